//! The fit at the solution: one pass for the residuals, weights and the stacked Jacobian's
//! triangular factor, then the covariance, sigmas, correlations and the observability report.

use boresight_frames::ARCSEC_PER_RAD;
use boresight_frames::gimbal::Mounts;
use boresight_frames::misalignment::ChainErrors;
use nalgebra::Vector3;

use super::gauss_newton::Normal;
use super::observability::{diagnose, name_null_space, name_observable};
use super::qr::StackedR;
use super::residual::{Chain, Design, Frame, covariance_failure, evaluate};
use super::solver::{Solver, column_scales, rank_of};
use super::{
    CHAIN, FrameResidual, FullModelFit, FullModelParams, Jac, NULL_COMPONENT_TOLERANCE,
    ObservabilityReport, Params, Square, Verdict,
};
use crate::noise::{
    CovarianceMethod, NoiseModel, NoiseReport, Sandwich, sandwich_overrules, sigma_ratios,
};
use crate::store::Store;
use crate::terms::Layout;
use crate::{CalibError, CalibratedModel, DownWeighted};

/// Where the iteration ended.
pub(super) struct Solution {
    pub(super) p: Params,
    pub(super) scale: f64,
    pub(super) iterations: usize,
    pub(super) frames_total: usize,
    pub(super) frames_with_camera: usize,
    pub(super) frames_without_camera: Vec<u64>,
    /// The parameters the noise design was evaluated at.
    pub(super) design_p: Params,
    /// Where each parameter sits.
    pub(super) layout: Layout,
    /// The noise components the fit used (its `method` and `sandwich_ratio` are set here).
    pub(super) noise: NoiseReport,
}

pub(super) fn finish(
    mounts: &Mounts,
    frames: &mut Store<Frame>,
    distances: &mut Store<f64>,
    at: Solution,
    params: &FullModelParams,
    solver: &mut Solver,
    each: &mut dyn FnMut(FrameResidual, Option<DownWeighted>),
) -> Result<FullModelFit, CalibError> {
    let Solution {
        p,
        scale,
        iterations,
        frames_total,
        frames_with_camera,
        frames_without_camera,
        design_p,
        layout,
        mut noise,
    } = at;
    let n = layout.n;
    let design = Design {
        noise: noise.components,
        p: design_p,
    };
    let chain = Chain::new(&p, &design, &layout);
    let mut meat = Sandwich::new(n);
    let mut stacked = StackedR::new(n);
    // The normal matrix's diagonal gives the columns' scales of the decomposition.
    let mut normal = Normal::new(n);
    let mut jw = Jac::zeros(n);
    let mut frames_down_weighted = 0;
    let (mut chi2, mut used, mut sum_sq) = (0.0, 0usize, Vector3::zeros());
    let (mut outer, mut inner) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    let (mut fc, mut dc) = (frames.chunks()?, distances.chunks()?);
    while let (Some(fs), Some(ds)) = (fc.next_chunk()?, dc.next_chunk()?) {
        for (f, &weighing_distance) in fs.iter().zip(ds) {
            let e = evaluate(f, &chain, Some(&mut jw)).ok_or_else(|| covariance_failure(f))?;
            let w = params.robust.weight(weighing_distance, scale);
            let d = e.rw.norm();
            stacked.push(&(&jw * w.sqrt()));
            let down = params.robust.reason_for_weight(d, scale, w).map(|reason| {
                frames_down_weighted += 1;
                DownWeighted {
                    index: f.index as usize,
                    frame_id: f.frame_id,
                    reason,
                }
            });
            each(
                FrameResidual {
                    index: f.index as usize,
                    frame_id: f.frame_id,
                    time_s: f.time_s,
                    residual_arcsec: [0, 1, 2].map(|k| e.r[k] * ARCSEC_PER_RAD),
                    mahalanobis: d,
                    weight: w,
                },
                down,
            );
            if w > 0.0 {
                used += 1;
                chi2 += w * d * d;
                meat.add((jw.transpose() * e.rw * w).as_slice());
                normal.add(e.rw.as_slice(), jw.as_slice(), w);
                sum_sq += e.r.component_mul(&e.r);
                let (a, b) = (f.alpha, f.beta);
                outer = (outer.0.min(a), outer.1.max(a));
                inner = (inner.0.min(b), inner.1.max(b));
            }
        }
    }
    let columns = column_scales(&normal.normal);
    let (sv, v) = solver.decompose(&stacked.finish(), &columns)?;
    let rank = rank_of(&sv, params.rank_tolerance);
    let dof = (3 * used).saturating_sub(rank).max(1);
    let variance_factor = chi2 / dof as f64;
    let rms = [0, 1, 2].map(|k| (sum_sq[k] / used.max(1) as f64).sqrt() * ARCSEC_PER_RAD);

    // Pseudo-inverse covariance over the observable subspace, back in the parameters' units.
    let mut model_cov = Square::zeros(n, n);
    for (k, s) in sv.iter().enumerate().take(rank) {
        let vk = v.column(k).component_mul(&columns);
        model_cov += &vk * vk.transpose() / (s * s);
    }
    let estimable: Vec<bool> = (0..n)
        .map(|i| {
            let null: f64 = (rank..n).map(|k| v[(i, k)] * v[(i, k)]).sum();
            null.sqrt() < NULL_COMPONENT_TOLERANCE
        })
        .collect();
    let sandwich_cov = meat.covariance(&model_cov);
    noise.sandwich_ratio = sigma_ratios(&model_cov, &sandwich_cov, &estimable);
    let (method, cov) = match params.noise {
        NoiseModel::Stated => (
            CovarianceMethod::StatedScaled,
            &model_cov * variance_factor.max(1.0),
        ),
        NoiseModel::Components if sandwich_overrules(&noise.sandwich_ratio, used) => {
            (CovarianceMethod::Sandwich, sandwich_cov)
        }
        NoiseModel::Components => (CovarianceMethod::Components, model_cov),
    };
    noise.method = method;
    let sigmas: Vec<Option<f64>> = (0..n)
        .map(|i| estimable[i].then(|| cov[(i, i)].sqrt()))
        .collect();
    let full = rank == n;
    let covariance = full.then(|| {
        (0..n)
            .map(|i| (0..n).map(|j| cov[(i, j)]).collect())
            .collect()
    });
    let correlations = full.then(|| {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt())
                    .collect()
            })
            .collect()
    });

    let top = sv[0];
    let relative = sv
        .iter()
        .map(|s| if top > 0.0 { s / top } else { 0.0 })
        .collect();
    let outer_span = (outer.1 - outer.0).max(0.0);
    let inner_span = (inner.1 - inner.0).max(0.0);
    let names = params.terms.names();
    let unobservable = name_null_space(&v, rank, &names);
    let observable = name_observable(&v, rank, &columns, &cov, &names);
    let diagnosis = diagnose(rank, n, outer_span, inner_span);
    let observability = ObservabilityReport {
        verdict: if full {
            Verdict::Full
        } else {
            Verdict::Deficient
        },
        condition_number: if rank > 0 {
            top / sv[rank - 1]
        } else {
            f64::INFINITY
        },
        singular_values: sv,
        relative_singular_values: relative,
        rank_tolerance: params.rank_tolerance,
        rank,
        outer_span,
        inner_span,
        unobservable,
        observable,
        estimable,
        diagnosis,
    };
    let mut chain_p = [0.0; CHAIN];
    chain_p.copy_from_slice(&p.as_slice()[..CHAIN]);
    Ok(FullModelFit {
        model: CalibratedModel {
            mounts: *mounts,
            chain: ChainErrors::from_parameters(&chain_p),
            terms: params.terms,
            values: layout.values(p.as_slice()),
        },
        names,
        units: params.terms.units(),
        sigmas,
        covariance,
        correlations,
        variance_factor,
        noise,
        robust_scale: scale,
        rms_residual_arcsec: rms,
        residuals: Vec::new(),
        down_weighted: Vec::new(),
        frames_total,
        frames_with_camera,
        frames_without_camera,
        frames_used: used,
        frames_down_weighted,
        observability,
        iterations,
    })
}
