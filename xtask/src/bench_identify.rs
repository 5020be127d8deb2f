//! `cargo xtask bench-identify`: success, false-solution and time figures of the star
//! identification over seeded random frames, scenario by scenario (the Targets of the star
//! identification issue; results in `docs/performance.md`).
//!
//! Frames come from the workspace's own pieces: a uniformly random attitude
//! (`Rotation::uniform`), the centroid-level simulator of `boresight-detector` on a pinhole
//! camera (whose true focal length may differ from the nominal one the solver uses) with
//! Gaussian centroid noise, optional dropped stars, Poisson false stars and magnitude noise
//! (which reorders the brightness ranking), the identification sky of `boresight-starid`, the
//! centroids turned into measured stars by `boresight_detector::measured_stars`, and an
//! optional prior: the truth turned by a random rotation of uniformly random angle in
//! `[0, prior]`. Identification runs on one thread, each frame timed alone.
//!
//! A solution is judged by the workspace's one false-solution rule,
//! `boresight_starid::SolutionCheck::CAMPAIGN` (boresight within 36 arcsec and rotation within
//! 0.1 degree of the truth), the rule the campaigns and their reports use.

use anyhow::Context;
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_catalog::{Catalog, StarIndex};
use boresight_detector::{
    CameraModel, CentroidNoise, CentroidSimParams, CentroidSimulator, Photometry, SkyView,
    measured_stars,
};
use boresight_frames::{Camera, Icrs, RAD_PER_DEG, Rotation};
use boresight_starid::{
    BatchFrame, IdentificationSky, MeasuredStar, Outcome, Prior, SolutionCheck, SolutionErrors,
    Verdict, identify_batch,
};

use boresight_cli::identify::{build_sky, identify_params};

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
    /// Identify each frame alone with the assumed noise (no pooled second pass).
    #[arg(long)]
    no_pool: bool,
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
            name: "fov-2deg",
            fov_deg: 2.0,
            ..BASE
        },
        Scenario {
            name: "fov-10deg",
            fov_deg: 10.0,
            ..BASE
        },
        Scenario {
            name: "fov-20deg",
            fov_deg: 20.0,
            ..BASE
        },
        Scenario {
            name: "fov-30deg",
            fov_deg: 30.0,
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
            name: "false-star-2",
            false_stars: 2.0,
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
            name: "mag-noise-0.5",
            mag_sigma: 0.5,
            ..BASE
        },
        Scenario {
            name: "noise-0.05px",
            noise_px: 0.05,
            ..BASE
        },
        Scenario {
            name: "noise-0.3px",
            noise_px: 0.3,
            ..BASE
        },
        Scenario {
            name: "noise-0.5px",
            noise_px: 0.5,
            ..BASE
        },
        Scenario {
            name: "noise-1px",
            noise_px: 1.0,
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

/// The centroid sigma the solver is given, whatever the scenario's noise: `boresight
/// identify`'s default `--sigma-px` (the noise is searched from it up to 1 px).
const ASSUMED_SIGMA_PX: f64 = 0.1;

/// One simulated frame.
struct Frame {
    truth: Rotation<Icrs, Camera>,
    centroids: Vec<[f64; 2]>,
    mags: Vec<f64>,
    /// HIP number of each centroid (0 for a false star).
    hips: Vec<u32>,
    /// Real (catalogue) stars among the centroids.
    real: usize,
    prior: Option<Rotation<Icrs, Camera>>,
}

/// The detector's centroid simulator for a scenario's true camera.
fn simulator<'a>(
    s: &Scenario,
    index: &'a StarIndex,
    true_camera: &CameraModel,
) -> anyhow::Result<CentroidSimulator<'a>> {
    let params = CentroidSimParams {
        noise: CentroidNoise::FixedPx(s.noise_px),
        limiting_mag: s.mag_limit,
        rolloff_mag: 0.0,
        drop_probability: s.drop_prob,
        false_stars_per_frame: s.false_stars,
        false_star_mag: [2.0, s.mag_limit],
        mag_sigma: s.mag_sigma,
    };
    let view = SkyView::new(*true_camera, Photometry::paper())?;
    Ok(CentroidSimulator::new(view, index, params)?)
}

fn simulate(s: &Scenario, sim: &mut CentroidSimulator<'_>, rng: &mut ChaCha8Rng) -> Frame {
    let truth = Rotation::<Icrs, Camera>::uniform(rng);
    let frame = sim.simulate(&truth, rng);
    let centroids: Vec<[f64; 2]> = frame.centroids.iter().map(|c| c.pixel).collect();
    let mags: Vec<f64> = frame.centroids.iter().map(|c| c.mag).collect();
    let hips: Vec<u32> = frame.centroids.iter().map(|c| c.hip.unwrap_or(0)).collect();
    let real = frame.centroids.iter().filter(|c| c.hip.is_some()).count();
    let prior = s.prior_deg.map(|deg| {
        let axis = Rotation::<Camera, Camera>::uniform(rng).quaternion() * Vector3::x();
        let angle = rng.random_range(0.0..deg * RAD_PER_DEG);
        // A rotation of the camera frame by a random angle about a random axis.
        Rotation::<Camera, Camera>::from_rotation_vector(axis * angle)
            .unwrap_or(Rotation::identity())
            * truth
    });
    Frame {
        truth,
        centroids,
        mags,
        hips,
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
        "| scenario | frames | >=3 stars: correct | =3: correct | =4: correct | >=4: correct | false (all) | ambiguous | undetermined | boresight > 3 sigma | median us | p99 us | max us |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut built: Vec<(f64, f64, IdentificationSky)> = Vec::new();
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
            let sky = build_sky(&camera, s.mag_limit, args.epoch_year)?;
            built.push((s.fov_deg, s.mag_limit, sky));
        }
        let Some((_, _, sky)) = built
            .iter()
            .find(|b| b.0 == s.fov_deg && b.1 == s.mag_limit)
        else {
            anyhow::bail!("database for {} missing", s.name);
        };
        let index = StarIndex::new(&catalog, s.mag_limit);
        let params = identify_params(
            s.scale_sigma
                .unwrap_or(boresight_starid::SolverParams::default().scale_sigma),
            ASSUMED_SIGMA_PX,
            1.0,
            s.accept_unverified,
        );
        // The scenario's seed depends on its name, not its position in the list.
        let name_hash = s.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        });
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ name_hash);
        let mut sim = simulator(&s, &index, &true_camera)?;
        // Every frame simulated first: the frames of a scenario are one camera's, and the
        // batch pools their noise (`boresight_starid::identify_batch`).
        let mut frames = Vec::with_capacity(args.frames);
        let mut batch = Vec::with_capacity(args.frames);
        for _ in 0..args.frames {
            let frame = simulate(&s, &mut sim, &mut rng);
            let mut measured: Vec<MeasuredStar> = Vec::new();
            measured_stars(
                &camera,
                frame
                    .centroids
                    .iter()
                    .zip(&frame.mags)
                    .map(|(&c, &m)| (c, Some(m))),
                ASSUMED_SIGMA_PX,
                &mut measured,
            );
            let prior = frame.prior.map(|attitude| Prior {
                attitude,
                radius_rad: s.prior_deg.unwrap_or(0.0) * RAD_PER_DEG,
            });
            batch.push(BatchFrame {
                stars: measured,
                prior,
            });
            frames.push(frame);
        }
        let result = identify_batch(sky.database(), params, &batch, !args.no_pool)?;
        if let Some(p) = &result.pooled {
            eprintln!(
                "  {}: noise pooled over {} frames ({} trimmed, {:.0} degrees of freedom): {:.3} px (upper 95 %: {:.3} px; true {} px)",
                s.name,
                p.frames,
                p.trimmed,
                p.dof,
                p.estimate * ASSUMED_SIGMA_PX,
                p.scale * ASSUMED_SIGMA_PX,
                s.noise_px
            );
        }
        let (mut ge3, mut eq3, mut eq4, mut ge4, mut all) = (
            Tally::default(),
            Tally::default(),
            Tally::default(),
            Tally::default(),
            Tally::default(),
        );
        let (mut undetermined, mut over_3_sigma) = (0usize, 0usize);
        let mut times: Vec<f64> = result.seconds.iter().map(|t| t * 1e6).collect();
        let mut fail_kinds = [0usize; 4];
        let mut imprecise = 0usize;
        for (frame, id) in frames.iter().zip(&result.identifications) {
            let check = SolutionCheck::CAMPAIGN;
            let (solved, correct) = match id.solution() {
                Some(sol) => (
                    true,
                    check.judge(&frame.truth, &sol.attitude) == Verdict::Correct,
                ),
                None => (false, false),
            };
            if let (Some(sol), false) = (id.solution(), correct) {
                let errors = SolutionErrors::between(&frame.truth, &sol.attitude);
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
                    "  {}: false solution ({}): {} real of {} centroids, {:?}, {} matched, p_false {:?}, boresight error {:.1} arcsec, rotation error {:.1} arcsec",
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
                    errors.boresight_arcsec,
                    errors.rotation_arcsec
                );
            }
            let ambiguous = matches!(id.outcome, Outcome::Ambiguous { .. });
            if let Outcome::Undetermined(sol) = &id.outcome {
                undetermined += 1;
                if SolutionCheck::CAMPAIGN
                    .judge(&frame.truth, &sol.attitude)
                    .is_false()
                    && std::env::var_os("BENCH_DEBUG").is_some()
                {
                    let e = SolutionErrors::between(&frame.truth, &sol.attitude);
                    eprintln!(
                        "    undetermined and off: boresight {:.1} arcsec (sigma {:.1}), rotation {:.1} arcsec (roll sigma {:.1})",
                        e.boresight_arcsec,
                        sol.boresight_sigma_rad() * boresight_frames::ARCSEC_PER_RAD,
                        e.rotation_arcsec,
                        sol.roll_sigma_rad() * boresight_frames::ARCSEC_PER_RAD
                    );
                }
            }
            if let Some(sol) = id.solution() {
                let e = SolutionErrors::between(&frame.truth, &sol.attitude);
                if e.boresight_arcsec
                    > 3.0 * sol.boresight_sigma_rad() * boresight_frames::ARCSEC_PER_RAD
                {
                    over_3_sigma += 1;
                    if std::env::var_os("BENCH_DEBUG").is_some() {
                        eprintln!(
                            "    beyond 3 sigma: {} real of {} centroids, {:?}, {} matched, noise scale {:.3}, boresight {:.1} arcsec (sigma {:.1}), rotation {:.1} arcsec (roll sigma {:.1})",
                            frame.real,
                            frame.centroids.len(),
                            sol.basis,
                            sol.matched.len(),
                            sol.noise_scale,
                            e.boresight_arcsec,
                            sol.boresight_sigma_rad() * boresight_frames::ARCSEC_PER_RAD,
                            e.rotation_arcsec,
                            sol.roll_sigma_rad() * boresight_frames::ARCSEC_PER_RAD
                        );
                    }
                }
            }
            if frame.real >= 3 && !solved {
                let kind = match id.outcome {
                    Outcome::TooFewStars { .. } => 0,
                    Outcome::NoMatch => 1,
                    Outcome::Ambiguous { .. } => 2,
                    Outcome::Solved(_) | Outcome::Undetermined(_) => 3,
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
            if frame.real >= 4 {
                ge4.add(solved, correct, ambiguous);
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| {} | {} | {:.2} % ({}/{}) | {:.2} % ({}/{}) | {:.2} % ({}/{}) | {:.2} % ({}/{}) | {:.2} % ({}) | {} | {} | {:.2} % ({}) | {:.1} | {:.1} | {:.1} |",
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
            ge4.pct(ge4.correct),
            ge4.correct,
            ge4.frames,
            all.pct(all.false_solutions),
            all.false_solutions,
            all.ambiguous,
            undetermined,
            100.0 * over_3_sigma as f64 / all.solved.max(1) as f64,
            over_3_sigma,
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
