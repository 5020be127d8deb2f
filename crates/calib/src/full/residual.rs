//! One frame prepared for the iteration, the parameter-dependent rotations, and a frame's
//! whitened residual and Jacobian at a parameter vector (the model of the module's
//! documentation).

use bytemuck::{Pod, Zeroable};
use nalgebra::{Cholesky, Matrix3, UnitQuaternion, Vector3};

use super::{Jac, Vec7};
use crate::CalibError;
use crate::noise::{FrameNoise, NoiseComponents};
use crate::so3::{about_z, inverse_right_jacobian, left_jacobian, log};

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
}

/// The noise model a Gauss-Newton run weighs with: the components, and the parameters at
/// which the frames' noise design (the tracker covariance mapped into the camera, the jitter
/// axes) is evaluated. Fixed during a run, so that each run is a least-squares problem with
/// fixed weights; the fit moves it between runs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Design {
    pub(super) noise: NoiseComponents,
    pub(super) p: Vec7,
}

/// The parameter-dependent rotations, shared by all frames.
pub(super) struct Chain {
    b: UnitQuaternion<f64>,
    n: UnitQuaternion<f64>,
    m: UnitQuaternion<f64>,
    jl_b: Matrix3<f64>,
    jl_m: Matrix3<f64>,
    noise: NoiseComponents,
    design_b: UnitQuaternion<f64>,
    design_n: UnitQuaternion<f64>,
    design_m: UnitQuaternion<f64>,
}

fn rotations(
    p: &Vec7,
) -> (
    UnitQuaternion<f64>,
    UnitQuaternion<f64>,
    UnitQuaternion<f64>,
) {
    (
        UnitQuaternion::from_scaled_axis(Vector3::new(p[0], p[1], p[2])),
        about_z(p[3]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[4], p[5], p[6])),
    )
}

impl Chain {
    /// The rotations of `p`, weighed with `design`.
    pub(super) fn new(p: &Vec7, design: &Design) -> Self {
        let (b, n, m) = rotations(p);
        let (design_b, design_n, design_m) = rotations(&design.p);
        Self {
            b,
            n,
            m,
            jl_b: left_jacobian(&Vector3::new(p[0], p[1], p[2])),
            jl_m: left_jacobian(&Vector3::new(p[4], p[5], p[6])),
            noise: design.noise,
            design_b,
            design_n,
            design_m,
        }
    }
}

/// A frame evaluated at a parameter vector: whitened residual and Jacobian.
pub(super) struct Evaluated {
    /// Raw residual, radians (camera components).
    pub(super) r: Vector3<f64>,
    /// `L^-1 r`.
    pub(super) rw: Vector3<f64>,
    /// `L^-1 dr/dp`, when asked for.
    pub(super) jw: Jac,
    /// The frame's noise design at `p` (for the variance components).
    pub(super) noise: FrameNoise,
}

pub(super) fn evaluate(f: &Frame, c: &Chain, jacobian: bool) -> Option<Evaluated> {
    let mc4 = c.m * f.c4;
    let p = mc4 * c.n * f.c3;
    let g = p * c.b;
    let e = f.a4 * (g * f.a2).inverse();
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
    Some(Evaluated { r, rw, jw, noise })
}

/// The full model's input, given one observation at a time: each is validated and prepared
/// (312 bytes a frame with a camera solution, 8 for the id of one without) in a [`Storage`];
pub(super) fn covariance_failure(f: &Frame) -> CalibError {
    CalibError::InvalidObservation {
        index: f.index as usize,
        frame_id: f.frame_id,
        field: "camera.cov",
        problem: "combined camera, tracker and jitter covariance is not positive definite"
            .to_owned(),
    }
}
