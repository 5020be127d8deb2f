//! The weighted, robust Gauss-Newton iteration ([`FullModelInput::fit`]): reweighting, the
//! normal equations (from a cache of the evaluations when it fits in memory), the step and its
//! halving.

use nalgebra::{SMatrix, Vector3};

use super::covariance::{Solution, finish};
use super::residual::{Chain, Design, Frame, covariance_failure, evaluate};
use super::solver::Solver;
use super::{ESTIMATOR, FullModelFit, FullModelInput, FullModelParams, Jac, P, Vec7};
use crate::noise::{
    ComponentSums, CovarianceMethod, MAX_COMPONENT_ITERATIONS, NoiseComponents, NoiseModel,
    NoiseReport,
};
use crate::robust::{median_of_store, scale_of_median};
use crate::store::{PerFrame, Store};
use crate::{CalibError, RobustParams};

/// Weighted cost at `p`, the weights of the distances in `distances` under `scale`; `None`
/// when a covariance fails.
fn cost(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    p: &Vec7,
    design: &Design,
    robust: &RobustParams,
    scale: f64,
) -> Result<Option<f64>, CalibError> {
    let chain = Chain::new(p, design);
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
    design: &Design,
    limit: usize,
    scratch: &mut Vec<i64>,
) -> Result<f64, CalibError> {
    let chain = Chain::new(p, design);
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
    design: &Design,
    robust: &RobustParams,
    scale: f64,
) -> Result<Normal, CalibError> {
    let chain = Chain::new(p, design);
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
        let mut solver = Solver::new();
        let mut scratch = Vec::new();
        let cache_fits = self
            .storage
            .holds(usable.saturating_mul(std::mem::size_of::<Cached>()));
        let mut state = Iterate {
            p: Vec7::from_row_slice(&initial),
            scale: 1.0,
            iterations: 0,
        };
        let mut design = Design {
            noise: NoiseComponents::STATED,
            p: state.p,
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
                params,
                cache_fits,
                limit,
                &mut scratch,
                &mut solver,
            )?;
            let moved = (state.p - design.p).amax();
            let next = match params.noise {
                NoiseModel::Stated => design.noise,
                NoiseModel::Components => {
                    // Helmert's step from the residuals of the frames with a weight.
                    let chain = Chain::new(&state.p, &design);
                    let mut sums = ComponentSums::new();
                    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
                    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
                        for (f, &d) in fs.iter().zip(ds) {
                            if params.robust.weight(d, state.scale) > 0.0 {
                                let e = evaluate(f, &chain, false)
                                    .ok_or_else(|| covariance_failure(f))?;
                                sums.add(&e.noise, &design.noise, &e.r)
                                    .ok_or_else(|| covariance_failure(f))?;
                            }
                        }
                    }
                    let (next, next_held) = sums.solve(P);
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
                p: state.p,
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
            per_frame,
        )
    }
}

/// The noise design is settled when the solution moved less than this from the parameters it
/// was evaluated at, radians.
const DESIGN_TOLERANCE: f64 = 1e-9;

/// Where one Gauss-Newton run ended.
struct Iterate {
    p: Vec7,
    scale: f64,
    iterations: usize,
}

/// The robust Gauss-Newton iteration from `p` at fixed noise components. `distances` holds
/// the frames' distances at the last reweighting on return.
#[allow(clippy::too_many_arguments)]
fn gauss_newton(
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    mut p: Vec7,
    design: &Design,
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
    let mut cache = Vec::new();
    while iterations < params.max_iterations {
        iterations += 1;
        // The weights are recomputed in the first `reweight_iterations` iterations, and
        // then stay those of the last of them.
        let state = if iterations > params.reweight_iterations {
            normal_equations(frames, distances, &p, design, &params.robust, scale)?
        } else if cache_fits {
            let cached = Some(&mut cache);
            scale = reweigh(frames, distances, cached, &p, design, limit, scratch)?;
            normal_from_cache(&cache, distances, &params.robust, scale)?
        } else {
            scale = reweigh(frames, distances, None, &p, design, limit, scratch)?;
            normal_equations(frames, distances, &p, design, &params.robust, scale)?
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
                match cost(
                    frames,
                    distances,
                    &(p + step),
                    design,
                    &params.robust,
                    scale,
                )? {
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
        scale = reweigh(frames, distances, None, &p, design, limit, scratch)?;
    }
    Ok(Iterate {
        p,
        scale,
        iterations,
    })
}
