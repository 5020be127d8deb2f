//! The full physical model by weighted, robust Gauss-Newton, with covariance and an
//! observability report.
//!
//! # Model and residual
//!
//! `A4 = M C4(beta) N C3(alpha) B C2 C1 A0` with the seven parameters
//! `p = [b_x, b_y, b_z, gamma, m_x, m_y, m_z]` of [`ChainErrors`] (encoder offsets are folded
//! into `B` and `M`, see the frames crate). The residual of frame `i` is the rotation vector,
//! in camera components, of the measured camera attitude against the model's:
//!
//! ```text
//! r_i(p) = log( A4_i (G(p) A0_i)^-1 ),   G(p) = M C4 N C3 B C2 C1  (tracker to camera)
//! ```
//!
//! With the measured `A4 = exp(d_c) A4_true` and `A0 = exp(d_t) A0_true` (see
//! [`crate::Observation`]), `r_i = d_c - G d_t` to first order, so its covariance is
//!
//! ```text
//! C_i = C_cam + G C_trk G^T
//! ```
//!
//! The tracker's roll error (its largest) lands on the camera's cross axes wherever the
//! tracker's boresight is not the camera's, which is why fixed per-axis camera weights are too
//! optimistic. Each frame is whitened by the Cholesky factor of `C_i`.
//!
//! # Jacobian
//!
//! With `P = M C4 N C3`, a parameter change `dp` moves `G` to `exp(w) G` with
//! `w = P J_l(b) db + (M C4 e_z) dgamma + J_l(m) dm`, and then `r` to
//! `r - J_r^-1(r) w` to first order, so `dr/dp = -J_r^-1(r) [P J_l(b) | M C4 e_z | J_l(m)]`.
//!
//! # Iteration
//!
//! Each iteration computes the residuals, the robust weights ([`crate::RobustParams`]), and
//! the normal matrix `H = A^T A` and gradient of the whitened, weighted Jacobian `A`
//! (3N x 7). The Gauss-Newton step is `-H^+ g` from `faer`'s eigendecomposition of `H`,
//! truncated at `rank_tolerance^2` times the largest eigenvalue (a minimum-norm step:
//! unobservable combinations are left at their starting values). At the solution, `A` itself
//! is stacked in a `faer` matrix and decomposed by SVD for the covariance and the
//! observability report (no squaring of its condition number there). A step that raises the cost (at fixed
//! weights) is halved. It stops when the largest parameter change is below `tolerance`. The
//! weights are frozen after `reweight_iterations` (20) so that a frame sitting on a threshold
//! cannot make the iteration cycle.
//!
//! # Uncertainty
//!
//! The covariance is `V S^-2 V^T` from the SVD of `A` at the solution, times
//! `max(1, variance_factor)` (never more confident than the residuals allow). It is returned
//! only when all seven parameters are observable; otherwise the observable parameters get a
//! standard deviation and the others `None`, and [`ObservabilityReport::unobservable`] names
//! the combinations that the data cannot see.

use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::ChainErrors;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Mat, Par};
use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use bytemuck::{Pod, Zeroable};
use faer::linalg::qr::no_pivoting::factor::{
    qr_in_place, qr_in_place_scratch, recommended_block_size,
};

use crate::robust::{median_of_store, scale_of_median};
use crate::so3::{about_x, about_y, about_z, inverse_right_jacobian, left_jacobian, log};
use crate::store::{CHUNK, Intake, PerFrame, Storage, Store};
use crate::{
    CalibError, CalibratedModel, DownWeighted, Observation, ObservationSink, RobustParams,
};

const ESTIMATOR: &str = "full model";
/// Number of parameters.
const P: usize = ChainErrors::PARAMETERS;
/// A parameter belongs to the null space when its component there exceeds this.
const NULL_COMPONENT_TOLERANCE: f64 = 1e-6;

type Jac = SMatrix<f64, 3, P>;
type Vec7 = SVector<f64, P>;

/// Tuning of the full-model fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FullModelParams {
    /// Robust weights.
    pub robust: RobustParams,
    /// Iteration limit.
    pub max_iterations: usize,
    /// The robust weights are recomputed in the first this many iterations, then frozen so
    /// that the Gauss-Newton iteration converges (a frame near a threshold could otherwise
    /// flip between two weights forever). Default 20; 0: no robust weights, every frame at
    /// weight 1.
    pub reweight_iterations: usize,
    /// Convergence: largest parameter change in an iteration, radians. Default 1e-12.
    pub tolerance: f64,
    /// Singular values below this fraction of the largest count as zero. Default 1e-6: at
    /// the noise levels of a star camera, a direction that weak has a standard deviation of
    /// the order of a radian and is not an estimate.
    pub rank_tolerance: f64,
    /// The starting point (default: no misalignment).
    pub initial: ChainErrors,
}

impl Default for FullModelParams {
    fn default() -> Self {
        Self {
            robust: RobustParams::default(),
            max_iterations: 100,
            reweight_iterations: 20,
            tolerance: 1e-12,
            rank_tolerance: 1e-6,
            initial: ChainErrors::default(),
        }
    }
}

/// One frame's residual at the solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameResidual {
    /// Position in the input slice.
    pub index: usize,
    /// The frame's identifier.
    pub frame_id: u64,
    /// The frame's time, seconds.
    pub time_s: f64,
    /// `log(A4 (model A3)^-1)` in camera components (x, y, roll), arcseconds.
    pub residual_arcsec: [f64; 3],
    /// Mahalanobis distance under the frame's combined covariance (unscaled).
    pub mahalanobis: f64,
    /// The robust weight it got (1, a Huber weight, or 0 when rejected).
    pub weight: f64,
}

/// A parameter combination the data cannot see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnobservableCombination {
    /// Coefficients over `[b_x, b_y, b_z, gamma, m_x, m_y, m_z]`, with a leading 1 on the
    /// combination's pivot parameter (reduced row echelon form of the null-space basis).
    pub coefficients: [f64; 7],
    /// The combination written out, e.g. `base_x - mounting_x`.
    pub description: String,
}

/// A parameter combination the data determine, when not every parameter is observable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservableCombination {
    /// Coefficients over `[b_x, b_y, b_z, gamma, m_x, m_y, m_z]`, with a leading 1 on the
    /// combination's pivot parameter (reduced row echelon form of the observable subspace).
    pub coefficients: [f64; 7],
    /// The combination written out, e.g. `base_x + 0.9998 mounting_x`.
    pub description: String,
    /// Its standard deviation, radians (the combination of the estimate is determined whatever
    /// the unobservable part).
    pub sigma: f64,
}

/// Whether the poses determine all seven parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// All seven parameters are observable.
    Full,
    /// Some combinations are unobservable; see the report.
    Deficient,
}

/// Singular values of the weighted Jacobian and what they mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservabilityReport {
    /// The verdict.
    pub verdict: Verdict,
    /// Singular values of the whitened, weighted Jacobian, largest first (1/rad).
    pub singular_values: [f64; 7],
    /// The same, divided by the largest.
    pub relative_singular_values: [f64; 7],
    /// The relative threshold applied.
    pub rank_tolerance: f64,
    /// Number of singular values above the threshold.
    pub rank: usize,
    /// Ratio of the largest to the smallest kept singular value.
    pub condition_number: f64,
    /// Range of the outer angle over the used frames, radians.
    pub outer_span: f64,
    /// Range of the inner angle over the used frames, radians.
    pub inner_span: f64,
    /// A basis of the unobservable combinations (empty when the verdict is `Full`).
    pub unobservable: Vec<UnobservableCombination>,
    /// For a `Deficient` verdict, a basis of the combinations the data do determine, with
    /// their sigmas (empty when the verdict is `Full`: the parameters themselves are).
    pub observable: Vec<ObservableCombination>,
    /// Which parameters are estimable on their own (no component in the null space).
    pub estimable: [bool; 7],
    /// A plain statement of the situation.
    pub diagnosis: String,
}

/// The result of the full-model fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FullModelFit {
    /// The calibrated model (mounts and estimated chain). For a deficient verdict the
    /// unobservable combinations keep their starting values (minimum-norm solution); the model
    /// then predicts well only near the poses it was fitted on.
    pub model: CalibratedModel,
    /// Parameter names, in order.
    pub names: Vec<String>,
    /// Standard deviations, radians; `None` for a parameter that is not estimable.
    pub sigmas: [Option<f64>; 7],
    /// Covariance (rad^2, row-major), only when all parameters are observable.
    pub covariance: Option<[[f64; 7]; 7]>,
    /// Correlation coefficients, only when all parameters are observable.
    pub correlations: Option<[[f64; 7]; 7]>,
    /// `sum(w d^2) / (3 n - rank)` over the weighted frames: about 1 when the covariances
    /// describe the spread. Above 1 it inflates the covariance.
    pub variance_factor: f64,
    /// The robust scale at the solution.
    pub robust_scale: f64,
    /// RMS residual per camera axis over the frames with a non-zero weight, arcseconds.
    pub rms_residual_arcsec: [f64; 3],
    /// Every frame with a camera solution, in input order (empty when the fit was asked for
    /// counts only, [`PerFrame::CountOnly`]).
    pub residuals: Vec<FrameResidual>,
    /// Frames with less than full weight, and why (empty for [`PerFrame::CountOnly`]).
    pub down_weighted: Vec<DownWeighted>,
    /// All frames given.
    pub frames_total: usize,
    /// Frames with a camera solution (the others are counted, not used).
    pub frames_with_camera: usize,
    /// Frame ids of the frames without a camera solution (empty for
    /// [`PerFrame::CountOnly`]: their number is `frames_total - frames_with_camera`).
    pub frames_without_camera: Vec<u64>,
    /// Frames with a non-zero weight.
    pub frames_used: usize,
    /// Frames with less than full weight.
    pub frames_down_weighted: usize,
    /// The observability report.
    pub observability: ObservabilityReport,
    /// Gauss-Newton iterations done.
    pub iterations: usize,
}

impl FullModelFit {
    /// The estimated chain errors.
    pub fn chain(&self) -> &ChainErrors {
        &self.model.chain
    }
}

/// One frame prepared for the iteration (312 bytes).
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct Frame {
    index: u64,
    frame_id: u64,
    time_s: f64,
    /// `A2 = C2 C1 A0`.
    a2: UnitQuaternion<f64>,
    /// Encoder angles, radians.
    alpha: f64,
    beta: f64,
    c3: UnitQuaternion<f64>,
    c4: UnitQuaternion<f64>,
    a4: UnitQuaternion<f64>,
    cov_camera: Matrix3<f64>,
    /// The tracker covariance in gimbal-base components, `C21 C_trk C21^T`.
    cov_tracker_base: Matrix3<f64>,
}

/// The parameter-dependent rotations, shared by all frames.
struct Chain {
    b: UnitQuaternion<f64>,
    n: UnitQuaternion<f64>,
    m: UnitQuaternion<f64>,
    jl_b: Matrix3<f64>,
    jl_m: Matrix3<f64>,
}

impl Chain {
    fn new(p: &Vec7) -> Self {
        let bv = Vector3::new(p[0], p[1], p[2]);
        let mv = Vector3::new(p[4], p[5], p[6]);
        Self {
            b: UnitQuaternion::from_scaled_axis(bv),
            n: about_z(p[3]),
            m: UnitQuaternion::from_scaled_axis(mv),
            jl_b: left_jacobian(&bv),
            jl_m: left_jacobian(&mv),
        }
    }
}

/// A frame evaluated at a parameter vector: whitened residual and Jacobian.
struct Evaluated {
    /// Raw residual, radians (camera components).
    r: Vector3<f64>,
    /// `L^-1 r`.
    rw: Vector3<f64>,
    /// `L^-1 dr/dp`, when asked for.
    jw: Jac,
}

fn evaluate(f: &Frame, c: &Chain, jacobian: bool) -> Option<Evaluated> {
    let mc4 = c.m * f.c4;
    let p = mc4 * c.n * f.c3;
    let g = p * c.b;
    let e = f.a4 * (g * f.a2).inverse();
    let r = log(&e);
    let rg = g.to_rotation_matrix().into_inner();
    let cov = f.cov_camera + rg * f.cov_tracker_base * rg.transpose();
    let chol = Cholesky::new(cov)?;
    let l = chol.l();
    let rw = l.solve_lower_triangular(&r)?;
    let jw = if jacobian {
        let jri = -inverse_right_jacobian(&r);
        let rp = p.to_rotation_matrix().into_inner();
        let mut j = Jac::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(jri * rp * c.jl_b));
        j.fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&(jri * (mc4 * Vector3::z())));
        j.fixed_view_mut::<3, 3>(0, 4).copy_from(&(jri * c.jl_m));
        l.solve_lower_triangular(&j)?
    } else {
        Jac::zeros()
    };
    Some(Evaluated { r, rw, jw })
}

/// The full model's input, given one observation at a time: each is validated and prepared
/// (312 bytes a frame with a camera solution, 8 for the id of one without) in a [`Storage`];
/// the fit then makes its passes over those. [`fit_full_model`] is this on a slice, in memory.
#[derive(Debug)]
pub struct FullModelInput {
    mounts: Mounts,
    c21: UnitQuaternion<f64>,
    c21m: Matrix3<f64>,
    intake: Intake<Frame>,
    without_camera: Store<u64>,
    storage: Storage,
}

impl FullModelInput {
    /// An empty input for a gimbal with `mounts`.
    pub fn new(mounts: &Mounts, storage: &Storage) -> Self {
        let c21 = mounts.body_to_gimbal_base.quaternion() * mounts.tracker_to_body.quaternion();
        Self {
            mounts: *mounts,
            c21,
            c21m: c21.to_rotation_matrix().into_inner(),
            intake: Intake::new(storage, "full-model frames"),
            without_camera: storage.store("full-model frames without a camera"),
            storage: storage.clone(),
        }
    }
}

impl ObservationSink for FullModelInput {
    fn push(&mut self, o: &Observation) -> Result<(), CalibError> {
        let (c21, c21m, without_camera) = (self.c21, self.c21m, &mut self.without_camera);
        self.intake.push(o, |index| {
            let Some(camera) = &o.camera else {
                without_camera.push(o.frame_id)?;
                return Ok(None);
            };
            Ok(Some(Frame {
                index: index as u64,
                frame_id: o.frame_id,
                time_s: o.time_s,
                a2: c21 * o.tracker.quaternion(),
                alpha: o.angles.outer(),
                beta: o.angles.inner(),
                c3: about_y(o.angles.outer()),
                c4: about_x(o.angles.inner()),
                a4: *camera.attitude.quaternion(),
                cov_camera: camera.cov,
                cov_tracker_base: c21m * o.tracker_cov * c21m.transpose(),
            }))
        })
    }

    fn len(&self) -> usize {
        self.intake.total()
    }

    fn reserve(&mut self, n: usize) {
        self.intake.frames.reserve(n);
    }
}

/// Workspace for the 7x7 decompositions, reused across iterations.
struct Solver {
    s: faer::diag::Diag<f64>,
    v: Mat<f64>,
    buffer: MemBuffer,
    h: Mat<f64>,
    eig_buffer: MemBuffer,
}

impl Solver {
    fn new() -> Self {
        let req = svd_scratch::<f64>(
            P,
            P,
            ComputeSvdVectors::No,
            ComputeSvdVectors::Thin,
            Par::Seq,
            Default::default(),
        );
        let eig_req = self_adjoint_evd_scratch::<f64>(
            P,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        Self {
            s: faer::diag::Diag::zeros(P),
            v: Mat::zeros(P, P),
            buffer: MemBuffer::new(req),
            h: Mat::zeros(P, P),
            eig_buffer: MemBuffer::new(eig_req),
        }
    }
    /// The truncated Gauss-Newton step `-H^+ g` from the eigendecomposition of the 7x7
    /// normal matrix `H = A^T A`, dropping eigenvalues below `tolerance^2` of the largest
    /// (the same directions as singular values of `A` below `tolerance`).
    fn step(
        &mut self,
        h: &SMatrix<f64, 7, 7>,
        g: &Vec7,
        tolerance: f64,
    ) -> Result<Vec7, CalibError> {
        for i in 0..P {
            for j in 0..P {
                self.h[(i, j)] = h[(i, j)];
            }
        }
        let stack = MemStack::new(&mut self.eig_buffer);
        self_adjoint_evd(
            self.h.as_ref(),
            self.s.as_mut(),
            Some(self.v.as_mut()),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| CalibError::Decomposition {
            estimator: ESTIMATOR,
        })?;
        let eig = self.s.column_vector();
        // Ascending order: the largest is last.
        let top = eig[P - 1];
        let mut step = Vec7::zeros();
        if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Ok(step);
        }
        for k in 0..P {
            let lambda = eig[k];
            if lambda > tolerance * tolerance * top {
                let vk = Vec7::from_fn(|i, _| self.v[(i, k)]);
                step -= vk * (vk.dot(g) / lambda);
            }
        }
        Ok(step)
    }

    /// Singular values (descending) and right singular vectors (columns) of `r`: those of
    /// the stacked Jacobian whose triangular factor it is.
    fn decompose(&mut self, r: &Mat<f64>) -> Result<([f64; 7], SMatrix<f64, 7, 7>), CalibError> {
        let stack = MemStack::new(&mut self.buffer);
        svd(
            r.as_ref(),
            self.s.as_mut(),
            None,
            Some(self.v.as_mut()),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| CalibError::Decomposition {
            estimator: ESTIMATOR,
        })?;
        let mut sv = [0.0; 7];
        let col = self.s.column_vector();
        for (k, x) in sv.iter_mut().enumerate() {
            *x = col[k];
        }
        let v = SMatrix::<f64, 7, 7>::from_fn(|i, j| self.v[(i, j)]);
        Ok((sv, v))
    }
}

fn rank_of(sv: &[f64; 7], tolerance: f64) -> usize {
    let top = sv[0];
    if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    sv.iter().take_while(|&&s| s > tolerance * top).count()
}

/// The triangular factor `R` (7x7) of the stacked, whitened and weighted Jacobian `A`
/// (3N x 7), accumulated chunk by chunk: `[R; A_chunk] = Q R'` (Householder QR), so that
/// `A^T A = R^T R` and `A` has the singular values and right singular vectors of `R`, with
/// the stability of a decomposition of `A` itself (no squaring of its condition number) in
/// the memory of one chunk.
struct StackedR {
    /// `R` in its first 7 rows, then room for a chunk of rows.
    work: Mat<f64>,
    q_coeff: Mat<f64>,
    buffer: MemBuffer,
    /// Rows of the chunk filled so far.
    rows: usize,
}

impl StackedR {
    fn new() -> Self {
        let rows = P + 3 * CHUNK;
        let block = recommended_block_size::<f64>(rows, P);
        Self {
            work: Mat::zeros(rows, P),
            q_coeff: Mat::zeros(block, P),
            buffer: MemBuffer::new(qr_in_place_scratch::<f64>(
                rows,
                P,
                block,
                Par::Seq,
                Default::default(),
            )),
            rows: 0,
        }
    }

    /// Appends the three rows of a frame's `sqrt(w) L^-1 dr/dp`.
    fn push(&mut self, rows: &Jac) {
        if P + self.rows + 3 > self.work.nrows() {
            self.reduce();
        }
        for row in 0..3 {
            for col in 0..P {
                self.work[(P + self.rows + row, col)] = rows[(row, col)];
            }
        }
        self.rows += 3;
    }

    /// Folds the pending rows into `R`.
    fn reduce(&mut self) {
        if self.rows == 0 {
            return;
        }
        let stack = MemStack::new(&mut self.buffer);
        qr_in_place(
            self.work.as_mut().get_mut(..P + self.rows, ..),
            self.q_coeff.as_mut(),
            Par::Seq,
            stack,
            Default::default(),
        );
        // The upper triangle of the first 7 rows is the new R.
        for i in 0..P {
            for j in 0..i {
                self.work[(i, j)] = 0.0;
            }
        }
        self.rows = 0;
    }

    /// The final `R`.
    fn finish(mut self) -> Mat<f64> {
        self.reduce();
        self.work.as_ref().get(..P, ..).to_owned()
    }
}

/// Weighted cost at `p`, the weights of the distances in `distances` under `scale`; `None`
/// when a covariance fails.
fn cost(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    p: &Vec7,
    robust: &RobustParams,
    scale: f64,
) -> Result<Option<f64>, CalibError> {
    let chain = Chain::new(p);
    let mut total = 0.0;
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &d) in fs.iter().zip(ds) {
            let w = robust.weight(d, scale);
            if w > 0.0 {
                match evaluate(f, &chain, false) {
                    Some(e) => total += w * e.rw.norm_squared(),
                    None => return Ok(None),
                }
            }
        }
    }
    Ok(Some(total))
}

fn covariance_failure(f: &Frame) -> CalibError {
    CalibError::InvalidObservation {
        index: f.index as usize,
        frame_id: f.frame_id,
        field: "camera.cov",
        problem: "combined camera and tracker covariance is not positive definite".to_owned(),
    }
}

/// A frame's whitened residual and Jacobian, kept from the distance pass for the normal
/// equations when every frame's fits in the storage's memory (192 bytes a frame): one
/// evaluation per reweighting iteration instead of two.
struct Cached {
    rw: Vector3<f64>,
    jw: Jac,
}

/// Replaces `distances` by the frames' Mahalanobis distances at `p` and returns their robust
/// scale (see [`crate::RobustParams`]). With a `cache`, each frame's evaluation (Jacobian
/// included) is kept in it for [`normal_from_cache`].
fn reweigh(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    mut cache: Option<&mut Vec<Cached>>,
    p: &Vec7,
    limit: usize,
    scratch: &mut Vec<i64>,
) -> Result<f64, CalibError> {
    let chain = Chain::new(p);
    distances.clear()?;
    if let Some(cache) = cache.as_deref_mut() {
        cache.clear();
    }
    frames.for_each(|f| {
        let e = evaluate(f, &chain, cache.is_some()).ok_or_else(|| covariance_failure(f))?;
        if let Some(cache) = cache.as_deref_mut() {
            cache.push(Cached { rw: e.rw, jw: e.jw });
        }
        distances.push(e.rw.norm())
    })?;
    Ok(scale_of_median(median_of_store(distances, limit, scratch)?))
}

/// The sums of one pass at fixed weights: normal matrix, gradient, cost.
struct Normal {
    gradient: Vec7,
    normal: SMatrix<f64, 7, 7>,
    cost: f64,
    any_weight: bool,
}

impl Normal {
    fn new() -> Self {
        Self {
            gradient: Vec7::zeros(),
            normal: SMatrix::<f64, 7, 7>::zeros(),
            cost: 0.0,
            any_weight: false,
        }
    }

    fn add(&mut self, rw: &Vector3<f64>, jw: &Jac, w: f64) {
        if w > 0.0 {
            self.any_weight = true;
            self.gradient += jw.transpose() * rw * w;
            self.normal += jw.transpose() * jw * w;
            self.cost += w * rw.norm_squared();
        }
    }
}

/// [`normal_equations`] from the evaluations [`reweigh`] cached at the same `p`.
fn normal_from_cache(
    cache: &[Cached],
    distances: &mut Store<f64>,
    robust: &RobustParams,
    scale: f64,
) -> Result<Normal, CalibError> {
    let mut n = Normal::new();
    let mut next = 0;
    distances.for_each_chunk(|ds| {
        let evaluated = cache.get(next..next + ds.len()).unwrap_or(&[]);
        next += ds.len();
        for (e, &d) in evaluated.iter().zip(ds) {
            n.add(&e.rw, &e.jw, robust.weight(d, scale));
        }
        Ok(())
    })?;
    Ok(n)
}

/// One pass of the normal equations at `p`, each frame weighted by its distance in
/// `distances` under `scale`.
fn normal_equations(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    p: &Vec7,
    robust: &RobustParams,
    scale: f64,
) -> Result<Normal, CalibError> {
    let chain = Chain::new(p);
    let mut n = Normal::new();
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &d) in fs.iter().zip(ds) {
            let e = evaluate(f, &chain, true).ok_or_else(|| covariance_failure(f))?;
            n.add(&e.rw, &e.jw, robust.weight(d, scale));
        }
    }
    Ok(n)
}

impl FullModelInput {
    /// Fits the full model to the observations given. Needs at least 7 with a camera
    /// solution (as many as parameters, so that every parameter has redundancy and the robust
    /// weights mean something); fewer poses than that in diversity give a `Deficient`
    /// verdict, not an error. With [`PerFrame::CountOnly`] the residuals, down-weighted
    /// frames and frames without a camera are counted, not listed.
    pub fn fit(
        mut self,
        params: &FullModelParams,
        per_frame: PerFrame,
    ) -> Result<FullModelFit, CalibError> {
        params.robust.check()?;
        let initial = params.initial.to_parameters();
        if !(params.tolerance.is_finite()
            && params.rank_tolerance.is_finite()
            && initial.iter().all(|x| x.is_finite()))
        {
            return Err(CalibError::NotFinite {
                what: "full-model parameters",
            });
        }
        let usable = self.intake.frames.len();
        if usable < P {
            return Err(CalibError::TooFewFrames {
                estimator: ESTIMATOR,
                usable,
                needed: P,
            });
        }
        let limit = self.storage.selection_limit();
        let total = self.intake.total();
        let frames = &mut self.intake.frames;
        // Each frame's distance at the last reweighting: its weight is a function of it and
        // of the scale, until the weights freeze.
        let mut distances = self.storage.store::<f64>("full-model distances");
        if params.reweight_iterations == 0 {
            // Never reweighted: distance 0, weight 1, for every frame.
            distances.push_zeros(usable)?;
        }
        let mut solver = Solver::new();
        let mut scratch = Vec::new();
        let mut p = Vec7::from_row_slice(&initial);
        let mut iterations = 0;
        let mut last_step = f64::INFINITY;
        let mut scale = 1.0;
        let cache_fits = self
            .storage
            .holds(usable.saturating_mul(std::mem::size_of::<Cached>()));
        let mut cache = Vec::new();
        while iterations < params.max_iterations {
            iterations += 1;
            // The weights are recomputed in the first `reweight_iterations` iterations, and
            // then stay those of the last of them.
            let state = if iterations > params.reweight_iterations {
                normal_equations(frames, &mut distances, &p, &params.robust, scale)?
            } else if cache_fits {
                let cached = Some(&mut cache);
                scale = reweigh(frames, &mut distances, cached, &p, limit, &mut scratch)?;
                normal_from_cache(&cache, &mut distances, &params.robust, scale)?
            } else {
                scale = reweigh(frames, &mut distances, None, &p, limit, &mut scratch)?;
                normal_equations(frames, &mut distances, &p, &params.robust, scale)?
            };
            if !state.any_weight {
                return Err(CalibError::TooFewAfterFiltering {
                    estimator: ESTIMATOR,
                    usable,
                    kept: 0,
                    needed: P,
                });
            }
            let mut step = solver.step(&state.normal, &state.gradient, params.rank_tolerance)?;
            // Beyond the linear regime, make sure the step lowers the cost at these weights.
            if step.amax() > 1e-7 {
                let mut halvings = 0;
                while halvings < 30 {
                    match cost(frames, &mut distances, &(p + step), &params.robust, scale)? {
                        Some(after) if after <= state.cost => break,
                        _ => {
                            step *= 0.5;
                            halvings += 1;
                        }
                    }
                }
            }
            p += step;
            last_step = step.amax();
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
        drop(cache);
        // Converged before the weights froze: they are recomputed at the solution.
        if iterations < params.reweight_iterations {
            scale = reweigh(frames, &mut distances, None, &p, limit, &mut scratch)?;
        }
        let frames_without_camera = match per_frame {
            PerFrame::Keep => {
                let mut ids = Vec::with_capacity(self.without_camera.len());
                self.without_camera.for_each(|&id| {
                    ids.push(id);
                    Ok(())
                })?;
                ids
            }
            PerFrame::CountOnly => Vec::new(),
        };
        let at_solution = Solution {
            p,
            scale,
            iterations,
            frames_total: total,
            frames_with_camera: usable,
            frames_without_camera,
        };
        finish(
            &self.mounts,
            frames,
            &mut distances,
            at_solution,
            params,
            &mut solver,
            per_frame,
        )
    }
}

/// Fits the full model (a [`FullModelInput`] in memory; use one directly for data that do
/// not fit). Needs at least 7 frames with a camera solution (as many as parameters, so that
/// every parameter has redundancy and the robust weights mean something); fewer poses than
/// that in diversity give a `Deficient` verdict, not an error.
pub fn fit_full_model(
    mounts: &Mounts,
    observations: &[Observation],
    params: &FullModelParams,
) -> Result<FullModelFit, CalibError> {
    let mut input = FullModelInput::new(mounts, &Storage::memory());
    input.extend_from_slice(observations)?;
    input.fit(params, PerFrame::Keep)
}

/// Where the iteration ended.
struct Solution {
    p: Vec7,
    scale: f64,
    iterations: usize,
    frames_total: usize,
    frames_with_camera: usize,
    frames_without_camera: Vec<u64>,
}

fn finish(
    mounts: &Mounts,
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    at: Solution,
    params: &FullModelParams,
    solver: &mut Solver,
    per_frame: PerFrame,
) -> Result<FullModelFit, CalibError> {
    let Solution {
        p,
        scale,
        iterations,
        frames_total,
        frames_with_camera,
        frames_without_camera,
    } = at;
    let chain = Chain::new(&p);
    let mut stacked = StackedR::new();
    let mut residuals = Vec::new();
    let mut down_weighted = Vec::new();
    let mut frames_down_weighted = 0;
    let (mut chi2, mut used, mut sum_sq) = (0.0, 0usize, Vector3::zeros());
    let (mut outer, mut inner) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &weighing_distance) in fs.iter().zip(ds) {
            let e = evaluate(f, &chain, true).ok_or_else(|| covariance_failure(f))?;
            let w = params.robust.weight(weighing_distance, scale);
            let d = e.rw.norm();
            stacked.push(&(e.jw * w.sqrt()));
            if per_frame == PerFrame::Keep {
                residuals.push(FrameResidual {
                    index: f.index as usize,
                    frame_id: f.frame_id,
                    time_s: f.time_s,
                    residual_arcsec: [0, 1, 2].map(|k| e.r[k] * ARCSEC_PER_RAD),
                    mahalanobis: d,
                    weight: w,
                });
            }
            if let Some(reason) = params.robust.reason_for_weight(d, scale, w) {
                frames_down_weighted += 1;
                if per_frame == PerFrame::Keep {
                    down_weighted.push(DownWeighted {
                        index: f.index as usize,
                        frame_id: f.frame_id,
                        reason,
                    });
                }
            }
            if w > 0.0 {
                used += 1;
                chi2 += w * d * d;
                sum_sq += e.r.component_mul(&e.r);
                let (a, b) = (f.alpha, f.beta);
                outer = (outer.0.min(a), outer.1.max(a));
                inner = (inner.0.min(b), inner.1.max(b));
            }
        }
    }
    let (sv, v) = solver.decompose(&stacked.finish())?;
    let rank = rank_of(&sv, params.rank_tolerance);
    let dof = (3 * used).saturating_sub(rank).max(1);
    let variance_factor = chi2 / dof as f64;
    let inflation = variance_factor.max(1.0);
    let rms = [0, 1, 2].map(|k| (sum_sq[k] / used.max(1) as f64).sqrt() * ARCSEC_PER_RAD);

    // Pseudo-inverse covariance over the observable subspace.
    let mut cov = SMatrix::<f64, 7, 7>::zeros();
    for (k, s) in sv.iter().enumerate().take(rank) {
        let vk = v.column(k);
        cov += vk * vk.transpose() / (s * s);
    }
    cov *= inflation;
    let mut estimable = [true; 7];
    for (i, e) in estimable.iter_mut().enumerate() {
        let null: f64 = (rank..P).map(|k| v[(i, k)] * v[(i, k)]).sum();
        *e = null.sqrt() < NULL_COMPONENT_TOLERANCE;
    }
    let sigmas = [0, 1, 2, 3, 4, 5, 6].map(|i| estimable[i].then(|| cov[(i, i)].sqrt()));
    let full = rank == P;
    let covariance =
        full.then(|| [0, 1, 2, 3, 4, 5, 6].map(|i| [0, 1, 2, 3, 4, 5, 6].map(|j| cov[(i, j)])));
    let correlations = full.then(|| {
        [0, 1, 2, 3, 4, 5, 6].map(|i| {
            [0, 1, 2, 3, 4, 5, 6].map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt())
        })
    });

    let top = sv[0];
    let relative = sv.map(|s| if top > 0.0 { s / top } else { 0.0 });
    let outer_span = (outer.1 - outer.0).max(0.0);
    let inner_span = (inner.1 - inner.0).max(0.0);
    let unobservable = name_null_space(&v, rank);
    let observable = name_observable(&v, rank, &cov);
    let diagnosis = diagnose(rank, outer_span, inner_span);
    let observability = ObservabilityReport {
        verdict: if full {
            Verdict::Full
        } else {
            Verdict::Deficient
        },
        singular_values: sv,
        relative_singular_values: relative,
        rank_tolerance: params.rank_tolerance,
        rank,
        condition_number: if rank > 0 {
            top / sv[rank - 1]
        } else {
            f64::INFINITY
        },
        outer_span,
        inner_span,
        unobservable,
        observable,
        estimable,
        diagnosis,
    };
    let chain = ChainErrors::from_parameters(&[p[0], p[1], p[2], p[3], p[4], p[5], p[6]]);
    Ok(FullModelFit {
        model: CalibratedModel {
            mounts: *mounts,
            chain,
        },
        names: ChainErrors::PARAMETER_NAMES
            .iter()
            .map(|s| (*s).to_owned())
            .collect(),
        sigmas,
        covariance,
        correlations,
        variance_factor,
        robust_scale: scale,
        rms_residual_arcsec: rms,
        residuals,
        down_weighted,
        frames_total,
        frames_with_camera,
        frames_without_camera,
        frames_used: used,
        frames_down_weighted,
        observability,
        iterations,
    })
}

fn diagnose(rank: usize, outer_span: f64, inner_span: f64) -> String {
    // A span below a microradian is no motion at all for this purpose.
    let still = |s: f64| s < 1e-6;
    if rank == P {
        "all seven parameters are observable".to_owned()
    } else if still(outer_span) && still(inner_span) {
        format!(
            "the gimbal did not move: only the product M C4 N C3 B at the one pose is observable \
             (rank {rank} of 7)"
        )
    } else if still(inner_span) {
        format!(
            "the inner angle did not vary: the non-orthogonality and mounting mix with the base \
             misalignment (rank {rank} of 7)"
        )
    } else if still(outer_span) {
        format!(
            "the outer angle did not vary: the base misalignment mixes with the \
             non-orthogonality and mounting (rank {rank} of 7)"
        )
    } else {
        format!("the poses are not diverse enough (rank {rank} of 7)")
    }
}

/// A readable basis of the null space: the reduced row echelon form of the null vectors.
fn name_null_space(v: &SMatrix<f64, 7, 7>, rank: usize) -> Vec<UnobservableCombination> {
    readable_basis((rank..P).map(|c| v.column(c).into()).collect())
        .into_iter()
        .map(|c| UnobservableCombination {
            coefficients: c,
            description: describe(&c),
        })
        .collect()
}

/// For a deficient verdict, a readable basis of what the poses do determine (the span of the
/// right singular vectors kept), each combination with its standard deviation under `cov`
/// (the pseudo-inverse covariance: a combination in that span has one estimate whatever the
/// unobservable part).
fn name_observable(
    v: &SMatrix<f64, 7, 7>,
    rank: usize,
    cov: &SMatrix<f64, 7, 7>,
) -> Vec<ObservableCombination> {
    if rank == P {
        return Vec::new();
    }
    readable_basis((0..rank).map(|c| v.column(c).into()).collect())
        .into_iter()
        .map(|c| {
            let cv = Vec7::from(c);
            ObservableCombination {
                coefficients: c,
                description: describe(&c),
                sigma: (cv.dot(&(cov * cv))).max(0.0).sqrt(),
            }
        })
        .collect()
}

/// A readable basis of the span of `rows`: their reduced row echelon form, with leading 1s on
/// pivot parameters in parameter order.
fn readable_basis(mut rows: Vec<[f64; 7]>) -> Vec<[f64; 7]> {
    let k = rows.len();
    if k == 0 {
        return Vec::new();
    }
    // Threshold pivoting: at each step the pivot is, among the remaining rows and unused
    // columns, the earliest column holding an entry at least half the largest one. Earliest
    // keeps the names led by the base and non-orthogonality parameters; "at least half" bounds
    // every coefficient by 2, so that a tiny pivot cannot blow a name up.
    let mut used = [false; P];
    let mut pivots = Vec::with_capacity(k);
    for step in 0..k {
        let mut largest = 0.0f64;
        for row in &rows[step..] {
            for (c, x) in row.iter().enumerate() {
                if !used[c] {
                    largest = largest.max(x.abs());
                }
            }
        }
        if largest < 1e-9 {
            break;
        }
        let Some((r, col)) = (0..P).filter(|&c| !used[c]).find_map(|c| {
            (step..k)
                .find(|&r| rows[r][c].abs() >= 0.5 * largest)
                .map(|r| (r, c))
        }) else {
            break;
        };
        rows.swap(step, r);
        let pv = rows[step][col];
        for x in rows[step].iter_mut() {
            *x /= pv;
        }
        let pivot = rows[step];
        for (other, row) in rows.iter_mut().enumerate() {
            if other != step {
                let f = row[col];
                for (x, pv) in row.iter_mut().zip(pivot) {
                    *x -= f * pv;
                }
            }
        }
        used[col] = true;
        pivots.push(col);
    }
    // In parameter order of the pivots.
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by_key(|&r| pivots.get(r).copied().unwrap_or(P));
    let rows: Vec<[f64; 7]> = order.into_iter().map(|r| rows[r]).collect();
    rows.into_iter()
        .map(|mut c| {
            for x in c.iter_mut() {
                // Round-off of the decomposition: clean below 1e-9.
                if x.abs() < 1e-9 {
                    *x = 0.0;
                }
            }
            c
        })
        .collect()
}

fn describe(c: &[f64; 7]) -> String {
    let mut out = String::new();
    for (x, name) in c.iter().zip(ChainErrors::PARAMETER_NAMES) {
        // Below the four printed decimals: left out of the text (kept in the coefficients).
        if x.abs() < 5e-5 {
            continue;
        }
        let sign = if *x < 0.0 { "-" } else { "+" };
        if out.is_empty() {
            if *x < 0.0 {
                out.push('-');
            }
        } else {
            out.push_str(&format!(" {sign} "));
        }
        if (x.abs() - 1.0).abs() > 1e-6 {
            out.push_str(&format!("{:.4} ", x.abs()));
        }
        out.push_str(name);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};

    /// The chunked QR's `R` has the singular values of the whole stacked matrix, computed
    /// independently by nalgebra's SVD of the matrix itself (more rows than two chunks, and
    /// columns of very different scales as the parameters' are).
    #[test]
    fn the_chunked_triangular_factor_has_the_singular_values_of_the_stacked_matrix() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let frames = 2 * CHUNK + 321;
        let scales = [1e6, 1e6, 3e5, 2e3, 1e6, 1e6, 3e5];
        let mut whole = DMatrix::<f64>::zeros(3 * frames, P);
        let mut stacked = StackedR::new();
        for i in 0..frames {
            let j = Jac::from_fn(|_, c| scales[c] * (rng.random::<f64>() - 0.5));
            whole.view_mut((3 * i, 0), (3, P)).copy_from(&j);
            stacked.push(&j);
        }
        let r = stacked.finish();
        let (sv, _) = Solver::new().decompose(&r).unwrap();
        let mut oracle: Vec<f64> = whole.singular_values().iter().copied().collect();
        oracle.sort_by(|a, b| b.total_cmp(a));
        for (k, (a, b)) in sv.iter().zip(&oracle).enumerate() {
            // Relative 1e-12: both are backward stable; the spread of scales is 500.
            assert!((a - b).abs() <= 1e-12 * b, "singular value {k}: {a} vs {b}");
        }
    }
}
