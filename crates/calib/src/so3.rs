//! Small SO(3) helpers on nalgebra types: axis rotations, the logarithm, and the Jacobians of
//! the exponential map used by the full model's Gauss-Newton steps.
//!
//! Conventions: `exp(phi + d) = exp(J_l(phi) d) exp(phi)` to first order (left Jacobian), and
//! `log(exp(r) exp(w)) = r + J_r^-1(r) w` to first order (inverse right Jacobian).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The rotation about x by `t`.
pub(crate) fn about_x(t: f64) -> UnitQuaternion<f64> {
    let (s, c) = (0.5 * t).sin_cos();
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(c, s, 0.0, 0.0))
}

/// The rotation about y by `t`.
pub(crate) fn about_y(t: f64) -> UnitQuaternion<f64> {
    let (s, c) = (0.5 * t).sin_cos();
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(c, 0.0, s, 0.0))
}

/// The rotation about z by `t`.
pub(crate) fn about_z(t: f64) -> UnitQuaternion<f64> {
    let (s, c) = (0.5 * t).sin_cos();
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(c, 0.0, 0.0, s))
}

/// The rotation vector (angle in `[0, pi]`) of `q`: the frames crate's log map.
pub(crate) use boresight_frames::log_map as log;

/// The cross-product matrix `[v]x`.
pub(crate) fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The left Jacobian `J_l(phi) = I + (1 - cos t)/t^2 [phi]x + (t - sin t)/t^3 [phi]x^2`.
pub(crate) fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let (a, b) = if t2 < 1e-8 {
        // Taylor series; the next terms are below 1e-17 at t^2 = 1e-8.
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let h = hat(phi);
    Matrix3::identity() + h * a + h * h * b
}

/// The inverse right Jacobian
/// `J_r^-1(r) = I + [r]x / 2 + (1/t^2 - (1 + cos t) / (2 t sin t)) [r]x^2`.
pub(crate) fn inverse_right_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = r.norm_squared();
    let c = if t2 < 1e-8 {
        // Taylor series 1/12 + t^2/720; the next term is below 1e-19 at t^2 = 1e-8.
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    let h = hat(r);
    Matrix3::identity() + h * 0.5 + h * h * c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(v: Vector3<f64>) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(v)
    }

    #[test]
    fn axis_rotations_match_nalgebra() {
        for t in [-2.0, -0.3, 0.0, 0.7, 3.0] {
            // Same half-angle sin/cos: 1e-15.
            assert!(
                about_x(t).angle_to(&UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t))
                    < 1e-15
            );
            assert!(
                about_y(t).angle_to(&UnitQuaternion::from_axis_angle(&Vector3::y_axis(), t))
                    < 1e-15
            );
            assert!(
                about_z(t).angle_to(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t))
                    < 1e-15
            );
        }
    }

    #[test]
    fn log_inverts_exp() {
        for v in [
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(1e-9, 2e-9, 0.0),
            Vector3::new(0.0, 3.0, 0.0),
        ] {
            // Rotation vectors below pi round-trip to 1e-14.
            assert!((log(&exp(v)) - v).norm() < 1e-14);
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let h = 1e-7;
        for phi in [
            Vector3::new(0.4, -0.3, 0.2),
            Vector3::new(1e-6, 0.0, -2e-6),
            Vector3::new(0.0, 0.0, 0.02),
        ] {
            let jl = left_jacobian(&phi);
            let jri = inverse_right_jacobian(&phi);
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                // exp(phi + d) exp(phi)^-1 = exp(J_l d).
                let left = log(&(exp(phi + d) * exp(phi).inverse())) / h;
                // log(exp(phi) exp(d)) - phi = J_r^-1 d.
                let right = (log(&(exp(phi) * exp(d))) - phi) / h;
                // Forward differences with h = 1e-7: truncation ~h, rounding ~1e-16/h: 1e-6.
                assert!((left - jl.column(k)).norm() < 1e-6, "J_l {phi} {k}");
                assert!((right - jri.column(k)).norm() < 1e-6, "J_r^-1 {phi} {k}");
            }
        }
    }
    #[test]
    fn the_small_angle_series_are_the_jacobians_to_rounding() {
        // Oracle: the Taylor series one term longer than the code's (the terms left out are
        // below 1e-19 relative), on rotation vectors of 1e-9 to just under 1e-4 rad (t^2 just
        // under the 1e-8 switch). Each Jacobian is I + a [v]x + b [v]x^2 ([v]x antisymmetric,
        // [v]x^2 symmetric), so an off-diagonal pair gives a = (J - J^T)_ij / (2 [v]x_ij) and
        // b = (J + J^T)_ij / (2 v_i v_j). Tolerances: a to 1e-12 relative; b to 2e-15 / t,
        // the rounding of J_ij (an ulp of a t) over b's share of it (b t^2): 2e-11 at 1e-4,
        // where the series' t^2 terms are 1e-9 of b. The closed forms at these angles are off
        // by 1e-16 / t^2 (1 - cos t cancels): 1e-8 to 1e2 relative.
        let coefficients = |j: Matrix3<f64>, v: &Vector3<f64>| {
            let h = hat(v);
            let (i, k) = (0, 1);
            let a = (j[(i, k)] - j[(k, i)]) / (2.0 * h[(i, k)]);
            let b = (j[(i, k)] + j[(k, i)]) / (2.0 * v[i] * v[k]);
            (a, b)
        };
        let close =
            |got: f64, want: f64, tolerance: f64| (got - want).abs() <= tolerance * want.abs();
        for t in [1e-9, 1e-6, 3e-5, 0.99e-4] {
            let v = Vector3::new(0.6, -0.48, 0.64) * t;
            let t2 = v.norm_squared();
            let (a, b) = coefficients(left_jacobian(&v), &v);
            let (a_want, b_want) = (
                0.5 - t2 / 24.0 + t2 * t2 / 720.0,
                1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
            );
            assert!(
                close(a, a_want, 1e-12) && close(b, b_want, 2e-15 / t),
                "J_l at {t}: {a} {b}"
            );
            let (half, c) = coefficients(inverse_right_jacobian(&v), &v);
            let c_want = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
            assert!(
                close(half, 0.5, 1e-12) && close(c, c_want, 2e-15 / t),
                "J_r^-1 at {t}: {half} {c}"
            );
        }
    }
}
