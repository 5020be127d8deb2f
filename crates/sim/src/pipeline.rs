//! The per-frame pipeline of a campaign: truth, sensors, camera attitude, per-frame estimates.

use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};

use boresight_detector::{
    CentroidNoise, CentroidSimParams, CentroidSimulator, Photometry, SkyView, measured_stars,
};
use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::PaperMisalignment;
use boresight_frames::{ARCSEC_PER_RAD, Camera, DEG_PER_RAD, Icrs, NominalCamera, Rotation};
use boresight_starid::{MeasuredStar, Outcome, Prior, SolutionErrors, Solver, SolverParams};

use crate::sky::{Sky, SkyKey};

const ARCSEC2_PER_RAD2: f64 = ARCSEC_PER_RAD * ARCSEC_PER_RAD;

use crate::record::{CameraStatus, FrameRecord};
use crate::scenario::{CameraAttitudeSource, Scenario};
use crate::timed::TimedModel;
use crate::truth::{FrameTruth, InjectedTruth, frame_rng, frame_truth, mounts, small_rotation};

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
    /// The scenario needs a sky (star identification) and none was given, or the sky given
    /// is for another camera.
    #[error("camera: {message}")]
    Sky {
        /// What is wrong.
        message: String,
    },
    /// The detector or the identification refused the scenario's camera settings.
    #[error("camera: {message}")]
    Camera {
        /// What is wrong.
        message: String,
    },
    /// A value outside its range (`scenario::ranges`), for a scenario not read from a file.
    #[error(transparent)]
    Range(#[from] crate::scenario::ScenarioError),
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
    /// The measured attitude and its covariance (camera axes, rad^2), when there is one.
    pub attitude: Option<(Rotation<Icrs, Camera>, Matrix3<f64>)>,
}

/// A campaign ready to run frames: the scenario with its truth and mounts resolved, and the
/// sky when the camera identifies stars.
#[derive(Debug, Clone)]
pub struct Campaign {
    scenario: Scenario,
    mounts: Mounts,
    sky: Option<Arc<Sky>>,
    centroid_params: CentroidSimParams,
    timed: Option<Arc<TimedModel>>,
}

/// Per-thread working space of a campaign: the centroid simulator and the identification
/// solver, which keep their buffers from frame to frame. Make one per thread with
/// [`Campaign::scratch`].
#[derive(Debug)]
pub struct Scratch<'c> {
    camera: Option<(CentroidSimulator<'c>, Solver<'c>)>,
    stars: Vec<MeasuredStar>,
}

/// The smallest centroid sigma the identification is told, pixels: a noise-free simulation
/// still needs a tolerance.
pub const MIN_ID_SIGMA_PX: f64 = 0.02;

impl Campaign {
    /// Whether a scenario identifies stars (and so needs a [`Sky`]).
    pub fn needs_sky(scenario: &Scenario) -> bool {
        !matches!(scenario.camera_attitude, CameraAttitudeSource::Known { .. })
    }

    /// The sky a scenario needs.
    pub fn sky_key(scenario: &Scenario) -> SkyKey {
        SkyKey::new(&scenario.camera, scenario.epoch_year)
    }

    /// Resolves a scenario. `sky` is required when the scenario identifies stars, and must
    /// have been built for [`Campaign::sky_key`].
    pub fn new(scenario: Scenario, sky: Option<Arc<Sky>>) -> Result<Self, SetupError> {
        scenario.check_ranges("", scenario.name.as_str())?;
        let mounts = mounts(&scenario.mounts)
            .map_err(|(field, source)| SetupError::Mount { field, source })?;
        let c = scenario.camera;
        let centroid_params = CentroidSimParams {
            noise: CentroidNoise::FixedPx(c.centroid_sigma_px.get()),
            limiting_mag: c.mag_limit,
            rolloff_mag: 0.0,
            drop_probability: c.drop_fraction.get(),
            false_stars_per_frame: c.false_stars_per_frame.get(),
            false_star_mag: [2.0, c.mag_limit.max(2.0)],
            mag_sigma: c.mag_sigma.get(),
        };
        centroid_params.validate().map_err(|e| SetupError::Camera {
            message: e.to_string(),
        })?;
        let sky = if Self::needs_sky(&scenario) {
            let sky = sky.ok_or_else(|| SetupError::Sky {
                message: "this scenario identifies stars and needs a sky".into(),
            })?;
            if sky.key != Self::sky_key(&scenario) {
                return Err(SetupError::Sky {
                    message: format!("the sky was built for {:?}, not this camera", sky.key),
                });
            }
            Some(sky)
        } else {
            None
        };
        let timed = TimedModel::new(&scenario).map(Arc::new);
        Ok(Self {
            scenario,
            mounts,
            sky,
            centroid_params,
            timed,
        })
    }

    /// Working space for one thread.
    pub fn scratch(&self) -> Result<Scratch<'_>, SetupError> {
        let camera = match &self.sky {
            None => None,
            Some(sky) => {
                let view = SkyView::new(sky.camera, Photometry::paper()).map_err(|e| {
                    SetupError::Camera {
                        message: e.to_string(),
                    }
                })?;
                let sim = CentroidSimulator::new(view, &sky.index, self.centroid_params).map_err(
                    |e| SetupError::Camera {
                        message: e.to_string(),
                    },
                )?;
                let solver = Solver::new(&sky.database, SolverParams::default()).map_err(|e| {
                    SetupError::Camera {
                        message: e.to_string(),
                    }
                })?;
                Some((sim, solver))
            }
        };
        Ok(Scratch {
            camera,
            stars: Vec::new(),
        })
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

    /// The continuous truth of a scenario with a time section.
    pub fn timed(&self) -> Option<&TimedModel> {
        self.timed.as_deref()
    }

    /// Half the diagonal of the camera's field, radians: the field an `Uncorrected` camera
    /// matches its stars over.
    pub fn camera_half_width(&self) -> f64 {
        let c = self.scenario.camera;
        let aspect = c.height_px.get() as f64 / c.width_px.get() as f64;
        let half = (0.5 * c.fov_deg.get() / DEG_PER_RAD).tan();
        (half * (1.0 + aspect * aspect).sqrt()).atan()
    }

    /// The truth of frame `index` (drawn again from its seeded stream): the frame's, or with
    /// a time section the continuous truth at its mid-exposure.
    pub fn frame_truth(&self, index: u64, rng: &mut rand_chacha::ChaCha8Rng) -> FrameTruth {
        let injected = self.truth(index);
        match &self.timed {
            None => frame_truth(&self.scenario, &injected, &self.mounts, index, rng),
            Some(m) => m.frame_truth(
                &self.scenario,
                &injected,
                &self.mounts,
                index,
                self.camera_half_width(),
                rng,
            ),
        }
    }

    /// The centroids frame `index` shows, `[x, y]` pixels with their measured magnitudes, as
    /// [`Campaign::run_frame`] draws them from the frame's seeded stream before identifying
    /// them (so a FRAMES.json of them identifies as the campaign did); `None` when the camera
    /// attitude is not identified from stars (`Known`) or the campaign has no sky.
    pub fn frame_centroids(
        &self,
        index: u64,
        scratch: &mut Scratch<'_>,
    ) -> Option<Vec<([f64; 2], f64)>> {
        if let CameraAttitudeSource::Known { .. } = self.scenario.camera_attitude {
            return None;
        }
        let mut rng = frame_rng(self.scenario.seed, index);
        let truth = self.frame_truth(index, &mut rng);
        let (sim, _) = scratch.camera.as_mut()?;
        let frame = sim.simulate(&truth.camera_seen, &mut rng);
        Some(frame.centroids.iter().map(|c| (c.pixel, c.mag)).collect())
    }

    /// Runs frame `index`: a pure function of (scenario, index); `scratch` only holds buffers.
    pub fn run_frame(&self, index: u64, scratch: &mut Scratch<'_>) -> FrameRecord {
        let mut rng = frame_rng(self.scenario.seed, index);
        let injected = self.truth(index);
        let truth = self.frame_truth(index, &mut rng);
        let measurement = match self.scenario.camera_attitude {
            CameraAttitudeSource::Known { noise_arcsec } => {
                let e = small_rotation(&mut rng, &noise_arcsec);
                let measured = Rotation::<Icrs, Camera>::from_quaternion_unchecked(
                    e * *truth.camera_seen.quaternion(),
                );
                let sigma =
                    Vector3::new(noise_arcsec.x, noise_arcsec.y, noise_arcsec.z) / ARCSEC_PER_RAD;
                CameraMeasurement {
                    status: CameraStatus::Known,
                    stars_in_view: 0,
                    centroids: 0,
                    matched: 0,
                    attitude: Some((
                        measured,
                        Matrix3::from_diagonal(&sigma.component_mul(&sigma)),
                    )),
                }
            }
            CameraAttitudeSource::LostInSpace => self.identify(&truth, None, &mut rng, scratch),
            CameraAttitudeSource::PriorCone { radius_deg } => {
                let predicted = self
                    .mounts
                    .predicted_camera(&truth.tracker_measured, &truth.encoders);
                let prior = Prior {
                    // The prediction stands for the camera within the cone.
                    attitude: predicted.assume_aligned_camera(),
                    radius_rad: radius_deg.get() / DEG_PER_RAD,
                };
                self.identify(&truth, Some(&prior), &mut rng, scratch)
            }
        };
        self.record(&injected, &truth, &measurement)
    }

    /// Simulates the centroids of the true camera attitude and identifies them.
    fn identify(
        &self,
        truth: &FrameTruth,
        prior: Option<&Prior>,
        rng: &mut rand_chacha::ChaCha8Rng,
        scratch: &mut Scratch<'_>,
    ) -> CameraMeasurement {
        let failed = |status, stars_in_view, centroids| CameraMeasurement {
            status,
            stars_in_view,
            centroids,
            matched: 0,
            attitude: None,
        };
        let Some((sim, solver)) = scratch.camera.as_mut() else {
            return failed(CameraStatus::NoMatch, 0, 0);
        };
        let camera = *sim.view().camera();
        let frame = sim.simulate(&truth.camera_seen, rng);
        let in_view = frame.in_view as u32;
        let sigma_px = self
            .scenario
            .camera
            .centroid_sigma_px
            .get()
            .max(MIN_ID_SIGMA_PX);
        measured_stars(
            &camera,
            frame.centroids.iter().map(|c| (c.pixel, Some(c.mag))),
            sigma_px,
            &mut scratch.stars,
        );
        let centroids = scratch.stars.len() as u32;
        match solver.identify(&scratch.stars, prior) {
            Ok(id) => match id.outcome {
                // The covariance weighs an undetermined attitude downstream.
                Outcome::Solved(solution) | Outcome::Undetermined(solution) => CameraMeasurement {
                    status: CameraStatus::Solved,
                    stars_in_view: in_view,
                    centroids,
                    matched: solution.matched.len() as u32,
                    attitude: Some((solution.attitude, solution.covariance)),
                },
                Outcome::TooFewStars { .. } => {
                    failed(CameraStatus::TooFewStars, in_view, centroids)
                }
                Outcome::NoMatch => failed(CameraStatus::NoMatch, in_view, centroids),
                Outcome::Ambiguous { .. } => failed(CameraStatus::Ambiguous, in_view, centroids),
            },
            // Only invalid input errors; the inputs here are checked, so count it as no match.
            Err(_) => failed(CameraStatus::NoMatch, in_view, centroids),
        }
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
        let per_frame = m.attitude.map(|(camera, cov)| {
            let t: Rotation<NominalCamera, Camera> = camera * predicted.inverse();
            let paper = PaperMisalignment::extract_paper(&t);
            let exact = PaperMisalignment::extract_exact(&t);
            (camera, cov, paper, exact, t.rotation_vector().z)
        });
        let q = per_frame.map(|p| p.0.to_wxyz());
        // The false-solution rule judges these (`FrameRecord::is_false_solution`).
        let errors = per_frame.map(|p| SolutionErrors::between(&truth.camera_seen, &p.0));
        FrameRecord {
            frame: truth.index,
            time_s: truth.time_s,
            tracker_qw: tw,
            tracker_qx: tx,
            tracker_qy: ty,
            tracker_qz: tz,
            outer_deg: truth.encoders.outer() * DEG_PER_RAD,
            inner_deg: truth.encoders.inner() * DEG_PER_RAD,
            true_outer_deg: truth.gimbal_true.outer() * DEG_PER_RAD,
            true_inner_deg: truth.gimbal_true.inner() * DEG_PER_RAD,
            true_ra_deg: ra * DEG_PER_RAD,
            true_dec_deg: dec * DEG_PER_RAD,
            status: m.status,
            stars_in_view: m.stars_in_view,
            centroids: m.centroids,
            matched: m.matched,
            camera_qw: q.map(|q| q[0]),
            camera_qx: q.map(|q| q[1]),
            camera_qy: q.map(|q| q[2]),
            camera_qz: q.map(|q| q[3]),
            camera_sigma_x_arcsec: per_frame.map(|p| p.1[(0, 0)].sqrt() * ARCSEC_PER_RAD),
            camera_sigma_y_arcsec: per_frame.map(|p| p.1[(1, 1)].sqrt() * ARCSEC_PER_RAD),
            camera_sigma_roll_arcsec: per_frame.map(|p| p.1[(2, 2)].sqrt() * ARCSEC_PER_RAD),
            camera_cov_xy_arcsec2: per_frame.map(|p| p.1[(0, 1)] * ARCSEC2_PER_RAD2),
            camera_cov_xz_arcsec2: per_frame.map(|p| p.1[(0, 2)] * ARCSEC2_PER_RAD2),
            camera_cov_yz_arcsec2: per_frame.map(|p| p.1[(1, 2)] * ARCSEC2_PER_RAD2),
            camera_error_arcsec: errors.map(|e| e.rotation_arcsec),
            camera_boresight_error_arcsec: errors.map(|e| e.boresight_arcsec),
            injected_d_alpha_deg: injected.paper.map(|p| p.d_alpha * DEG_PER_RAD),
            injected_d_beta_deg: injected.paper.map(|p| p.d_beta * DEG_PER_RAD),
            paper_d_alpha_deg: per_frame.map(|p| p.2.d_alpha * DEG_PER_RAD),
            paper_d_beta_deg: per_frame.map(|p| p.2.d_beta * DEG_PER_RAD),
            exact_d_alpha_deg: per_frame.map(|p| p.3.d_alpha * DEG_PER_RAD),
            exact_d_beta_deg: per_frame.map(|p| p.3.d_beta * DEG_PER_RAD),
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
        let c = Campaign::new(s, None).unwrap();
        let mut scratch = c.scratch().unwrap();
        for i in 0..200 {
            let r = c.run_frame(i, &mut scratch);
            // A constant T is exact at every pose; noise-free: 1e-9 degree.
            assert!((r.exact_d_alpha_deg.unwrap() - 0.75).abs() < 1e-9, "{r:?}");
            assert!((r.exact_d_beta_deg.unwrap() - 1.0).abs() < 1e-9);
            assert!((r.paper_d_alpha_deg.unwrap() - 0.75).abs() < 1e-6);
            assert!(r.camera_error_arcsec.unwrap() < 1e-6);
        }
        let a = c.run_frame(17, &mut scratch);
        assert_eq!(a, c.run_frame(17, &mut scratch));
    }

    /// The covariance a solved frame records (three sigmas and three cross terms, the
    /// columns of `frames.csv`) is the one its error follows: over the solved frames, the
    /// normalised error `e^T C^-1 e` of the recorded attitude against the simulated truth,
    /// with `C` rebuilt from the record alone, has the mean of a chi-square with 3 degrees of
    /// freedom (3, within 0.6 for ~200 frames: the mean's sigma is sqrt(6/200) = 0.17, and
    /// QUEST's first-order covariance is good to a few percent); sigmas in the wrong unit move
    /// it far outside. And each recorded correlation is the one the errors show.
    #[test]
    fn a_solved_frame_records_the_covariance_its_error_follows() {
        let s = Scenario::parse(
            r#"(name: "t", frames: 400, seed: 21, attitude: Random,
                gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
                truth: Paper(d_alpha_deg: 0.0, d_beta_deg: 0.0),
                camera: (fov_deg: 5.0, width_px: 1024, height_px: 1024, mag_limit: 6.5,
                         centroid_sigma_px: 0.3),
                camera_attitude: LostInSpace)"#,
            "t.ron",
        )
        .unwrap();
        let catalog = boresight_catalog::Catalog::bundled().unwrap();
        let sky = Arc::new(Sky::build(&catalog, Campaign::sky_key(&s)).unwrap());
        let c = Campaign::new(s, Some(sky)).unwrap();
        let mut scratch = c.scratch().unwrap();
        let (mut sum, mut n, mut correlated) = (0.0, 0u32, 0u32);
        let (mut signed, mut recorded) = ([0.0; 3], [0.0; 3]);
        for i in 0..400 {
            let r = c.run_frame(i, &mut scratch);
            if r.status != CameraStatus::Solved || r.is_false_solution() {
                continue;
            }
            let truth = frame_truth(
                &c.scenario,
                &c.truth(i),
                &c.mounts,
                i,
                &mut frame_rng(c.scenario.seed, i),
            );
            let q = [r.camera_qw, r.camera_qx, r.camera_qy, r.camera_qz].map(Option::unwrap);
            let measured = Rotation::<Icrs, Camera>::from_wxyz(q).unwrap();
            // attitude = R(e) A_true: e in camera components, arcsec.
            let e = (measured * truth.camera_true.inverse()).rotation_vector() * ARCSEC_PER_RAD;
            let k = r.camera_covariance_arcsec2(0.0).unwrap();
            let cov = Matrix3::new(k[0], k[1], k[2], k[1], k[3], k[4], k[2], k[4], k[5]);
            let rho = k[2] / (k[0] * k[5]).sqrt();
            correlated += u32::from(rho.abs() > 0.1);
            // Each recorded cross term against the errors' own products: the sum over
            // frames of sign(rho_ij) e_i e_j / (s_i s_j) estimates the mean |rho_ij|.
            for (m, (i, j)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
                let r = cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt();
                let product = e[i] * e[j] / (cov[(i, i)] * cov[(j, j)]).sqrt();
                signed[m] += r.signum() * product;
                recorded[m] += r.abs();
            }
            sum += (e.transpose() * cov.try_inverse().unwrap() * e)[(0, 0)];
            n += 1;
        }
        assert!(n > 150, "{n} solved frames");
        let mean = sum / f64::from(n);
        eprintln!(
            "mean NEES {mean:.3} over {n} solved frames, {correlated} with |rho_x,roll| > 0.1"
        );
        assert!((mean - 3.0).abs() < 0.6, "mean NEES {mean} over {n} frames");
        // The cross terms are there to carry: some frames have x-roll correlations.
        assert!(correlated > 0, "no correlated frame");
        let nf = f64::from(n);
        let (recorded, signed) = (recorded.map(|v| v / nf), signed.map(|v| v / nf));
        eprintln!(
            "mean |rho| recorded (xy, x-roll, y-roll) {recorded:.3?}, seen in the errors \
             {signed:.3?}"
        );
        // Each product has a spread of about 1, so each mean is known to 1/sqrt(n) = 0.054:
        // within 0.15 (3 sigma). A cross term lost (recorded 0) or of the wrong sign (seen
        // -0.3 against a recorded 0.3) fails; the NEES alone does not see a flipped sign.
        for m in 0..3 {
            assert!(
                (signed[m] - recorded[m]).abs() < 0.15,
                "cross term {m}: recorded mean |rho| {}, the errors give {}",
                recorded[m],
                signed[m]
            );
        }
    }

    #[test]
    fn lost_in_space_frames_recover_the_paper_angles_on_the_real_sky() {
        let s = Scenario::parse(
            r#"(name: "t", frames: 300, seed: 9, attitude: Random,
                gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
                truth: Paper(d_alpha_deg: 1.5, d_beta_deg: 1.0),
                camera_attitude: LostInSpace)"#,
            "t.ron",
        )
        .unwrap();
        let catalog = boresight_catalog::Catalog::bundled().unwrap();
        let sky = Arc::new(Sky::build(&catalog, Campaign::sky_key(&s)).unwrap());
        let c = Campaign::new(s, Some(sky)).unwrap();
        let mut scratch = c.scratch().unwrap();
        let (mut three_plus, mut solved, mut wrong) = (0, 0, 0);
        for i in 0..300 {
            let r = c.run_frame(i, &mut scratch);
            if r.stars_in_view >= 3 {
                three_plus += 1;
            }
            if r.status == CameraStatus::Solved {
                solved += 1;
                // 0.1 px noise on a 5 degree, 1024 px camera: a few arcsec on the boresight
                // and tens of arcsec in roll; a wrong identification is degrees off.
                if r.is_false_solution() {
                    wrong += 1;
                } else {
                    assert!((r.exact_d_alpha_deg.unwrap() - 1.5).abs() < 0.01, "{r:?}");
                }
            }
        }
        // The real sky: about 72 % of 5 degree pointings show 3+ stars (docs/sky.md).
        assert!(three_plus > 180, "{three_plus}");
        // The identification target is 99.5 % of those; 95 % here keeps the test robust.
        assert!(
            solved as f64 > 0.95 * three_plus as f64,
            "{solved} of {three_plus}"
        );
        assert_eq!(wrong, 0);
    }
}
