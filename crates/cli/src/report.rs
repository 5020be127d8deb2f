//! Writes what `boresight-report` makes of a campaign: `summary.json`, `summary.ron`, the
//! figures and `report.md` ([`Outputs`]), `timing.json` ([`Timing`]) and
//! `docs/reproduction.md` ([`write_reproduction`]), every file atomically. The formatting is
//! the library's; this module only writes.

use std::path::{Path, PathBuf};

use anyhow::Context;

use boresight_calib::Storage;
use boresight_report::CampaignOutputs;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::Scenario;
use boresight_sim::summary::Summary;

use crate::atomic;

pub(crate) use boresight_report::summary_header;

/// A campaign's outputs, gathered one row at a time ([`CampaignOutputs`]).
pub(crate) struct Outputs(CampaignOutputs);

impl Outputs {
    /// For `scenario`'s rows, the estimators' prepared frames in `storage`.
    pub(crate) fn new(scenario: &Scenario, storage: &Storage) -> anyhow::Result<Self> {
        Ok(Self(CampaignOutputs::new(scenario, storage)?))
    }

    /// Adds the next row.
    pub(crate) fn push(&mut self, r: &FrameRecord) {
        self.0.push(r);
    }

    /// Rows pushed so far.
    pub(crate) fn frames(&self) -> u64 {
        self.0.frames()
    }

    /// Writes `summary.json`, `summary.ron`, the figures and `report.md` into `dir` and
    /// returns the campaign's entry of the summary table: its line, then one line per
    /// estimator that ran.
    pub(crate) fn write(self, dir: &Path, scenario: &Scenario) -> anyhow::Result<String> {
        let report = self.0.finish(scenario)?;
        for f in &report.files {
            atomic::write(&dir.join(&f.name), &f.bytes)?;
        }
        for w in &report.warnings {
            eprintln!("{}: {w}", report.summary.name);
        }
        let mut entry = report.line;
        for l in &report.estimator_lines {
            entry.push('\n');
            entry.push_str(l);
        }
        Ok(entry)
    }
}

/// A campaign's entry of the summary table with its timing at the end of the first line.
pub(crate) fn table_entry(entry: &str, timing: &Timing) -> String {
    match entry.split_once('\n') {
        Some((first, rest)) => format!("{first}  ({})\n{rest}", timing.line()),
        None => format!("{entry}  ({})", timing.line()),
    }
}

/// Writes the outputs of rows held in memory into `dir` (a finished campaign streams its rows
/// through [`Outputs`] instead; the files are the same) and returns its table entry.
#[cfg(test)]
pub(crate) fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    records: &[FrameRecord],
) -> anyhow::Result<String> {
    let mut outputs = Outputs::new(scenario, &Storage::memory())?;
    for r in records {
        outputs.push(r);
    }
    outputs.write(dir, scenario)
}

/// How long a campaign took: `OUT/<name>/timing.json`, the one output that is not
/// deterministic (it differs from run to run, between `--threads`, shards and resumes, which is
/// why it is not in `summary.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct Timing {
    /// Campaign name.
    pub(crate) campaign: String,
    /// Worker threads of the frames (1 for `merge`, which runs none).
    pub(crate) threads: usize,
    /// Building the sky (catalogue index and identification database), seconds: 0 when an
    /// earlier campaign of the same run built it, absent when none is needed.
    pub(crate) sky_build_s: Option<f64>,
    /// Frames run by this invocation (fewer than the campaign's with `--resume` or `--shard`;
    /// absent for `merge`).
    pub(crate) frames_run: Option<u64>,
    /// Running those frames (writing their blocks included), seconds.
    pub(crate) frames_s: Option<f64>,
    /// `frames_run / frames_s`.
    pub(crate) frames_per_s: Option<f64>,
    /// Concatenating the blocks into `frames.csv`, streaming it through the summary, the
    /// estimators and the plots and writing them, seconds (absent for a shard).
    pub(crate) finalize_s: Option<f64>,
}

impl Timing {
    /// The figures for the end of a summary-table line.
    pub(crate) fn line(&self) -> String {
        let mut parts = Vec::new();
        if let Some(s) = self.sky_build_s.filter(|&s| s > 0.0) {
            parts.push(format!("sky {s:.1} s"));
        }
        if let (Some(n), Some(s)) = (self.frames_run, self.frames_s) {
            let rate = self
                .frames_per_s
                .map_or(String::new(), |r| format!(", {r:.0} frames/s"));
            parts.push(format!("{n} frames in {s:.1} s{rate}"));
        }
        if let Some(s) = self.finalize_s {
            parts.push(format!("finalize {s:.1} s"));
        }
        parts.push(format!("{} threads", self.threads));
        parts.join(", ")
    }
}

/// Writes `timing.json` into a campaign folder (atomically).
pub(crate) fn write_timing(dir: &Path, timing: &Timing) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(timing).context("timing to JSON")?;
    atomic::write(&dir.join("timing.json"), format!("{json}\n").as_bytes())
}

/// Rewrites `doc` (docs/reproduction.md) from the `summary.json` in each campaign folder
/// ([`boresight_report::reproduction_text`]).
pub(crate) fn write_reproduction(doc: &Path, campaign_dirs: &[PathBuf]) -> anyhow::Result<()> {
    let mut summaries = Vec::new();
    for dir in campaign_dirs {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let s: Summary =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        summaries.push(s);
    }
    atomic::write(
        doc,
        boresight_report::reproduction_text(&summaries).as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    use boresight_sim::pipeline::Campaign;
    use boresight_sim::record::CameraStatus;
    use boresight_sim::scenario::FrameCount;

    fn preset(name: &str, frames: u64) -> Scenario {
        let text = boresight_sim::preset(name).unwrap();
        let mut s = Scenario::parse(text, name).unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        s
    }

    fn run(scenario: &Scenario) -> Vec<FrameRecord> {
        // Known camera attitudes: no sky needed.
        let c = Campaign::new(scenario.clone(), None).unwrap();
        let mut scratch = c.scratch().unwrap();
        (0..scenario.frames.get())
            .map(|i| c.run_frame(i, &mut scratch))
            .collect()
    }

    fn temp_dir(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-report-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn the_outputs_are_written_atomically_with_their_figures() {
        let scenario = preset("paper-3.1.1", 300);
        let dir = temp_dir("311");
        let entry = write_outputs(&dir, &scenario, &run(&scenario)).unwrap();
        // The campaign's line, then one line per estimator that ran (3.1.1 runs all three).
        let lines: Vec<&str> = entry.lines().collect();
        assert!(lines[0].starts_with("paper-3.1.1"), "{entry}");
        assert_eq!(lines.len(), 4, "{entry}");
        assert!(lines[3].trim_start().starts_with("full"), "{entry}");
        for file in [
            "summary.json",
            "summary.ron",
            "report.md",
            "estimates.svg",
            "estimates.png",
            "sky.svg",
            "sky.png",
            "parameters.svg",
            "parameters.png",
        ] {
            assert!(dir.join(file).exists(), "{file}");
        }
        // Atomic writes leave no temporary files behind.
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.starts_with('.'), "left over: {name}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn streaming_frames_csv_gives_the_outputs_of_the_rows_in_memory() {
        // 2,500 frames: three blocks, the last one partial. Rows with identification outcomes
        // and one that is not an observation (a zero tracker quaternion).
        let scenario = preset("paper-3.1.1", 2500);
        let records: Vec<FrameRecord> = run(&scenario)
            .into_iter()
            .map(|mut r| {
                r.stars_in_view = (r.frame % 6) as u32;
                if r.stars_in_view < 3 {
                    r.status = CameraStatus::TooFewStars;
                    r.camera_qw = None;
                } else {
                    r.status = CameraStatus::Solved;
                }
                if r.frame == 1234 {
                    r.tracker_qw = 0.0;
                    r.tracker_qx = 0.0;
                    r.tracker_qy = 0.0;
                    r.tracker_qz = 0.0;
                }
                r
            })
            .collect();
        let disk = temp_dir("stream-disk");
        for (k, block) in records.chunks(crate::campaign::BLOCK as usize).enumerate() {
            let mut w = csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(Vec::new());
            for r in block {
                w.serialize(r).unwrap();
            }
            let frames = records.len() as u64;
            crate::blocks::write(&disk, k as u64, frames, &w.into_inner().unwrap()).unwrap();
        }
        let line = crate::campaign::finalize(&disk, &scenario).unwrap();
        // The summary of the rows held in memory, serialised as the campaign does.
        let mounts = boresight_sim::truth::mounts(&scenario.mounts).unwrap();
        let in_memory = Summary::compute(&scenario, &mounts, &records);
        assert_eq!(in_memory.rows_not_observations, 1);
        let json = format!("{}\n", serde_json::to_string_pretty(&in_memory).unwrap());
        let streamed = std::fs::read_to_string(disk.join("summary.json")).unwrap();
        assert_eq!(
            streamed, json,
            "summary.json differs from the in-memory summary"
        );
        // Every other output too: byte for byte the files written from the rows in memory
        // (the CSV round trip of every f64 is exact).
        let memory = temp_dir("stream-memory");
        assert_eq!(write_outputs(&memory, &scenario, &records).unwrap(), line);
        for file in [
            "summary.ron",
            "report.md",
            "estimates.svg",
            "sky.svg",
            "identification.svg",
            "parameters.svg",
        ] {
            let a = std::fs::read(disk.join(file));
            let b = std::fs::read(memory.join(file));
            assert_eq!(a.is_ok(), b.is_ok(), "{file}");
            if let (Ok(a), Ok(b)) = (a, b) {
                assert!(a == b, "{file} differs");
            }
        }
        let report = std::fs::read_to_string(disk.join("report.md")).unwrap();
        assert!(
            report.contains("1 rows of `frames.csv` are not calibration observations"),
            "{report}"
        );
        let _ = std::fs::remove_dir_all(&disk);
        let _ = std::fs::remove_dir_all(&memory);
    }
}
