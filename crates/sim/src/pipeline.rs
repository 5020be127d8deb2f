//! The per-frame pipeline of a campaign: truth, sensors, camera attitude, per-frame estimates.

use nalgebra::Vector3;

use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::PaperMisalignment;
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, NominalCamera, Rotation};

use crate::record::{CameraStatus, FrameRecord};
use crate::scenario::{CameraAttitudeSource, Scenario};
use crate::truth::{FrameTruth, InjectedTruth, frame_rng, frame_truth, mounts, small_rotation};

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// Why a scenario could not be set up for running.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetupError {
    /// A mount quaternion in the scenario was refused.
    #[error("{field}: {source}")]
    Mount {
        /// The scenario field.
        field: &'static str,
        /// Why.
        source: boresight_frames::FrameError,
    },
    /// The scenario asks for something this build cannot do yet.
    #[error("{field}: {message}")]
    Unsupported {
        /// The scenario field.
        field: &'static str,
        /// What is missing.
        message: String,
    },
}

/// The camera's measurement of one frame.
#[derive(Debug, Clone, Copy)]
pub struct CameraMeasurement {
    /// The outcome.
    pub status: CameraStatus,
    /// Catalogue stars in view.
    pub stars_in_view: u32,
    /// Centroids handed to the identification.
    pub centroids: u32,
    /// Stars matched.
    pub matched: u32,
    /// The measured attitude and its 1-sigma per camera axis (radians), when there is one.
    pub attitude: Option<(Rotation<Icrs, Camera>, Vector3<f64>)>,
}

/// A campaign ready to run frames: the scenario with its truth and mounts resolved.
#[derive(Debug, Clone)]
pub struct Campaign {
    scenario: Scenario,
    mounts: Mounts,
}

impl Campaign {
    /// Resolves a scenario.
    pub fn new(scenario: Scenario) -> Result<Self, SetupError> {
        let mounts = mounts(&scenario.mounts)
            .map_err(|(field, source)| SetupError::Mount { field, source })?;
        if !matches!(scenario.camera_attitude, CameraAttitudeSource::Known { .. }) {
            return Err(SetupError::Unsupported {
                field: "camera_attitude",
                message: "star identification in campaigns is not wired in yet; use Known".into(),
            });
        }
        Ok(Self { scenario, mounts })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The injected truth of frame `index`.
    pub fn truth(&self, index: u64) -> InjectedTruth {
        InjectedTruth::for_frame(&self.scenario.truth, index, self.scenario.frames.get())
    }

    /// The mounts.
    pub fn mounts(&self) -> &Mounts {
        &self.mounts
    }

    /// Runs frame `index`: a pure function of (scenario, index).
    pub fn run_frame(&self, index: u64) -> FrameRecord {
        let mut rng = frame_rng(self.scenario.seed, index);
        let injected = self.truth(index);
        let truth = frame_truth(&self.scenario, &injected, &self.mounts, index, &mut rng);
        let measurement = match self.scenario.camera_attitude {
            CameraAttitudeSource::Known { noise_arcsec } => {
                let e = small_rotation(&mut rng, &noise_arcsec);
                let measured = Rotation::<Icrs, Camera>::from_unit_quaternion(
                    e * *truth.camera_true.quaternion(),
                );
                let sigma =
                    Vector3::new(noise_arcsec.x, noise_arcsec.y, noise_arcsec.z) / ARCSEC_PER_RAD;
                CameraMeasurement {
                    status: CameraStatus::Known,
                    stars_in_view: 0,
                    centroids: 0,
                    matched: 0,
                    attitude: Some((measured, sigma)),
                }
            }
            // `Campaign::new` refuses the other sources until they are wired in.
            _ => CameraMeasurement {
                status: CameraStatus::NoMatch,
                stars_in_view: 0,
                centroids: 0,
                matched: 0,
                attitude: None,
            },
        };
        self.record(&injected, &truth, &measurement)
    }

    fn record(
        &self,
        injected: &InjectedTruth,
        truth: &FrameTruth,
        m: &CameraMeasurement,
    ) -> FrameRecord {
        let [tw, tx, ty, tz] = truth.tracker_measured.to_wxyz();
        let bore = truth
            .camera_true
            .inverse()
            .apply(&boresight_frames::UnitVector::<Camera>::from_unit_unchecked(Vector3::z()));
        let (ra, dec) = bore.to_lon_lat();
        let predicted: Rotation<Icrs, NominalCamera> = self
            .mounts
            .predicted_camera(&truth.tracker_measured, &truth.encoders);
        let per_frame = m.attitude.map(|(camera, sigma)| {
            let t: Rotation<NominalCamera, Camera> = camera * predicted.inverse();
            let paper = PaperMisalignment::extract_paper(&t);
            let exact = PaperMisalignment::extract_exact(&t);
            (camera, sigma, paper, exact, t.rotation_vector().z)
        });
        let q = per_frame.map(|p| p.0.to_wxyz());
        FrameRecord {
            frame: truth.index,
            time_s: truth.time_s,
            tracker_qw: tw,
            tracker_qx: tx,
            tracker_qy: ty,
            tracker_qz: tz,
            outer_deg: truth.encoders.outer() * DEG,
            inner_deg: truth.encoders.inner() * DEG,
            true_outer_deg: truth.gimbal_true.outer() * DEG,
            true_inner_deg: truth.gimbal_true.inner() * DEG,
            true_ra_deg: ra * DEG,
            true_dec_deg: dec * DEG,
            status: m.status,
            stars_in_view: m.stars_in_view,
            centroids: m.centroids,
            matched: m.matched,
            camera_qw: q.map(|q| q[0]),
            camera_qx: q.map(|q| q[1]),
            camera_qy: q.map(|q| q[2]),
            camera_qz: q.map(|q| q[3]),
            camera_sigma_x_arcsec: per_frame.map(|p| p.1.x * ARCSEC_PER_RAD),
            camera_sigma_y_arcsec: per_frame.map(|p| p.1.y * ARCSEC_PER_RAD),
            camera_sigma_roll_arcsec: per_frame.map(|p| p.1.z * ARCSEC_PER_RAD),
            camera_error_arcsec: per_frame
                .map(|p| p.0.angle_to(&truth.camera_true) * ARCSEC_PER_RAD),
            injected_d_alpha_deg: injected.paper.map(|p| p.d_alpha * DEG),
            injected_d_beta_deg: injected.paper.map(|p| p.d_beta * DEG),
            paper_d_alpha_deg: per_frame.map(|p| p.2.d_alpha * DEG),
            paper_d_beta_deg: per_frame.map(|p| p.2.d_beta * DEG),
            exact_d_alpha_deg: per_frame.map(|p| p.3.d_alpha * DEG),
            exact_d_beta_deg: per_frame.map(|p| p.3.d_beta * DEG),
            roll_arcsec: per_frame.map(|p| p.4 * ARCSEC_PER_RAD),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_free_known_frames_recover_the_paper_angles() {
        let s = Scenario::parse(
            r#"(name: "t", frames: 200, seed: 5, attitude: Random,
                gimbal: SkyScan,
                truth: Paper(d_alpha_deg: 0.75, d_beta_deg: 1.0),
                camera_attitude: Known(noise_arcsec: (0.0, 0.0, 0.0)))"#,
            "t.ron",
        )
        .unwrap();
        let c = Campaign::new(s).unwrap();
        for i in 0..200 {
            let r = c.run_frame(i);
            // A constant T is exact at every pose; noise-free: 1e-9 degree.
            assert!((r.exact_d_alpha_deg.unwrap() - 0.75).abs() < 1e-9, "{r:?}");
            assert!((r.exact_d_beta_deg.unwrap() - 1.0).abs() < 1e-9);
            assert!((r.paper_d_alpha_deg.unwrap() - 0.75).abs() < 1e-6);
            assert!(r.camera_error_arcsec.unwrap() < 1e-6);
        }
        assert_eq!(c.run_frame(17), c.run_frame(17));
    }
}
