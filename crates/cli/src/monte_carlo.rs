//! `boresight monte-carlo`: a campaign's calibration rerun over independent seeds, and whether
//! its sigmas are honest ([`boresight_sim::monte_carlo`] runs and scores, `boresight_report`
//! writes the report and the figure).
//!
//! Runs go in parallel (rayon), one seed per task, in batches; after each batch every finished
//! run's draws are rewritten atomically to `OUT/draws.jsonl`, so a killed run keeps them and
//! `--resume` does only the rest.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use rayon::prelude::*;

use boresight_report::figures::SigmaCheck;
use boresight_sim::monte_carlo::{self, Draw};
use boresight_sim::pipeline::Campaign;
use boresight_sim::scenario::FrameCount;

use crate::{atomic, output};

/// Flags of `boresight monte-carlo`.
#[derive(Debug, clap::Args)]
#[command(after_help = MONTE_CARLO_EXAMPLES)]
pub struct Args {
    /// The scenario: a RON file or the name of a bundled preset.
    #[arg(value_name = "SCENARIO")]
    scenario: PathBuf,
    /// Independent runs (seeds).
    #[arg(long, default_value_t = 200, value_parser = crate::flags::count(1, 1_000_000))]
    runs: u64,
    /// Override the number of frames of each run.
    #[arg(long)]
    frames: Option<u64>,
    /// Override the campaign seed the runs' seeds derive from.
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder. Default: ./boresight-out/monte-carlo/<scenario name>.
    #[arg(long, value_name = "OUT")]
    out: Option<PathBuf>,
    /// Write over an output folder that is not empty.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Keep the finished runs of an interrupted Monte Carlo in the folder and do the rest.
    #[arg(long)]
    resume: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = crate::flags::count_usize(1, crate::flags::MAX_THREADS))]
    threads: Option<usize>,
}

const MONTE_CARLO_EXAMPLES: &str = "\
Examples:
  boresight monte-carlo paper-3.2                  # 200 runs into ./boresight-out/monte-carlo/paper-3.2/
  boresight monte-carlo beyond --runs 200 --frames 2000 --threads 2
  boresight monte-carlo beyond --runs 200 --frames 2000 --resume   # finish an interrupted run

Writes draws.jsonl (one line per run and estimator), monte_carlo.json (the statistics),
report.md and sigma_check.png / .svg (reported sigma against actual scatter).";

/// The files written at the top of the folder.
const FILES: &[&str] = &[
    "scenario.ron",
    "draws.jsonl",
    "monte_carlo.json",
    "report.md",
    "sigma_check.png",
    "sigma_check.svg",
];

/// What `monte_carlo.json` holds.
#[derive(Debug, serde::Serialize)]
struct Output<'a> {
    scenario: &'a str,
    runs: u64,
    frames: u64,
    campaign_seed: u64,
    reference: &'a monte_carlo::Estimand,
    estimators: &'a [monte_carlo::EstimatorStats],
    runs_with_estimator_errors: usize,
}

/// Reads the draws of an earlier, interrupted run; a damaged line (the file is written
/// atomically, so only a hand edit makes one) is an error naming it.
fn read_draws(path: &Path) -> anyhow::Result<Vec<Draw>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = crate::input::read_text(path, crate::input::STATE)?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{}:{}: not a draw", path.display(), i + 1))
        })
        .collect()
}

fn write_draws(path: &Path, draws: &[Draw], done: &BTreeSet<u64>) -> anyhow::Result<()> {
    let mut text = String::new();
    for d in draws {
        text.push_str(&serde_json::to_string(d)?);
        text.push('\n');
    }
    // Runs that finished without any estimator result still count as done.
    let marker = path.with_file_name("runs_done.json");
    atomic::write(&marker, serde_json::to_string(done)?.as_bytes())?;
    atomic::write(path, text.as_bytes())
}

/// One run's draws and its estimators' errors.
type RunOutcome = (u64, Vec<Draw>, Vec<String>);

/// `boresight monte-carlo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let source = crate::campaign::resolve(&args.scenario)?;
    let mut scenario = source.scenario;
    if let Some(frames) = args.frames {
        scenario.frames = FrameCount::new(frames).map_err(|e| anyhow::anyhow!("--frames: {e}"))?;
    }
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    if args.runs == 0 {
        bail!("--runs: at least one run is needed");
    }
    let name = scenario.name.as_str().to_owned();
    let inputs = output::Inputs::new().with_opt("scenario", source.file.as_deref());
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| output::default_dir("monte-carlo", &name));
    output::check_dir(
        &dir,
        &inputs,
        output::Existing::from_force(args.force || args.resume),
        "--force or --resume",
        FILES,
    )?;
    // One run per folder at a time.
    let _lock = crate::folder::lock(&dir)?;
    let reference = monte_carlo::estimand(&scenario).with_context(|| {
        format!("{name}: the truth changes from frame to frame; a Monte Carlo needs a constant one")
    })?;
    let manifest = dir.join("scenario.ron");
    let text = format!("// runs: {}\n{}", args.runs, scenario.to_ron());
    if args.resume && manifest.exists() {
        let old = crate::input::read_text(&manifest, crate::input::SCENARIO)?;
        if old != text {
            bail!(
                "{}: --resume with a different scenario or number of runs than the run in \
                 this folder; remove the folder or drop --resume",
                manifest.display()
            );
        }
    }
    let draws_path = dir.join("draws.jsonl");
    let done_path = dir.join("runs_done.json");
    let (mut draws, mut done) = if args.resume {
        let done: BTreeSet<u64> = if done_path.exists() {
            serde_json::from_str(&crate::input::read_text(&done_path, crate::input::STATE)?)
                .with_context(|| format!("{}: not a list of runs", done_path.display()))?
        } else {
            BTreeSet::new()
        };
        (read_draws(&draws_path)?, done)
    } else {
        (Vec::new(), BTreeSet::new())
    };
    atomic::write(&manifest, text.as_bytes())?;
    let sky = if Campaign::needs_sky(&scenario) {
        let mut catalog = None;
        Some(Arc::new(crate::campaign::build_sky(
            &mut catalog,
            Campaign::sky_key(&scenario),
        )?))
    } else {
        None
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("starting the thread pool")?;
    let due: Vec<u64> = (0..args.runs).filter(|k| !done.contains(k)).collect();
    let progress = crate::progress::Progress::counting(&name, args.runs, "runs");
    progress.set(done.len() as u64);
    let batch = (pool.current_num_threads() * 4).max(1);
    let mut errors: Vec<(u64, String)> = Vec::new();
    for chunk in due.chunks(batch) {
        let results: Vec<anyhow::Result<RunOutcome>> = pool.install(|| {
            chunk
                .par_iter()
                .map(|&k| {
                    let s = monte_carlo::scenario_for_run(&scenario, k);
                    let summary = monte_carlo::run_seed(&s, sky.clone())
                        .with_context(|| format!("run {k}"))?;
                    Ok((
                        k,
                        monte_carlo::draws(k, s.seed, &summary, &reference),
                        summary.estimator_errors.clone(),
                    ))
                })
                .collect()
        });
        for r in results {
            let (k, d, e) = r?;
            draws.extend(d);
            errors.extend(e.into_iter().map(|e| (k, e)));
            done.insert(k);
        }
        draws.sort_by_key(|d| d.run);
        write_draws(&draws_path, &draws, &done)?;
        progress.set(done.len() as u64);
    }
    progress.finish();
    let stats = monte_carlo::statistics(&draws);
    let runs_with_errors = errors.iter().map(|e| e.0).collect::<BTreeSet<_>>().len();
    let json = serde_json::to_string_pretty(&Output {
        scenario: &name,
        runs: args.runs,
        frames: scenario.frames.get(),
        campaign_seed: scenario.seed,
        reference: &reference,
        estimators: &stats,
        runs_with_estimator_errors: runs_with_errors,
    })?;
    atomic::write(&dir.join("monte_carlo.json"), json.as_bytes())?;
    let mut report = boresight_report::monte_carlo_report(
        &name,
        args.runs,
        scenario.frames.get(),
        &reference,
        &stats,
    );
    if !errors.is_empty() {
        report.push_str(&format!(
            "\n\n{} runs had an estimator that gave no answer (first: run {}, {}).\n",
            runs_with_errors, errors[0].0, errors[0].1
        ));
    }
    atomic::write(&dir.join("report.md"), report.as_bytes())?;
    let figure = boresight_report::render(&SigmaCheck::new(
        &format!(
            "{name}: reported sigma against actual scatter, {} runs",
            args.runs
        ),
        &stats,
    ));
    for (file, bytes) in figure.files() {
        atomic::write(&dir.join(file), &bytes)?;
    }
    for w in &figure.warnings {
        eprintln!("{name}: {w}");
    }
    println!(
        "{:<10} {:<17} {:>10} {:>9} {:>8} {:>8}  verdict",
        "estimator", "parameter", "scatter\"", "sigma\"", "ratio", "1σ cov"
    );
    for e in &stats {
        for p in &e.parameters {
            let figure = |v: f64| {
                if p.runs == 0 {
                    "–".to_owned()
                } else {
                    format!("{v:.4}")
                }
            };
            println!(
                "{:<10} {:<17} {:>10} {:>9} {:>8} {:>8}  {}",
                e.estimator,
                p.name,
                figure(p.scatter_arcsec),
                figure(p.mean_sigma_arcsec),
                p.ratio.map_or("–".into(), |r| format!("{r:.3}")),
                p.coverage_1sigma
                    .map_or("–".into(), |c| format!("{:.1}%", 100.0 * c)),
                boresight_report::sigma_verdict(p)
            );
        }
    }
    println!("outputs: {}", dir.display());
    Ok(())
}
