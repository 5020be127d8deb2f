//! The continuous truth of a scenario with a time section: the motion, the orbit, the
//! observer's velocity, the breathing mounting, and what each sensor sees and when.
//!
//! Written apart from the calibration model (`calib`): the breathing is a rotation of the
//! camera after its mounting, `A4(t) = D(t) A4_chain`, `D(t) = exp([sum_h c_h cos(h phi) +
//! s_h sin(h phi)])`; the latency is in the stamps (each sensor is sampled at its true instant,
//! the stamp is that instant plus the latency); an `Uncorrected` sensor reports the attitude
//! that best maps the natural directions of the stars in its field onto their apparent
//! directions ([`frames::aberration::aberrate`](boresight_frames::aberration::aberrate) at the
//! observer's velocity), solved by starid's q-method over a grid of its field, not by the
//! boresight formula the stream reader corrects with.
//!
//! Times are integer nanoseconds since the epoch (TAI-uniform), so that every time tag is
//! exact; the physics takes them as seconds.

use hifitime::{Duration, Epoch};
use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;

use boresight_frames::aberration::{SPEED_OF_LIGHT_KM_S, unaberrate};
use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::{
    ARCSEC_PER_RAD, Camera, Icrs, RAD_PER_DEG, Rotation, StarTracker, UnitVector,
};
use boresight_starid::attitude::{Observation as StarObservation, q_method};
use boresight_telemetry::ephemeris::earth_barycentric_velocity_km_s;

use crate::scenario::time::{AberrationOutput, Scale, TimeSpec};
use crate::scenario::{AttitudeSchedule, GimbalSchedule, Scenario};
use crate::truth::{FrameTruth, InjectedTruth, gimbal_noise, small_rotation};

/// The Earth's equatorial radius, km (WGS 84).
pub const EARTH_RADIUS_KM: f64 = 6378.137;
/// The Earth's gravitational parameter, km^3/s^2 (WGS 84).
pub const EARTH_MU_KM3_S2: f64 = 398_600.441_8;

const NS: f64 = 1e9;

/// The phase of each stream's first sample, as a fraction of its interval (so that no stream
/// samples at the camera's instants or at another's).
const TRACKER_PHASE: f64 = 0.37;
const ENCODER_PHASE: f64 = 0.61;
const VELOCITY_PHASE: f64 = 0.5;

/// A circular orbit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircularOrbit {
    /// Semi-major axis, km.
    pub radius_km: f64,
    /// Period, seconds.
    pub period_s: f64,
    /// Speed, km/s.
    pub speed_km_s: f64,
    inclination: f64,
    raan: f64,
    latitude_argument: f64,
}

impl CircularOrbit {
    /// The orbit of a scenario's spec.
    pub fn new(spec: &crate::scenario::time::OrbitSpec) -> Self {
        let a = EARTH_RADIUS_KM + spec.altitude_km.get();
        Self {
            radius_km: a,
            period_s: std::f64::consts::TAU * (a * a * a / EARTH_MU_KM3_S2).sqrt(),
            speed_km_s: (EARTH_MU_KM3_S2 / a).sqrt(),
            inclination: spec.inclination_deg.get() * RAD_PER_DEG,
            raan: spec.raan_deg.get() * RAD_PER_DEG,
            latitude_argument: spec.latitude_argument_deg.get() * RAD_PER_DEG,
        }
    }

    /// The argument of latitude at `t` seconds after the epoch, radians.
    pub fn latitude_argument(&self, t: f64) -> f64 {
        self.latitude_argument + std::f64::consts::TAU * t / self.period_s
    }

    /// Geocentric velocity at `t`, km/s, ICRS (equatorial) components.
    pub fn velocity_km_s(&self, t: f64) -> Vector3<f64> {
        let u = self.latitude_argument(t);
        let (su, cu) = u.sin_cos();
        let (si, ci) = self.inclination.sin_cos();
        let (so, co) = self.raan.sin_cos();
        Vector3::new(-su * co - cu * ci * so, -su * so + cu * ci * co, cu * si) * self.speed_km_s
    }
}

/// Earth's barycentric velocity over a campaign: the ephemeris at nodes six hours apart,
/// quadratic through the three nearest (interpolation error below 1e-6 km/s, a micro-arcsecond
/// of aberration), so that a million samples do not each evaluate the series.
#[derive(Debug, Clone, PartialEq)]
struct EarthVelocity {
    step_s: f64,
    first_s: f64,
    nodes: Vec<Vector3<f64>>,
}

impl EarthVelocity {
    const STEP_S: f64 = 6.0 * 3600.0;

    fn new(epoch: Epoch, from_s: f64, to_s: f64) -> Self {
        let first_s = from_s - Self::STEP_S;
        let n = ((to_s + Self::STEP_S - first_s) / Self::STEP_S).ceil() as usize + 1;
        let nodes = (0..n.max(3))
            .map(|k| {
                let t = first_s + k as f64 * Self::STEP_S;
                earth_barycentric_velocity_km_s(epoch + Duration::from_seconds(t))
            })
            .collect();
        Self {
            step_s: Self::STEP_S,
            first_s,
            nodes,
        }
    }

    fn at(&self, t: f64) -> Vector3<f64> {
        let x = (t - self.first_s) / self.step_s;
        let last = self.nodes.len() - 3;
        let k = (x.round() as isize - 1).clamp(0, last as isize) as usize;
        let u = x - k as f64;
        // Lagrange on nodes k, k + 1, k + 2 at u in node units.
        let l0 = (u - 1.0) * (u - 2.0) / 2.0;
        let l1 = -u * (u - 2.0);
        let l2 = u * (u - 1.0) / 2.0;
        self.nodes[k] * l0 + self.nodes[k + 1] * l1 + self.nodes[k + 2] * l2
    }
}

/// The sample times of one stream: integer nanoseconds `first + k step` up to the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Samples {
    /// The first sample, ns after the epoch.
    pub first_ns: i64,
    /// The interval, ns.
    pub step_ns: i64,
    /// Number of samples.
    pub count: u64,
}

impl Samples {
    fn new(rate_hz: f64, phase: f64, end_ns: i64) -> Self {
        let step_ns = ((NS / rate_hz).round() as i64).max(1);
        let first_ns = (phase * step_ns as f64).round() as i64;
        let count = if end_ns >= first_ns {
            ((end_ns - first_ns) / step_ns) as u64 + 1
        } else {
            0
        };
        Self {
            first_ns,
            step_ns,
            count,
        }
    }

    /// Sample `k`'s time, ns.
    pub fn at_ns(&self, k: u64) -> i64 {
        self.first_ns + k as i64 * self.step_ns
    }

    /// The sample nearest to `t_ns`.
    pub fn nearest(&self, t_ns: i64) -> u64 {
        let k = ((t_ns - self.first_ns) as f64 / self.step_ns as f64).round();
        (k.max(0.0) as u64).min(self.count.saturating_sub(1))
    }
}

/// Seconds of an instant in nanoseconds.
pub fn seconds(ns: i64) -> f64 {
    ns as f64 / NS
}

/// A scenario's continuous truth and its sensors' clocks.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedModel {
    spec: TimeSpec,
    epoch: Epoch,
    attitude: AttitudeSchedule,
    gimbal: GimbalSchedule,
    frames: u64,
    first_mid_ns: i64,
    interval_ns: i64,
    end_ns: i64,
    /// The tracker's samples (true instants).
    pub tracker: Samples,
    /// The encoders' samples.
    pub encoders: Samples,
    /// The velocity stream's samples, when there is one.
    pub velocity: Option<Samples>,
    /// The orbit, when there is one.
    pub orbit: Option<CircularOrbit>,
    earth: Option<EarthVelocity>,
    /// Breathing harmonics: `(h, cos, sin)` rotation vectors, radians, camera axes.
    breathing: Vec<(f64, Vector3<f64>, Vector3<f64>)>,
}

fn ns_of(s: f64) -> i64 {
    (s * NS).round() as i64
}

impl TimedModel {
    /// The model of a scenario, `None` without a time section (its values are checked by
    /// the scenario's ranges).
    pub fn new(scenario: &Scenario) -> Option<Self> {
        let spec = scenario.time.clone()?;
        let epoch = spec.epoch.epoch();
        let frames = scenario.frames.get();
        let first_mid_ns = ns_of(spec.margin_s.get());
        let interval_ns = ns_of(scenario.frame_interval_s.get());
        let end_ns = first_mid_ns + (frames as i64 - 1) * interval_ns + first_mid_ns;
        let tracker = Samples::new(spec.tracker.rate_hz.get(), TRACKER_PHASE, end_ns);
        let encoders = Samples::new(spec.encoders.rate_hz.get(), ENCODER_PHASE, end_ns);
        let velocity = spec
            .velocity
            .map(|v| Samples::new(v.rate_hz.get(), VELOCITY_PHASE, end_ns));
        let orbit = spec.orbit.as_ref().map(CircularOrbit::new);
        let earth = (spec.velocity.is_some() && spec.earth_velocity)
            .then(|| EarthVelocity::new(epoch, 0.0, seconds(end_ns)));
        let arcsec = |(x, y, z): (f64, f64, f64)| Vector3::new(x, y, z) / ARCSEC_PER_RAD;
        let breathing = spec
            .breathing
            .iter()
            .map(|b| {
                (
                    f64::from(b.harmonic),
                    arcsec(b.cos_arcsec),
                    arcsec(b.sin_arcsec),
                )
            })
            .collect();
        Some(Self {
            epoch,
            attitude: scenario.attitude,
            gimbal: scenario.gimbal,
            frames,
            first_mid_ns,
            interval_ns,
            end_ns,
            tracker,
            encoders,
            velocity,
            orbit,
            earth,
            breathing,
            spec,
        })
    }

    /// The time section.
    pub fn spec(&self) -> &TimeSpec {
        &self.spec
    }

    /// The epoch.
    pub fn epoch(&self) -> Epoch {
        self.epoch
    }

    /// The end of the streams, ns after the epoch.
    pub fn end_ns(&self) -> i64 {
        self.end_ns
    }

    /// Frame `i`'s true mid-exposure, ns after the epoch.
    pub fn mid_ns(&self, i: u64) -> i64 {
        self.first_mid_ns + i as i64 * self.interval_ns
    }

    /// Frame `i`'s stamp, ns: its mid-exposure plus the camera's latency.
    pub fn camera_stamp_ns(&self, i: u64) -> i64 {
        self.mid_ns(i) + ns_of(self.spec.camera.latency_s)
    }

    /// Tracker sample `k`'s stamp, ns: its true instant plus the tracker's latency.
    pub fn tracker_stamp_ns(&self, k: u64) -> i64 {
        self.tracker.at_ns(k) + ns_of(self.spec.tracker.latency_s)
    }

    /// Number of camera frames.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The time tag of `ns` after the epoch in `scale`, `2026-03-01T00:00:01.250000000 UTC`.
    pub fn tag(&self, ns: i64, scale: Scale) -> String {
        let e = self.epoch + Duration::from_total_nanoseconds(i128::from(ns));
        let (y, mo, d, h, mi, s, n) = e.to_gregorian(scale.hifitime());
        format!(
            "{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{n:09} {}",
            scale.word()
        )
    }

    /// The orbit period, the thermal cycle's, when there is an orbit.
    pub fn period_s(&self) -> Option<f64> {
        self.orbit.map(|o| o.period_s)
    }

    /// The observer's velocity relative to the barycentre at `t` seconds, km/s, ICRS (zero
    /// without a velocity stream).
    pub fn velocity_km_s(&self, t: f64) -> Vector3<f64> {
        if self.spec.velocity.is_none() {
            return Vector3::zeros();
        }
        let orbital = self.orbit.map_or(Vector3::zeros(), |o| o.velocity_km_s(t));
        let earth = self.earth.as_ref().map_or(Vector3::zeros(), |e| e.at(t));
        orbital + earth
    }

    /// `v / c` at `t`, when the observer moves.
    pub fn beta(&self, t: f64) -> Option<Vector3<f64>> {
        self.spec
            .velocity
            .is_some()
            .then(|| self.velocity_km_s(t) / SPEED_OF_LIGHT_KM_S)
    }

    /// The orbit phase `2 pi t / period` at `t`, radians (0 without an orbit).
    pub fn phase(&self, t: f64) -> f64 {
        self.period_s()
            .map_or(0.0, |p| std::f64::consts::TAU * t / p)
    }

    /// The breathing rotation `D(t)` (camera to camera) at `t`.
    pub fn breathing(&self, t: f64) -> UnitQuaternion<f64> {
        let phi = self.phase(t);
        let v = self
            .breathing
            .iter()
            .fold(Vector3::zeros(), |acc, (h, c, s)| {
                acc + c * (h * phi).cos() + s * (h * phi).sin()
            });
        UnitQuaternion::from_scaled_axis(v)
    }

    /// The true tracker attitude at `t` seconds.
    pub fn tracker_true(&self, t: f64) -> Rotation<Icrs, StarTracker> {
        let q =
            crate::truth::attitude_at(&self.attitude, t).unwrap_or_else(UnitQuaternion::identity);
        Rotation::from_quaternion_unchecked(q)
    }

    /// The encoder readings at `t` seconds (radians), the scan's.
    pub fn encoders_at(&self, t: f64) -> GimbalAngles {
        let (o, i) = crate::truth::gimbal_at(&self.gimbal, t).unwrap_or((0.0, 0.0));
        GimbalAngles::new(o, i).unwrap_or(GimbalAngles::zero())
    }

    /// The true camera at `t`: the breathing rotation after the truth chain.
    pub fn camera_true(
        &self,
        truth: &InjectedTruth,
        mounts: &Mounts,
        tracker: &Rotation<Icrs, StarTracker>,
        gimbal: &GimbalAngles,
        t: f64,
    ) -> Rotation<Icrs, Camera> {
        let chain = truth.chain.camera_attitude(mounts, tracker, gimbal);
        Rotation::from_quaternion_unchecked(self.breathing(t) * chain.quaternion())
    }

    /// What the tracker reports at `t` before its noise: its apparent attitude when it does
    /// not correct aberration, else the true one.
    pub fn tracker_seen(
        &self,
        truth: &Rotation<Icrs, StarTracker>,
        t: f64,
    ) -> Rotation<Icrs, StarTracker> {
        match (self.spec.tracker.aberration, self.beta(t)) {
            (AberrationOutput::Uncorrected, Some(b)) => {
                let half = 0.5 * self.spec.tracker.fov_deg.get() * RAD_PER_DEG;
                Rotation::from_quaternion_unchecked(apparent_attitude(truth.quaternion(), &b, half))
            }
            _ => *truth,
        }
    }

    /// What the camera's own solution is at `t` before its noise (`half_width` of its field,
    /// radians).
    pub fn camera_seen(
        &self,
        truth: &Rotation<Icrs, Camera>,
        t: f64,
        half_width: f64,
    ) -> Rotation<Icrs, Camera> {
        match (self.spec.camera.aberration, self.beta(t)) {
            (AberrationOutput::Uncorrected, Some(b)) => Rotation::from_quaternion_unchecked(
                apparent_attitude(truth.quaternion(), &b, half_width),
            ),
            _ => *truth,
        }
    }

    /// The truth of frame `index` at its true mid-exposure, drawing from `rng` in the order
    /// gimbal noise, tracker noise (as [`crate::truth::frame_truth`]).
    pub fn frame_truth(
        &self,
        scenario: &Scenario,
        truth: &InjectedTruth,
        mounts: &Mounts,
        index: u64,
        camera_half_width: f64,
        rng: &mut impl Rng,
    ) -> FrameTruth {
        let t = seconds(self.mid_ns(index));
        let tracker_true = self.tracker_true(t);
        let encoders = self.encoders_at(t);
        let (no, ni) = gimbal_noise(&scenario.gimbal_noise, rng);
        let gimbal_true =
            GimbalAngles::new(encoders.outer() + no, encoders.inner() + ni).unwrap_or(encoders);
        let e = small_rotation(rng, &scenario.tracker_noise);
        let seen = self.tracker_seen(&tracker_true, t);
        let tracker_measured = Rotation::from_quaternion_unchecked(e * seen.quaternion());
        let camera_true = self.camera_true(truth, mounts, &tracker_true, &gimbal_true, t);
        FrameTruth {
            index,
            time_s: t,
            tracker_true,
            tracker_measured,
            encoders,
            gimbal_true,
            camera_true,
            camera_seen: self.camera_seen(&camera_true, t, camera_half_width),
        }
    }
}

/// The attitude a star sensor of true attitude `truth` (ICRS to sensor) reports when it
/// matches the apparent directions of its stars to their catalogue (natural) directions: the
/// q-method over a 7 x 7 grid of directions spanning its field of half-width `half_width`
/// (radians), each seen at `b` (sensor axes) where its natural direction is
/// `unaberrate(truth^-1 b)`.
pub fn apparent_attitude(
    truth: &UnitQuaternion<f64>,
    beta: &Vector3<f64>,
    half_width: f64,
) -> UnitQuaternion<f64> {
    let inverse = truth.inverse();
    let tan = half_width.tan();
    let mut obs = Vec::with_capacity(49);
    for i in -3..=3 {
        for j in -3..=3 {
            let b =
                Vector3::new(f64::from(i) * tan / 3.0, f64::from(j) * tan / 3.0, 1.0).normalize();
            let natural = unaberrate(&(inverse * b), beta);
            obs.push(StarObservation::new(
                UnitVector::<Icrs>::from_unit_unchecked(natural),
                UnitVector::<Camera>::from_unit_unchecked(b),
                1e-5,
            ));
        }
    }
    match q_method(&obs) {
        Ok(s) => *s.attitude.quaternion(),
        // A grid over a field of at least a degree is never degenerate.
        Err(_) => *truth,
    }
}
