//! `cargo xtask bench-identify`: success, false-solution and time figures of the star
//! identification over seeded random frames, scenario by scenario (the Targets of the star
//! identification issue; results in `docs/performance.md`).
//!
//! Frames are generated here from the bundled catalogue: a uniformly random attitude, the stars
//! to the magnitude limit that fall on the image of a pinhole camera (whose true focal length
//! may differ from the nominal one the solver uses), Gaussian centroid noise, optional dropped
//! stars, Poisson false stars, magnitude noise (which reorders the brightness ranking), and an
//! optional prior: the truth turned by a random rotation of uniformly random angle in
//! `[0, prior]`. Identification runs on one thread, each frame timed alone.
//!
//! A solution is correct when its boresight is within 36 arcsec and its rotation about the
//! boresight within 0.1 degree of the truth; any other solution is false.

use std::time::Instant;

use anyhow::Context;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};

use boresight_catalog::{Catalog, StarIndex};
use boresight_detector::CameraModel;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};
use boresight_starid::{Database, MeasuredStar, Outcome, Prior, ReferenceStar, Solver};

use boresight_cli::identify::{build_database, measured_stars, solver_params};

/// Flags of `cargo xtask bench-identify`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Frames per scenario.
    #[arg(long, default_value_t = 1000)]
    frames: usize,
    /// Master seed (each scenario mixes in its own index).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Only the scenarios whose name contains this.
    #[arg(long)]
    only: Option<String>,
    /// Epoch of the simulated sky (Julian year).
    #[arg(long, default_value_t = 2025.0)]
    epoch_year: f64,
}

#[derive(Debug, Clone)]
struct Scenario {
    name: &'static str,
    fov_deg: f64,
    mag_limit: f64,
    noise_px: f64,
    drop_prob: f64,
    false_stars: f64,
    mag_sigma: f64,
    /// True focal length = nominal * (1 + focal_error).
    focal_error: f64,
    prior_deg: Option<f64>,
    /// The solver's focal-scale sigma (None: default).
    scale_sigma: Option<f64>,
    /// The solver's `accept_unverified_unique`.
    accept_unverified: bool,
}

const BASE: Scenario = Scenario {
    name: "lost-in-space",
    fov_deg: 5.0,
    mag_limit: 6.5,
    noise_px: 0.1,
    drop_prob: 0.0,
    false_stars: 0.0,
    mag_sigma: 0.0,
    focal_error: 0.0,
    prior_deg: None,
    scale_sigma: None,
    accept_unverified: false,
};

fn scenarios() -> Vec<Scenario> {
    vec![
        BASE,
        Scenario {
            name: "prior-3deg",
            prior_deg: Some(3.0),
            ..BASE
        },
        Scenario {
            name: "fov-10deg",
            fov_deg: 10.0,
            ..BASE
        },
        Scenario {
            name: "drop-10pct",
            drop_prob: 0.1,
            ..BASE
        },
        Scenario {
            name: "false-star-1",
            false_stars: 1.0,
            ..BASE
        },
        Scenario {
            name: "false-star-1-accept-unverified",
            false_stars: 1.0,
            accept_unverified: true,
            ..BASE
        },
        Scenario {
            name: "mag-noise-0.3",
            mag_sigma: 0.3,
            ..BASE
        },
        Scenario {
            name: "noise-0.3px",
            noise_px: 0.3,
            ..BASE
        },
        Scenario {
            name: "focal-1e-4",
            focal_error: 1e-4,
            ..BASE
        },
        Scenario {
            name: "focal-1e-3",
            focal_error: 1e-3,
            ..BASE
        },
        Scenario {
            name: "focal-1e-3-scale-sigma-1e-3",
            focal_error: 1e-3,
            scale_sigma: Some(1e-3),
            ..BASE
        },
    ]
}

/// One simulated frame.
struct Frame {
    truth: UnitQuaternion<f64>,
    centroids: Vec<[f64; 2]>,
    mags: Vec<f64>,
    /// HIP number of each centroid (0 for a false star).
    hips: Vec<u32>,
    /// Real (catalogue) stars among the centroids.
    real: usize,
    prior: Option<UnitQuaternion<f64>>,
}

fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    loop {
        let v: [f64; 4] = std::array::from_fn(|_| StandardNormal.sample(rng));
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 1e-6 {
            return UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v[0] / n,
                v[1] / n,
                v[2] / n,
                v[3] / n,
            ));
        }
    }
}

fn simulate(
    s: &Scenario,
    index: &StarIndex,
    true_camera: &CameraModel,
    rng: &mut ChaCha8Rng,
    cone: &mut Vec<usize>,
) -> Frame {
    let truth = random_rotation(rng);
    let to_icrs = truth.inverse();
    let boresight = UnitVector::<Icrs>::from_unit_unchecked(to_icrs * Vector3::z());
    index.cone_into(&boresight, true_camera.corner_radius_rad() + 1e-3, cone);
    let mut stars: Vec<([f64; 2], f64, u32)> = Vec::new();
    let mut real = 0;
    for &i in cone.iter() {
        let star = &index.stars()[i];
        let v = UnitVector::<Camera>::from_unit_unchecked(truth * star.direction.as_vector());
        let Some(p) = true_camera.project_in_image(&v) else {
            continue;
        };
        let nx: f64 = StandardNormal.sample(rng);
        let ny: f64 = StandardNormal.sample(rng);
        let nm: f64 = StandardNormal.sample(rng);
        if s.drop_prob > 0.0 && rng.random::<f64>() < s.drop_prob {
            continue;
        }
        let p = [p[0] + s.noise_px * nx, p[1] + s.noise_px * ny];
        real += 1;
        stars.push((p, star.v_mag + s.mag_sigma * nm, star.hip));
    }
    if s.false_stars > 0.0 {
        let count = Poisson::new(s.false_stars)
            .map(|d| d.sample(rng))
            .unwrap_or(0.0) as usize;
        let (w, h) = (
            f64::from(true_camera.width_px()),
            f64::from(true_camera.height_px()),
        );
        for _ in 0..count {
            let p = [rng.random_range(0.0..w), rng.random_range(0.0..h)];
            stars.push((p, rng.random_range(2.0..s.mag_limit), 0));
        }
    }
    stars.sort_by(|a, b| a.1.total_cmp(&b.1));
    let prior = s.prior_deg.map(|deg| {
        let axis = random_rotation(rng) * Vector3::x();
        let angle = rng.random_range(0.0..deg.to_radians());
        UnitQuaternion::from_scaled_axis(axis * angle) * truth
    });
    Frame {
        truth,
        centroids: stars.iter().map(|s| s.0).collect(),
        mags: stars.iter().map(|s| s.1).collect(),
        hips: stars.iter().map(|s| s.2).collect(),
        real,
        prior,
    }
}

#[derive(Debug, Default)]
struct Tally {
    frames: usize,
    solved: usize,
    correct: usize,
    false_solutions: usize,
    ambiguous: usize,
}

impl Tally {
    fn add(&mut self, solved: bool, correct: bool, ambiguous: bool) {
        self.frames += 1;
        self.solved += usize::from(solved);
        self.correct += usize::from(correct);
        self.false_solutions += usize::from(solved && !correct);
        self.ambiguous += usize::from(ambiguous);
    }

    fn pct(&self, k: usize) -> f64 {
        if self.frames == 0 {
            f64::NAN
        } else {
            100.0 * k as f64 / self.frames as f64
        }
    }
}

/// Boresight error and rotation about the boresight (radians) of `solved` against `truth`.
fn errors(solved: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> (f64, f64) {
    // Error rotation of the camera frame onto itself.
    let e = solved * truth.inverse();
    let v = e.scaled_axis();
    (v.x.hypot(v.y), v.z.abs())
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

pub(crate) fn run(args: &Args) -> anyhow::Result<()> {
    let catalog = Catalog::bundled()
        .context("loading the bundled catalogue")?
        .propagate_to(args.epoch_year);
    println!(
        "| scenario | frames | >=3 stars: correct | =3: correct | =4: correct | false (all) | ambiguous | median us | p99 us | max us |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut built: Vec<(f64, f64, Database, Vec<ReferenceStar>)> = Vec::new();
    for s in scenarios() {
        if args
            .only
            .as_ref()
            .is_some_and(|o| !s.name.contains(o.as_str()))
        {
            continue;
        }
        let camera = CameraModel::pinhole(1024, 1024, s.fov_deg)?;
        let true_camera = camera.with_focal_px(camera.focal_px() * (1.0 + s.focal_error))?;
        if !built.iter().any(|b| b.0 == s.fov_deg && b.1 == s.mag_limit) {
            let stars = boresight_cli::identify::reference_stars(s.mag_limit, args.epoch_year)?;
            let (db, _) = build_database(&stars, &camera, s.mag_limit)?;
            built.push((s.fov_deg, s.mag_limit, db, stars));
        }
        let Some((_, _, db, _)) = built
            .iter()
            .find(|b| b.0 == s.fov_deg && b.1 == s.mag_limit)
        else {
            anyhow::bail!("database for {} missing", s.name);
        };
        let index = StarIndex::new(&catalog, s.mag_limit);
        let params = boresight_starid::SolverParams {
            accept_unverified_unique: s.accept_unverified,
            ..solver_params(
                s.scale_sigma
                    .unwrap_or(boresight_starid::SolverParams::default().scale_sigma),
            )
        };
        let mut solver = Solver::new(db, params)?;
        // The scenario's seed depends on its name, not its position in the list.
        let name_hash = s.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        });
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ name_hash);
        let mut cone = Vec::new();
        let mut measured: Vec<MeasuredStar> = Vec::new();
        let (mut ge3, mut eq3, mut eq4, mut all) = (
            Tally::default(),
            Tally::default(),
            Tally::default(),
            Tally::default(),
        );
        let mut times = Vec::with_capacity(args.frames);
        let mut fail_kinds = [0usize; 4];
        let mut imprecise = 0usize;
        for _ in 0..args.frames {
            let frame = simulate(&s, &index, &true_camera, &mut rng, &mut cone);
            measured_stars(
                &camera,
                &frame.centroids,
                Some(&frame.mags),
                s.noise_px,
                &mut measured,
            );
            let prior = frame.prior.map(|q| Prior {
                attitude: Rotation::from_unit_quaternion(q),
                radius_rad: s.prior_deg.unwrap_or(0.0).to_radians(),
            });
            let start = Instant::now();
            let id = solver.identify(&measured, prior.as_ref())?;
            times.push(start.elapsed().as_secs_f64() * 1e6);
            let (solved, correct) = match id.solution() {
                Some(sol) => {
                    let (bore, roll) = errors(sol.attitude.quaternion(), &frame.truth);
                    (
                        true,
                        bore * ARCSEC_PER_RAD <= 36.0 && roll.to_degrees() <= 0.1,
                    )
                }
                None => (false, false),
            };
            if let (Some(sol), false) = (id.solution(), correct) {
                let (bore, roll) = errors(sol.attitude.quaternion(), &frame.truth);
                let right_stars = sol.matched.iter().all(|m| frame.hips[m.measured] == m.hip);
                if right_stars {
                    imprecise += 1;
                } else {
                    let pairs: Vec<String> = sol
                        .matched
                        .iter()
                        .map(|m| format!("{}:{}/{}", m.measured, m.hip, frame.hips[m.measured]))
                        .collect();
                    eprintln!("    matched (centroid:hip/true hip): {}", pairs.join(" "));
                }
                eprintln!(
                    "  {}: false solution ({}): {} real of {} centroids, {:?}, {} matched, p_false {:?}, boresight error {:.1} arcsec, roll error {:.3} deg",
                    s.name,
                    if right_stars {
                        "right stars, attitude off"
                    } else {
                        "wrong stars"
                    },
                    frame.real,
                    frame.centroids.len(),
                    sol.basis,
                    sol.matched.len(),
                    sol.false_match_probability,
                    bore * ARCSEC_PER_RAD,
                    roll.to_degrees()
                );
            }
            let ambiguous = matches!(id.outcome, Outcome::Ambiguous { .. });
            if frame.real >= 3 && !solved {
                let kind = match id.outcome {
                    Outcome::TooFewStars { .. } => 0,
                    Outcome::NoMatch => 1,
                    Outcome::Ambiguous { .. } => 2,
                    Outcome::Solved(_) => 3,
                };
                fail_kinds[kind] += 1;
            }
            if std::env::var_os("BENCH_DEBUG").is_some() && frame.real == 3 && !solved {
                eprintln!(
                    "    debug: {} centroids, hips {:?}, {:?}",
                    frame.centroids.len(),
                    frame.hips,
                    id.diagnostics
                );
            }
            all.add(solved, correct, ambiguous);
            if frame.real >= 3 {
                ge3.add(solved, correct, ambiguous);
            }
            if frame.real == 3 {
                eq3.add(solved, correct, ambiguous);
            }
            if frame.real == 4 {
                eq4.add(solved, correct, ambiguous);
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| {} | {} | {:.2} % ({}/{}) | {:.2} % ({}/{}) | {:.2} % ({}/{}) | {:.2} % ({}) | {} | {:.1} | {:.1} | {:.1} |",
            s.name,
            all.frames,
            ge3.pct(ge3.correct),
            ge3.correct,
            ge3.frames,
            eq3.pct(eq3.correct),
            eq3.correct,
            eq3.frames,
            eq4.pct(eq4.correct),
            eq4.correct,
            eq4.frames,
            all.pct(all.false_solutions),
            all.false_solutions,
            all.ambiguous,
            percentile(&times, 0.5),
            percentile(&times, 0.99),
            times.last().copied().unwrap_or(f64::NAN),
        );
        eprintln!(
            "  {}: unsolved frames with >= 3 real stars: no_match {}, ambiguous {}; false solutions with the right stars: {imprecise}",
            s.name, fail_kinds[1], fail_kinds[2]
        );
    }
    Ok(())
}
