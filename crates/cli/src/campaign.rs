//! `boresight campaign` and `boresight merge`: run scenarios in parallel, resumably,
//! in shards, and write their outputs.
//!
//! Frames run in blocks of [`BLOCK`] frames. Each block is written atomically to
//! `OUT/blocks/NNNNNNNNNN.csv` (rows without a header), so a killed run keeps every finished
//! block and `--resume` skips them. Blocks run in parallel (rayon); the frames of a block run
//! in order; every frame depends only on (scenario, frame index). `--shard I/N` runs the blocks
//! `k` with `k % N == I`; `boresight merge` gathers shards' blocks. Once every block is
//! present, `frames.csv` is their concatenation under one header, and the summary, report and
//! plots are computed from `frames.csv` alone, so a merged run is byte-identical to a single
//! run.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use rayon::prelude::*;

use boresight_calib::Storage;
use boresight_sim::pipeline::Campaign;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::{FrameCount, Scenario};
use boresight_sim::sky::{Sky, SkyKey};
use std::sync::Arc;

use crate::{atomic, output};

/// Frames per block: the unit of parallel work, of resumption and of sharding.
pub(crate) use crate::blocks::{BLOCK, block_path};

/// Flags of `boresight campaign`.
#[derive(Debug, clap::Args)]
#[command(after_help = CAMPAIGN_EXAMPLES)]
pub struct Args {
    /// Scenarios: RON files, or names of bundled presets (`paper-3.3.1`, `beyond.ron`; a path
    /// that exists wins). Without any, every bundled preset runs.
    #[arg(value_name = "SCENARIO")]
    files: Vec<PathBuf>,
    /// List the bundled presets (name and a one-line description) and exit.
    #[arg(long, exclusive = true)]
    list: bool,
    /// Output folder: each campaign goes to OUT/<scenario name>/. Default:
    /// ./boresight-out/campaign.
    #[arg(long, value_name = "OUT")]
    out: Option<PathBuf>,
    /// Write over a campaign folder that is not empty (its blocks and frames.csv are removed
    /// first), and over an --export-telemetry folder.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = crate::flags::count_usize(1, crate::flags::MAX_THREADS))]
    threads: Option<usize>,
    /// Override the number of frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Keep finished blocks of an interrupted run in the campaign folder and do only the rest.
    #[arg(long)]
    resume: bool,
    /// Run only shard I of N (`I/N`, 0-based): the blocks k with k % N == I.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(u64, u64)>,
    /// Also write the frames as telemetry into DIR: system.ron, telemetry.csv, truth.ron and
    /// truth.json; for a scenario with a time section, the sensor streams instead of
    /// telemetry.csv (tracker.csv, encoders.csv, camera.csv, velocity.csv, queries.csv). One
    /// scenario, not with --shard.
    #[arg(long, value_name = "DIR")]
    export_telemetry: Option<PathBuf>,
}

const CAMPAIGN_EXAMPLES: &str = "\
Examples:
  boresight campaign --list                 # the bundled presets
  boresight campaign paper-3.3.1            # into ./boresight-out/campaign/paper-3.3.1/
  boresight campaign my.ron --out runs/ --threads 2
  boresight campaign beyond --frames 1000000 --seed 9
  boresight campaign beyond --frames 1000000 --seed 9 --resume   # finish an interrupted run
  boresight campaign beyond --shard 3/8 --out s3/   # then: boresight merge s*/beyond --out merged/beyond
  boresight campaign my.ron --export-telemetry export/";

impl Args {
    /// Every bundled preset, as they are (their own frames and seeds), into `out`, writing over
    /// earlier outputs there, or resuming them: what `cargo xtask reproduce` runs.
    pub fn every_preset(out: PathBuf, threads: Option<usize>, resume: bool) -> Self {
        Self {
            files: Vec::new(),
            list: false,
            out: Some(out),
            force: !resume,
            threads,
            frames: None,
            seed: None,
            resume,
            shard: None,
            export_telemetry: None,
        }
    }
}

/// Flags of `boresight merge`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example:\n  boresight merge shards/*/beyond --out merged/beyond")]
pub struct MergeArgs {
    /// Shard output folders of one campaign (each holds `scenario.ron` and `blocks/`).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where to write the merged campaign. Default: ./boresight-out/campaign/<scenario name>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an output folder that is not empty.
    #[arg(long)]
    force: bool,
}

fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected I/N such as 0/4, found {s:?}"))?;
    let i: u64 = i
        .parse()
        .map_err(|_| format!("shard index {i:?} is not a number"))?;
    let n: u64 = n
        .parse()
        .map_err(|_| format!("shard count {n:?} is not a number"))?;
    if n == 0 || i >= n {
        return Err(format!("expected 0 <= I < N, found {i}/{n}"));
    }
    Ok((i, n))
}

/// Where a scenario comes from: a file, or a bundled preset.
pub(crate) struct Source {
    /// The path given, when it names a file.
    pub(crate) file: Option<PathBuf>,
    /// The scenario.
    pub(crate) scenario: Scenario,
}

/// Reads the scenario named by `arg`: the file when `arg` exists, else the preset of that name.
pub(crate) fn resolve(arg: &Path) -> anyhow::Result<Source> {
    if arg.exists() {
        let name = arg.display().to_string();
        let text = crate::input::read_text(arg, crate::input::SCENARIO)?;
        return Ok(Source {
            file: Some(arg.to_path_buf()),
            scenario: Scenario::parse(&text, &name)?,
        });
    }
    let name = arg.to_string_lossy();
    match boresight_sim::preset(&name) {
        Some(text) => Ok(Source {
            file: None,
            scenario: Scenario::parse(text, &format!("preset {name}"))?,
        }),
        None => bail!(
            "scenario {name}: no such file, and no preset of that name (presets: {}; \
             boresight campaign --list describes them)",
            boresight_sim::preset_names().collect::<Vec<_>>().join(", ")
        ),
    }
}

/// The scenarios to run: the given files or presets, or every preset.
fn scenarios(args: &Args) -> anyhow::Result<Vec<Source>> {
    let mut out = Vec::new();
    if args.files.is_empty() {
        for (name, text) in boresight_sim::PRESETS {
            out.push(Source {
                file: None,
                scenario: Scenario::parse(text, &format!("preset {name}"))?,
            });
        }
    } else {
        for file in &args.files {
            out.push(resolve(file)?);
        }
    }
    for s in &mut out {
        if let Some(frames) = args.frames {
            s.scenario.frames =
                FrameCount::new(frames).map_err(|e| anyhow::anyhow!("--frames: {e}"))?;
        }
        if let Some(seed) = args.seed {
            s.scenario.seed = seed;
        }
    }
    Ok(out)
}

/// `boresight campaign --list`: every preset's name and one-line description.
fn list() {
    let width = boresight_sim::preset_names()
        .map(str::len)
        .max()
        .unwrap_or(0);
    for (file, text) in boresight_sim::PRESETS {
        let name = file.strip_suffix(".ron").unwrap_or(file);
        println!(
            "{name:<width$}  {}",
            boresight_sim::preset_description(text)
        );
    }
}

/// The files a campaign writes at the top of its folder (checked against the inputs).
const CAMPAIGN_FILES: &[&str] = &["scenario.ron", "frames.csv", "summary.json", "report.md"];

/// `boresight campaign`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    run_campaigns(args).map(|_| ())
}

/// Runs the campaigns of `args`; returns the folders of those that finished (not shards).
pub fn run_campaigns(args: &Args) -> anyhow::Result<Vec<PathBuf>> {
    if args.list {
        list();
        return Ok(Vec::new());
    }
    let sources = scenarios(args)?;
    if args.export_telemetry.is_some() && (sources.len() != 1 || args.shard.is_some()) {
        bail!("--export-telemetry takes exactly one scenario and no --shard");
    }
    let out_root = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new(output::DEFAULT_ROOT).join("campaign"));
    // Every output folder is checked before any frame runs.
    let inputs = sources
        .iter()
        .filter_map(|s| s.file.as_deref())
        .fold(output::Inputs::new(), |i, f| i.with("scenario", f));
    let existing = output::Existing::from_force(args.force || args.resume);
    for s in &sources {
        let dir = out_root.join(s.scenario.name.as_str());
        output::check_dir(
            &dir,
            &inputs,
            existing,
            "--force or --resume",
            CAMPAIGN_FILES,
        )?;
    }
    if let Some(export) = &args.export_telemetry {
        let files = crate::export::export_files(&sources[0].scenario);
        output::check_dir(export, &inputs, existing, "--force", &files)?;
    }
    let scenarios: Vec<Scenario> = sources.into_iter().map(|s| s.scenario).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("starting the thread pool")?;
    let mut summaries = Vec::new();
    let mut finished = Vec::new();
    let mut skies: Vec<Arc<Sky>> = Vec::new();
    let mut catalog = None;
    for scenario in scenarios {
        let dir = out_root.join(scenario.name.as_str());
        let name = scenario.name.as_str().to_owned();
        let mut sky_build_s = None;
        let sky = if Campaign::needs_sky(&scenario) {
            let key = Campaign::sky_key(&scenario);
            Some(match skies.iter().find(|s| s.key == key) {
                Some(sky) => {
                    sky_build_s = Some(0.0);
                    Arc::clone(sky)
                }
                None => {
                    let sky_started = Instant::now();
                    let sky = Arc::new(build_sky(&mut catalog, key)?);
                    sky_build_s = Some(sky_started.elapsed().as_secs_f64());
                    skies.push(Arc::clone(&sky));
                    sky
                }
            })
        } else {
            None
        };
        let campaign = Campaign::new(scenario, sky).with_context(|| format!("campaign {name}"))?;
        // One run per campaign folder at a time.
        let _lock = crate::folder::lock(&dir)?;
        let started = Instant::now();
        let frames_run = pool.install(|| run_blocks(&campaign, &dir, args.resume, args.shard))?;
        let elapsed = started.elapsed().as_secs_f64();
        let mut timing = crate::report::Timing {
            campaign: name.clone(),
            threads: pool.current_num_threads(),
            sky_build_s,
            frames_run: Some(frames_run),
            frames_s: Some(elapsed),
            frames_per_s: (elapsed > 0.0).then(|| frames_run as f64 / elapsed),
            finalize_s: None,
        };
        if args.shard.is_none() {
            let finalize_started = Instant::now();
            let line = finalize(&dir, campaign.scenario())?;
            timing.finalize_s = Some(finalize_started.elapsed().as_secs_f64());
            crate::report::write_timing(&dir, &timing)?;
            if let Some(export) = &args.export_telemetry {
                let frames = dir.join("frames.csv");
                crate::export::export_telemetry(&campaign, export, |each| {
                    for_each_frame(&frames, each)
                })?;
            }
            summaries.push(crate::report::table_entry(&line, &timing));
            finished.push(dir.clone());
        } else {
            crate::report::write_timing(&dir, &timing)?;
            eprintln!(
                "{name}: shard done ({}); merge the shards with `boresight merge`",
                timing.line()
            );
        }
    }
    if !summaries.is_empty() {
        println!("{}", crate::report::summary_header());
        for s in summaries {
            println!("{s}");
        }
        println!("outputs: {}", out_root.display());
    }
    Ok(finished)
}

/// Rewrites `doc` (`docs/reproduction.md`) from the summaries in the finished campaign
/// folders: what `cargo xtask reproduce` ends with.
pub fn write_reproduction(doc: &Path, campaign_dirs: &[PathBuf]) -> anyhow::Result<()> {
    crate::report::write_reproduction(doc, campaign_dirs)
}

/// Builds a sky (catalogue index and identification database), loading the bundled
/// catalogue on first use.
pub(crate) fn build_sky(
    catalog: &mut Option<boresight_catalog::Catalog>,
    key: SkyKey,
) -> anyhow::Result<Sky> {
    if catalog.is_none() {
        *catalog =
            Some(boresight_catalog::Catalog::bundled().context("loading the bundled catalogue")?);
    }
    let started = Instant::now();
    let cat = catalog.as_ref().context("catalogue")?;
    let sky = Sky::build(cat, key)?;
    let stats = sky.database.stats();
    eprintln!(
        "sky: {:.1} deg field, V <= {}, epoch {}: {} stars, {} triangles, built in {:.2} s",
        key.fov_deg,
        key.mag_limit,
        key.epoch_year,
        stats.stars,
        stats.triangles,
        started.elapsed().as_secs_f64()
    );
    Ok(sky)
}

/// Runs the blocks of one campaign that are due (this shard's, not already done); returns how
/// many frames ran.
fn run_blocks(
    campaign: &Campaign,
    dir: &Path,
    resume: bool,
    shard: Option<(u64, u64)>,
) -> anyhow::Result<u64> {
    let scenario = campaign.scenario();
    let frames = scenario.frames.get();
    let blocks = frames.div_ceil(BLOCK);
    let manifest = dir.join("scenario.ron");
    let text = scenario.to_ron();
    if manifest.exists() {
        let old = crate::input::read_text(&manifest, crate::input::SCENARIO)?;
        if resume && old != text {
            bail!(
                "{}: --resume with a different scenario than the run in this folder; \
                 remove the folder or drop --resume",
                manifest.display()
            );
        }
    }
    if !resume {
        let _ = fs::remove_dir_all(dir.join("blocks"));
    }
    // A frames.csv beside blocks being rerun would not be theirs.
    let _ = fs::remove_file(dir.join("frames.csv"));
    atomic::write(&manifest, text.as_bytes())?;
    let cleaned = crate::blocks::clean_temporaries(dir)?;
    if cleaned > 0 {
        eprintln!(
            "{}: removed {cleaned} temporary block files of an interrupted run",
            dir.display()
        );
    }
    let (shard_index, shard_count) = shard.unwrap_or((0, 1));
    let mut due = Vec::new();
    for k in (0..blocks).filter(|k| k % shard_count == shard_index) {
        if !resume {
            due.push(k);
            continue;
        }
        match crate::blocks::check(dir, k, frames)? {
            None => {}
            Some(why) => {
                if why != "missing" {
                    eprintln!("{}: {why}; running it again", block_path(dir, k).display());
                }
                due.push(k);
            }
        }
    }
    let due_frames: u64 = due.iter().map(|&k| (frames - k * BLOCK).min(BLOCK)).sum();
    let progress = crate::progress::Progress::new(scenario.name.as_str(), due_frames);
    let done = AtomicU64::new(0);
    due.par_iter().try_for_each_init(
        || campaign.scratch(),
        |scratch, &k| -> anyhow::Result<()> {
            let scratch = scratch.as_mut().map_err(|e| anyhow::anyhow!("{e}"))?;
            let start = k * BLOCK;
            let end = (start + BLOCK).min(frames);
            let mut writer = csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(Vec::with_capacity(((end - start) * 400) as usize));
            for i in start..end {
                writer.serialize(campaign.run_frame(i, scratch))?;
            }
            let bytes = writer.into_inner().context("buffering block")?;
            crate::blocks::write(dir, k, frames, &bytes)?;
            let n = done.fetch_add(end - start, Ordering::Relaxed) + (end - start);
            progress.set(n);
            Ok(())
        },
    )?;
    progress.finish();
    Ok(due_frames)
}

/// The header line of `frames.csv`.
fn header() -> anyhow::Result<Vec<u8>> {
    // The csv writer emits the header from the struct's field names with the first record.
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    w.serialize(FrameRecord::default())?;
    let bytes = w.into_inner().context("header")?;
    let end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .unwrap_or(bytes.len());
    let mut line = bytes[..end].to_vec();
    line.push(b'\n');
    Ok(line)
}

/// Bytes each of the estimators' stores keeps in memory before moving to a temporary file.
/// The three inputs' four stores are filled together, and the estimator running adds at most
/// three more budgets of working memory (distances, cached evaluations, a median's keys): the
/// estimators' memory is bounded by about 7 x 32 MiB whatever the number of frames
/// (docs/performance.md, "Campaign memory").
const ESTIMATOR_STORE_BYTES: usize = 32 << 20;

/// Concatenates the blocks into `frames.csv` and writes the summary, report and plots.
/// Returns the summary-table line.
pub(crate) fn finalize(dir: &Path, scenario: &Scenario) -> anyhow::Result<String> {
    let frames = scenario.frames.get();
    let blocks = frames.div_ceil(BLOCK);
    let mut bad = Vec::new();
    for k in 0..blocks {
        if let Some(why) = crate::blocks::check(dir, k, frames)? {
            bad.push((k, why));
        }
    }
    if let Some((k, why)) = bad.first() {
        bail!(
            "{}: {} of {blocks} blocks missing or damaged (first: {}: {why}); run the missing \
             shards or --resume",
            dir.display(),
            bad.len(),
            block_path(dir, *k).display()
        );
    }
    let header = header()?;
    atomic::write_with(&dir.join("frames.csv"), |f| {
        let mut out = std::io::BufWriter::new(f);
        out.write_all(&header)?;
        for k in 0..blocks {
            let mut block = fs::File::open(block_path(dir, k))?;
            std::io::copy(&mut block, &mut out)?;
        }
        out.flush()?;
        Ok(())
    })?;
    // The rows stream through the summary and the plots; none is held, and the estimators'
    // prepared frames move to unnamed temporary files in `dir` beyond their budget.
    let path = dir.join("frames.csv");
    let storage = Storage::spill_above(ESTIMATOR_STORE_BYTES, Some(dir.to_path_buf()));
    let mut outputs = crate::report::Outputs::new(scenario, &storage)?;
    for_each_frame(&path, |r| outputs.push(r))?;
    if outputs.frames() != frames {
        bail!(
            "{}: {} rows, expected {frames}",
            path.display(),
            outputs.frames()
        );
    }
    outputs.write(dir, scenario)
}

/// Reads `frames.csv` row by row, in order, handing each row to `each`; returns the rows read.
fn for_each_frame(path: &Path, mut each: impl FnMut(&FrameRecord)) -> anyhow::Result<u64> {
    let file = fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut reader = csv::ReaderBuilder::new()
        .buffer_capacity(1 << 20)
        .from_reader(file);
    let headers = reader
        .byte_headers()
        .with_context(|| format!("{}: header", path.display()))?
        .clone();
    let mut raw = csv::ByteRecord::new();
    let mut rows = 0u64;
    // Line numbers count the header as line 1.
    while reader
        .read_byte_record(&mut raw)
        .with_context(|| format!("{}: row {}", path.display(), rows + 2))?
    {
        let record: FrameRecord = raw
            .deserialize(Some(&headers))
            .with_context(|| format!("{}: row {}", path.display(), rows + 2))?;
        each(&record);
        rows += 1;
    }
    Ok(rows)
}

/// `boresight merge`: gathers the blocks of shard folders and finalizes the campaign.
pub fn merge(args: &MergeArgs) -> anyhow::Result<()> {
    let mut scenario_text: Option<String> = None;
    for dir in &args.dirs {
        let path = dir.join("scenario.ron");
        let text = crate::input::read_text(&path, crate::input::SCENARIO)?;
        match &scenario_text {
            None => scenario_text = Some(text),
            Some(first) if *first != text => {
                bail!(
                    "{}: not the same scenario as {}",
                    path.display(),
                    args.dirs[0].display()
                )
            }
            Some(_) => {}
        }
    }
    let text = scenario_text.context("no shard folders")?;
    let scenario = Scenario::parse(&text, "scenario.ron")?;
    let inputs = args
        .dirs
        .iter()
        .fold(output::Inputs::new(), |i, d| i.with("shard folder", d));
    let out = output::dir(
        args.out.as_deref(),
        || output::default_dir("campaign", scenario.name.as_str()),
        &inputs,
        args.force,
        CAMPAIGN_FILES,
    )?;
    // Blocks of an earlier run in a folder written over (--force) are not this campaign's.
    let _ = fs::remove_dir_all(out.join("blocks"));
    atomic::write(&out.join("scenario.ron"), text.as_bytes())?;
    let _lock = crate::folder::lock(&out)?;
    // Each block (rows and checksum) from the shard that has it; a block two shards give with
    // different bytes is refused by name, and `finalize` refuses a damaged or missing one.
    // (The first shard's path, and the length and CRC-32 of its bytes: no block is held.)
    let mut from: std::collections::BTreeMap<String, (PathBuf, usize, u32)> = Default::default();
    for dir in &args.dirs {
        let blocks = dir.join("blocks");
        for entry in
            fs::read_dir(&blocks).with_context(|| format!("reading {}", blocks.display()))?
        {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let ours = name.ends_with(".csv") || name.ends_with(".sum");
            if !ours || name.starts_with('.') {
                continue;
            }
            let bytes = fs::read(entry.path())?;
            let id = (bytes.len(), crc32fast::hash(&bytes));
            if let Some((first, len, crc)) = from.get(&name) {
                if (*len, *crc) != id {
                    bail!(
                        "block {name} is in {} and in {} with different contents; remove the \
                         wrong one",
                        first.display(),
                        entry.path().display()
                    );
                }
                continue;
            }
            atomic::write(&out.join("blocks").join(&name), &bytes)?;
            from.insert(name, (entry.path(), id.0, id.1));
        }
    }
    let finalize_started = Instant::now();
    let line = finalize(&out, &scenario)?;
    let timing = crate::report::Timing {
        campaign: scenario.name.as_str().to_owned(),
        threads: 1,
        sky_build_s: None,
        frames_run: None,
        frames_s: None,
        frames_per_s: None,
        finalize_s: Some(finalize_started.elapsed().as_secs_f64()),
    };
    crate::report::write_timing(&out, &timing)?;
    println!("{}", crate::report::summary_header());
    println!("{}", crate::report::table_entry(&line, &timing));
    Ok(())
}
