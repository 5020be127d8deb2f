//! Simulated frames from the truth models of the frames crate, for the tests.

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::TruthChain;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Frame, Icrs, Rotation};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::{CameraSolution, Observation, covariance_from_sigmas};

pub(crate) const ARCSEC: f64 = 1.0 / ARCSEC_PER_RAD;
pub(crate) const DEG: f64 = std::f64::consts::PI / 180.0;

/// How the frames are made.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scenario {
    pub mounts: Mounts,
    pub truth: TruthChain,
    /// Camera error sigmas (x, y, roll), radians; also the covariance reported.
    pub camera_sigma: [f64; 3],
    /// Tracker error sigmas (x, y, roll), radians; also the covariance reported.
    pub tracker_sigma: [f64; 3],
    /// Whether to add the noise (the covariances are reported either way).
    pub noise: bool,
    /// Outer angle range, radians (uniform).
    pub outer: (f64, f64),
    /// Inner angle range, radians (uniform).
    pub inner: (f64, f64),
    /// Whether the tracker attitude scans the sky (uniform) or stays fixed.
    pub scan_sky: bool,
    pub frames: usize,
    /// Fraction of frames without a camera solution.
    pub no_solution: f64,
    /// Fraction of frames whose camera attitude is replaced by a gross error.
    pub outliers: f64,
    /// Angle range of a gross error, radians.
    pub outlier_angle: (f64, f64),
    /// The paper's high-frequency gimbal noise (section 3.2): the true angles are the readings
    /// plus `U(0, 1)` times this, radians (not seen by the encoders).
    pub angle_noise_uniform: f64,
    /// Zero-mean Gaussian gimbal jitter unseen by the encoders, `(outer, inner)` sigmas,
    /// radians.
    pub angle_jitter: (f64, f64),
}

/// The mounts used by the tests: the tracker's boresight 70 degrees from the body's z, so the
/// tracker's roll error reaches the camera's cross axes.
pub(crate) fn tilted_mounts() -> Mounts {
    Mounts {
        tracker_to_body: Rotation::from_axis_angle([1.0, 0.2, 0.0], 70.0 * DEG)
            .unwrap_or_else(|_| unreachable!()),
        body_to_gimbal_base: Rotation::from_axis_angle([0.0, 0.0, 1.0], 30.0 * DEG)
            .unwrap_or_else(|_| unreachable!()),
    }
}

impl Scenario {
    /// The issue's noisy scenario: camera 1, 1, 30 arcsec, tracker 2, 2, 15 arcsec, outer in
    /// [-90, 90] and inner in [-30, 60] degrees, 500 frames.
    pub(crate) fn issue(truth: TruthChain) -> Self {
        Self {
            mounts: tilted_mounts(),
            truth,
            camera_sigma: [1.0 * ARCSEC, 1.0 * ARCSEC, 30.0 * ARCSEC],
            tracker_sigma: [2.0 * ARCSEC, 2.0 * ARCSEC, 15.0 * ARCSEC],
            noise: true,
            outer: (-90.0 * DEG, 90.0 * DEG),
            inner: (-30.0 * DEG, 60.0 * DEG),
            scan_sky: true,
            frames: 500,
            no_solution: 0.0,
            outliers: 0.0,
            outlier_angle: (1.0 * DEG, 5.0 * DEG),
            angle_noise_uniform: 0.0,
            angle_jitter: (0.0, 0.0),
        }
    }
}

/// A uniform random rotation: the workspace's one ([`Rotation::uniform`]).
pub(crate) fn random_rotation<A: Frame, B: Frame>(rng: &mut ChaCha8Rng) -> Rotation<A, B> {
    Rotation::uniform(rng)
}

fn gaussian(rng: &mut ChaCha8Rng, sigma: [f64; 3]) -> Vector3<f64> {
    Vector3::new(
        sigma[0] * rng.sample::<f64, _>(StandardNormal),
        sigma[1] * rng.sample::<f64, _>(StandardNormal),
        sigma[2] * rng.sample::<f64, _>(StandardNormal),
    )
}

/// Frames, and the indices of those given a gross error.
pub(crate) fn simulate(s: &Scenario, seed: u64) -> (Vec<Observation>, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let fixed = random_rotation(&mut rng);
    let camera_cov = covariance_from_sigmas(s.camera_sigma);
    let tracker_cov = covariance_from_sigmas(s.tracker_sigma);
    let mut out = Vec::with_capacity(s.frames);
    let mut gross = Vec::new();
    for i in 0..s.frames {
        let tracker_true = if s.scan_sky {
            random_rotation(&mut rng)
        } else {
            fixed
        };
        let angles = GimbalAngles::new(
            rng.random_range(s.outer.0..=s.outer.1),
            rng.random_range(s.inner.0..=s.inner.1),
        )
        .unwrap_or_else(|_| unreachable!());
        // Drawn only when asked for, so that the other scenarios' random streams are unchanged.
        let actual = if s.angle_noise_uniform > 0.0 {
            GimbalAngles::new(
                angles.outer() + s.angle_noise_uniform * rng.random::<f64>(),
                angles.inner() + s.angle_noise_uniform * rng.random::<f64>(),
            )
            .unwrap_or_else(|_| unreachable!())
        } else if s.angle_jitter != (0.0, 0.0) {
            GimbalAngles::new(
                angles.outer() + s.angle_jitter.0 * rng.sample::<f64, _>(StandardNormal),
                angles.inner() + s.angle_jitter.1 * rng.sample::<f64, _>(StandardNormal),
            )
            .unwrap_or_else(|_| unreachable!())
        } else {
            angles
        };
        let camera_true = s.truth.camera_attitude(&s.mounts, &tracker_true, &actual);
        let (dt, dc) = if s.noise {
            (
                gaussian(&mut rng, s.tracker_sigma),
                gaussian(&mut rng, s.camera_sigma),
            )
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        let tracker = Rotation::from_quaternion_unchecked(
            UnitQuaternion::from_scaled_axis(dt) * tracker_true.quaternion(),
        );
        let mut camera = Rotation::from_quaternion_unchecked(
            UnitQuaternion::from_scaled_axis(dc) * camera_true.quaternion(),
        );
        let solved = rng.random::<f64>() >= s.no_solution;
        if solved && rng.random::<f64>() < s.outliers {
            let axis = gaussian(&mut rng, [1.0; 3]).normalize();
            let angle = rng.random_range(s.outlier_angle.0..=s.outlier_angle.1);
            camera = Rotation::from_quaternion_unchecked(
                UnitQuaternion::from_scaled_axis(axis * angle) * camera.quaternion(),
            );
            gross.push(i);
        }
        out.push(Observation {
            motion: None,
            time_s: i as f64,
            frame_id: 1000 + i as u64,
            tracker,
            tracker_cov,
            angles,
            camera: solved.then_some(CameraSolution {
                attitude: camera,
                cov: camera_cov,
            }),
        });
    }
    (out, gross)
}

/// The frame's stated covariance in camera axes for a predicted camera attitude,
/// `C_cam + A C_trk A^T` with `A` the tracker-to-camera rotation of the prediction (the
/// covariance the stated model weights the frame by). The frame must have a camera solution.
pub(crate) fn stated_camera_covariance(
    o: &Observation,
    predicted: &Rotation<Icrs, Camera>,
) -> Matrix3<f64> {
    let a = (predicted.quaternion() * o.tracker.quaternion().inverse())
        .to_rotation_matrix()
        .into_inner();
    o.camera.map_or_else(Matrix3::zeros, |c| c.cov) + a * o.tracker_cov * a.transpose()
}

/// The frame made to state `factor` times less noise than it carries: its camera's and
/// tracker's covariances divided by `factor^2`.
pub(crate) fn understate(o: &mut Observation, factor: f64) {
    let f2 = factor * factor;
    o.tracker_cov /= f2;
    if let Some(c) = o.camera.as_mut() {
        c.cov /= f2;
    }
}
