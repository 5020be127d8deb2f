//! A campaign with a time section as sensor streams (`docs/telemetry.md`, Sensor streams):
//! `tracker.csv`, `encoders.csv`, `camera.csv`, `velocity.csv` (when the observer moves),
//! `queries.csv` (instants to predict at), the system file and the truth.
//!
//! The tracker, encoder and velocity streams and the queries are written straight from the
//! continuous truth ([`TimedModel`]), sample by sample; the camera stream from the campaign's
//! frame records (its attitudes are the frames' own: identified, or known with noise), pushed
//! in order. Nothing is held per row. Each stream's times are ISO time tags on its own scale
//! (the scenario's `time.*.scale`), in nanoseconds, exact.
//!
//! Tracker sample `k` carries its own noise, drawn from [`frame_rng`]`(seed, 2^48 + k)`, a
//! stream no frame uses. Query `j` is the tracker sample nearest the middle of camera frames
//! `j` and `j + 1`, at its true instant, on the tracker's scale; its truth (`frame_id` `j`) is
//! `camera_true`, the true (geometric, breathing) camera at that instant, and `camera_ideal`,
//! the same truth with that tracker sample's noise: what a perfect calibration predicts there
//! from the streams (the encoders are read without noise; interpolating them at 100 Hz costs
//! 1e-10 arcsec).

use std::io::{self, Write};

use boresight_detector::frames_file::{FrameEntry, FrameTime};
use boresight_frames::gimbal::Mounts;
use boresight_frames::{DEG_PER_RAD, Rotation};
use boresight_telemetry::system::{
    DEFAULT_GAP_FACTOR, DEFAULT_MAX_TIME_OFFSET_S, StreamSettings, System, VelocityReference,
};
use nalgebra::Vector3;

use super::{ExportError, StreamTruth, TruthFile, TruthFrame, floor3, sigma_defaults, truth_file};
use crate::pipeline::Campaign;
use crate::record::FrameRecord;
use crate::scenario::GimbalSchedule;
use crate::timed::{TimedModel, seconds};
use crate::truth::{frame_rng, small_rotation};

/// The stream of tracker sample `k`'s noise is `TRACKER_NOISE_STREAM + k`.
pub const TRACKER_NOISE_STREAM: u64 = 1 << 48;

/// The files of a stream export, beside `system.ron`, `truth.ron` and `truth.json`.
pub const STREAM_FILES: [&str; 5] = [
    "tracker.csv",
    "encoders.csv",
    "camera.csv",
    "velocity.csv",
    "queries.csv",
];

/// Why a stream export stopped.
#[derive(Debug, thiserror::Error)]
pub enum StreamExportError {
    /// A frame record that does not convert.
    #[error(transparent)]
    Record(#[from] ExportError),
    /// A write failed.
    #[error("writing the streams: {0}")]
    Io(#[from] io::Error),
    /// Frame records out of order.
    #[error("camera frame {found} pushed where frame {expected} was due")]
    Order {
        /// The frame expected.
        expected: u64,
        /// The frame pushed.
        found: u64,
    },
}

/// Writes a campaign with a time section as sensor streams.
#[derive(Debug)]
pub struct StreamExporter<'a> {
    campaign: &'a Campaign,
    model: &'a TimedModel,
    mounts: Mounts,
    tracker_sigma: [f64; 3],
    camera_sigma: [f64; 3],
    camera_rows: u64,
}

fn comment_lines(out: &mut impl Write, comment: &str) -> io::Result<()> {
    for line in comment.lines() {
        writeln!(out, "# {line}")?;
    }
    Ok(())
}

impl<'a> StreamExporter<'a> {
    /// The exporter of `campaign`, `None` when its scenario has no time section.
    pub fn new(campaign: &'a Campaign) -> Option<Self> {
        let model = campaign.timed()?;
        let (tracker_sigma, camera_sigma) = sigma_defaults(campaign.scenario());
        Some(Self {
            campaign,
            model,
            mounts: *campaign.mounts(),
            tracker_sigma,
            camera_sigma,
            camera_rows: 0,
        })
    }

    /// Whether the export has a velocity stream.
    pub fn has_velocity(&self) -> bool {
        self.model.velocity.is_some()
    }

    fn tracker_error(&self, k: u64) -> nalgebra::UnitQuaternion<f64> {
        let s = self.campaign.scenario();
        small_rotation(
            &mut frame_rng(s.seed, TRACKER_NOISE_STREAM + k),
            &s.tracker_noise,
        )
    }

    /// Writes `tracker.csv`; returns the rows written.
    pub fn write_tracker(&self, out: &mut impl Write, comment: &str) -> io::Result<u64> {
        comment_lines(out, comment)?;
        writeln!(
            out,
            "time,qw,qx,qy,qz,tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,tracker_sigma_roll_arcsec"
        )?;
        let m = self.model;
        let scale = m.spec().tracker.scale;
        let [sx, sy, sz] = self.tracker_sigma;
        for k in 0..m.tracker.count {
            let t = seconds(m.tracker.at_ns(k));
            let seen = m.tracker_seen(&m.tracker_true(t), t);
            let q = Rotation::<boresight_frames::Icrs, boresight_frames::StarTracker>::from_quaternion_unchecked(
                self.tracker_error(k) * seen.quaternion(),
            );
            let [w, x, y, z] = q.to_wxyz();
            writeln!(
                out,
                "{},{w},{x},{y},{z},{sx},{sy},{sz}",
                m.tag(m.tracker_stamp_ns(k), scale)
            )?;
        }
        Ok(m.tracker.count)
    }

    /// Writes `encoders.csv`; returns the rows written.
    pub fn write_encoders(&self, out: &mut impl Write, comment: &str) -> io::Result<u64> {
        comment_lines(out, comment)?;
        writeln!(out, "time,outer_deg,inner_deg")?;
        let m = self.model;
        let scale = m.spec().encoders.scale;
        for k in 0..m.encoders.count {
            let ns = m.encoders.at_ns(k);
            let g = m.encoders_at(seconds(ns));
            writeln!(
                out,
                "{},{},{}",
                m.tag(ns, scale),
                g.outer() * DEG_PER_RAD,
                g.inner() * DEG_PER_RAD
            )?;
        }
        Ok(m.encoders.count)
    }

    /// Writes `velocity.csv` (the observer's velocity relative to the barycentre, ICRS,
    /// km/s); returns the rows written, 0 without a velocity stream (nothing written).
    pub fn write_velocity(&self, out: &mut impl Write, comment: &str) -> io::Result<u64> {
        let m = self.model;
        let (Some(samples), Some(clock)) = (m.velocity, m.spec().velocity) else {
            return Ok(0);
        };
        comment_lines(out, comment)?;
        writeln!(out, "time,vx_km_s,vy_km_s,vz_km_s")?;
        for k in 0..samples.count {
            let ns = samples.at_ns(k);
            let v = m.velocity_km_s(seconds(ns));
            writeln!(out, "{},{},{},{}", m.tag(ns, clock.scale), v.x, v.y, v.z)?;
        }
        Ok(samples.count)
    }

    /// Number of query instants: one between each two camera frames.
    pub fn queries(&self) -> u64 {
        self.model.frames().saturating_sub(1)
    }

    /// The tracker sample of query `j`.
    fn query_sample(&self, j: u64) -> u64 {
        let m = self.model;
        let middle = (m.mid_ns(j) + m.mid_ns(j + 1)) / 2;
        m.tracker.nearest(middle)
    }

    /// Writes `queries.csv` (`time, frame_id`); returns the rows written.
    pub fn write_queries(&self, out: &mut impl Write, comment: &str) -> io::Result<u64> {
        comment_lines(out, comment)?;
        writeln!(out, "time,frame_id")?;
        let m = self.model;
        let scale = m.spec().tracker.scale;
        for j in 0..self.queries() {
            let ns = m.tracker.at_ns(self.query_sample(j));
            writeln!(out, "{},{j}", m.tag(ns, scale))?;
        }
        Ok(self.queries())
    }

    /// The truth of query `j`.
    pub fn query_truth(&self, j: u64) -> TruthFrame {
        let m = self.model;
        let k = self.query_sample(j);
        let t = seconds(m.tracker.at_ns(k));
        let injected = self.campaign.truth(0);
        let tracker = m.tracker_true(t);
        let measured =
            Rotation::from_quaternion_unchecked(self.tracker_error(k) * tracker.quaternion());
        let g = m.encoders_at(t);
        let w = |q: [f64; 4]| (q[0], q[1], q[2], q[3]);
        TruthFrame {
            frame_id: j,
            camera_true: w(m
                .camera_true(&injected, &self.mounts, &tracker, &g, t)
                .to_wxyz()),
            camera_ideal: w(m
                .camera_true(&injected, &self.mounts, &measured, &g, t)
                .to_wxyz()),
        }
    }

    /// Writes the header of `camera.csv`.
    pub fn write_camera_header(&self, out: &mut impl Write, comment: &str) -> io::Result<()> {
        comment_lines(out, comment)?;
        writeln!(
            out,
            "time,frame_id,exposure_s,qw,qx,qy,qz,camera_sigma_x_arcsec,camera_sigma_y_arcsec,camera_sigma_roll_arcsec"
        )
    }

    /// Camera rows written so far.
    pub fn camera_rows(&self) -> u64 {
        self.camera_rows
    }

    /// Writes the camera row of the next frame record (frames in order from 0).
    pub fn push_camera(
        &mut self,
        r: &FrameRecord,
        out: &mut impl Write,
    ) -> Result<(), StreamExportError> {
        if r.frame != self.camera_rows {
            return Err(StreamExportError::Order {
                expected: self.camera_rows,
                found: r.frame,
            });
        }
        let m = self.model;
        let tag = m.tag(m.camera_stamp_ns(r.frame), m.spec().camera.scale);
        let exposure = m.spec().camera.exposure_s.get();
        match (r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz) {
            (Some(w), Some(x), Some(y), Some(z)) => {
                let q = Rotation::<boresight_frames::Icrs, boresight_frames::Camera>::from_wxyz([
                    w, x, y, z,
                ])
                .map_err(|source| ExportError {
                    frame: r.frame,
                    field: "camera_q",
                    source,
                })?;
                let [w, x, y, z] = q.to_wxyz();
                let [sx, sy, sz] = match (
                    r.camera_sigma_x_arcsec,
                    r.camera_sigma_y_arcsec,
                    r.camera_sigma_roll_arcsec,
                ) {
                    (Some(a), Some(b), Some(c)) => floor3([a, b, c]),
                    _ => self.camera_sigma,
                };
                writeln!(
                    out,
                    "{tag},{},{exposure},{w},{x},{y},{z},{sx},{sy},{sz}",
                    r.frame
                )?;
            }
            _ => writeln!(out, "{tag},{},{exposure},,,,,,,", r.frame)?,
        }
        self.camera_rows += 1;
        Ok(())
    }

    /// Whether the campaign identifies its camera frames from stars, so that
    /// [`StreamExporter::write_frames`] has centroids to write.
    pub fn has_frames(&self) -> bool {
        !matches!(
            self.campaign.scenario().camera_attitude,
            crate::scenario::CameraAttitudeSource::Known { .. }
        )
    }

    /// Writes `frames.json`: the camera stream as centroids to identify (`boresight calibrate
    /// --frames`), each frame's centroids as the campaign simulated them before identifying
    /// them (brightest first, flux `10^(-0.4 mag)` of the measured magnitude), with its stamp
    /// as the camera tags it and its exposure. One frame at a time (memory does not grow with
    /// the frames). Returns the frames written; an error when the campaign's camera
    /// attitudes do not come from stars ([`StreamExporter::has_frames`]).
    pub fn write_frames(&self, out: &mut impl Write) -> io::Result<u64> {
        let c = self.campaign;
        let mut scratch = c.scratch().map_err(io::Error::other)?;
        let s = c.scenario();
        let m = self.model;
        let header = serde_json::json!({
            "fov_deg": s.camera.fov_deg.get(),
            "width_px": s.camera.width_px.get(),
            "height_px": s.camera.height_px.get(),
            "epoch_year": s.epoch_year,
        });
        let mut text = header.to_string();
        text.pop();
        write!(out, "{text},\"frames\":[")?;
        let frames = s.frames.get();
        for k in 0..frames {
            let mut centroids = c.frame_centroids(k, &mut scratch).ok_or_else(|| {
                io::Error::other("the campaign's camera attitudes do not come from stars")
            })?;
            centroids.sort_by(|a, b| a.1.total_cmp(&b.1));
            let entry = FrameEntry {
                id: k,
                centroids: centroids.iter().map(|c| c.0).collect(),
                flux: Some(centroids.iter().map(|c| 10f64.powf(-0.4 * c.1)).collect()),
                prior_q: None,
                truth: None,
                time: Some(FrameTime::Tag(
                    m.tag(m.camera_stamp_ns(k), m.spec().camera.scale),
                )),
                exposure_s: Some(m.spec().camera.exposure_s.get()),
            };
            if k > 0 {
                out.write_all(b",")?;
            }
            serde_json::to_writer(&mut *out, &entry)?;
        }
        out.write_all(b"]}\n")?;
        Ok(frames)
    }

    /// The system file: the scenario's mounts and sigmas, encoder ranges covering the scan,
    /// and the stream settings (epoch, aberration outputs, barycentric velocities, orbit
    /// period with phase zero at the epoch).
    pub fn system(&self) -> System {
        let m = self.model;
        let range = |min: f64, max: f64| (min.floor() - 1.0, max.ceil() + 1.0);
        let (outer, inner) = match self.campaign.scenario().gimbal {
            GimbalSchedule::Fixed {
                outer_deg,
                inner_deg,
            } => (
                range(outer_deg.get(), outer_deg.get()),
                range(inner_deg.get(), inner_deg.get()),
            ),
            GimbalSchedule::Scan {
                outer_deg,
                inner_deg,
                ..
            } => (
                range(outer_deg.min, outer_deg.max),
                range(inner_deg.min, inner_deg.max),
            ),
            _ => ((-180.0, 180.0), (-180.0, 180.0)),
        };
        System {
            mounts: self.mounts,
            outer_range_deg: outer,
            inner_range_deg: inner,
            tracker_sigma_arcsec: self.tracker_sigma,
            camera_sigma_arcsec: self.camera_sigma,
            streams: StreamSettings {
                epoch: Some(m.epoch()),
                tracker_aberration: m.spec().tracker.aberration,
                camera_aberration: m.spec().camera.aberration,
                tracker_boresight: Vector3::z(),
                camera_boresight: Vector3::z(),
                gap_factor: DEFAULT_GAP_FACTOR,
                max_time_offset_s: DEFAULT_MAX_TIME_OFFSET_S,
                velocity_reference: VelocityReference::Barycentric,
                orbit_period_s: m.period_s(),
                orbit_phase_epoch: m.period_s().map(|_| m.epoch()),
            },
        }
    }

    /// The truth file's header (no frames: push [`StreamExporter::query_truth`] of each
    /// query to a [`super::TruthWriter`]).
    pub fn truth_header(&self) -> TruthFile {
        let spec = self.model.spec();
        TruthFile {
            streams: Some(StreamTruth {
                epoch: spec.epoch.as_str().to_owned(),
                camera_latency_s: spec.camera.latency_s,
                camera_time_offset_s: -spec.camera.latency_s,
                tracker_latency_s: spec.tracker.latency_s,
                tracker_time_offset_s: -spec.tracker.latency_s,
                exposure_s: spec.camera.exposure_s.get(),
                orbit_period_s: self.model.period_s(),
                orbit_speed_km_s: self.model.orbit.map(|o| o.speed_km_s),
                breathing: spec.breathing.clone(),
                camera_frames: self.model.frames(),
                queries: self.queries(),
            }),
            ..truth_file(self.campaign, &self.mounts, Vec::new())
        }
    }
}
