//! Calibration of the camera's misalignment on the two-axis gimbal, from frames of
//! (star-tracker attitude, encoder angles, camera attitude from its own star identification).
//!
//! # Primer
//!
//! An [`Observation`] is one frame: the tracker attitude `A0` with its covariance, the encoder
//! angles, and the camera's attitude `A4` with its covariance when the camera solved (frames
//! without a solution are kept and counted). The mounts `C1`, `C2` are known inputs
//! ([`Mounts`](boresight_frames::gimbal::Mounts)). Three estimators:
//!
//! - [`paper_estimate`]: the paper's, as published (eqs 13-21), flaws included, for
//!   reproduction, with its figures of merit ([`PaperEstimate::figures_of_merit`]);
//! - [`two_angle_estimate`]: the paper's constant `T` done right: exact angles, roll too,
//!   weights from the covariances, robust location;
//! - [`fit_full_model`]: the seven identifiable parameters of the chain
//!   ([`ChainErrors`](boresight_frames::misalignment::ChainErrors)) by weighted, robust
//!   Gauss-Newton, with covariance, correlations, per-frame residuals, down-weighted frames
//!   and an [`ObservabilityReport`].
//!
//! Each gives a [`CalibratedModel`], whose [`CalibratedModel::predict`] returns the camera
//! attitude for any tracker attitude and encoder angles. The library is sequential and its
//! results are serde-serialisable (the tools write them as RON). Its one file IO is optional:
//! for inputs too large for memory, each estimator has an input fed one observation at a time
//! ([`PaperInput`], [`TwoAngleInput`], [`FullModelInput`], all [`ObservationSink`]s) whose
//! prepared frames a [`Storage`] can move to unnamed temporary files beyond a byte budget.
//!
//! ```
//! use boresight_calib::{fit_full_model, FullModelParams, Observation};
//! use boresight_frames::gimbal::{GimbalAngles, Mounts};
//! use boresight_frames::misalignment::ChainErrors;
//! use boresight_frames::{Icrs, Rotation, StarTracker};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mounts = Mounts::identity();
//! let truth = ChainErrors::from_parameters(&[1e-3, -2e-3, 5e-4, 3e-4, 2e-3, 1e-3, -1e-3]);
//! let sigma = boresight_calib::covariance_from_sigmas([5e-6, 5e-6, 1.5e-4]);
//! let mut frames = Vec::new();
//! for i in 0..40 {
//!     let t = i as f64;
//!     let tracker = Rotation::<Icrs, StarTracker>::from_axis_angle([t.sin(), 1.0, t.cos()], 0.1 * t)?;
//!     let angles = GimbalAngles::new(1.5 * (0.7 * t).sin(), 0.8 * (1.3 * t).cos())?;
//!     let camera = truth.camera_attitude(&mounts, &tracker, &angles);
//!     frames.push(Observation {
//!         time_s: t, frame_id: i, tracker, tracker_cov: sigma, angles,
//!         camera: Some(boresight_calib::CameraSolution { attitude: camera, cov: sigma }),
//!         motion: None,
//!     });
//! }
//! let fit = fit_full_model(&mounts, &frames, &FullModelParams::default())?;
//! let p = fit.chain().to_parameters();
//! let t = truth.to_parameters();
//! assert!(p.iter().zip(t).all(|(a, b)| (a - b).abs() < 1e-9));
//! # Ok(()) }
//! ```

#![deny(missing_docs)]

mod error;
mod full;
mod model;
pub mod noise;
mod observation;
mod paper;
mod robust;
mod so3;
mod store;
pub mod terms;
mod two_angle;
mod uncertainty;

pub use error::CalibError;
pub use full::{
    FrameResidual, FullModelFit, FullModelInput, FullModelParams, ObservabilityReport,
    ObservableCombination, UnobservableCombination, Verdict, fit_full_model,
};
pub use model::CalibratedModel;
pub use noise::{CovarianceMethod, NoiseComponents, NoiseModel, NoiseReport};
pub use observation::{
    CameraSolution, Motion, Observation, ObservationSink, covariance_from_sigmas, validate,
};
pub use paper::{
    PaperEstimate, PaperFigures, PaperFrame, PaperInput, PaperParams, PaperVerdict, paper_estimate,
};
pub use robust::{DownWeightReason, DownWeighted, RobustParams, median_in_passes};
pub use store::{PerFrame, Records, Storage};
pub use terms::{Breathing, ModelTerms, ParameterUnit, TermValues};
pub use two_angle::{
    TwoAngleEstimate, TwoAngleInput, TwoAngleParams, angles_from_t, t_from_angles,
    two_angle_estimate, two_angle_jacobian,
};
pub use uncertainty::{ParameterCovariance, PredictionCovariance, PredictionUncertainty};

#[cfg(test)]
mod tests;
