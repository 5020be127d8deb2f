//! The crate's checks (the issue's), on frames simulated from the truth models of the frames
//! crate ([`sim`]): test code only, compiled for `cargo test`. One module per concern; the
//! helpers shared by several are here.

mod bad_input;
mod inputs;
mod noise;
mod noise_free;
mod observability;
mod outliers;
mod paper_reading;
pub(crate) mod sim;
mod surface;
mod terms;

use boresight_frames::gimbal::GimbalAngles;
use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, PaperMisalignment, TruthChain};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, StarTracker};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::*;
use sim::{ARCSEC, DEG, Scenario, random_rotation, simulate};

/// A realistic truth: encoder offsets, base misalignment and non-orthogonality of tens of
/// arcseconds, a camera mounting of a fraction of a degree.
fn chain_truth() -> TruthChain {
    TruthChain {
        chain: ChainErrors {
            base: Vector3::new(20.0, -30.0, 15.0) * ARCSEC,
            nonorthogonality: 12.0 * ARCSEC,
            mounting: Vector3::new(0.5, -0.3, 0.8) * DEG,
        },
        encoder: EncoderOffsets {
            outer: 40.0 * ARCSEC,
            inner: -25.0 * ARCSEC,
        },
    }
}

/// The paper's constant `T` extended by a roll, as a truth chain (`M = T`).
fn constant_t_truth(d_alpha: f64, d_beta: f64, roll: f64) -> TruthChain {
    TruthChain {
        chain: ChainErrors {
            base: Vector3::zeros(),
            nonorthogonality: 0.0,
            mounting: t_from_angles(d_alpha, d_beta, roll).rotation_vector(),
        },
        encoder: EncoderOffsets::default(),
    }
}

fn noise_free(truth: TruthChain, frames: usize) -> Scenario {
    Scenario {
        noise: false,
        frames,
        ..Scenario::issue(truth)
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Angle between the predicted and true boresights (camera +z) over a grid of poses.
fn boresight_rms(model: &CalibratedModel, truth: &TruthChain, rng: &mut ChaCha8Rng) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for outer in (-90..=90).step_by(15) {
        for inner in (-30..=60).step_by(10) {
            let tracker: Rotation<Icrs, StarTracker> = random_rotation(rng);
            let angles = GimbalAngles::new(
                outer as f64 * DEG + 0.37 * DEG,
                inner as f64 * DEG + 0.21 * DEG,
            )
            .unwrap();
            let predicted: Rotation<Icrs, Camera> = model.predict_at(&tracker, &angles);
            let actual = truth.camera_attitude(&model.mounts, &tracker, &angles);
            let z = Vector3::z();
            let a = predicted.quaternion().inverse() * z;
            let b = actual.quaternion().inverse() * z;
            let angle = a.cross(&b).norm().atan2(a.dot(&b));
            sum += angle * angle;
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}
