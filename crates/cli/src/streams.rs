//! The stream flags `calibrate` and `predict` share (`--tracker`, `--encoders`,
//! `--velocity`), and their reading: this opens the files; `boresight_telemetry::streams`
//! reads them.

use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::Context;

use boresight_telemetry::streams::{
    CameraStream, Keep, QueryTimes, Streams, read_camera, read_encoders, read_query_times,
    read_tracker, read_velocity,
};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::BadRow;
use boresight_telemetry::time::Timeline;

/// The sensor streams, instead of `--telemetry`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct StreamArgs {
    /// Tracker stream CSV (`time, qw, qx, qy, qz`, optional sigmas), instead of --telemetry.
    #[arg(long, requires = "encoders", conflicts_with = "telemetry")]
    pub(crate) tracker: Option<PathBuf>,
    /// Encoder stream CSV (`time, outer_deg, inner_deg`).
    #[arg(long, requires = "tracker", conflicts_with = "telemetry")]
    pub(crate) encoders: Option<PathBuf>,
    /// Observer velocity CSV (`time, vx_km_s, vy_km_s, vz_km_s`, barycentric, ICRS): turns on
    /// the aberration correction of sensors whose output is `Uncorrected`.
    #[arg(long, requires = "tracker", conflicts_with = "telemetry")]
    pub(crate) velocity: Option<PathBuf>,
}

impl StreamArgs {
    /// The input files, for the output policy.
    pub(crate) fn paths(&self) -> Vec<(&'static str, &Path)> {
        [
            ("--tracker", self.tracker.as_deref()),
            ("--encoders", self.encoders.as_deref()),
            ("--velocity", self.velocity.as_deref()),
        ]
        .into_iter()
        .filter_map(|(f, p)| p.map(|p| (f, p)))
        .collect()
    }
}

fn open(path: &Path) -> anyhow::Result<(BufReader<std::fs::File>, String)> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).with_context(|| format!("opening {name}"))?;
    Ok((BufReader::with_capacity(1 << 20, file), name))
}

/// The timeline of a run: the system file's epoch, or the first time tag read.
pub(crate) fn timeline(system: &System) -> Timeline {
    system
        .streams
        .epoch
        .map_or_else(Timeline::from_first_tag, Timeline::at)
}

/// Reads a camera stream.
pub(crate) fn camera(
    path: &Path,
    system: &System,
    timeline: &mut Timeline,
    skip: bool,
) -> anyhow::Result<CameraStream> {
    let (r, name) = open(path)?;
    Ok(read_camera(r, &name, system, timeline, skip)?)
}

/// Reads query times.
pub(crate) fn queries(
    path: &Path,
    timeline: &mut Timeline,
    skip: bool,
) -> anyhow::Result<QueryTimes> {
    let (r, name) = open(path)?;
    Ok(read_query_times(r, &name, timeline, skip)?)
}

/// Reads the tracker, encoder and velocity streams (after the camera or the queries, whose
/// first time tag is the epoch when the system file has none), and every row they skipped.
/// Only the rows within the system file's `max_time_offset_s` of one of `instants` (the
/// camera stamps or the query times) are held, so memory follows the camera frames, not the
/// length of the streams.
pub(crate) fn read(
    args: &StreamArgs,
    system: &System,
    timeline: &mut Timeline,
    skip: bool,
    instants: &[f64],
) -> anyhow::Result<(Streams, Vec<BadRow>)> {
    let keep = Keep::near(instants.iter().copied(), system.streams.max_time_offset_s);
    let (Some(tracker), Some(encoders)) = (&args.tracker, &args.encoders) else {
        anyhow::bail!("the sensor streams need --tracker and --encoders");
    };
    let (r, name) = open(tracker)?;
    let tracker = read_tracker(r, &name, system, timeline, skip, &keep)?;
    let (r, name) = open(encoders)?;
    let encoders = read_encoders(r, &name, system, timeline, skip, &keep)?;
    let velocity = match &args.velocity {
        Some(path) => {
            let (r, name) = open(path)?;
            Some(read_velocity(r, &name, system, timeline, skip, &keep)?)
        }
        None => None,
    };
    let mut skipped: Vec<BadRow> = Vec::new();
    skipped.extend(tracker.times.skipped.iter().cloned());
    skipped.extend(encoders.times.skipped.iter().cloned());
    if let Some(v) = &velocity {
        skipped.extend(v.times.skipped.iter().cloned());
    }
    Ok((Streams::new(tracker, encoders, velocity)?, skipped))
}
