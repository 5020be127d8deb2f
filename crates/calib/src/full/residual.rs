//! One frame prepared for the iteration, the parameter-dependent rotations, and a frame's
//! whitened residual and Jacobian at a parameter vector (the model of the module's
//! documentation).

use bytemuck::{Pod, Zeroable};
use nalgebra::{Cholesky, Matrix3, UnitQuaternion, Vector3};

use super::{Jac, Vec7};
use crate::CalibError;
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

/// The parameter-dependent rotations, shared by all frames.
pub(super) struct Chain {
    b: UnitQuaternion<f64>,
    n: UnitQuaternion<f64>,
    m: UnitQuaternion<f64>,
    jl_b: Matrix3<f64>,
    jl_m: Matrix3<f64>,
}

impl Chain {
    pub(super) fn new(p: &Vec7) -> Self {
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
pub(super) struct Evaluated {
    /// Raw residual, radians (camera components).
    pub(super) r: Vector3<f64>,
    /// `L^-1 r`.
    pub(super) rw: Vector3<f64>,
    /// `L^-1 dr/dp`, when asked for.
    pub(super) jw: Jac,
}

pub(super) fn evaluate(f: &Frame, c: &Chain, jacobian: bool) -> Option<Evaluated> {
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
pub(super) fn covariance_failure(f: &Frame) -> CalibError {
    CalibError::InvalidObservation {
        index: f.index as usize,
        frame_id: f.frame_id,
        field: "camera.cov",
        problem: "combined camera and tracker covariance is not positive definite".to_owned(),
    }
}
