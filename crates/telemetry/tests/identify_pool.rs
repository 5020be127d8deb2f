//! The identify-then-calibrate step's identification (`identify_missing`, what `boresight
//! calibrate --telemetry --frames` runs) pools the frames' centroid noise: frames simulated
//! here with 0.5 px of centroid noise and given 0.1 px are identified more often with the noise
//! pooled than frame by frame, the pool finds the noise, and without pooling the rows are
//! those of a frame-by-frame loop of `Solver::identify`.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_detector::CameraModel;
use boresight_detector::frames_file::{FrameEntry, FramesFile};
use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::{Camera, Icrs, RAD_PER_DEG, Rotation};
use boresight_sim::export::export;
use boresight_sim::pipeline::Campaign;
use boresight_sim::scenario::Scenario;
use boresight_starid::{FieldOfView, IdentificationSky, Prior, Solver, SolverParams};
use boresight_telemetry::calibrate::{CalibrateParams, calibrate};
use boresight_telemetry::identify::{IdentifyParams, identify_missing};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{Telemetry, read_telemetry, write_telemetry};

/// Rows of the campaign; the first `EMPTIED` lose their camera solution.
const ROWS: u64 = 400;
const EMPTIED: usize = 300;
/// The frames' camera: 5 degrees (many frames of 3 or 4 stars, whose own residuals say little), 1024 px square (18 arcsec a pixel).
const FOV_DEG: f64 = 5.0;
const SIDE_PX: u32 = 1024;
/// The noise put on the centroids and the one the identification is given, pixels.
const NOISE_PX: f64 = 0.5;
const GIVEN_PX: f64 = 0.1;

/// A campaign exported as telemetry whose first [`EMPTIED`] rows have no camera solution, and a
/// frames file of their centroids: the catalogue stars to V 6 seen at each row's true camera
/// attitude, [`NOISE_PX`] of Gaussian noise on each axis, brightest first.
fn rows_and_frames() -> (System, Telemetry, FramesFile, Vec<Rotation<Icrs, Camera>>) {
    let text = format!(
        r#"(name: "pool", frames: {ROWS}, seed: 23, attitude: Random,
            gimbal: Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0)),
            tracker_noise: (2.0, 2.0, 15.0),
            truth: Chain(base_arcsec: (120.0, -80.0, 200.0), nonorthogonality_arcsec: 45.0,
                         mounting_arcsec: (-300.0, 150.0, 600.0),
                         encoder_offsets_arcsec: (1800.0, -900.0)),
            camera_attitude: Known(noise_arcsec: (2.0, 2.0, 30.0)))"#
    );
    let scenario = Scenario::parse(&text, "pool.ron").unwrap();
    let campaign = Campaign::new(scenario, None).unwrap();
    let mut scratch = campaign.scratch().unwrap();
    let records: Vec<_> = (0..ROWS)
        .map(|i| campaign.run_frame(i, &mut scratch))
        .collect();
    let mut e = export(&campaign, &records).unwrap();
    let camera = CameraModel::pinhole(SIDE_PX, SIDE_PX, FOV_DEG).unwrap();
    let catalog = boresight_catalog::Catalog::bundled().unwrap();
    let stars = boresight_starid::reference_stars(&catalog, 2025.0, 6.5);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Box-Muller: one standard normal draw.
    let mut normal = || {
        let (u, v): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let mut frames = Vec::new();
    let mut truths = Vec::new();
    for (row, truth) in e.rows.iter_mut().zip(&e.truth.frames).take(EMPTIED) {
        assert_eq!(row.frame_id, truth.frame_id);
        row.camera = None;
        row.camera_sigma_arcsec = None;
        row.camera_cov_arcsec2 = None;
        let q = truth.camera_true;
        let attitude = Rotation::<Icrs, Camera>::from_wxyz([q.0, q.1, q.2, q.3]).unwrap();
        let mut seen: Vec<([f64; 2], f64)> = stars
            .iter()
            .filter_map(|s| {
                let p = camera.project(&attitude.apply(&s.direction))?;
                let p = [p[0] + NOISE_PX * normal(), p[1] + NOISE_PX * normal()];
                let side = f64::from(SIDE_PX);
                ((0.0..side).contains(&p[0]) && (0.0..side).contains(&p[1])).then_some((p, s.v_mag))
            })
            .collect();
        seen.sort_by(|a, b| a.1.total_cmp(&b.1));
        truths.push(attitude);
        frames.push(FrameEntry {
            id: row.frame_id,
            centroids: seen.iter().map(|s| s.0).collect(),
            flux: Some(seen.iter().map(|s| 10f64.powf(-0.4 * s.1)).collect()),
            prior_q: None,
            truth: None,
            time: None,
            exposure_s: None,
        });
    }
    let system = System::parse(&e.system.to_ron(), "system.ron").unwrap();
    let csv = write_telemetry(&e.rows, "the pool test");
    let telemetry = read_telemetry(csv.as_bytes(), "telemetry.csv", &system, false).unwrap();
    let frames = FramesFile {
        fov_deg: FOV_DEG,
        width_px: SIDE_PX,
        height_px: SIDE_PX,
        epoch_year: Some(2025.0),
        frames,
    };
    (system, telemetry, frames, truths)
}

/// The emptied rows' camera attitudes after `identify_missing` with `pool_noise`, what it
/// reported, and how many identified rows have a boresight error (camera x and y) within 3 of
/// their sigmas on both axes.
fn identified(
    pool_noise: bool,
) -> (
    Vec<Option<Rotation<Icrs, Camera>>>,
    boresight_telemetry::identify::Identified,
    usize,
) {
    let (system, mut telemetry, frames, truths) = rows_and_frames();
    let catalog = boresight_catalog::Catalog::bundled().unwrap();
    let params = IdentifyParams {
        sigma_px: GIVEN_PX,
        pool_noise,
        ..IdentifyParams::default()
    };
    let id = identify_missing(
        &system,
        &mut telemetry,
        &CalibrateParams::default(),
        &frames,
        "frames.json",
        &catalog,
        &params,
    )
    .unwrap();
    let rows = &telemetry.rows[..EMPTIED];
    let within = rows
        .iter()
        .zip(&truths)
        .filter(|(r, truth)| {
            let (Some(q), Some(sigma)) = (r.camera, r.camera_sigma_arcsec) else {
                return false;
            };
            let d = (q.quaternion() * truth.quaternion().inverse()).scaled_axis()
                * boresight_frames::ARCSEC_PER_RAD;
            d.x.abs() < 3.0 * sigma[0] && d.y.abs() < 3.0 * sigma[1]
        })
        .count();
    (rows.iter().map(|r| r.camera).collect(), id, within)
}

#[test]
fn pooled_noise_identifies_more_rows_and_finds_the_noise() {
    // Oracle: the truth and the noise put in (0.5 px, 5 times the 0.1 px given). The pool's
    // estimate is within 5 % of 5 (its standard error over thousands of degrees of freedom is
    // about 1 %); identified again at the pool's bound, at least 10 % more of the rows are
    // identified than frame by frame, and at least 99 % of them have their camera x and y
    // error within 3 sigma (measured 2026-12-25: 217 rows alone, 211 within 3 sigma; 258
    // pooled, 257; factor 4.958 over 209 frames, 2,115 degrees of freedom).
    let (alone, a, a_within) = identified(false);
    let (pooled, p, p_within) = identified(true);
    assert_eq!((a.tried, p.tried), (EMPTIED, EMPTIED));
    assert_eq!(a.noise.pooled, None);
    let noise = p.noise.pooled.expect("enough degrees of freedom to pool");
    eprintln!(
        "rows identified: {} alone ({a_within} within 3 sigma), {} pooled ({p_within}) of \
         {EMPTIED}; pooled factor {:.3} (bound {:.3}) over {} frames, {:.0} dof",
        a.solved, p.solved, noise.estimate, noise.scale, noise.frames, noise.dof
    );
    assert!(
        (noise.estimate - NOISE_PX / GIVEN_PX).abs() < 0.25,
        "{noise:?}"
    );
    assert!(
        noise.dof >= 100.0 && noise.scale >= noise.estimate,
        "{noise:?}"
    );
    assert!(
        p.solved as f64 >= a.solved as f64 + 0.1 * EMPTIED as f64,
        "pooled {} against alone {}",
        p.solved,
        a.solved
    );
    // Within 3 sigma: at least 99 % of the pooled rows (a Gaussian 2-D error is beyond on
    // either axis in 0.5 %).
    assert!(
        p_within as f64 >= 0.99 * p.solved as f64,
        "within 3 sigma: pooled {p_within} of {}, alone {a_within} of {}",
        p.solved,
        a.solved
    );
    assert_eq!(alone.iter().filter(|c| c.is_some()).count(), a.solved);
    assert_eq!(pooled.iter().filter(|c| c.is_some()).count(), p.solved);
    assert!(
        p.noise.describe().contains("pooled over"),
        "{}",
        p.noise.describe()
    );
}

#[test]
fn without_pooling_the_rows_are_the_frame_by_frame_identifications() {
    // Oracle: the identification as it was before the pool, a loop of `Solver::identify` at
    // the given sigma in the first calibration's cone (1 degree), row by row.
    let (system, telemetry, frames, _) = rows_and_frames();
    let (cameras, id, _) = identified(false);
    let first = calibrate(&system, &telemetry, "first", &CalibrateParams::default()).unwrap();
    let model = first.calibration.model;
    let camera = frames.camera().unwrap();
    let field =
        FieldOfView::from_focal_px(f64::from(SIDE_PX), f64::from(SIDE_PX), camera.focal_px())
            .unwrap();
    let catalog = boresight_catalog::Catalog::bundled().unwrap();
    let sky = IdentificationSky::build(&catalog, 2025.0, 6.5, field).unwrap();
    let mut solver = Solver::new(sky.database(), SolverParams::default()).unwrap();
    let mut measured = Vec::new();
    let mut solved = 0;
    for ((row, frame), got) in telemetry.rows.iter().zip(&frames.frames).zip(&cameras) {
        boresight_detector::measured_stars(
            &camera,
            frame
                .centroids
                .iter()
                .enumerate()
                .map(|(i, &c)| (c, frame.flux_magnitude(i))),
            GIVEN_PX,
            &mut measured,
        );
        let angles =
            GimbalAngles::new(row.outer_deg * RAD_PER_DEG, row.inner_deg * RAD_PER_DEG).unwrap();
        let prior = Prior {
            attitude: model.predict_at(&row.tracker, &angles),
            radius_rad: RAD_PER_DEG,
        };
        let want = solver
            .identify(&measured, Some(&prior))
            .unwrap()
            .identified()
            .map(|s| s.attitude);
        solved += usize::from(want.is_some());
        assert_eq!(
            got.map(|r| *r.quaternion()),
            want.map(|r| *r.quaternion()),
            "frame {}",
            frame.id
        );
    }
    assert_eq!(solved, id.solved);
}
