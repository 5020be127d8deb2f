//! `boresight identify`: star identification of every frame of a FRAMES.json file, one JSON
//! line per frame.
//!
//! The database is read from `--db`, the cache or built once (`crate::database`; where it
//! came from, its size and time go to stderr), then the frames are
//! identified one after the other on one thread, each timed alone with a monotonic clock.
//!
//! A frame's own input errors (a centroid more than `CENTROID_MARGIN_PX` outside the image, a
//! flux list of the wrong length, a prior of the wrong norm) refuse that frame alone: its line
//! has `status: "refused"` and the reason; the other frames are identified. Every solved
//! (`solved`, `undetermined`) line carries the attitude's covariance and sigmas, every
//! unsolved one a `reason` with its numbers (docs/starid.md, "Output").

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use boresight_catalog::Catalog;
use boresight_detector::frames_file::FramesFile;
use boresight_detector::{CameraModel, measured_stars};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation};
use boresight_starid::{
    Basis, BatchFrame, FieldOfView, Identification, IdentificationSky, Outcome, Prior,
    SolverParams, identify_batch,
};

/// Flags of `boresight identify`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The frames to identify (FRAMES.json).
    #[arg(long)]
    frames: PathBuf,
    /// Where to write one JSON line per frame (standard output when absent).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an existing --out file.
    #[arg(long)]
    force: bool,
    /// Faintest catalogue V magnitude in the database.
    #[arg(long, default_value_t = 6.5, value_parser = crate::flags::MAG_LIMIT.parser())]
    mag_limit: f64,
    /// Epoch of the observations (Julian year); overrides the file's `epoch_year`.
    #[arg(long, value_parser = crate::flags::EPOCH_YEAR.parser())]
    epoch_year: Option<f64>,
    /// Use each frame's `prior_q` with this cone radius, degrees (lost in space when absent).
    #[arg(long, value_parser = crate::flags::PRIOR_DEG.parser())]
    prior_deg: Option<f64>,
    /// One-axis centroid noise, pixels: the first level searched (the triangle and match
    /// tolerances follow it).
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::SIGMA_PX.parser())]
    sigma_px: f64,
    /// The largest centroid noise searched, pixels: levels `sigma_px * 2.5^k` up to it are
    /// tried until one solves (equal to --sigma-px: no search).
    #[arg(long, default_value_t = 1.0, value_parser = crate::flags::SIGMA_PX.parser())]
    max_sigma_px: f64,
    /// Accept a frame of 4 or more centroids whose single surviving triangle interpretation
    /// did not verify (the other centroids stay unexplained). Solves 3 real stars plus false
    /// detections; risk: a wrong triangle is then guarded only by its uniqueness and the
    /// predicted-but-unseen test (docs/starid.md).
    #[arg(long)]
    accept_unverified: bool,
    /// Identify each frame with --sigma-px alone. By default the frames, one camera's, pool
    /// their residuals into the camera's centroid noise and are identified again with it
    /// (when they give at least 100 degrees of freedom; docs/starid.md, "Noise").
    #[arg(long)]
    no_pool_noise: bool,
    /// Relative uncertainty of the focal length (widens the triangle tolerance).
    #[arg(long, default_value_t = SolverParams::default().scale_sigma,
          value_parser = crate::flags::SCALE_SIGMA.parser())]
    scale_sigma: f64,
    #[command(flatten)]
    db: crate::database::DbArgs,
}

/// The magnitudes some generators (`make_frames.py`) write beside the centroids.
#[derive(Debug, Deserialize)]
struct MagsFile {
    frames: Vec<MagsEntry>,
}

#[derive(Debug, Deserialize)]
struct MagsEntry {
    #[serde(default)]
    mags: Option<Vec<f64>>,
}

/// One line of RESULTS.jsonl.
#[derive(Debug, Serialize)]
struct ResultLine {
    id: u64,
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    camera_q: Option<[f64; 4]>,
    matched: Vec<[u64; 2]>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    accuracy: Option<Accuracy>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<Reason>,
    time_us: f64,
}

/// The accuracy of an identified frame's attitude.
#[derive(Debug, Serialize)]
pub(crate) struct Accuracy {
    /// Covariance of the attitude error (small rotation about camera x, y, z = roll), arcsec^2.
    covariance_arcsec2: [[f64; 3]; 3],
    boresight_sigma_arcsec: f64,
    roll_sigma_arcsec: f64,
    residual_rms_arcsec: f64,
    /// The centroid noise the solution implies (the level searched and the residuals).
    sigma_px_estimated: f64,
    basis: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    false_match_probability: Option<f64>,
    predicted_bright: u32,
    unseen_bright: u32,
}

/// Why a frame is not solved, with its numbers.
#[derive(Debug, Serialize)]
pub(crate) struct Reason {
    message: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    stars_used: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    triangles_tried: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hypotheses: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    noise_levels: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    best_candidate: Option<BestLine>,
}

#[derive(Debug, Serialize)]
pub(crate) struct BestLine {
    hips: [u32; 3],
    centroids: [usize; 3],
    predicted: u32,
    matched: u32,
    predicted_bright: u32,
    unseen_bright: u32,
    false_match_probability: f64,
    rejection: &'static str,
}

/// The accuracy fields of an identified frame (`sigma_px` the first level searched).
pub(crate) fn accuracy(id: &Identification, sigma_px: f64) -> Option<Accuracy> {
    let s = id.identified()?;
    let a2 = ARCSEC_PER_RAD * ARCSEC_PER_RAD;
    Some(Accuracy {
        covariance_arcsec2: std::array::from_fn(|i| {
            std::array::from_fn(|j| s.covariance[(i, j)] * a2)
        }),
        boresight_sigma_arcsec: s.boresight_sigma_rad() * ARCSEC_PER_RAD,
        roll_sigma_arcsec: s.roll_sigma_rad() * ARCSEC_PER_RAD,
        residual_rms_arcsec: s.residual_rms_rad * ARCSEC_PER_RAD,
        sigma_px_estimated: sigma_px * s.noise_scale,
        basis: match s.basis {
            Basis::Verified => "verified",
            Basis::UniqueTriangle => "unique_triangle",
        },
        false_match_probability: s.false_match_probability,
        predicted_bright: s.predicted_bright,
        unseen_bright: s.unseen_bright,
    })
}

/// The reason of an unsolved frame, with the work done and the closest candidate.
pub(crate) fn reason(id: &Identification, params: &SolverParams) -> Option<Reason> {
    let d = &id.diagnostics;
    let mut message = match &id.outcome {
        Outcome::Solved(_) => return None,
        Outcome::Undetermined(s) => format!(
            "the stars are identified but the attitude misses the stated accuracy: boresight \
             sigma {:.1} arcsec (at most {:.1}), roll sigma {:.1} arcsec (at most {:.1})",
            s.boresight_sigma_rad() * ARCSEC_PER_RAD,
            params.max_boresight_sigma_rad * ARCSEC_PER_RAD,
            s.roll_sigma_rad() * ARCSEC_PER_RAD,
            params.max_roll_sigma_rad * ARCSEC_PER_RAD
        ),
        Outcome::TooFewStars { stars } => {
            format!("{stars} centroids: at least 3 are needed")
        }
        Outcome::NoMatch => match &d.best {
            None => "no catalogue triangle within the tolerance of any measured triangle".into(),
            Some(b) => format!(
                "no candidate accepted; the best was refused: {}",
                b.rejection.as_str()
            ),
        },
        Outcome::Ambiguous { candidates } => format!(
            "{} interpretations survive the gates (at least {}); none is chosen",
            d.interpretations,
            candidates.len()
        ),
    };
    if d.budget_spent && matches!(id.outcome, Outcome::NoMatch | Outcome::Ambiguous { .. }) {
        message.push_str(&format!(
            "; the search stopped when the frame's work budget was spent ({} catalogue \
             triangles walked, {} match tests; docs/starid.md): the tolerances (--sigma-px, \
             --scale-sigma) are too wide to identify this frame",
            d.tree_candidates, d.match_tests
        ));
    }
    Some(Reason {
        message,
        stars_used: Some(d.stars_used),
        triangles_tried: Some(d.triangles),
        hypotheses: Some(d.hypotheses),
        noise_levels: Some(d.noise_levels),
        best_candidate: d.best.map(|b| BestLine {
            hips: b.hips,
            centroids: b.measured,
            predicted: b.predicted,
            matched: b.matched,
            predicted_bright: b.predicted_bright,
            unseen_bright: b.unseen_bright,
            false_match_probability: b.false_match_probability,
            rejection: b.rejection.as_str(),
        }),
    })
}

/// The status word of an outcome in RESULTS.jsonl.
pub fn status(outcome: &Outcome) -> &'static str {
    match outcome {
        Outcome::Solved(_) => "solved",
        Outcome::Undetermined(_) => "undetermined",
        Outcome::TooFewStars { .. } => "too_few_stars",
        Outcome::NoMatch => "no_match",
        Outcome::Ambiguous { .. } => "ambiguous",
    }
}

/// The identification sky of `camera` from the bundled catalogue at `epoch_year` to
/// `mag_limit` (`boresight_starid::IdentificationSky`), always built (no cache), its build
/// time and size printed to stderr.
pub fn build_sky(
    camera: &CameraModel,
    mag_limit: f64,
    epoch_year: f64,
) -> anyhow::Result<IdentificationSky> {
    sky_for(
        camera,
        mag_limit,
        epoch_year,
        &crate::database::DbArgs::build_only(),
    )
}

/// The identification sky of `camera` as [`build_sky`], its database from `--db`, the cache
/// or a build ([`crate::database::sky`]).
pub fn sky_for(
    camera: &CameraModel,
    mag_limit: f64,
    epoch_year: f64,
    db: &crate::database::DbArgs,
) -> anyhow::Result<IdentificationSky> {
    let catalog = Catalog::bundled().context("loading the bundled catalogue")?;
    let field = FieldOfView::from_focal_px(
        f64::from(camera.width_px()),
        f64::from(camera.height_px()),
        camera.focal_px(),
    )?;
    crate::database::sky(&catalog, epoch_year, mag_limit, field, db)
}

/// Solver parameters for a focal-length uncertainty.
pub fn solver_params(scale_sigma: f64) -> SolverParams {
    SolverParams {
        scale_sigma,
        ..SolverParams::default()
    }
}

/// Solver parameters of `boresight identify`'s flags: the focal-length uncertainty, the
/// noise levels from `sigma_px` to `max_sigma_px`, and `accept_unverified_unique`.
pub fn identify_params(
    scale_sigma: f64,
    sigma_px: f64,
    max_sigma_px: f64,
    accept_unverified: bool,
) -> SolverParams {
    SolverParams {
        max_noise_scale: (max_sigma_px / sigma_px).max(1.0),
        accept_unverified_unique: accept_unverified,
        ..solver_params(scale_sigma)
    }
}

/// `[[centroid_index, hip], ...]` of an identification.
pub(crate) fn matched_pairs(id: &Identification) -> Vec<[u64; 2]> {
    id.identified()
        .map(|s| {
            s.matched
                .iter()
                .map(|m| [m.measured as u64, u64::from(m.hip)])
                .collect()
        })
        .unwrap_or_default()
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let inputs = crate::output::Inputs::new().with("--frames", &args.frames);
    let out = match &args.out {
        Some(path) => Some(crate::output::file(path, &inputs, args.force)?),
        None => None,
    };
    let name = args.frames.display().to_string();
    let text = crate::input::read_text(&args.frames, crate::input::FRAMES)?;
    let file = FramesFile::parse(&text, &name)?;
    let mags: Option<MagsFile> = serde_json::from_str(&text).ok();
    let camera = file.camera().with_context(|| format!("{name}: camera"))?;
    let epoch = args.epoch_year.or(file.epoch_year).unwrap_or(2025.0);
    let sky = sky_for(&camera, args.mag_limit, epoch, &args.db)?;
    let params = identify_params(
        args.scale_sigma,
        args.sigma_px,
        args.max_sigma_px,
        args.accept_unverified,
    );
    let prior_rad = args.prior_deg.map(f64::to_radians);

    // Each frame's stars, or the reason its input is refused; then one batch of the others
    // (`boresight_starid::identify_batch`: a first pass at --sigma-px, the noise pooled, a
    // second pass at it).
    let mut inputs: Vec<Result<usize, String>> = Vec::with_capacity(file.frames.len());
    let mut batch = Vec::with_capacity(file.frames.len());
    let mut refused = 0usize;
    // The whole per-frame work (checks, unprojection, identification, result line), beside
    // each line's `time_us` of the identification alone: what the Python bindings' one-thread
    // `identify_many` is measured against (docs/performance.md).
    let loop_start = Instant::now();
    for (index, frame) in file.frames.iter().enumerate() {
        if let Err(e) = file.check_frame(index, &name) {
            refused += 1;
            inputs.push(Err(e.to_string()));
            continue;
        }
        // Magnitudes: the generator's `mags`, or instrumental ones from `flux`.
        let file_mags = mags
            .as_ref()
            .and_then(|m| m.frames.get(index))
            .and_then(|m| m.mags.as_ref())
            .filter(|m| m.len() == frame.centroids.len());
        let magnitude = |i: usize| match file_mags {
            Some(m) => m.get(i).copied(),
            None => frame.flux_magnitude(i),
        };
        let mut measured = Vec::new();
        measured_stars(
            &camera,
            frame
                .centroids
                .iter()
                .enumerate()
                .map(|(i, &c)| (c, magnitude(i))),
            args.sigma_px,
            &mut measured,
        );
        let prior = match (prior_rad, frame.prior_q) {
            (Some(radius_rad), Some(q)) => Some(Prior {
                attitude: Rotation::<Icrs, Camera>::from_wxyz(q)
                    .with_context(|| format!("{name}: frame {index}: prior_q"))?,
                radius_rad,
            }),
            (Some(_), None) => anyhow::bail!(
                "{name}: frame {index} (id {}): --prior-deg given but the frame has no prior_q",
                frame.id
            ),
            _ => None,
        };
        inputs.push(Ok(batch.len()));
        batch.push(BatchFrame {
            stars: measured,
            prior,
        });
    }
    let result =
        identify_batch(sky.database(), params, &batch, !args.no_pool_noise).map_err(|e| {
            let id = inputs
                .iter()
                .zip(&file.frames)
                .find(|(k, _)| k.as_ref().is_ok_and(|&k| k == e.frame))
                .map_or(0, |(_, f)| f.id);
            anyhow::anyhow!("{name}: frame id {id}: {}", e.source)
        })?;
    // The sigma the second pass gave the stars (the first's when nothing was pooled).
    let sigma_px = args.sigma_px * result.pooled.map_or(1.0, |p| p.scale);
    let mut solved = 0usize;
    let mut lines = Vec::with_capacity(file.frames.len());
    for (input, frame) in inputs.into_iter().zip(&file.frames) {
        let k = match input {
            Ok(k) => k,
            Err(message) => {
                lines.push(ResultLine {
                    id: frame.id,
                    status: "refused",
                    camera_q: None,
                    matched: Vec::new(),
                    accuracy: None,
                    reason: Some(Reason {
                        message,
                        stars_used: None,
                        triangles_tried: None,
                        hypotheses: None,
                        noise_levels: None,
                        best_candidate: None,
                    }),
                    time_us: 0.0,
                });
                continue;
            }
        };
        let id = &result.identifications[k];
        if id.solution().is_some() {
            solved += 1;
        }
        let time_us = result.seconds[k] * 1e6;
        lines.push(ResultLine {
            id: frame.id,
            status: status(&id.outcome),
            camera_q: id.identified().map(|s| s.attitude.to_wxyz()),
            matched: matched_pairs(id),
            accuracy: accuracy(id, sigma_px),
            reason: reason(id, &params),
            time_us: (time_us * 1000.0).round() / 1000.0,
        });
    }
    let loop_us = loop_start.elapsed().as_secs_f64() * 1e6;
    let mut buf = Vec::new();
    for line in &lines {
        serde_json::to_writer(&mut buf, line)?;
        buf.push(b'\n');
    }
    match out {
        Some(mut pending) => {
            pending.file().write_all(&buf)?;
            pending.commit()?;
        }
        None => std::io::stdout().write_all(&buf)?,
    }
    // (An empty sum of floats is -0.)
    let identify_us: f64 = lines.iter().map(|l| l.time_us).sum::<f64>() + 0.0;
    let per_frame = |us: f64| us / lines.len().max(1) as f64;
    match &result.pooled {
        Some(p) => eprintln!(
            "centroid noise pooled over {} frames ({} left out, {:.0} degrees of freedom): \
             {:.3} px (upper 95 % bound {:.3} px, given {} px); every frame identified again \
             at the bound",
            p.frames,
            p.trimmed,
            p.dof,
            args.sigma_px * p.estimate,
            sigma_px,
            args.sigma_px
        ),
        None if !args.no_pool_noise => eprintln!(
            "centroid noise not pooled: fewer than {} degrees of freedom from the frames \
             identified with 4 or more stars; every frame at the given {} px and its own \
             residuals",
            boresight_starid::MIN_POOL_DOF,
            args.sigma_px
        ),
        None => {}
    }
    eprintln!(
        "identified {solved} of {} frames ({refused} refused for their input): {:.2} us a \
         frame, of which the identification {:.2} us (both passes)",
        lines.len(),
        per_frame(loop_us),
        per_frame(identify_us)
    );
    Ok(())
}
