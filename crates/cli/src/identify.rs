//! `boresight identify`: star identification of every frame of a FRAMES.json file, one JSON
//! line per frame.
//!
//! The database is built once (its build time and size go to stderr), then the frames are
//! identified one after the other on one thread, each timed alone with a monotonic clock.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use boresight_catalog::Catalog;
use boresight_detector::frames_file::FramesFile;
use boresight_detector::{CameraModel, measured_stars};
use boresight_frames::{Camera, Icrs, Rotation};
use boresight_starid::{
    FieldOfView, Identification, IdentificationSky, Outcome, Prior, Solver, SolverParams,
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
    /// One-axis centroid noise, pixels (sets the triangle and match tolerances).
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::SIGMA_PX.parser())]
    sigma_px: f64,
    /// Relative uncertainty of the focal length (widens the triangle tolerance).
    #[arg(long, default_value_t = SolverParams::default().scale_sigma,
          value_parser = crate::flags::SCALE_SIGMA.parser())]
    scale_sigma: f64,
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
    time_us: f64,
}

/// The status word of an outcome in RESULTS.jsonl.
pub fn status(outcome: &Outcome) -> &'static str {
    match outcome {
        Outcome::Solved(_) => "solved",
        Outcome::TooFewStars { .. } => "too_few_stars",
        Outcome::NoMatch => "no_match",
        Outcome::Ambiguous { .. } => "ambiguous",
    }
}

/// The identification sky of `camera` from the bundled catalogue at `epoch_year` to
/// `mag_limit` (`boresight_starid::IdentificationSky`), its build time and size printed to
/// stderr.
pub fn build_sky(
    camera: &CameraModel,
    mag_limit: f64,
    epoch_year: f64,
) -> anyhow::Result<IdentificationSky> {
    let catalog = Catalog::bundled().context("loading the bundled catalogue")?;
    let field = FieldOfView::from_focal_px(
        f64::from(camera.width_px()),
        f64::from(camera.height_px()),
        camera.focal_px(),
    )?;
    let sky = IdentificationSky::build(&catalog, epoch_year, mag_limit, field)
        .context("building the star-identification database")?;
    let stats = sky.database().stats();
    eprintln!(
        "database: {} stars to V {mag_limit}, {} pairs, {} triangles, {:.1} MB, built in {:.3} s",
        stats.stars,
        stats.pairs,
        stats.triangles,
        stats.heap_bytes as f64 / 1e6,
        sky.build_seconds()
    );
    Ok(sky)
}

/// Solver parameters for a centroid noise and focal-length uncertainty.
pub fn solver_params(scale_sigma: f64) -> SolverParams {
    SolverParams {
        scale_sigma,
        ..SolverParams::default()
    }
}

/// `[[centroid_index, hip], ...]` of an identification.
pub(crate) fn matched_pairs(id: &Identification) -> Vec<[u64; 2]> {
    id.solution()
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
    let file = FramesFile::from_json_str(&text, &name)?;
    let mags: Option<MagsFile> = serde_json::from_str(&text).ok();
    let camera = file.camera().with_context(|| format!("{name}: camera"))?;
    let epoch = args.epoch_year.or(file.epoch_year).unwrap_or(2025.0);
    let sky = build_sky(&camera, args.mag_limit, epoch)?;
    let mut solver = Solver::new(sky.database(), solver_params(args.scale_sigma))?;
    let prior_rad = args.prior_deg.map(f64::to_radians);

    let mut lines = Vec::with_capacity(file.frames.len());
    let mut measured = Vec::new();
    let mut solved = 0usize;
    for (index, frame) in file.frames.iter().enumerate() {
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
        let start = Instant::now();
        let id = solver.identify(&measured, prior.as_ref())?;
        let time_us = start.elapsed().as_secs_f64() * 1e6;
        if id.solution().is_some() {
            solved += 1;
        }
        lines.push(ResultLine {
            id: frame.id,
            status: status(&id.outcome),
            camera_q: id.solution().map(|s| s.attitude.to_wxyz()),
            matched: matched_pairs(&id),
            time_us: (time_us * 1000.0).round() / 1000.0,
        });
    }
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
    eprintln!("identified {solved} of {} frames", lines.len());
    Ok(())
}
