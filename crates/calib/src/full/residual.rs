//! One frame prepared for the iteration, the parameter-dependent rotations, and a frame's
//! whitened residual and Jacobian at a parameter vector (the model of the module's
//! documentation).

use bytemuck::{Pod, Zeroable};
use nalgebra::{Cholesky, Matrix3, UnitQuaternion, Vector3};

use super::{CHAIN, Jac, Params};
use crate::CalibError;
use crate::noise::{FrameNoise, NoiseComponents};
use crate::so3::{about_x, about_y, about_z, inverse_right_jacobian, left_jacobian, log};
use crate::terms::{Layout, TermValues, encoder_error, harmonic_factors};

#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C)]
pub(super) struct Frame {
    pub(super) index: u64,
    pub(super) frame_id: u64,
    pub(super) time_s: f64,
    /// `A2 = C2 C1 A0`.
    pub(super) a2: UnitQuaternion<f64>,
    /// Encoder angles, radians.
    pub(super) alpha: f64,
    pub(super) beta: f64,
    pub(super) c3: UnitQuaternion<f64>,
    pub(super) c4: UnitQuaternion<f64>,
    pub(super) a4: UnitQuaternion<f64>,
    pub(super) cov_camera: Matrix3<f64>,
    /// The tracker covariance in gimbal-base components, `C21 C_trk C21^T`.
    pub(super) cov_tracker_base: Matrix3<f64>,
    /// The tracker's body rate in gimbal-base components, `C21 omega`, rad/s (zero without
    /// motion).
    pub(super) omega_base: Vector3<f64>,
    /// Encoder rates, rad/s (zero without motion).
    pub(super) alpha_rate: f64,
    pub(super) beta_rate: f64,
}

/// The noise model a Gauss-Newton run weighs with: the components, and the parameters at
/// which the frames' noise design (the tracker covariance mapped into the camera, the jitter
/// axes) is evaluated. Fixed during a run, so that each run is a least-squares problem with
/// fixed weights; the fit moves it between runs.
#[derive(Debug, Clone)]
pub(super) struct Design {
    pub(super) noise: NoiseComponents,
    pub(super) p: Params,
}

/// The rotations of seven chain parameters and their left Jacobians.
struct Rotations {
    b: UnitQuaternion<f64>,
    n: UnitQuaternion<f64>,
    m: UnitQuaternion<f64>,
    jl_b: Matrix3<f64>,
    jl_m: Matrix3<f64>,
}

impl Rotations {
    fn new(p: &[f64]) -> Self {
        let b = Vector3::new(p[0], p[1], p[2]);
        let m = Vector3::new(p[4], p[5], p[6]);
        Self {
            b: UnitQuaternion::from_scaled_axis(b),
            n: about_z(p[3]),
            m: UnitQuaternion::from_scaled_axis(m),
            jl_b: left_jacobian(&b),
            jl_m: left_jacobian(&m),
        }
    }
}

/// The parameter-dependent part of the model, shared by all frames.
pub(super) struct Chain {
    layout: Layout,
    p: Vec<f64>,
    values: TermValues,
    /// The chain's rotations when they do not depend on the frame's time.
    fixed: Option<Rotations>,
    noise: NoiseComponents,
    design_b: UnitQuaternion<f64>,
    design_n: UnitQuaternion<f64>,
    design_m: UnitQuaternion<f64>,
}

impl Chain {
    /// The model at `p` (laid out by `layout`), weighed with `design`.
    pub(super) fn new(p: &Params, design: &Design, layout: &Layout) -> Self {
        let p: Vec<f64> = p.iter().copied().collect();
        let design_rotations = Rotations::new(&design.p.as_slice()[..CHAIN]);
        Self {
            layout: *layout,
            values: layout.values(&p),
            fixed: layout
                .breathing
                .is_none()
                .then(|| Rotations::new(&p[..CHAIN])),
            p,
            noise: design.noise,
            design_b: design_rotations.b,
            design_n: design_rotations.n,
            design_m: design_rotations.m,
        }
    }
}

/// A frame evaluated at a parameter vector: its residual, whitened residual and noise design.
pub(super) struct Evaluated {
    /// Raw residual, radians (camera components).
    pub(super) r: Vector3<f64>,
    /// `L^-1 r`.
    pub(super) rw: Vector3<f64>,
    /// The frame's noise design at `p` (for the variance components).
    pub(super) noise: FrameNoise,
}

/// Evaluates frame `f` under `c`; with `jacobian`, also writes `L^-1 dr/dp` into it (3 x
/// parameters). `None` when the frame's covariance is not positive definite.
pub(super) fn evaluate(f: &Frame, c: &Chain, jacobian: Option<&mut Jac>) -> Option<Evaluated> {
    let at_time;
    let rot = match &c.fixed {
        Some(r) => r,
        None => {
            at_time = Rotations::new(&c.layout.chain_at(&c.p, f.time_s));
            &at_time
        }
    };
    let v = &c.values;
    let (s_c, s_t) = v.shifts();
    let [ko, ki] = v.encoder_scale;
    let [ao, bo, ai, bi] = v.once_per_rev;
    let alpha = f.alpha + f.alpha_rate * s_c + encoder_error(ko, ao, bo, f.alpha);
    let beta = f.beta + f.beta_rate * s_c + encoder_error(ki, ai, bi, f.beta);
    let c3 = if alpha == f.alpha {
        f.c3
    } else {
        about_y(alpha)
    };
    let c4 = if beta == f.beta { f.c4 } else { about_x(beta) };
    let a2 = if s_t == 0.0 {
        f.a2
    } else {
        UnitQuaternion::from_scaled_axis(-f.omega_base * s_t) * f.a2
    };
    let mc4 = rot.m * c4;
    let mc4n = mc4 * rot.n;
    let pn = mc4n * c3;
    let g = pn * rot.b;
    let e = f.a4 * (g * a2).inverse();
    let r = log(&e);
    // The noise design at the design parameters: jitter on the outer angle turns the camera
    // about `M C4 N e_y`, on the inner about `M e_x` (see `crate::noise`).
    let design_mc4n = c.design_m * f.c4 * c.design_n;
    let rg = (design_mc4n * f.c3 * c.design_b)
        .to_rotation_matrix()
        .into_inner();
    let noise = FrameNoise {
        camera: f.cov_camera,
        tracker: rg * f.cov_tracker_base * rg.transpose(),
        outer: design_mc4n * Vector3::y(),
        inner: c.design_m * Vector3::x(),
    };
    let cov = c.noise.covariance(&noise);
    let chol = Cholesky::new(cov)?;
    let l = chol.l();
    let rw = l.solve_lower_triangular(&r)?;
    if let Some(j) = jacobian {
        jacobian_into(j, f, c, rot, &r, [&pn, &mc4, &mc4n, &g]);
        if !l.solve_lower_triangular_mut(j) {
            return None;
        }
    }
    Some(Evaluated { r, rw, noise })
}

/// `dr/dp` of the module's documentation and [`crate::terms`]: each column is `-J_r^-1(r) w`
/// for the left perturbation `w` of the predicted camera that the parameter makes.
fn jacobian_into(
    j: &mut Jac,
    f: &Frame,
    c: &Chain,
    rot: &Rotations,
    r: &Vector3<f64>,
    [pn, mc4, mc4n, g]: [&UnitQuaternion<f64>; 4],
) {
    let layout = &c.layout;
    if j.ncols() != layout.n {
        *j = Jac::zeros(layout.n);
    }
    let jri = -inverse_right_jacobian(r);
    let rp = pn.to_rotation_matrix().into_inner();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(jri * rp * rot.jl_b));
    j.fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&(jri * (mc4 * Vector3::z())));
    j.fixed_view_mut::<3, 3>(0, 4).copy_from(&(jri * rot.jl_m));
    // An encoder angle's change turns the camera about these axes.
    let w_outer = jri * (mc4n * Vector3::y());
    let w_inner = jri * (rot.m * Vector3::x());
    let mut set = |col: usize, w: Vector3<f64>| j.fixed_view_mut::<3, 1>(0, col).copy_from(&w);
    if let Some(i) = layout.scale {
        set(i, w_outer * f.alpha);
        set(i + 1, w_inner * f.beta);
    }
    if let Some(i) = layout.once_per_rev {
        let (so, co) = f.alpha.sin_cos();
        let (si, ci) = f.beta.sin_cos();
        set(i, w_outer * co);
        set(i + 1, w_outer * so);
        set(i + 2, w_inner * ci);
        set(i + 3, w_inner * si);
    }
    // The tracker turning by `-omega s` turns the predicted camera by `-R_G omega s`.
    let w_tracker = jri * (g * f.omega_base);
    if let Some(i) = layout.camera_dt {
        set(
            i,
            w_outer * f.alpha_rate + w_inner * f.beta_rate - w_tracker,
        );
    }
    if let Some(i) = layout.tracker_dt {
        set(i, w_tracker);
    }
    if let Some((start, b)) = &layout.breathing {
        let factors = harmonic_factors(b, f.time_s);
        for (row, fr) in factors.iter().enumerate().take(2 * b.harmonics) {
            for k in 0..CHAIN {
                let col = j.column(k) * *fr;
                j.column_mut(start + CHAIN * row + k).copy_from(&col);
            }
        }
    }
}

/// The error of a frame whose combined covariance is not positive definite.
pub(super) fn covariance_failure(f: &Frame) -> CalibError {
    CalibError::InvalidObservation {
        index: f.index as usize,
        frame_id: f.frame_id,
        field: "camera.cov",
        problem: "combined camera, tracker and jitter covariance is not positive definite"
            .to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terms::{Breathing, ModelTerms};
    use rand::{RngExt, SeedableRng};

    fn random_quaternion(rng: &mut rand_chacha::ChaCha8Rng) -> UnitQuaternion<f64> {
        let v = Vector3::from_fn(|_, _| rng.random::<f64>() - 0.5) * 4.0;
        UnitQuaternion::from_scaled_axis(v)
    }

    /// Every column of the whitened Jacobian, chain and terms, against central differences
    /// of the whitened residual (the noise design fixed, as in a Gauss-Newton run), on random
    /// frames and parameters: agreement to 1e-6 of the column's size.
    #[test]
    fn every_jacobian_column_matches_finite_differences() {
        let terms = ModelTerms {
            encoder_scale: true,
            encoder_once_per_rev: true,
            camera_time_offset: true,
            tracker_time_offset: true,
            breathing: Some(Breathing {
                period_s: 5400.0,
                phase_epoch_s: 100.0,
                harmonics: 2,
            }),
        };
        let layout = terms.layout();
        let units = terms.units();
        let n = layout.n;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..20 {
            let (alpha, beta) = (
                rng.random::<f64>() * 6.0 - 3.0,
                rng.random::<f64>() * 3.0 - 1.5,
            );
            let a2 = random_quaternion(&mut rng);
            let a4 = UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.02, 0.015))
                * about_x(beta)
                * about_y(alpha)
                * a2;
            let f = Frame {
                index: 0,
                frame_id: 0,
                time_s: rng.random::<f64>() * 20_000.0,
                a2,
                alpha,
                beta,
                c3: about_y(alpha),
                c4: about_x(beta),
                a4,
                cov_camera: Matrix3::from_diagonal(&Vector3::new(1e-11, 2e-11, 1e-9)),
                cov_tracker_base: Matrix3::from_diagonal(&Vector3::new(3e-11, 1e-11, 5e-10)),
                omega_base: Vector3::from_fn(|_, _| rng.random::<f64>() - 0.5) * 0.02,
                alpha_rate: rng.random::<f64>() * 0.04 - 0.02,
                beta_rate: rng.random::<f64>() * 0.04 - 0.02,
            };
            let p = Params::from_fn(n, |i, _| {
                let scale = match units[i] {
                    crate::ParameterUnit::Radian => 1e-3,
                    crate::ParameterUnit::Second => 0.05,
                    crate::ParameterUnit::Ratio => 1e-4,
                };
                scale * (rng.random::<f64>() - 0.5)
            });
            let design = Design {
                noise: NoiseComponents::STATED,
                p: Params::zeros(n),
            };
            let mut jw = Jac::zeros(n);
            evaluate(&f, &Chain::new(&p, &design, &layout), Some(&mut jw)).unwrap();
            for k in 0..n {
                let h = match units[k] {
                    crate::ParameterUnit::Radian => 1e-6,
                    crate::ParameterUnit::Second => 1e-4,
                    crate::ParameterUnit::Ratio => 1e-6,
                };
                let at = |d: f64| {
                    let mut q = p.clone();
                    q[k] += d;
                    evaluate(&f, &Chain::new(&q, &design, &layout), None)
                        .unwrap()
                        .rw
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                let col = jw.column(k);
                let size = col.norm().max(1e-3 * jw.norm() / (n as f64).sqrt());
                assert!(
                    (fd - col).norm() <= 1e-6 * size,
                    "column {k} ({}): analytic {:?}, differences {fd:?}",
                    terms.names()[k],
                    col.iter().collect::<Vec<_>>()
                );
            }
        }
    }
}
