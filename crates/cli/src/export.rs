//! `boresight campaign SCENARIO.ron --export-telemetry DIR`: a campaign's frames as telemetry.
//!
//! Writes `DIR/system.ron`, `DIR/telemetry.csv`, `DIR/truth.ron` and `DIR/truth.json` (the same
//! truth) in the formats of
//! `boresight-telemetry` (the conversion is `boresight_sim::export`), so that
//! `boresight calibrate --system DIR/system.ron --telemetry DIR/telemetry.csv` runs on them.
//!
//! The frames stream: each row of `frames.csv` is converted and appended to temporary files
//! beside the targets as it is read, and no row is held, so memory does not grow with the
//! number of frames. Once every row is written, `truth.json`, `truth.ron` and then `telemetry.csv` are
//! renamed into place, and `system.ron` (whose encoder ranges are known only after the last row)
//! is written last; an existing `system.ron` is removed first. A killed export therefore never
//! leaves a truncated file under a final name, and a folder with a `system.ron` holds a complete
//! export.

use std::fs;
use std::io::{BufWriter, ErrorKind};
use std::path::Path;

use anyhow::{Context, bail};

use boresight_sim::export::streams::STREAM_FILES;
use boresight_sim::export::{Exporter, StreamExporter, TruthJsonWriter, TruthWriter};
use boresight_sim::pipeline::Campaign;
use boresight_sim::record::FrameRecord;
use boresight_sim::scenario::Scenario;
use boresight_telemetry::telemetry::{TelemetryWriter, WrittenColumns};

use crate::atomic;

/// Output buffer of each streamed file, bytes.
const BUFFER: usize = 1 << 20;

/// The comment at the top of `telemetry.csv`.
fn comment(s: &Scenario) -> String {
    format!(
        "Synthetic telemetry of campaign `{}` (seed {}, {} frames), written by \
         boresight campaign --export-telemetry.\nThe truth is in truth.ron and truth.json beside this file.",
        s.name.as_str(),
        s.seed,
        s.frames.get()
    )
}

/// The files an export writes: the one-row-per-frame files, or a time section's streams.
pub(crate) fn export_files(s: &Scenario) -> Vec<&'static str> {
    let mut files = vec!["system.ron", "truth.ron", "truth.json"];
    if s.time.is_some() {
        files.extend(STREAM_FILES);
    } else {
        files.push("telemetry.csv");
    }
    files
}

/// The comment at the top of each stream file.
fn stream_comment(s: &Scenario, what: &str) -> String {
    format!(
        "{what} of campaign `{}` (seed {}, {} camera frames), written by boresight campaign --export-telemetry.\nThe truth is in truth.ron and truth.json beside this file.",
        s.name.as_str(),
        s.seed,
        s.frames.get()
    )
}

/// Writes a campaign with a time section as sensor streams (`boresight_sim::export::streams`):
/// the tracker, encoder and velocity streams, the queries and the truth straight from the
/// continuous truth, then the camera stream from the frame records, then `system.ron`; each
/// file atomically, `system.ron` last (a folder with one holds a complete export).
fn export_streams(
    campaign: &Campaign,
    exporter: &mut StreamExporter<'_>,
    dir: &Path,
    frames: impl FnOnce(&mut dyn FnMut(&FrameRecord)) -> anyhow::Result<u64>,
) -> anyhow::Result<()> {
    let s = campaign.scenario();
    let expected = s.frames.get();
    let streamed = |name: &str,
                    write: &dyn Fn(&mut BufWriter<&mut fs::File>) -> std::io::Result<u64>|
     -> anyhow::Result<u64> {
        let mut rows = 0;
        atomic::write_with(&dir.join(name), |file| {
            let mut out = BufWriter::with_capacity(BUFFER, file);
            rows = write(&mut out)?;
            out.into_inner().map_err(|e| e.into_error())?;
            Ok(())
        })?;
        Ok(rows)
    };
    let tracker = streamed("tracker.csv", &|out| {
        exporter.write_tracker(out, &stream_comment(s, "Star tracker"))
    })?;
    let encoders = streamed("encoders.csv", &|out| {
        exporter.write_encoders(out, &stream_comment(s, "Gimbal encoders"))
    })?;
    // A file this export does not write is removed, so the folder holds no older one.
    let remove_old = |name: &str| match fs::remove_file(dir.join(name)) {
        Err(e) if e.kind() != ErrorKind::NotFound => {
            Err(e).with_context(|| format!("removing an old {name}"))
        }
        _ => Ok(()),
    };
    if exporter.has_velocity() {
        streamed("velocity.csv", &|out| {
            exporter.write_velocity(
                out,
                &stream_comment(s, "Observer velocity (barycentric, ICRS)"),
            )
        })?;
    } else {
        remove_old("velocity.csv")?;
    }
    if exporter.has_frames() {
        streamed("frames.json", &|out| exporter.write_frames(out))?;
    } else {
        remove_old("frames.json")?;
    }
    let queries = streamed("queries.csv", &|out| {
        exporter.write_queries(out, &stream_comment(s, "Query instants"))
    })?;
    atomic::write_with(&dir.join("truth.ron"), |truth_file| {
        atomic::write_with(&dir.join("truth.json"), |json_file| {
            let mut truth = TruthWriter::new(
                BufWriter::with_capacity(BUFFER, &mut *truth_file),
                exporter.truth_header(),
            )?;
            let mut json = TruthJsonWriter::new(
                BufWriter::with_capacity(BUFFER, &mut *json_file),
                exporter.truth_header(),
            )?;
            for j in 0..exporter.queries() {
                let frame = exporter.query_truth(j);
                truth.push(&frame)?;
                json.push(&frame)?;
            }
            truth.finish()?;
            json.finish()?;
            Ok(())
        })
    })?;
    let mut with_camera = 0u64;
    atomic::write_with(&dir.join("camera.csv"), |camera_file| {
        let mut out = BufWriter::with_capacity(BUFFER, &mut *camera_file);
        exporter.write_camera_header(&mut out, &stream_comment(s, "Camera"))?;
        let mut failed: Option<anyhow::Error> = None;
        let read = frames(&mut |r| {
            if failed.is_some() {
                return;
            }
            with_camera += u64::from(r.camera_qw.is_some());
            failed = exporter.push_camera(r, &mut out).err().map(Into::into);
        })?;
        if let Some(e) = failed {
            return Err(e);
        }
        if read != expected || exporter.camera_rows() != expected {
            bail!(
                "{} frame records read, {} exported, expected {expected}",
                read,
                exporter.camera_rows()
            );
        }
        out.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    })?;
    atomic::write(
        &dir.join("system.ron"),
        exporter.system().to_ron().as_bytes(),
    )?;
    eprintln!(
        "exported {expected} camera frames ({with_camera} with a solution), {tracker} tracker and {encoders} encoder rows, {queries} query instants to {}",
        dir.display()
    );
    Ok(())
}

/// Writes the three files for a finished campaign. `frames` reads the campaign's frame records
/// in order, handing each to the function it is given, and returns how many it read (it is
/// `for_each_frame` on `frames.csv`).
pub(crate) fn export_telemetry(
    campaign: &Campaign,
    dir: &Path,
    frames: impl FnOnce(&mut dyn FnMut(&FrameRecord)) -> anyhow::Result<u64>,
) -> anyhow::Result<()> {
    let expected = campaign.scenario().frames.get();
    let comment = comment(campaign.scenario());
    let system_path = dir.join("system.ron");
    match fs::remove_file(&system_path) {
        Err(e) if e.kind() != ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing {}", system_path.display()));
        }
        _ => {}
    }
    if let Some(mut streams) = StreamExporter::new(campaign) {
        return export_streams(campaign, &mut streams, dir, frames);
    }
    let mut exporter = Exporter::new(campaign);
    let mut with_camera = 0u64;
    atomic::write_with(&dir.join("telemetry.csv"), |telemetry_file| {
        atomic::write_with(&dir.join("truth.ron"), |truth_file| {
            atomic::write_with(&dir.join("truth.json"), |json_file| {
                // What write_telemetry decides from the rows: every exported row has tracker
                // sigmas; identified frames have covariances.
                let columns = WrittenColumns {
                    sigmas: expected > 0,
                    ..exporter.columns()
                };
                let mut telemetry = TelemetryWriter::with_columns(
                    BufWriter::with_capacity(BUFFER, &mut *telemetry_file),
                    &comment,
                    columns,
                )?;
                let mut truth = TruthWriter::new(
                    BufWriter::with_capacity(BUFFER, &mut *truth_file),
                    exporter.truth(Vec::new()),
                )?;
                let mut json = TruthJsonWriter::new(
                    BufWriter::with_capacity(BUFFER, &mut *json_file),
                    exporter.truth(Vec::new()),
                )?;
                let mut failed: Option<anyhow::Error> = None;
                let read = frames(&mut |r| {
                    if failed.is_some() {
                        return;
                    }
                    let mut step = || -> anyhow::Result<()> {
                        let (row, frame) = exporter.push(r)?;
                        with_camera += u64::from(row.camera.is_some());
                        telemetry.write_row(&row)?;
                        truth.push(&frame)?;
                        json.push(&frame)?;
                        Ok(())
                    };
                    failed = step().err();
                })?;
                if let Some(e) = failed {
                    return Err(e);
                }
                if read != expected || exporter.rows() != expected {
                    bail!(
                        "{} frame records read, {} exported, expected {expected}",
                        read,
                        exporter.rows()
                    );
                }
                telemetry.finish()?;
                truth.finish()?;
                json.finish()?;
                Ok(())
            })
        })
    })?;
    atomic::write(&system_path, exporter.system().to_ron().as_bytes())?;
    eprintln!(
        "exported {} rows ({with_camera} with a camera solution) to {}",
        exporter.rows(),
        dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_sim::export::export;
    use boresight_sim::scenario::FrameCount;
    use boresight_telemetry::telemetry::write_telemetry;

    fn campaign(frames: u64) -> (Campaign, Vec<FrameRecord>) {
        // Camera attitude known: no sky needed.
        let text = boresight_sim::PRESETS
            .iter()
            .find(|(name, _)| *name == "paper-3.1.1.ron")
            .unwrap()
            .1;
        let mut s = Scenario::parse(text, "paper-3.1.1.ron").unwrap();
        s.frames = FrameCount::new(frames).unwrap();
        let c = Campaign::new(s, None).unwrap();
        let mut scratch = c.scratch().unwrap();
        let records = (0..frames).map(|i| c.run_frame(i, &mut scratch)).collect();
        (c, records)
    }

    fn scratch_dir(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-export-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn the_streamed_files_are_those_of_the_in_memory_export() {
        let (c, records) = campaign(300);
        let dir = scratch_dir("same");
        export_telemetry(&c, &dir, |each| {
            records.iter().for_each(each);
            Ok(records.len() as u64)
        })
        .unwrap();
        let e = export(&c, &records).unwrap();
        let read = |name: &str| fs::read_to_string(dir.join(name)).unwrap();
        assert_eq!(read("system.ron"), e.system.to_ron());
        assert_eq!(
            read("telemetry.csv"),
            write_telemetry(&e.rows, &comment(c.scenario()))
        );
        assert_eq!(read("truth.ron"), e.truth.to_ron());
        assert_eq!(read("truth.json"), e.truth.to_json());
        assert_eq!(
            names(&dir),
            ["system.ron", "telemetry.csv", "truth.json", "truth.ron"]
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_export_leaves_no_file_under_a_final_name() {
        let (c, records) = campaign(40);
        let dir = scratch_dir("failed");
        // A complete export first: the failed one must not leave its system.ron behind.
        let all = |each: &mut dyn FnMut(&FrameRecord)| {
            records.iter().for_each(each);
            Ok(40)
        };
        export_telemetry(&c, &dir, all).unwrap();
        fs::remove_file(dir.join("telemetry.csv")).unwrap();
        fs::remove_file(dir.join("truth.ron")).unwrap();
        fs::remove_file(dir.join("truth.json")).unwrap();
        // Fewer rows than the scenario's frames (a truncated frames.csv).
        let e = export_telemetry(&c, &dir, |each| {
            records[..25].iter().for_each(each);
            Ok(25)
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("25 frame records read"), "{e:#}");
        // A reader error part way.
        let e = export_telemetry(&c, &dir, |each| {
            records[..10].iter().for_each(each);
            anyhow::bail!("frames.csv: row 12: bad")
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("row 12"), "{e:#}");
        // A record that does not convert (a zero tracker quaternion) stops the export.
        let mut bad = records.clone();
        bad[5].tracker_qw = 0.0;
        bad[5].tracker_qx = 0.0;
        bad[5].tracker_qy = 0.0;
        bad[5].tracker_qz = 0.0;
        let e = export_telemetry(&c, &dir, |each| {
            bad.iter().for_each(each);
            Ok(40)
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("frame 5: tracker_q"), "{e:#}");
        // Only temporary files (dot-named) are left.
        let left = names(&dir);
        assert!(left.iter().all(|n| n.starts_with('.')), "{left:?}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
