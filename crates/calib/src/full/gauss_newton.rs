//! The weighted, robust Gauss-Newton iteration ([`FullModelInput::fit`]): reweighting, the
//! normal equations (from a cache of the evaluations when it fits in memory), the step and its
//! halving.

use nalgebra::Vector3;

use super::covariance::{Solution, finish};
use super::residual::{Chain, Design, Frame, covariance_failure, evaluate};
use super::solver::Solver;
use super::{ESTIMATOR, FullModelFit, FullModelInput, FullModelParams, Jac, Params, Square};
use crate::noise::{
    ComponentSums, CovarianceMethod, MAX_COMPONENT_ITERATIONS, NoiseComponents, NoiseModel,
    NoiseReport,
};
use crate::robust::{median_of_store, scale_of_median};
use crate::store::{PerFrame, Store};
use crate::terms::{Layout, TermValues};
use crate::{CalibError, DownWeighted, FrameResidual, RobustParams};

/// Weighted cost at `p`, the weights of the distances in `distances` under `scale`; `None`
/// when a covariance fails.
fn cost(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    p: &Params,
    design: &Design,
    layout: &Layout,
    robust: &RobustParams,
    scale: f64,
) -> Result<Option<f64>, CalibError> {
    let chain = Chain::new(p, design, layout);
    let mut total = 0.0;
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &d) in fs.iter().zip(ds) {
            let w = robust.weight(d, scale);
            if w > 0.0 {
                match evaluate(f, &chain, None) {
                    Some(e) => total += w * e.rw.norm_squared(),
                    None => return Ok(None),
                }
            }
        }
    }
    Ok(Some(total))
}
/// The frames' whitened residuals and Jacobians, kept from the distance pass for the normal
/// equations when every frame's fits in the storage's memory (`8 (3 + 3 n)` bytes a frame
/// for `n` parameters): one evaluation per reweighting iteration instead of two.
struct Cache {
    /// Per frame: `rw` then `jw` column-major.
    data: Vec<f64>,
    stride: usize,
}

impl Cache {
    fn new(parameters: usize) -> Self {
        Self {
            data: Vec::new(),
            stride: 3 + 3 * parameters,
        }
    }

    /// Bytes a frame takes.
    fn frame_bytes(parameters: usize) -> usize {
        8 * (3 + 3 * parameters)
    }

    fn push(&mut self, rw: &Vector3<f64>, jw: &Jac) {
        self.data.extend_from_slice(rw.as_slice());
        self.data.extend_from_slice(jw.as_slice());
    }

    /// The `k`-th frame's `rw` and `jw` columns.
    fn frames(&self) -> impl Iterator<Item = (&[f64], &[f64])> {
        self.data.chunks_exact(self.stride).map(|c| c.split_at(3))
    }
}

/// Replaces `distances` by the frames' Mahalanobis distances at `p` and returns their robust
/// scale (see [`crate::RobustParams`]). With a `cache`, each frame's evaluation (Jacobian
/// included) is kept in it for [`normal_from_cache`].
#[allow(clippy::too_many_arguments)]
fn reweigh(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    mut cache: Option<&mut Cache>,
    p: &Params,
    design: &Design,
    layout: &Layout,
    limit: usize,
    scratch: &mut Vec<i64>,
) -> Result<f64, CalibError> {
    let chain = Chain::new(p, design, layout);
    distances.clear()?;
    if let Some(cache) = cache.as_deref_mut() {
        cache.data.clear();
    }
    let mut jw = Jac::zeros(layout.n);
    frames.for_each(|f| {
        let want = cache.is_some().then_some(&mut jw);
        let e = evaluate(f, &chain, want).ok_or_else(|| covariance_failure(f))?;
        if let Some(cache) = cache.as_deref_mut() {
            cache.push(&e.rw, &jw);
        }
        distances.push(e.rw.norm())
    })?;
    Ok(scale_of_median(median_of_store(distances, limit, scratch)?))
}

/// The sums of one pass at fixed weights: normal matrix, gradient, cost.
pub(super) struct Normal {
    pub(super) gradient: Params,
    /// The upper triangle is accumulated; [`Normal::finish`] mirrors it.
    pub(super) normal: Square,
    cost: f64,
    any_weight: bool,
}

impl Normal {
    pub(super) fn new(parameters: usize) -> Self {
        Self {
            gradient: Params::zeros(parameters),
            normal: Square::zeros(parameters, parameters),
            cost: 0.0,
            any_weight: false,
        }
    }

    /// Adds a frame: `rw` its whitened residual, `jw` its whitened Jacobian column-major
    /// (3 x n), `w` its weight.
    pub(super) fn add(&mut self, rw: &[f64], jw: &[f64], w: f64) {
        if w > 0.0 {
            self.any_weight = true;
            let n = self.gradient.len();
            for i in 0..n {
                let ci = &jw[3 * i..3 * i + 3];
                self.gradient[i] += w * (ci[0] * rw[0] + ci[1] * rw[1] + ci[2] * rw[2]);
                for j in i..n {
                    let cj = &jw[3 * j..3 * j + 3];
                    self.normal[(i, j)] += w * (ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2]);
                }
            }
            self.cost += w * (rw[0] * rw[0] + rw[1] * rw[1] + rw[2] * rw[2]);
        }
    }

    /// The sums complete: the normal matrix made symmetric.
    fn finish(mut self) -> Self {
        let n = self.gradient.len();
        for i in 0..n {
            for j in 0..i {
                self.normal[(i, j)] = self.normal[(j, i)];
            }
        }
        self
    }
}

/// [`normal_equations`] from the evaluations [`reweigh`] cached at the same `p`.
fn normal_from_cache(
    cache: &Cache,
    distances: &mut Store<f64>,
    parameters: usize,
    robust: &RobustParams,
    scale: f64,
) -> Result<Normal, CalibError> {
    let mut n = Normal::new(parameters);
    let mut evaluated = cache.frames();
    distances.for_each_chunk(|ds| {
        for (&d, (rw, jw)) in ds.iter().zip(evaluated.by_ref()) {
            n.add(rw, jw, robust.weight(d, scale));
        }
        Ok(())
    })?;
    Ok(n.finish())
}

/// One pass of the normal equations at `p`, each frame weighted by its distance in
/// `distances` under `scale`.
fn normal_equations(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    p: &Params,
    design: &Design,
    layout: &Layout,
    robust: &RobustParams,
    scale: f64,
) -> Result<Normal, CalibError> {
    let chain = Chain::new(p, design, layout);
    let mut n = Normal::new(layout.n);
    let mut jw = Jac::zeros(layout.n);
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &d) in fs.iter().zip(ds) {
            let e = evaluate(f, &chain, Some(&mut jw)).ok_or_else(|| covariance_failure(f))?;
            n.add(e.rw.as_slice(), jw.as_slice(), robust.weight(d, scale));
        }
    }
    Ok(n.finish())
}

impl FullModelInput {
    /// Fits the full model to the observations given. Needs at least as many with a camera
    /// solution as parameters (7 and those of [`FullModelParams::terms`]), so that every
    /// parameter has redundancy and the robust weights mean something; fewer poses than that
    /// in diversity give a `Deficient` verdict, not an error. With [`PerFrame::CountOnly`] the residuals, down-weighted
    /// frames and frames without a camera are counted, not listed.
    pub fn fit(
        self,
        params: &FullModelParams,
        per_frame: PerFrame,
    ) -> Result<FullModelFit, CalibError> {
        let (mut residuals, mut down_weighted) = (Vec::new(), Vec::new());
        let keep = per_frame == PerFrame::Keep;
        let mut fit = self.fit_inner(params, per_frame, &mut |r, d| {
            if keep {
                residuals.push(r);
                down_weighted.extend(d);
            }
        })?;
        fit.residuals = residuals;
        fit.down_weighted = down_weighted;
        Ok(fit)
    }

    /// [`FullModelInput::fit`] with [`PerFrame::CountOnly`], handing each frame with a camera
    /// solution to `each` instead, in the order of the observations: its residual at the
    /// solution and, when it counted for less than a full weight, why. What a caller that
    /// writes the frames out as they come needs, in bounded memory.
    pub fn fit_each(
        self,
        params: &FullModelParams,
        each: &mut dyn FnMut(FrameResidual, Option<DownWeighted>),
    ) -> Result<FullModelFit, CalibError> {
        self.fit_inner(params, PerFrame::CountOnly, each)
    }

    fn fit_inner(
        mut self,
        params: &FullModelParams,
        per_frame: PerFrame,
        each: &mut dyn FnMut(FrameResidual, Option<DownWeighted>),
    ) -> Result<FullModelFit, CalibError> {
        params.robust.check()?;
        params.terms.check()?;
        let layout = params.terms.layout();
        let initial = layout.pack(&params.initial.to_parameters(), &TermValues::default());
        let n = layout.n;
        if !(params.tolerance.is_finite()
            && params.rank_tolerance.is_finite()
            && initial.iter().all(|x| x.is_finite()))
        {
            return Err(CalibError::NotFinite {
                what: "full-model parameters",
            });
        }
        let usable = self.intake.frames.len();
        if usable < n {
            return Err(CalibError::TooFewFrames {
                estimator: ESTIMATOR,
                usable,
                needed: n,
            });
        }
        let limit = self.storage.selection_limit();
        let total = self.intake.total();
        let frames = &mut self.intake.frames;
        // Each frame's distance at the last reweighting: its weight is a function of it and
        // of the scale, until the weights freeze.
        let mut distances = self.storage.store::<f64>("full-model distances");
        let mut solver = Solver::new(n);
        let mut scratch = Vec::new();
        let cache_fits = self
            .storage
            .holds(usable.saturating_mul(Cache::frame_bytes(n)));
        let mut state = Iterate {
            p: Params::from_vec(initial),
            scale: 1.0,
            iterations: 0,
        };
        let mut design = Design {
            noise: NoiseComponents::STATED,
            p: state.p.clone(),
        };
        let mut held = Vec::new();
        let mut converged;
        let mut jitter_standard_error = [None, None];
        let mut rounds = 0;
        loop {
            rounds += 1;
            state = gauss_newton(
                frames,
                &mut distances,
                state.p,
                &design,
                &layout,
                params,
                cache_fits,
                limit,
                &mut scratch,
                &mut solver,
            )?;
            let moved = (&state.p - &design.p).amax();
            let next = match params.noise {
                NoiseModel::Stated => design.noise,
                NoiseModel::Components => {
                    // Helmert's step from the residuals of the frames with a weight.
                    let chain = Chain::new(&state.p, &design, &layout);
                    let mut sums = ComponentSums::new();
                    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
                    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
                        for (f, &d) in fs.iter().zip(ds) {
                            if params.robust.weight(d, state.scale) > 0.0 {
                                let e = evaluate(f, &chain, None)
                                    .ok_or_else(|| covariance_failure(f))?;
                                sums.add(&e.noise, &design.noise, &e.r)
                                    .ok_or_else(|| covariance_failure(f))?;
                            }
                        }
                    }
                    let (next, next_held) = sums.solve(n);
                    held = next_held;
                    jitter_standard_error = sums.jitter_standard_errors(&next);
                    next
                }
            };
            converged = moved < DESIGN_TOLERANCE && ComponentSums::converged(&design.noise, &next);
            if converged || rounds >= MAX_COMPONENT_ITERATIONS {
                break;
            }
            design = Design {
                noise: next,
                p: state.p.clone(),
            };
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
            p: state.p,
            scale: state.scale,
            iterations: state.iterations,
            design_p: design.p,
            layout,
            noise: NoiseReport {
                model: params.noise,
                components: design.noise,
                method: CovarianceMethod::StatedScaled,
                iterations: rounds,
                converged,
                held,
                jitter_standard_error,
                sandwich_ratio: Vec::new(),
            },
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
            each,
        )
    }
}

/// The noise design is settled when the solution moved less than this from the parameters it
/// was evaluated at, radians.
const DESIGN_TOLERANCE: f64 = 1e-9;

/// A step longer than this (radians, largest component) is checked against the cost; a
/// shorter one is inside the linear regime, where the Gauss-Newton step lowers the cost.
const LINEAR_STEP: f64 = 1e-7;

/// The most halvings of one step: 2^-30 of a step is below any tolerance.
const MAX_HALVINGS: usize = 30;

/// The line search. Beyond the linear regime (a step's largest component above
/// [`LINEAR_STEP`]), halves `step` until the cost after it, `cost_after(step)`, is no higher
/// than `cost_now`, at most [`MAX_HALVINGS`] times. A `None` cost (a frame whose covariance
/// failed at the trial point) counts as higher.
fn shorten_until_no_higher(
    step: &mut Params,
    cost_now: f64,
    mut cost_after: impl FnMut(&Params) -> Result<Option<f64>, CalibError>,
) -> Result<(), CalibError> {
    if step.amax() <= LINEAR_STEP {
        return Ok(());
    }
    let mut halvings = 0;
    while halvings < MAX_HALVINGS {
        match cost_after(step)? {
            Some(after) if after <= cost_now => break,
            _ => {
                *step *= 0.5;
                halvings += 1;
            }
        }
    }
    Ok(())
}

/// Where one Gauss-Newton run ended.
struct Iterate {
    p: Params,
    scale: f64,
    iterations: usize,
}

/// The robust Gauss-Newton iteration from `p` at fixed noise components. `distances` holds
/// the frames' distances at the last reweighting on return.
#[allow(clippy::too_many_arguments)]
fn gauss_newton(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    mut p: Params,
    design: &Design,
    layout: &Layout,
    params: &FullModelParams,
    cache_fits: bool,
    limit: usize,
    scratch: &mut Vec<i64>,
    solver: &mut Solver,
) -> Result<Iterate, CalibError> {
    let usable = frames.len();
    distances.clear()?;
    if params.reweight_iterations == 0 {
        // Never reweighted: distance 0, weight 1, for every frame.
        distances.push_zeros(usable)?;
    }
    let mut iterations = 0;
    let mut last_step = f64::INFINITY;
    let mut scale = 1.0;
    let mut cache = Cache::new(layout.n);
    while iterations < params.max_iterations {
        iterations += 1;
        // The weights are recomputed in the first `reweight_iterations` iterations, and
        // then stay those of the last of them.
        let state = if iterations > params.reweight_iterations {
            normal_equations(frames, distances, &p, design, layout, &params.robust, scale)?
        } else if cache_fits {
            let cached = Some(&mut cache);
            scale = reweigh(
                frames, distances, cached, &p, design, layout, limit, scratch,
            )?;
            normal_from_cache(&cache, distances, layout.n, &params.robust, scale)?
        } else {
            scale = reweigh(frames, distances, None, &p, design, layout, limit, scratch)?;
            normal_equations(frames, distances, &p, design, layout, &params.robust, scale)?
        };
        if !state.any_weight {
            return Err(CalibError::TooFewAfterFiltering {
                estimator: ESTIMATOR,
                usable,
                kept: 0,
                needed: layout.n,
            });
        }
        let mut step = solver.step(&state.normal, &state.gradient, params.rank_tolerance)?;
        shorten_until_no_higher(&mut step, state.cost, |step| {
            cost(
                frames,
                distances,
                &(&p + step),
                design,
                layout,
                &params.robust,
                scale,
            )
        })?;
        last_step = step.amax();
        p += step;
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
        scale = reweigh(frames, distances, None, &p, design, layout, limit, scratch)?;
    }
    Ok(Iterate {
        p,
        scale,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::sim::{ARCSEC, DEG, Scenario, simulate, stated_camera_covariance};
    use crate::{ObservationSink, Storage};
    use boresight_frames::misalignment::{ChainErrors, EncoderOffsets, TruthChain};
    use nalgebra::Matrix3;

    #[test]
    fn the_cost_is_the_weighted_sum_of_the_frames_squared_mahalanobis_distances() {
        // Oracle: each frame's residual from the public chain, `log(A4 A4_pred^-1)`, and its
        // stated covariance in camera axes, `C_cam + A C_trk A^T` (A the tracker-to-camera
        // rotation of the prediction), weighed by `RobustParams::weight` of a distance given
        // to it (0 to 12, under a scale of 1.5: full, Huber and zero weights). The cost at the
        // truth's parameters is the sum of `w r^T C^-1 r` (1e-9 relative: two routes through
        // the chain).
        let truth = TruthChain {
            chain: ChainErrors {
                base: Vector3::new(20.0, -30.0, 15.0) * ARCSEC,
                nonorthogonality: 12.0 * ARCSEC,
                mounting: Vector3::new(0.5, -0.3, 0.8) * DEG,
            },
            encoder: EncoderOffsets::default(),
        };
        let s = Scenario {
            frames: 60,
            ..Scenario::issue(truth)
        };
        let (observations, _) = simulate(&s, 4);
        let storage = Storage::memory();
        let mut input = FullModelInput::new(&s.mounts, &storage);
        input.extend_from_slice(&observations).unwrap();
        let layout = crate::ModelTerms::default().layout();
        let p = Params::from_vec(layout.pack(&truth.chain.to_parameters(), &TermValues::default()));
        let design = Design {
            noise: crate::NoiseComponents::STATED,
            p: p.clone(),
        };
        let mut distances = storage.store::<f64>("distances");
        let given: Vec<f64> = (0..observations.len()).map(|i| 0.2 * i as f64).collect();
        for &d in &given {
            distances.push(d).unwrap();
        }
        let robust = RobustParams::default();
        let scale = 1.5;
        let got = cost(
            &mut input.intake.frames,
            &mut distances,
            &p,
            &design,
            &layout,
            &robust,
            scale,
        )
        .unwrap()
        .unwrap();
        let model = crate::CalibratedModel::chain_only(s.mounts, truth.chain);
        let (mut want, mut weights) = (0.0, [0usize; 3]);
        for (o, &d) in observations.iter().zip(&given) {
            let predicted = model.predict_at(&o.tracker, &o.angles);
            let camera = o.camera.unwrap();
            let r = (camera.attitude.quaternion() * predicted.quaternion().inverse()).scaled_axis();
            let c: Matrix3<f64> = stated_camera_covariance(o, &predicted);
            let w = robust.weight(d, scale);
            weights[usize::from(w > 0.0) + usize::from(w == 1.0)] += 1;
            want += w * (r.transpose() * c.try_inverse().unwrap() * r)[0];
        }
        assert!(
            weights.iter().all(|&k| k > 5),
            "zero, Huber, full: {weights:?}"
        );
        assert!((got / want - 1.0).abs() < 1e-9, "{got} against {want}");
    }

    #[test]
    fn the_normal_sums_are_the_weighted_products_of_the_stacked_frames() {
        // Oracle: nalgebra's products of the stacked whitened Jacobian J (3 rows a frame),
        // residuals r and weights W: gradient J^T W r, normal matrix J^T W J (symmetric after
        // `finish`), cost r^T W r, to 1e-12 relative. Weights 0 to 1.5 (a zero-weight frame
        // counts for nothing); the values are of order 1 to 100, like whitened ones.
        let (n, frames) = (5, 7);
        let value = |k: usize| ((k * 37 % 101) as f64 - 50.0) * 0.9;
        let jw: Vec<Jac> = (0..frames)
            .map(|f| Jac::from_fn(n, |r, c| value(f * 31 + r * 7 + c * 3)))
            .collect();
        let rw: Vec<Vector3<f64>> = (0..frames)
            .map(|f| Vector3::new(value(f + 1), value(3 * f + 2), value(5 * f + 3)))
            .collect();
        let w: Vec<f64> = (0..frames).map(|f| 0.25 * f as f64).collect();
        let mut sums = Normal::new(n);
        for f in 0..frames {
            sums.add(rw[f].as_slice(), jw[f].as_slice(), w[f]);
        }
        let sums = sums.finish();
        let j = nalgebra::DMatrix::from_fn(3 * frames, n, |r, c| jw[r / 3][(r % 3, c)]);
        let r = nalgebra::DVector::from_fn(3 * frames, |r, _| rw[r / 3][r % 3]);
        let weights =
            nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_fn(3 * frames, |r, _| {
                w[r / 3]
            }));
        let gradient = j.transpose() * &weights * &r;
        let normal = j.transpose() * &weights * &j;
        let cost = (r.transpose() * &weights * &r)[0];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        for i in 0..n {
            assert!(close(sums.gradient[i], gradient[i]), "gradient {i}");
            for k in 0..n {
                assert!(
                    close(sums.normal[(i, k)], normal[(i, k)]),
                    "normal ({i}, {k})"
                );
            }
        }
        assert!(close(sums.cost, cost), "{} {cost}", sums.cost);
        assert!(sums.any_weight);
        let mut none = Normal::new(n);
        none.add(rw[0].as_slice(), jw[0].as_slice(), 0.0);
        assert!(!none.any_weight && none.cost == 0.0);
    }

    #[test]
    fn a_cached_frame_takes_the_bytes_the_memory_budget_counts() {
        // Oracle: the cache's own storage. The budget (`Storage::holds`) is asked for
        // `frame_bytes` a frame; each frame pushed must take exactly that, whatever the number
        // of parameters, and read back as its residual and Jacobian.
        for n in [1, 7, 9, 26] {
            let mut cache = Cache::new(n);
            for k in 0..3 {
                let rw = Vector3::new(1.0, 2.0, 3.0) * f64::from(k);
                let jw = Jac::from_fn(n, |r, c| (r + 3 * c) as f64 + 0.5);
                cache.push(&rw, &jw);
                let bytes = cache.data.len() * std::mem::size_of::<f64>();
                assert_eq!(
                    bytes,
                    (k as usize + 1) * Cache::frame_bytes(n),
                    "{n} parameters"
                );
            }
            let frames: Vec<_> = cache.frames().collect();
            assert_eq!(frames.len(), 3);
            assert_eq!(frames[2].0, [2.0, 4.0, 6.0]);
            assert_eq!(frames[2].1.len(), 3 * n);
            assert_eq!(frames[2].1[3 * n - 1], (2 + 3 * (n - 1)) as f64 + 0.5);
        }
    }

    /// The line search on a cost given by a closure, counting its calls.
    fn search(
        step: &[f64],
        cost_now: f64,
        cost: impl Fn(&Params) -> Option<f64>,
    ) -> (Params, usize) {
        let mut step = Params::from_column_slice(step);
        let mut calls = 0;
        shorten_until_no_higher(&mut step, cost_now, |s| {
            calls += 1;
            Ok(cost(s))
        })
        .expect("the closure never fails");
        (step, calls)
    }

    #[test]
    fn the_line_search_halves_an_overshooting_step_until_the_cost_is_no_higher() {
        // Oracle: on the quadratic `|x - f s0|^2` from x = 0 (cost `f^2 |s0|^2`), the step
        // `2^-k s0` costs `(2^-k - f)^2 |s0|^2`, so the search stops at the smallest k with
        // `2^-k <= 2 f` (counted by brute force here), after k + 1 evaluations; the step is
        // `2^-k s0` exactly (halving is exact in binary).
        let s0 = [0.02, -0.01, 0.005, 0.0];
        for f in [0.9, 0.5, 0.3, 0.2, 0.13, 0.05, 0.01, 1e-4, 3e-7] {
            let target = Params::from_column_slice(&s0) * f;
            let now = target.norm_squared();
            let (step, calls) = search(&s0, now, |s| Some((s - &target).norm_squared()));
            let k = (0..=MAX_HALVINGS)
                .find(|&k| 0.5f64.powi(k as i32) <= 2.0 * f)
                .expect("f is above 2^-31");
            let expected = Params::from_column_slice(&s0) * 0.5f64.powi(k as i32);
            assert_eq!(step, expected, "f = {f}: {k} halvings");
            assert_eq!(calls, k + 1, "f = {f}");
        }
    }

    #[test]
    fn the_line_search_accepts_an_equal_cost_and_counts_a_failed_cost_as_higher() {
        let s0 = [1e-3, 2e-3];
        // The full step's cost equals the current one: accepted unchanged, one evaluation.
        let (step, calls) = search(&s0, 4.0, |_| Some(4.0));
        assert_eq!((step.as_slice(), calls), (&s0[..], 1));
        // No cost (a covariance failed) beyond a radius of 0.6e-3: two halvings.
        let (step, calls) = search(&s0, 4.0, |s| (s.norm() < 0.6e-3).then_some(1.0));
        assert_eq!((step.as_slice(), calls), (&[0.25e-3, 0.5e-3][..], 3));
    }

    #[test]
    fn the_line_search_stops_after_thirty_halvings_and_skips_a_linear_step() {
        // A cost that never comes down: exactly MAX_HALVINGS = 30 halvings and evaluations.
        let (step, calls) = search(&[0.5, -1.0], 0.0, |_| Some(1.0));
        assert_eq!(MAX_HALVINGS, 30);
        assert_eq!(step.as_slice(), &[0.5 * 2f64.powi(-30), -(2f64.powi(-30))]);
        assert_eq!(calls, 30);
        // A step of at most LINEAR_STEP (1e-7 rad) is not evaluated, also at exactly 1e-7;
        // one just above is.
        for (s, evaluated) in [(1e-7, 0), (-1e-7, 0), (3e-8, 0), (1.0000001e-7, 1)] {
            let (step, calls) = search(&[s, 0.0], 0.0, |_| Some(0.0));
            assert_eq!((step[0], calls), (s, evaluated), "step {s}");
        }
        // A failure of the cost is returned.
        let mut step = Params::from_column_slice(&[1.0]);
        let failed = shorten_until_no_higher(&mut step, 0.0, |_| {
            Err(CalibError::NotFinite {
                what: "the test's cost",
            })
        });
        assert!(matches!(
            failed,
            Err(CalibError::NotFinite {
                what: "the test's cost"
            })
        ));
    }
}
