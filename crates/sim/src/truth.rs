//! Seeded truth for one frame: attitudes, encoder readings, the true camera, the tracker's
//! measurement.
//!
//! Frame `i` of a campaign with seed `s` draws from [`frame_rng`]`(s, i)`: a ChaCha8 generator
//! keyed by `s` on stream `i`. The draws of a frame therefore do not depend on which thread
//! runs it, on the order frames run in, or on how many frames there are.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, PaperMisalignment, TruthChain};
use boresight_frames::{
    ARCSEC_PER_RAD, Camera, FrameError, Icrs, RAD_PER_DEG, Rotation, StarTracker,
};

use crate::scenario::{
    AttitudeSchedule, AxisSigmas, GimbalNoise, GimbalSchedule, MountsSpec, Scenario, TruthSpec,
};

/// The random stream of frame `frame` of a campaign with seed `campaign_seed`.
pub fn frame_rng(campaign_seed: u64, frame: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(campaign_seed);
    rng.set_stream(frame);
    rng
}

/// The truth and the sensor readings of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameTruth {
    /// Frame index in the campaign.
    pub index: u64,
    /// Time of the frame, seconds from the campaign start.
    pub time_s: f64,
    /// The true star-tracker attitude.
    pub tracker_true: Rotation<Icrs, StarTracker>,
    /// The star tracker's measurement (truth plus its noise).
    pub tracker_measured: Rotation<Icrs, StarTracker>,
    /// The encoder readings.
    pub encoders: GimbalAngles,
    /// The true gimbal angles (readings plus unseen high-frequency motion).
    pub gimbal_true: GimbalAngles,
    /// The true camera attitude `A4`.
    pub camera_true: Rotation<Icrs, Camera>,
    /// The attitude the camera's own solution finds before its noise: `camera_true`, or with a
    /// time section and an `Uncorrected` camera the apparent one (stars displaced by
    /// aberration).
    pub camera_seen: Rotation<Icrs, Camera>,
}

/// What a scenario injects, resolved into the frames crate's types.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectedTruth {
    /// The chain truth (the paper's `T` is the chain with only a camera mounting).
    pub chain: TruthChain,
    /// The paper's two angles, when the scenario injects the paper's model.
    pub paper: Option<PaperMisalignment>,
}

impl InjectedTruth {
    fn from_paper(paper: PaperMisalignment) -> Self {
        Self {
            chain: TruthChain {
                chain: ChainErrors::from_paper(&paper),
                encoder: EncoderOffsets::default(),
            },
            paper: Some(paper),
        }
    }

    /// Resolves a scenario's truth for frame `index` of `frames` (only a sweep depends on the
    /// frame).
    pub fn for_frame(spec: &TruthSpec, index: u64, frames: u64) -> Self {
        let arcsec = |v: f64| v / ARCSEC_PER_RAD;
        match *spec {
            TruthSpec::Paper {
                d_alpha_deg,
                d_beta_deg,
            } => Self::from_paper(PaperMisalignment {
                d_alpha: d_alpha_deg.get() * RAD_PER_DEG,
                d_beta: d_beta_deg.get() * RAD_PER_DEG,
            }),
            TruthSpec::PaperSweep {
                d_alpha_deg,
                d_beta_deg,
            } => {
                let f = if frames > 1 {
                    index as f64 / (frames - 1) as f64
                } else {
                    0.0
                };
                let at = |r: crate::scenario::DegRange| (r.min + (r.max - r.min) * f) * RAD_PER_DEG;
                Self::from_paper(PaperMisalignment {
                    d_alpha: at(d_alpha_deg),
                    d_beta: at(d_beta_deg),
                })
            }
            TruthSpec::Chain {
                base_arcsec,
                nonorthogonality_arcsec,
                mounting_arcsec,
                encoder_offsets_arcsec,
            } => Self {
                chain: TruthChain {
                    chain: ChainErrors {
                        base: Vector3::new(base_arcsec.0, base_arcsec.1, base_arcsec.2).map(arcsec),
                        nonorthogonality: arcsec(nonorthogonality_arcsec),
                        mounting: Vector3::new(
                            mounting_arcsec.0,
                            mounting_arcsec.1,
                            mounting_arcsec.2,
                        )
                        .map(arcsec),
                    },
                    encoder: EncoderOffsets {
                        outer: arcsec(encoder_offsets_arcsec.0),
                        inner: arcsec(encoder_offsets_arcsec.1),
                    },
                },
                paper: None,
            },
        }
    }
}

/// Resolves the scenario's mounts; a non-unit quaternion is an error naming the mount.
pub fn mounts(spec: &MountsSpec) -> Result<Mounts, (&'static str, FrameError)> {
    let q = |(w, x, y, z): (f64, f64, f64, f64)| [w, x, y, z];
    Ok(Mounts {
        tracker_to_body: Rotation::from_wxyz(q(spec.tracker_to_body))
            .map_err(|e| ("mounts.tracker_to_body", e))?,
        body_to_gimbal_base: Rotation::from_wxyz(q(spec.body_to_gimbal_base))
            .map_err(|e| ("mounts.body_to_gimbal_base", e))?,
    })
}

/// Point `k` of `n` on a Fibonacci sphere lattice, north to south: `(lon, lat)` radians.
pub fn fibonacci_point(k: u64, n: u64) -> (f64, f64) {
    let n = n.max(1) as f64;
    let k = k as f64;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let z = 1.0 - (2.0 * k + 1.0) / n;
    let lon = (golden * k).rem_euclid(std::f64::consts::TAU);
    (lon, z.clamp(-1.0, 1.0).asin())
}

/// The attitude whose +z axis points at `(lon, lat)` with the given roll: the frame's x axis
/// starts towards increasing longitude (east) and the frame then turns by `roll` about +z.
fn pointing(lon: f64, lat: f64, roll: f64) -> UnitQuaternion<f64> {
    // Rows of the attitude matrix are the frame's axes in the inertial frame.
    let z = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
    let east = Vector3::new(-lon.sin(), lon.cos(), 0.0);
    let north = z.cross(&east);
    let m = nalgebra::Matrix3::from_rows(&[east.transpose(), north.transpose(), z.transpose()]);
    let base = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll) * base
}

/// A small rotation with independent Gaussian components of the given sigmas (arcsec).
pub fn small_rotation(rng: &mut impl Rng, sigmas: &AxisSigmas) -> UnitQuaternion<f64> {
    let mut g = || -> f64 { StandardNormal.sample(rng) };
    let v = Vector3::new(g() * sigmas.x, g() * sigmas.y, g() * sigmas.z) / ARCSEC_PER_RAD;
    UnitQuaternion::from_scaled_axis(v)
}

fn uniform_in(rng: &mut impl Rng, min: f64, max: f64) -> f64 {
    if max > min {
        rng.random_range(min..=max)
    } else {
        min
    }
}

/// `A0 = Rz(roll) Ry(pitch) Rx(yaw)`, degrees.
fn euler(yaw: f64, pitch: f64, roll: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll * RAD_PER_DEG)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch * RAD_PER_DEG)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), yaw * RAD_PER_DEG)
}

/// The attitude of a continuous schedule (`Fixed`, `Spin`) at `t` seconds; `None` for the
/// schedules that draw one attitude per frame.
pub fn attitude_at(schedule: &AttitudeSchedule, t: f64) -> Option<UnitQuaternion<f64>> {
    match *schedule {
        AttitudeSchedule::Fixed {
            yaw_deg,
            pitch_deg,
            roll_deg,
        } => Some(euler(yaw_deg.get(), pitch_deg.get(), roll_deg.get())),
        AttitudeSchedule::Spin {
            yaw_deg,
            pitch_deg,
            roll_deg,
            rate_deg_s: (x, y, z),
        } => {
            let w = Vector3::new(x, y, z) * RAD_PER_DEG;
            let start = euler(yaw_deg.get(), pitch_deg.get(), roll_deg.get());
            Some(UnitQuaternion::from_scaled_axis(-w * t) * start)
        }
        AttitudeSchedule::SkyScan { .. } | AttitudeSchedule::Random => None,
    }
}

/// The golden ratio: the inner scan's period over the outer's, per degree of half-width.
const GOLDEN: f64 = 1.618_033_988_749_895;

/// The encoder readings of a continuous schedule (`Fixed`, `Scan`) at `t` seconds, radians;
/// `None` for the schedules that jump from frame to frame.
pub fn gimbal_at(schedule: &GimbalSchedule, t: f64) -> Option<(f64, f64)> {
    let scan = |r: crate::scenario::DegRange, rate: f64, phase: f64| {
        let (c, a) = (0.5 * (r.min + r.max), 0.5 * (r.max - r.min));
        if a > 0.0 {
            (c + a * (rate * t / a + phase).sin()) * RAD_PER_DEG
        } else {
            c * RAD_PER_DEG
        }
    };
    match *schedule {
        GimbalSchedule::Fixed {
            outer_deg,
            inner_deg,
        } => Some((outer_deg.get() * RAD_PER_DEG, inner_deg.get() * RAD_PER_DEG)),
        GimbalSchedule::Scan {
            outer_deg,
            inner_deg,
            max_rate_deg_s,
        } => {
            let r = max_rate_deg_s.get();
            Some((
                scan(outer_deg, r, 0.0),
                scan(inner_deg, r / GOLDEN, std::f64::consts::FRAC_PI_3),
            ))
        }
        GimbalSchedule::Raster { .. } | GimbalSchedule::SkyScan | GimbalSchedule::Random { .. } => {
            None
        }
    }
}

/// The encoder readings of frame `index` of `n`, radians.
fn encoder_angles(
    schedule: &GimbalSchedule,
    index: u64,
    n: u64,
    time_s: f64,
    rng: &mut impl Rng,
) -> (f64, f64) {
    match *schedule {
        GimbalSchedule::Scan { .. } => gimbal_at(schedule, time_s).unwrap_or((0.0, 0.0)),
        GimbalSchedule::Fixed {
            outer_deg,
            inner_deg,
        } => (outer_deg.get() * RAD_PER_DEG, inner_deg.get() * RAD_PER_DEG),
        GimbalSchedule::Raster {
            outer_deg,
            outer_steps,
            inner_deg,
            inner_steps,
        } => {
            let (no, ni) = (outer_steps.get(), inner_steps.get());
            let io = (index / ni) % no;
            let ii = index % ni;
            let at = |r: crate::scenario::DegRange, i: u64, n: u64| {
                if n <= 1 {
                    0.5 * (r.min + r.max)
                } else {
                    r.min + (r.max - r.min) * i as f64 / (n - 1) as f64
                }
            };
            (
                at(outer_deg, io, no) * RAD_PER_DEG,
                at(inner_deg, ii, ni) * RAD_PER_DEG,
            )
        }
        GimbalSchedule::SkyScan => {
            // Boresight in the base frame for (alpha, beta) is
            // (-sin a cos b, sin b, cos a cos b): invert it.
            let (lon, lat) = fibonacci_point(index, n);
            let d = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
            let inner = d.y.clamp(-1.0, 1.0).asin();
            let outer = (-d.x).atan2(d.z);
            (outer, inner)
        }
        GimbalSchedule::Random {
            outer_deg,
            inner_deg,
        } => (
            uniform_in(rng, outer_deg.min, outer_deg.max) * RAD_PER_DEG,
            uniform_in(rng, inner_deg.min, inner_deg.max) * RAD_PER_DEG,
        ),
    }
}

/// The unseen gimbal motion of one frame, radians `(outer, inner)`.
pub(crate) fn gimbal_noise(noise: &GimbalNoise, rng: &mut impl Rng) -> (f64, f64) {
    match *noise {
        GimbalNoise::None => (0.0, 0.0),
        GimbalNoise::Uniform {
            outer_deg,
            inner_deg,
        } => (
            outer_deg.get() * RAD_PER_DEG * rng.random::<f64>(),
            inner_deg.get() * RAD_PER_DEG * rng.random::<f64>(),
        ),
        GimbalNoise::Symmetric {
            outer_deg,
            inner_deg,
        } => (
            outer_deg.get() * RAD_PER_DEG * rng.random_range(-1.0..=1.0),
            inner_deg.get() * RAD_PER_DEG * rng.random_range(-1.0..=1.0),
        ),
        GimbalNoise::Gaussian {
            outer_arcsec,
            inner_arcsec,
        } => {
            let a: f64 = StandardNormal.sample(rng);
            let b: f64 = StandardNormal.sample(rng);
            (
                a * outer_arcsec.get() / ARCSEC_PER_RAD,
                b * inner_arcsec.get() / ARCSEC_PER_RAD,
            )
        }
    }
}

/// Generates the truth of frame `index`, drawing from `rng` (the frame's own stream, see
/// [`frame_rng`]). The order of draws is fixed: attitude, encoders, gimbal noise, tracker noise.
pub fn frame_truth(
    scenario: &Scenario,
    truth: &InjectedTruth,
    mounts: &Mounts,
    index: u64,
    rng: &mut impl Rng,
) -> FrameTruth {
    let n = scenario.frames.get();
    let time_s = index as f64 * scenario.frame_interval_s.get();
    let tracker_q = match scenario.attitude {
        AttitudeSchedule::Spin { .. } => {
            attitude_at(&scenario.attitude, time_s).unwrap_or_else(UnitQuaternion::identity)
        }
        AttitudeSchedule::Fixed {
            yaw_deg,
            pitch_deg,
            roll_deg,
        } => euler(yaw_deg.get(), pitch_deg.get(), roll_deg.get()),
        AttitudeSchedule::SkyScan { roll_deg } => {
            let (lon, lat) = fibonacci_point(index, n);
            pointing(lon, lat, roll_deg.get() * RAD_PER_DEG)
        }
        AttitudeSchedule::Random => *Rotation::<Icrs, StarTracker>::uniform(rng).quaternion(),
    };
    let tracker_true = Rotation::<Icrs, StarTracker>::from_quaternion_unchecked(tracker_q);
    let (outer, inner) = encoder_angles(&scenario.gimbal, index, n, time_s, rng);
    let (noise_outer, noise_inner) = gimbal_noise(&scenario.gimbal_noise, rng);
    // Finite by construction: schedule angles are checked finite degrees, noise is finite.
    let encoders = GimbalAngles::new(outer, inner).unwrap_or(GimbalAngles::zero());
    let gimbal_true =
        GimbalAngles::new(outer + noise_outer, inner + noise_inner).unwrap_or(encoders);
    let tracker_error = small_rotation(rng, &scenario.tracker_noise);
    // The error is a rotation of the tracker frame: measured = E * true.
    let tracker_measured = Rotation::from_quaternion_unchecked(tracker_error * tracker_q);
    let camera_true = truth
        .chain
        .camera_attitude(mounts, &tracker_true, &gimbal_true);
    FrameTruth {
        index,
        time_s,
        tracker_true,
        tracker_measured,
        encoders,
        gimbal_true,
        camera_true,
        camera_seen: camera_true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn scenario(gimbal: &str, attitude: &str) -> Scenario {
        Scenario::parse(
            &format!(
                r#"(name: "t", frames: 500, seed: 3, attitude: {attitude}, gimbal: {gimbal},
                   tracker_noise: (2.0, 2.0, 15.0),
                   truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
                   camera_attitude: LostInSpace)"#
            ),
            "t.ron",
        )
        .unwrap()
    }

    #[test]
    fn frame_streams_do_not_depend_on_order() {
        let s = scenario(
            "Random(outer_deg: (-90.0, 90.0), inner_deg: (-30.0, 60.0))",
            "Random",
        );
        let truth = InjectedTruth::for_frame(&s.truth, 0, 1);
        let m = Mounts::identity();
        let forward: Vec<_> = (0..50)
            .map(|i| frame_truth(&s, &truth, &m, i, &mut frame_rng(s.seed, i)))
            .collect();
        for i in (0..50).rev() {
            let again = frame_truth(&s, &truth, &m, i, &mut frame_rng(s.seed, i));
            assert_eq!(again.tracker_measured, forward[i as usize].tracker_measured);
            assert_eq!(again.encoders, forward[i as usize].encoders);
        }
        // Different frames draw different attitudes.
        assert!(forward[0].tracker_true.angle_to(&forward[1].tracker_true) > 1e-6);
    }

    #[test]
    fn gimbal_sky_scan_points_the_boresight_at_the_lattice() {
        let s = scenario(
            "SkyScan",
            "Fixed(yaw_deg: 0.0, pitch_deg: 0.0, roll_deg: 0.0)",
        );
        let n = s.frames.get();
        let m = Mounts::identity();
        let truth = InjectedTruth::for_frame(
            &TruthSpec::Paper {
                d_alpha_deg: crate::scenario::Degrees::new(0.0).unwrap(),
                d_beta_deg: crate::scenario::Degrees::new(0.0).unwrap(),
            },
            0,
            1,
        );
        for i in [0, 1, 77, 250, 499] {
            let f = frame_truth(&s, &truth, &m, i, &mut frame_rng(s.seed, i));
            // Boresight of the camera in the ICRS = base frame here (A0 = I, mounts = I).
            let bore = f.camera_true.inverse().matrix() * Vector3::z();
            let (lon, lat) = fibonacci_point(i, n);
            let want = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
            // Inverse trigonometry and one rotation product: 1e-12.
            assert!((bore - want).norm() < 1e-12, "frame {i}: {bore} vs {want}");
        }
    }

    #[test]
    fn sky_scan_attitude_points_the_tracker_boresight() {
        let s = scenario(
            "Fixed(outer_deg: 0.0, inner_deg: 0.0)",
            "SkyScan(roll_deg: 10.0)",
        );
        let truth = InjectedTruth::for_frame(&s.truth, 0, 1);
        let m = Mounts::identity();
        let f = frame_truth(&s, &truth, &m, 123, &mut frame_rng(s.seed, 123));
        let bore = f.tracker_true.inverse().matrix() * Vector3::z();
        let (lon, lat) = fibonacci_point(123, 500);
        let want = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
        assert!((bore - want).norm() < 1e-12);
    }

    #[test]
    fn tracker_noise_has_the_stated_sigma() {
        let s = scenario("Fixed(outer_deg: 0.0, inner_deg: 0.0)", "Random");
        let truth = InjectedTruth::for_frame(&s.truth, 0, 1);
        let m = Mounts::identity();
        let n = 4000;
        let mut sum = Vector3::zeros();
        for i in 0..n {
            let f = frame_truth(&s, &truth, &m, i, &mut frame_rng(99, i));
            let e =
                (f.tracker_measured * f.tracker_true.inverse()).rotation_vector() * ARCSEC_PER_RAD;
            sum += e.component_mul(&e);
        }
        let rms = (sum / n as f64).map(f64::sqrt);
        // 4000 samples: the sample sigma is within 3 x 1/sqrt(2n) = 3.4 % of the truth.
        for (got, want) in [(rms.x, 2.0), (rms.y, 2.0), (rms.z, 15.0)] {
            assert!((got / want - 1.0).abs() < 0.034, "{got} vs {want}");
        }
    }
}
