//! The centroid noise of one camera, found from many of its frames, and the two-pass
//! identification of a batch of frames that uses it.
//!
//! One frame of a few stars cannot tell its own noise: four stars leave 5 degrees of freedom,
//! so its chi-square per degree of freedom is below a third of its mean in 1 frame in 30, and
//! a triangle's residuals hide every error that rotates or shifts its three points. The
//! frames of one file come from one camera and share its centroid noise, so [`NoisePool`]
//! pools the residual chi-square of every frame identified from four or more verified stars
//! (thousands of degrees of freedom) and [`identify_batch`] identifies every frame again
//! with the pooled noise as its given sigma: the gates, the first searched level and the
//! covariance of every frame, three-star frames included, then rest on the measured noise
//! and not on an assumed one (issue 18: at 0.5 px given 0.1 px, 2.7 % of the solved frames
//! had a boresight error over 3 sigma).

use std::time::Instant;

use super::solver::chi2_quantile;
use super::{Basis, Identification, MeasuredStar, Prior, Solver, SolverParams, VerifiedTriangle};
use crate::StarIdError;
use crate::database::Database;

#[cfg(test)]
mod tests;

/// The fewest pooled degrees of freedom for an estimate (the 95 % upper bound is then within
/// 17 % of the noise); below, frames keep the noise they were given.
pub const MIN_POOL_DOF: f64 = 100.0;

/// The standard normal quantile of the trimming: a frame whose chi-square is above its
/// 99.9 % quantile at the pooled noise is left out (a wrong match, a double star, a blend).
const TRIM_Z: f64 = 3.09;

/// Residual chi-squares of identified frames, relative to the sigmas their stars were given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NoisePool {
    /// `(chi2, dof)` of each frame added.
    frames: Vec<(f64, f64)>,
}

/// The noise pooled from a [`NoisePool`], as a factor on the sigmas the stars were given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PooledNoise {
    /// The point estimate of `noise / given sigma` (the root of the kept frames' chi-square
    /// over their degrees of freedom).
    pub estimate: f64,
    /// Its upper 95 % bound: the factor [`identify_batch`] applies to every star's sigma.
    pub scale: f64,
    /// Degrees of freedom of the kept frames.
    pub dof: f64,
    /// Frames kept.
    pub frames: usize,
    /// Frames left out by the trimming (chi-square above its 99.9 % quantile).
    pub trimmed: usize,
}

impl NoisePool {
    /// An empty pool.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the residuals of `id` when its stars are identified (solved or undetermined)
    /// from a verified hypothesis with at least four matched stars; returns whether it did.
    pub fn add(&mut self, id: &Identification) -> bool {
        let Some(s) = id.identified() else {
            return false;
        };
        let n = s.matched.len();
        if s.basis != Basis::Verified || n < 4 || !s.residual_chi2.is_finite() {
            return false;
        }
        self.frames.push((s.residual_chi2, (2 * n - 3) as f64));
        true
    }

    /// Adds the frames of `other` (a pool filled on another thread, say): the pool of both is
    /// the pool of all their frames, whatever the order.
    pub fn merge(&mut self, other: &NoisePool) {
        self.frames.extend_from_slice(&other.frames);
    }

    /// Frames added.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was added.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The pooled noise, or `None` below [`MIN_POOL_DOF`] degrees of freedom (before or
    /// after trimming).
    ///
    /// A robust start (the median of each frame's chi-square over its distribution's median)
    /// then two trimmed pools: frames whose chi-square exceeds its 99.9 % quantile at the
    /// current estimate are left out, the rest summed.
    pub fn estimate(&self) -> Option<PooledNoise> {
        let total: f64 = self.frames.iter().map(|f| f.1).sum();
        if total < MIN_POOL_DOF {
            return None;
        }
        let mut ratios: Vec<f64> = self
            .frames
            .iter()
            .map(|&(chi2, dof)| chi2 / chi2_quantile(dof, 0.0))
            .collect();
        ratios.sort_by(f64::total_cmp);
        let mut s2 = ratios[ratios.len() / 2];
        let mut kept = (0.0, 0.0, 0usize);
        for _ in 0..2 {
            kept = self
                .frames
                .iter()
                .filter(|&&(chi2, dof)| chi2 <= chi2_quantile(dof, TRIM_Z) * s2)
                .fold((0.0, 0.0, 0usize), |(c, d, k), &(chi2, dof)| {
                    (c + chi2, d + dof, k + 1)
                });
            if kept.1 < MIN_POOL_DOF || kept.0 <= 0.0 {
                return None;
            }
            s2 = kept.0 / kept.1;
        }
        let (chi2, dof, frames) = kept;
        Some(PooledNoise {
            estimate: (chi2 / dof).sqrt(),
            scale: (chi2 / chi2_quantile(dof, -1.645)).sqrt(),
            dof,
            frames,
            trimmed: self.frames.len() - frames,
        })
    }
}

impl PooledNoise {
    /// The solver parameters of the second pass from those of the first: the noise known, and
    /// the searched levels up to the same largest absolute noise (`max_noise_scale` divided
    /// by [`PooledNoise::scale`], at least 1).
    pub fn second_pass(&self, params: SolverParams) -> SolverParams {
        SolverParams {
            max_noise_scale: (params.max_noise_scale / self.scale).max(1.0),
            noise_known: true,
            ..params
        }
    }
}

/// `stars` with every sigma multiplied by `factor`, into `out` (cleared first): the stars of
/// a frame as the second pass gives them to the solver (`factor` [`PooledNoise::scale`]).
pub fn scale_sigmas(stars: &[MeasuredStar], factor: f64, out: &mut Vec<MeasuredStar>) {
    out.clear();
    out.extend(stars.iter().map(|s| MeasuredStar {
        sigma_rad: s.sigma_rad * factor,
        ..*s
    }));
}

/// One frame of a batch: its stars (sigmas as assumed) and its prior, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchFrame {
    /// The measured stars, with the sigmas of the assumed centroid noise.
    pub stars: Vec<MeasuredStar>,
    /// The prior attitude cone, if any.
    pub prior: Option<Prior>,
}

/// What [`identify_batch`] found.
#[derive(Debug, Clone)]
pub struct BatchResult {
    /// One identification per frame, in order: the second pass's when the noise was pooled.
    pub identifications: Vec<Identification>,
    /// Seconds of identification per frame (both passes).
    pub seconds: Vec<f64>,
    /// The pooled noise the second pass used (`None`: too few degrees of freedom, or pooling
    /// off; the identifications are then the first pass's).
    pub pooled: Option<PooledNoise>,
}

/// A frame's input refused by the solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("frame {frame}: {source}")]
pub struct BatchError {
    /// Index of the frame in the batch.
    pub frame: usize,
    /// Why.
    #[source]
    pub source: StarIdError,
}

/// Identifies every frame of `frames` (one camera) with `params`, then, when `pool` is set
/// and the identified frames give at least [`MIN_POOL_DOF`] degrees of freedom, pools their
/// noise ([`NoisePool`]) and identifies every frame again with each star's sigma multiplied
/// by the pooled factor's upper 95 % bound ([`PooledNoise::second_pass`]).
pub fn identify_batch(
    db: &Database,
    params: SolverParams,
    frames: &[BatchFrame],
    pool: bool,
) -> Result<BatchResult, BatchError> {
    let (mut identifications, mut seconds) = identify_pass(db, params, frames, 1.0, &[])?;
    let mut noise = NoisePool::new();
    for id in &identifications {
        noise.add(id);
    }
    let pooled = if pool { noise.estimate() } else { None };
    if let Some(pooled) = pooled {
        let first: Vec<Option<VerifiedTriangle>> = identifications
            .iter()
            .map(|id| id.diagnostics.verified)
            .collect();
        let (again, more) =
            identify_pass(db, pooled.second_pass(params), frames, pooled.scale, &first)?;
        identifications = again;
        for (t, dt) in seconds.iter_mut().zip(more) {
            *t += dt;
        }
    }
    Ok(BatchResult {
        identifications,
        seconds,
        pooled,
    })
}

/// One pass over `frames` with every star's sigma multiplied by `factor`, each frame's
/// triangle of `first` (the first pass's verified answers; empty in the first pass) tried
/// first ([`Solver::identify_from`]): the identifications and the seconds each took.
fn identify_pass(
    db: &Database,
    params: SolverParams,
    frames: &[BatchFrame],
    factor: f64,
    first: &[Option<VerifiedTriangle>],
) -> Result<(Vec<Identification>, Vec<f64>), BatchError> {
    let mut solver = Solver::new(db, params).map_err(|source| BatchError { frame: 0, source })?;
    let mut identifications = Vec::with_capacity(frames.len());
    let mut seconds = Vec::with_capacity(frames.len());
    let mut scaled = Vec::new();
    for (frame, f) in frames.iter().enumerate() {
        scale_sigmas(&f.stars, factor, &mut scaled);
        let start = Instant::now();
        let id = solver
            .identify_from(
                &scaled,
                f.prior.as_ref(),
                first.get(frame).and_then(Option::as_ref),
            )
            .map_err(|source| BatchError { frame, source })?;
        seconds.push(start.elapsed().as_secs_f64());
        identifications.push(id);
    }
    Ok((identifications, seconds))
}
