//! The paper's constant misalignment done right: exact angles, the roll too, per-frame weights
//! from the covariances, and a robust location.
//!
//! The model is a constant rotation in the camera frame, `A4 = T A3` with
//! `T = Rx(d_beta) Ry(d_alpha) Rz(roll)`: the paper's `T = R_in(d_beta) R_out(d_alpha)`
//! extended by the roll about the optical axis, applied first. Per frame,
//! `T_i = A4 A3^-1` and the three angles are extracted exactly ([`angles_from_t`]):
//!
//! ```text
//! d_alpha = atan2(T13, hypot(T11, T12)),  d_beta = atan2(-T23, T33),  roll = atan2(-T12, T11)
//! ```
//!
//! (the frames crate's `extract_exact` is exact for the two-angle form only; with a roll
//! present these are the exact ones). Each frame's angles get the covariance of `T_i`'s
//! error, `C = C_cam + R C_trk R^T` with `R = A4 A0^-1` the tracker-to-camera rotation, mapped
//! to the angles through the Jacobian `K` of the angle parameterisation (`delta = K dtheta`,
//! so the weight is `K^T C^-1 K`). The location is the weighted mean, iterated with the robust
//! weights of [`crate::RobustParams`] from a component-wise median start.

use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::ChainErrors;
use boresight_frames::{Camera, NominalCamera, Rotation};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use bytemuck::{Pod, Zeroable};

use crate::noise::{
    ComponentSums, CovarianceMethod, FrameNoise, MAX_COMPONENT_ITERATIONS, NoiseComponents,
    NoiseModel, NoiseReport, Sandwich, sandwich_overrules, sigma_ratios,
};
use crate::robust::{median_by_passes, median_of_store, scale_of_squared_median, total_order_key};
use crate::so3::{about_x, about_y, about_z};
use crate::store::{CHUNK, Intake, PerFrame, Storage, Store};
use crate::{
    CalibError, CalibratedModel, CameraSolution, DownWeighted, Observation, ObservationSink,
    RobustParams,
};

const ESTIMATOR: &str = "two-angle estimator";

/// Tuning of the two-angle estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwoAngleParams {
    /// Robust weights.
    pub robust: RobustParams,
    /// Iteration limit of the reweighting.
    pub max_iterations: usize,
    /// The weights are recomputed in the first this many iterations, then frozen (so that a
    /// frame on a threshold cannot make the iteration cycle). Default 20; 0: no robust
    /// weights, every frame at weight 1.
    pub reweight_iterations: usize,
    /// Convergence: largest change of an angle between iterations, radians. Default 1e-13.
    pub tolerance: f64,
    /// The residuals' noise model (default: variance components estimated with the fit,
    /// see [`crate::noise`]).
    #[serde(default)]
    pub noise: NoiseModel,
}

impl Default for TwoAngleParams {
    fn default() -> Self {
        Self {
            robust: RobustParams::default(),
            max_iterations: 100,
            reweight_iterations: 20,
            tolerance: 1e-13,
            noise: NoiseModel::default(),
        }
    }
}

/// The estimate of `T = Rx(d_beta) Ry(d_alpha) Rz(roll)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TwoAngleEstimate {
    /// Rotation about y (the paper's `d_alpha`), radians.
    pub d_alpha: f64,
    /// Rotation about x (the paper's `d_beta`), radians.
    pub d_beta: f64,
    /// Rotation about the optical axis z, radians.
    pub roll: f64,
    /// Covariance of `(d_alpha, d_beta, roll)`, rad^2: the inverse of the summed weights
    /// under the estimated noise components (or the sandwich covariance, or for
    /// [`NoiseModel::Stated`] times `max(1, variance_factor)`; see `noise.method`).
    pub covariance: Matrix3<f64>,
    /// `sum(w d^2) / (3 n - 3)` over the weighted frames: about 1 when the covariances
    /// describe the spread (by construction, near 1 with the estimated components).
    pub variance_factor: f64,
    /// The noise model: components found, covariance used, the sandwich check.
    pub noise: NoiseReport,
    /// The robust scale at the solution (see [`crate::RobustParams`]).
    pub robust_scale: f64,
    /// All frames given.
    pub frames_total: usize,
    /// Frames without a camera solution (counted, not used).
    pub frames_without_camera: usize,
    /// Frames with a non-zero weight.
    pub frames_used: usize,
    /// Frames with less than full weight.
    pub frames_down_weighted: usize,
    /// Frames with less than full weight, and why (empty when the estimate was asked for
    /// counts only, [`PerFrame::CountOnly`]).
    pub down_weighted: Vec<DownWeighted>,
    /// Reweighting iterations done.
    pub iterations: usize,
}

impl TwoAngleEstimate {
    /// The estimated `T`.
    pub fn rotation(&self) -> Rotation<NominalCamera, Camera> {
        t_from_angles(self.d_alpha, self.d_beta, self.roll)
    }

    /// Standard deviations of `(d_alpha, d_beta, roll)`, radians.
    pub fn sigmas(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.covariance[(i, i)].sqrt())
    }

    /// The estimate as a model: `B = I`, `gamma = 0`, `M = T`.
    pub fn model(&self, mounts: &Mounts) -> CalibratedModel {
        CalibratedModel {
            mounts: *mounts,
            terms: Default::default(),
            values: Default::default(),
            chain: ChainErrors {
                base: Vector3::zeros(),
                nonorthogonality: 0.0,
                mounting: self.rotation().rotation_vector(),
            },
        }
    }
}

/// The Jacobian `K` of `T = Rx(d_beta) Ry(d_alpha) Rz(roll)`: a change `(da, db, droll)` of
/// the angles turns `T` by `K (da, db, droll)` (camera components, on the left). Its columns
/// are the axes `Rx(b) e_y`, `e_x` and `Rx(b) Ry(a) e_z`; it does not depend on the roll.
pub fn two_angle_jacobian(d_alpha: f64, d_beta: f64) -> Matrix3<f64> {
    let (sa, ca) = d_alpha.sin_cos();
    let (sb, cb) = d_beta.sin_cos();
    jacobian_of(sa, ca, sb, cb)
}

fn jacobian_of(sa: f64, ca: f64, sb: f64, cb: f64) -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, sa, cb, 0.0, -sb * ca, sb, 0.0, cb * ca)
}

/// `T = Rx(d_beta) Ry(d_alpha) Rz(roll)`.
pub fn t_from_angles(d_alpha: f64, d_beta: f64, roll: f64) -> Rotation<NominalCamera, Camera> {
    Rotation::from_quaternion_unchecked(about_x(d_beta) * about_y(d_alpha) * about_z(roll))
}

/// `(d_alpha, d_beta, roll)` of `T = Rx(d_beta) Ry(d_alpha) Rz(roll)`, exact for
/// `|d_alpha| < 90` degrees.
pub fn angles_from_t(t: &Rotation<NominalCamera, Camera>) -> [f64; 3] {
    angles_of_matrix(&t.matrix())
}

fn angles_of_matrix(m: &Matrix3<f64>) -> [f64; 3] {
    [
        m[(0, 2)].atan2((m[(0, 0)] * m[(0, 0)] + m[(0, 1)] * m[(0, 1)]).sqrt()),
        (-m[(1, 2)]).atan2(m[(2, 2)]),
        (-m[(0, 1)]).atan2(m[(0, 0)]),
    ]
}

/// A symmetric 3x3 matrix packed as `[xx, yy, zz, xy, xz, yz]`: the per-frame weights are
/// summed and applied 10,000 times per iteration, and the packed form halves that work.
type Sym3 = [f64; 6];

fn pack(m: &Matrix3<f64>) -> Sym3 {
    [
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        0.5 * (m[(0, 1)] + m[(1, 0)]),
        0.5 * (m[(0, 2)] + m[(2, 0)]),
        0.5 * (m[(1, 2)] + m[(2, 1)]),
    ]
}

fn unpack(s: &Sym3) -> Matrix3<f64> {
    Matrix3::new(s[0], s[3], s[4], s[3], s[1], s[5], s[4], s[5], s[2])
}

/// `S v`.
fn sym_mul(s: &Sym3, v: &[f64; 3]) -> [f64; 3] {
    [
        s[0] * v[0] + s[3] * v[1] + s[4] * v[2],
        s[3] * v[0] + s[1] * v[1] + s[5] * v[2],
        s[4] * v[0] + s[5] * v[1] + s[2] * v[2],
    ]
}

/// `v^T S v`.
fn sym_quad(s: &Sym3, v: &[f64; 3]) -> f64 {
    s[0] * v[0] * v[0]
        + s[1] * v[1] * v[1]
        + s[2] * v[2] * v[2]
        + 2.0 * (s[3] * v[0] * v[1] + s[4] * v[0] * v[2] + s[5] * v[1] * v[2])
}

/// One frame prepared: its angles, the Jacobian `K` of the angles (row-major), and its noise
/// design (stated camera and tracker covariances in camera components, jitter axes).
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct Prepared {
    index: u64,
    frame_id: u64,
    theta: [f64; 3],
    k: [f64; 9],
    camera: Sym3,
    tracker: Sym3,
    outer: [f64; 3],
    inner: [f64; 3],
}

impl Prepared {
    fn k(&self) -> Matrix3<f64> {
        Matrix3::from_row_slice(&self.k)
    }

    fn noise(&self) -> FrameNoise {
        FrameNoise {
            camera: unpack(&self.camera),
            tracker: unpack(&self.tracker),
            outer: Vector3::from(self.outer),
            inner: Vector3::from(self.inner),
        }
    }

    /// The weight of the angles under the components, `K^T C^-1 K`; `None` when singular.
    fn weight(&self, c: &NoiseComponents) -> Option<Sym3> {
        let info = c.covariance(&self.noise()).try_inverse()?;
        let k = self.k();
        Some(pack(&(k.transpose() * info * k)))
    }
}

/// The frames' weights under one set of components, a chunk at a time.
fn weights_of(
    chunk: &[Prepared],
    c: &NoiseComponents,
    out: &mut Vec<Sym3>,
) -> Result<(), CalibError> {
    out.clear();
    for f in chunk {
        out.push(f.weight(c).ok_or_else(|| singular(f))?);
    }
    Ok(())
}

fn singular(f: &Prepared) -> CalibError {
    CalibError::InvalidObservation {
        index: f.index as usize,
        frame_id: f.frame_id,
        field: "camera.cov",
        problem: "combined camera, tracker and jitter covariance is singular".to_owned(),
    }
}

/// The two-angle estimator's input, given one observation at a time: each is validated and
/// reduced to its angles and their weight (112 bytes) in a [`Storage`]; the estimate then
/// makes its passes over those. [`two_angle_estimate`] is this on a slice, in memory.
#[derive(Debug)]
pub struct TwoAngleInput {
    tracker_to_base: UnitQuaternion<f64>,
    intake: Intake<Prepared>,
    storage: Storage,
}

impl TwoAngleInput {
    /// An empty input for a gimbal with `mounts`.
    pub fn new(mounts: &Mounts, storage: &Storage) -> Self {
        Self {
            tracker_to_base: mounts.body_to_gimbal_base.quaternion()
                * mounts.tracker_to_body.quaternion(),
            intake: Intake::new(storage, "two-angle frames"),
            storage: storage.clone(),
        }
    }

    /// The estimate over the observations given. Needs at least 3 with a camera solution.
    /// With [`PerFrame::CountOnly`] the down-weighted frames are counted, not listed.
    pub fn estimate(
        self,
        params: &TwoAngleParams,
        per_frame: PerFrame,
    ) -> Result<TwoAngleEstimate, CalibError> {
        let mut listed = Vec::new();
        let keep = per_frame == PerFrame::Keep;
        let mut e = self.estimate_each(params, &mut |d| {
            if keep {
                listed.push(d);
            }
        })?;
        e.down_weighted = listed;
        Ok(e)
    }

    /// [`TwoAngleInput::estimate`] with [`PerFrame::CountOnly`], handing each down-weighted
    /// or rejected frame to `each` instead, in the order of the observations: what a caller
    /// that writes the frames out as they come needs, in bounded memory.
    pub fn estimate_each(
        mut self,
        params: &TwoAngleParams,
        each: &mut dyn FnMut(DownWeighted),
    ) -> Result<TwoAngleEstimate, CalibError> {
        params.robust.check()?;
        let total = self.intake.total();
        let frames = &mut self.intake.frames;
        let usable = frames.len();
        if usable < 3 {
            return Err(CalibError::TooFewFrames {
                estimator: ESTIMATOR,
                usable,
                needed: 3,
            });
        }
        let limit = self.storage.selection_limit();
        let mut scratch = Vec::with_capacity(usable.min(limit));
        let mut start = [0.0; 3];
        for (axis, value) in start.iter_mut().enumerate() {
            *value = median_by_passes(usable, limit, &mut scratch, |sink| {
                frames.for_each_chunk(|chunk| {
                    sink.extend(chunk.iter().map(|f| total_order_key(f.theta[axis])));
                    Ok(())
                })
            })?;
        }
        let mut distances = self.storage.store::<f64>("two-angle distances");
        let mut weight_store = self.storage.store::<Sym3>("two-angle weights");
        let mut components = NoiseComponents::STATED;
        let mut held = Vec::new();
        let mut jitter_standard_error = [None, None];
        let mut converged = params.noise == NoiseModel::Stated;
        let mut rounds = 0;
        let mut located = Located {
            theta: Vector3::from(start),
            scale: 1.0,
            info: Matrix3::zeros(),
            iterations: 0,
        };
        loop {
            rounds += 1;
            located = locate(
                frames,
                &mut distances,
                &mut weight_store,
                &mut scratch,
                limit,
                params,
                &components,
                located.theta,
            )?;
            if converged || rounds >= MAX_COMPONENT_ITERATIONS {
                break;
            }
            // Helmert's step from the residuals of the frames with a weight.
            let weigh = params.robust.squared_weigher(located.scale);
            let mut sums = ComponentSums::new();
            let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
            while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
                for (f, &q) in fs.iter().zip(ds) {
                    if weigh.weight(q) > 0.0 {
                        let e = f.k() * (Vector3::from(f.theta) - located.theta);
                        sums.add(&f.noise(), &components, &e)
                            .ok_or_else(|| singular(f))?;
                    }
                }
            }
            let (next, next_held) = sums.solve(3);
            jitter_standard_error = sums.jitter_standard_errors(&next);
            converged = ComponentSums::converged(&components, &next);
            components = next;
            held = next_held;
        }
        let Located {
            theta,
            scale,
            info,
            iterations,
        } = located;
        // Final bookkeeping at the solution, with the weights of the last solve; a frame's
        // reported distance is the one its weight comes from.
        let weigh = params.robust.squared_weigher(scale);
        let mut chi2 = 0.0;
        let mut used = 0usize;
        let mut frames_down_weighted = 0;
        let mut sandwich = Sandwich::new(3);
        let mut weights = Vec::with_capacity(CHUNK);
        let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
        while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
            weights_of(fs, &components, &mut weights)?;
            for ((f, &q), wm) in fs.iter().zip(ds).zip(&weights) {
                let w = weigh.weight(q);
                if w > 0.0 {
                    used += 1;
                    let e = [
                        f.theta[0] - theta.x,
                        f.theta[1] - theta.y,
                        f.theta[2] - theta.z,
                    ];
                    chi2 += w * sym_quad(wm, &e).max(0.0);
                    sandwich.add(&sym_mul(wm, &e).map(|x| x * w));
                }
                if let Some(reason) = params.robust.reason_for_weight(q.sqrt(), scale, w) {
                    frames_down_weighted += 1;
                    each(DownWeighted {
                        index: f.index as usize,
                        frame_id: f.frame_id,
                        reason,
                    });
                }
            }
        }
        let dof = (3 * used).saturating_sub(3).max(1);
        let variance_factor = chi2 / dof as f64;
        let model_cov = info
            .try_inverse()
            .unwrap_or(Matrix3::from_element(f64::NAN));
        let dynamic = |m: &Matrix3<f64>| nalgebra::DMatrix::from_column_slice(3, 3, m.as_slice());
        let sandwich_cov =
            Matrix3::from_column_slice(sandwich.covariance(&dynamic(&model_cov)).as_slice());
        let sandwich_ratio =
            sigma_ratios(&dynamic(&model_cov), &dynamic(&sandwich_cov), &[true; 3]);
        let (method, covariance) = match params.noise {
            NoiseModel::Stated => (
                CovarianceMethod::StatedScaled,
                model_cov * variance_factor.max(1.0),
            ),
            NoiseModel::Components if sandwich_overrules(&sandwich_ratio, used) => {
                (CovarianceMethod::Sandwich, sandwich_cov)
            }
            NoiseModel::Components => (CovarianceMethod::Components, model_cov),
        };
        Ok(TwoAngleEstimate {
            d_alpha: theta.x,
            d_beta: theta.y,
            roll: theta.z,
            covariance,
            variance_factor,
            noise: NoiseReport {
                model: params.noise,
                components,
                method,
                iterations: rounds,
                converged,
                held,
                jitter_standard_error,
                sandwich_ratio,
            },
            robust_scale: scale,
            frames_total: total,
            frames_without_camera: total - usable,
            frames_used: used,
            frames_down_weighted,
            down_weighted: Vec::new(),
            iterations,
        })
    }
}

/// Where the location's iteration ended at fixed noise components.
struct Located {
    theta: Vector3<f64>,
    scale: f64,
    /// The summed weights of the last solve.
    info: Matrix3<f64>,
    iterations: usize,
}

/// The robust weighted location at fixed noise components, from `start`.
#[allow(clippy::too_many_arguments)]
fn locate(
    frames: &mut Store<Prepared>,
    distances: &mut Store<f64>,
    weight_store: &mut Store<Sym3>,
    scratch: &mut Vec<i64>,
    limit: usize,
    params: &TwoAngleParams,
    components: &NoiseComponents,
    start: Vector3<f64>,
) -> Result<Located, CalibError> {
    let usable = frames.len();
    let mut theta = start;
    // Squared Mahalanobis distances: the scale is the square root of their median and the
    // weights compare them with squared thresholds, so a square root is taken only for the
    // few frames beyond the Huber threshold. `distances` holds them at the last reweighting;
    // the weights are recomputed from them, a chunk at a time, in every pass.
    let distance_sq = |f: &Prepared, w: &Sym3, theta: &Vector3<f64>| {
        let e = [
            f.theta[0] - theta.x,
            f.theta[1] - theta.y,
            f.theta[2] - theta.z,
        ];
        sym_quad(w, &e).max(0.0)
    };
    distances.clear()?;
    if params.reweight_iterations == 0 {
        // Never reweighted: distance 0, weight 1, for every frame.
        distances.push_zeros(usable)?;
    }
    let mut buffer = Vec::with_capacity(CHUNK);
    // The frames' weights under these components, computed once (a 3x3 inverse each) and
    // read in every pass.
    let mut weights = Vec::with_capacity(CHUNK);
    weight_store.clear()?;
    let mut chunks = frames.chunks()?;
    while let Some(chunk) = chunks.next_chunk()? {
        weights_of(chunk, components, &mut weights)?;
        weight_store.extend_from_slice(&weights)?;
    }
    let mut iterations = 0;
    let mut last_step = f64::INFINITY;
    let (mut info, mut scale) = (Matrix3::zeros(), 1.0);
    while iterations < params.max_iterations {
        iterations += 1;
        if iterations <= params.reweight_iterations {
            distances.clear()?;
            let (mut fc, mut wc) = (frames.chunks()?, weight_store.chunks()?);
            while let (Some(chunk), Some(weights)) = (fc.next_chunk()?, wc.next_chunk()?) {
                buffer.clear();
                buffer.extend(
                    chunk
                        .iter()
                        .zip(weights)
                        .map(|(f, w)| distance_sq(f, w, &theta)),
                );
                distances.extend_from_slice(&buffer)?;
            }
            let median_sq = median_of_store(distances, limit, scratch)?;
            scale = scale_of_squared_median(median_sq);
        }
        let weigh = params.robust.squared_weigher(scale);
        let mut info_packed: Sym3 = [0.0; 6];
        let mut rhs = [0.0; 3];
        let (mut fc, mut dc, mut wc) = (
            frames.chunks()?,
            distances.chunks()?,
            weight_store.chunks()?,
        );
        while let (Some(fs), Some(ds), Some(ws)) =
            (fc.next_chunk()?, dc.next_chunk()?, wc.next_chunk()?)
        {
            buffer.clear();
            buffer.extend(ds.iter().map(|&q| weigh.weight(q)));
            // No branch on `w > 0`: a rejected frame adds exact zeros.
            for ((f, &w), wm) in fs.iter().zip(&buffer).zip(ws) {
                let wt = sym_mul(wm, &f.theta);
                for (sum, x) in info_packed.iter_mut().zip(wm) {
                    *sum += w * x;
                }
                for (sum, x) in rhs.iter_mut().zip(&wt) {
                    *sum += w * x;
                }
            }
        }
        info = unpack(&info_packed);
        let rhs = Vector3::from(rhs);
        let Some(chol) = info.cholesky() else {
            return Err(CalibError::TooFewAfterFiltering {
                estimator: ESTIMATOR,
                usable,
                kept: 0,
                needed: 1,
            });
        };
        let next = chol.solve(&rhs);
        last_step = (next - theta).amax();
        theta = next;
        if last_step < params.tolerance {
            break;
        }
    }
    if last_step >= params.tolerance {
        return Err(CalibError::NoConvergence {
            estimator: ESTIMATOR,
            iterations,
            last_step,
        });
    }
    Ok(Located {
        theta,
        scale,
        info,
        iterations,
    })
}

/// Reduces one observation with a camera solution to its angles and their weight.
#[inline]
fn prepare(
    tracker_to_base: UnitQuaternion<f64>,
    o: &Observation,
    camera: &CameraSolution,
    index: usize,
) -> Result<Prepared, CalibError> {
    let a0 = o.tracker.quaternion();
    let a4 = camera.attitude.quaternion();
    let a3 = about_x(o.angles.inner()) * about_y(o.angles.outer()) * tracker_to_base * a0;
    let t: UnitQuaternion<f64> = a4 * a3.inverse();
    let tm = t.to_rotation_matrix().into_inner();
    let theta = angles_of_matrix(&tm);
    let r = (a4 * a0.inverse()).to_rotation_matrix().into_inner();
    let tracker = r * o.tracker_cov * r.transpose();
    if (camera.cov + tracker).try_inverse().is_none() {
        return Err(CalibError::InvalidObservation {
            index,
            frame_id: o.frame_id,
            field: "camera.cov",
            problem: "combined camera and tracker covariance is singular".to_owned(),
        });
    }
    // sin and cos of d_alpha and d_beta straight from T (no trigonometry):
    // T13 = sin a, hypot(T11, T12) = cos a, -T23 = sin b cos a, T33 = cos b cos a.
    // Elements of a rotation matrix are bounded: a plain square root cannot overflow.
    let ca = (tm[(0, 0)] * tm[(0, 0)] + tm[(0, 1)] * tm[(0, 1)]).sqrt();
    let sa = tm[(0, 2)];
    let cb_ca = tm[(2, 2)];
    let sb_ca = -tm[(1, 2)];
    let (sb, cb) = if ca > 0.0 {
        (sb_ca / ca, cb_ca / ca)
    } else {
        (0.0, 1.0)
    };
    let k = jacobian_of(sa, ca, sb, cb);
    // Jitter axes in camera components: outer `T C4(beta) e_y`, inner `T e_x`.
    let outer = tm * (about_x(o.angles.inner()) * Vector3::y());
    let inner = tm * Vector3::x();
    let mut k_rows = [0.0; 9];
    k_rows.copy_from_slice(k.transpose().as_slice());
    Ok(Prepared {
        index: index as u64,
        frame_id: o.frame_id,
        theta,
        k: k_rows,
        camera: pack(&camera.cov),
        tracker: pack(&tracker),
        outer: outer.into(),
        inner: inner.into(),
    })
}

impl ObservationSink for TwoAngleInput {
    fn push(&mut self, o: &Observation) -> Result<(), CalibError> {
        let tracker_to_base = self.tracker_to_base;
        self.intake.push(o, |index| {
            o.camera
                .as_ref()
                .map(|camera| prepare(tracker_to_base, o, camera, index))
                .transpose()
        })
    }

    fn len(&self) -> usize {
        self.intake.total()
    }

    fn reserve(&mut self, n: usize) {
        self.intake.frames.reserve(n);
    }
}

/// The two-angle (plus roll) estimator. Needs at least 3 frames with a camera solution.
/// (A [`TwoAngleInput`] in memory; use one directly for data that do not fit.)
pub fn two_angle_estimate(
    mounts: &Mounts,
    observations: &[Observation],
    params: &TwoAngleParams,
) -> Result<TwoAngleEstimate, CalibError> {
    let mut input = TwoAngleInput::new(mounts, &Storage::memory());
    input.extend_from_slice(observations)?;
    input.estimate(params, PerFrame::Keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::sim::{ARCSEC, DEG, Scenario, simulate};
    use boresight_frames::misalignment::{EncoderOffsets, TruthChain};

    #[test]
    fn the_jacobian_is_the_left_derivative_of_t_at_any_angles() {
        // Oracle: central differences of `t_from_angles` (h = 1e-6 rad: error 1e-12), the
        // rotation vector of T(x + h e_k) T(x - h e_k)^-1 over 2h, at angles of up to 80
        // degrees, where every entry of K is far from its small-angle value (1e-9).
        for [a, b, r] in [
            [0.3, -0.7, 1.1],
            [-1.2, 0.9, -2.5],
            [1.4, 1.3, 0.0],
            [0.0, 0.0, 0.0],
        ] {
            let k = two_angle_jacobian(a, b);
            let h = 1e-6;
            for c in 0..3 {
                let mut up = [a, b, r];
                let mut down = [a, b, r];
                up[c] += h;
                down[c] -= h;
                let t = |x: [f64; 3]| *t_from_angles(x[0], x[1], x[2]).quaternion();
                let w = (t(up) * t(down).inverse()).scaled_axis() / (2.0 * h);
                for row in 0..3 {
                    assert!(
                        (k[(row, c)] - w[row]).abs() < 1e-9,
                        "({a}, {b}, {r}): K[{row}, {c}] = {} against {}",
                        k[(row, c)],
                        w[row]
                    );
                }
            }
            // The angles come back from T (|d_alpha| < 90 degrees).
            let back = angles_from_t(&t_from_angles(a, b, r));
            for (x, y) in back.iter().zip([a, b, r]) {
                assert!((x - y).abs() < 1e-12, "({a}, {b}, {r}): {back:?}");
            }
        }
    }

    #[test]
    fn packed_symmetric_matrices_multiply_as_the_matrices_do() {
        // Oracle: nalgebra's products of the unpacked matrix (1e-12); packing keeps the
        // symmetric part of any matrix.
        let m = Matrix3::new(2.0, 0.3, -0.7, 0.5, 3.0, 0.2, -0.1, 0.6, 4.0);
        let s = pack(&m);
        let sym = (m + m.transpose()) * 0.5;
        assert_eq!(unpack(&s), sym);
        assert_eq!(pack(&sym), s);
        let v = [0.7, -1.3, 2.1];
        let nv = Vector3::from(v);
        let mul = sym_mul(&s, &v);
        let want = sym * nv;
        for i in 0..3 {
            assert!((mul[i] - want[i]).abs() < 1e-12);
        }
        assert!((sym_quad(&s, &v) - nv.dot(&(sym * nv))).abs() < 1e-12);
    }

    /// Each observation with a camera solution, with its index and its prepared record.
    fn prepared<'a>(
        mounts: &Mounts,
        frames: &'a [Observation],
    ) -> Vec<(usize, &'a Observation, Prepared)> {
        let input = TwoAngleInput::new(mounts, &Storage::memory());
        frames
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let camera = o.camera.as_ref()?;
                Some((i, o, prepare(input.tracker_to_base, o, camera, i).unwrap()))
            })
            .collect()
    }

    /// A camera mounting alone (what the two-angle model describes).
    fn mounting_only() -> TruthChain {
        TruthChain {
            chain: ChainErrors {
                base: Vector3::zeros(),
                nonorthogonality: 0.0,
                mounting: Vector3::new(0.5, -0.3, 0.8) * DEG,
            },
            encoder: EncoderOffsets::default(),
        }
    }

    #[test]
    fn the_sigmas_are_the_covariances_diagonal() {
        let truth = mounting_only();
        let s = Scenario {
            frames: 300,
            ..Scenario::issue(truth)
        };
        let (frames, _) = simulate(&s, 5);
        let e = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
        let sigmas = e.sigmas();
        for (i, sigma) in sigmas.iter().enumerate() {
            assert_eq!(*sigma, e.covariance[(i, i)].sqrt());
            assert!(*sigma > 1e-8 && *sigma < 1e-4, "{sigmas:?}");
        }
    }

    #[test]
    fn the_variance_factor_and_frames_used_are_those_of_the_weighted_residuals() {
        // Oracle: each frame's angles and K from `prepare` (K is checked against central
        // differences above), its stated covariance C = C_cam + R C_trk R^T built here, and its
        // weight from the estimate's own list (1, the Huber weight given, or 0 when rejected):
        // frames used = those of positive weight, variance factor
        // sum w e^T K^T C^-1 K e / (3 used - 3) with e the frame's angles less the estimate's
        // (1e-9 relative). 10 % of the frames carry 3 to 40 arcsec errors, so that some are
        // Huber-weighted and some rejected; under the stated model.
        let truth = mounting_only();
        let s = Scenario {
            frames: 600,
            outliers: 0.1,
            outlier_angle: (3.0 * ARCSEC, 40.0 * ARCSEC),
            no_solution: 0.05,
            ..Scenario::issue(truth)
        };
        let (frames, _) = simulate(&s, 33);
        let params = TwoAngleParams {
            noise: NoiseModel::Stated,
            ..TwoAngleParams::default()
        };
        let e = two_angle_estimate(&s.mounts, &frames, &params).unwrap();
        let mut weight = vec![1.0; frames.len()];
        let (mut huber, mut rejected) = (0, 0);
        for d in &e.down_weighted {
            weight[d.index] = match d.reason {
                crate::DownWeightReason::Huber { weight, .. } => {
                    huber += 1;
                    weight
                }
                crate::DownWeightReason::Rejected { .. } => {
                    rejected += 1;
                    0.0
                }
            };
        }
        assert!(
            huber >= 5 && rejected >= 5,
            "{huber} Huber, {rejected} rejected"
        );
        let (mut chi2, mut used) = (0.0, 0usize);
        let (mut info, mut meat) = (Matrix3::zeros(), Matrix3::zeros());
        for (i, o, f) in prepared(&s.mounts, &frames) {
            if weight[i] == 0.0 {
                continue;
            }
            used += 1;
            let camera = o.camera.as_ref().unwrap();
            let r = (camera.attitude.quaternion() * o.tracker.quaternion().inverse())
                .to_rotation_matrix()
                .into_inner();
            let c = camera.cov + r * o.tracker_cov * r.transpose();
            let k = f.k();
            let err = Vector3::new(
                f.theta[0] - e.d_alpha,
                f.theta[1] - e.d_beta,
                f.theta[2] - e.roll,
            );
            let w_frame = k.transpose() * c.try_inverse().unwrap() * k;
            chi2 += weight[i] * (err.transpose() * w_frame * err)[0];
            info += w_frame * weight[i];
            let score = w_frame * err * weight[i];
            meat += score * score.transpose();
        }
        assert_eq!(e.frames_used, used);
        // Three frames with a camera are enough, two are not.
        let with_camera: Vec<Observation> = frames
            .iter()
            .filter(|o| o.camera.is_some())
            .take(3)
            .cloned()
            .collect();
        let three = two_angle_estimate(&s.mounts, &with_camera, &params).unwrap();
        assert_eq!(three.frames_used, 3);
        assert!(matches!(
            two_angle_estimate(&s.mounts, &with_camera[..2], &params),
            Err(CalibError::TooFewFrames {
                usable: 2,
                needed: 3,
                ..
            })
        ));
        let want = chi2 / (3 * used - 3) as f64;
        assert!(
            (e.variance_factor / want - 1.0).abs() < 1e-9,
            "{} against {want}",
            e.variance_factor
        );
        // The covariance is the inverse information inflated by the variance factor (above
        // 1 here: the gross errors), and the sandwich ratios those of A^-1 M A^-1 with the
        // scores w W e (1e-7 relative).
        assert!(e.variance_factor > 1.0, "{}", e.variance_factor);
        let model = info.try_inverse().unwrap();
        let stated = model * e.variance_factor;
        assert!(
            (e.covariance - stated).abs().max() < 1e-9 * stated.abs().max(),
            "{} against {stated}",
            e.covariance
        );
        let sandwich = model * meat * model;
        for k in 0..3 {
            let ratio = (sandwich[(k, k)] / model[(k, k)]).sqrt();
            let got = e.noise.sandwich_ratio[k].unwrap();
            assert!(
                (got / ratio - 1.0).abs() < 1e-7,
                "{k}: {got} against {ratio}"
            );
        }
    }

    #[test]
    fn the_sandwich_overrules_the_components_exactly_when_its_rule_says() {
        // Clean frames: the components describe the noise and give the covariance. Camera
        // noise about ten times its stated sigma on the frames with the outer angle beyond 60
        // degrees (which no camera factor describes): the sandwich's rule fires and its
        // covariance is the one given. Either way the method is the rule's verdict.
        use rand::{RngExt, SeedableRng};
        let s = Scenario {
            frames: 2000,
            ..Scenario::issue(mounting_only())
        };
        let (clean, _) = simulate(&s, 8);
        let mut noisy = clean.clone();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for o in &mut noisy {
            if o.angles.outer().abs() > 60.0 * DEG
                && let Some(c) = o.camera.as_mut()
            {
                let extra = Vector3::new(1.0, 1.0, 10.0)
                    .map(|x| 10.0 * x * ARCSEC * rng.sample::<f64, _>(rand_distr::StandardNormal));
                c.attitude = Rotation::from_quaternion_unchecked(
                    UnitQuaternion::from_scaled_axis(extra) * c.attitude.quaternion(),
                );
            }
        }
        let params = TwoAngleParams::default();
        assert_eq!(params.noise, NoiseModel::Components);
        for (frames, overruled) in [(&clean, false), (&noisy, true)] {
            let e = two_angle_estimate(&s.mounts, frames, &params).unwrap();
            let rule = sandwich_overrules(&e.noise.sandwich_ratio, e.frames_used);
            assert_eq!(rule, overruled, "{:?}", e.noise.sandwich_ratio);
            let want = if rule {
                CovarianceMethod::Sandwich
            } else {
                CovarianceMethod::Components
            };
            assert_eq!(e.noise.method, want);
        }
    }

    #[test]
    fn the_iterations_reported_are_the_fewest_that_converge() {
        // Oracle: the estimate run again with at most `iterations - 1` iterations does not
        // converge (NoConvergence after exactly that many), and with `iterations` gives the
        // same estimate.
        let s = Scenario {
            frames: 300,
            ..Scenario::issue(mounting_only())
        };
        let (frames, _) = simulate(&s, 12);
        // The stated model: one location run (under the components each round starts again
        // from the last, and `iterations` is the last round's).
        let params = TwoAngleParams {
            noise: NoiseModel::Stated,
            ..TwoAngleParams::default()
        };
        let e = two_angle_estimate(&s.mounts, &frames, &params).unwrap();
        assert!(
            e.iterations >= 2 && e.iterations < params.max_iterations,
            "{} iterations",
            e.iterations
        );
        let at_most = |max_iterations, tolerance| {
            let p = TwoAngleParams {
                max_iterations,
                tolerance,
                ..params
            };
            two_angle_estimate(&s.mounts, &frames, &p)
        };
        assert_eq!(at_most(e.iterations, params.tolerance).unwrap(), e);
        match at_most(e.iterations - 1, params.tolerance) {
            Err(CalibError::NoConvergence { iterations, .. }) => {
                assert_eq!(iterations, e.iterations - 1);
            }
            other => panic!("expected no convergence, got {other:?}"),
        }
    }

    #[test]
    fn a_perfect_tracker_is_accepted() {
        // A tracker covariance of zero (allowed: positive semi-definite) with the camera's
        // positive definite: the combined covariance is the camera's, never singular.
        // 10 % of the frames without a camera: the input counts every observation given.
        let s = Scenario {
            frames: 100,
            no_solution: 0.1,
            ..Scenario::issue(mounting_only())
        };
        let (mut frames, _) = simulate(&s, 13);
        for o in &mut frames {
            o.tracker_cov = Matrix3::zeros();
        }
        let mut input = TwoAngleInput::new(&s.mounts, &Storage::memory());
        input.extend_from_slice(&frames).unwrap();
        assert_eq!(input.len(), frames.len());
        let e = input
            .estimate(&TwoAngleParams::default(), PerFrame::Keep)
            .unwrap();
        assert!(e.frames_used < frames.len());
        assert_eq!(
            e.frames_used,
            frames.iter().filter(|o| o.camera.is_some()).count()
        );
    }

    #[test]
    fn a_frames_k_is_the_jacobian_at_its_own_angles() {
        // Oracle: `two_angle_jacobian` at the frame's angles (itself checked against central
        // differences above), against the K that `prepare` builds from T's elements without
        // trigonometry (1e-12), for mountings of 20 to 50 degrees, where cos(d_alpha) and
        // sin(d_beta) are far from 1 and 0.
        for (k, mounting) in [
            Vector3::new(0.5, -0.6, 0.4),
            Vector3::new(-0.3, 0.7, -0.2),
            Vector3::new(0.2, 0.1, 0.9),
        ]
        .into_iter()
        .enumerate()
        {
            let s = Scenario {
                frames: 20,
                ..Scenario::issue(TruthChain {
                    chain: ChainErrors {
                        mounting,
                        ..mounting_only().chain
                    },
                    ..mounting_only()
                })
            };
            let (frames, _) = simulate(&s, 20 + k as u64);
            for (_, _, f) in prepared(&s.mounts, &frames) {
                assert!(
                    f.theta[0].abs() > 0.1 || f.theta[1].abs() > 0.1,
                    "{:?}",
                    f.theta
                );
                let want = two_angle_jacobian(f.theta[0], f.theta[1]);
                assert!(
                    (f.k() - want).abs().max() < 1e-12,
                    "{mounting:?}: {} against {want}",
                    f.k()
                );
            }
        }
    }
}
