//! QUEST (Shuster) with the method of sequential rotations: the characteristic polynomial's
//! largest root by Newton-Raphson, its refinement, and the quaternion from the adjugate.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector4};

use super::*;

/// What QUEST may do beyond the plain algorithm. The public entry points use
/// [`Policy::PUBLIC`]; the tests switch parts off to show what they buy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Policy {
    /// The method of sequential rotations (else ICRS only, however close to 180 degrees).
    pub(super) rotate_frames: bool,
    /// The q-method when the characteristic polynomial is ill-conditioned (else QUEST goes on).
    pub(super) fall_back: bool,
}

impl Policy {
    pub(super) const PUBLIC: Policy = Policy {
        rotate_frames: true,
        fall_back: true,
    };
}

/// Newton-Raphson stops when the step is below this (`lambda` is of order 1); the
/// Rayleigh-quotient refinement takes it the rest of the way.
const NEWTON_TOLERANCE: f64 = 1e-13;
/// The refinement stops when the Rayleigh quotient moves `lambda` by no more than this
/// (a few ulp of 1).
const REFINEMENT_TOLERANCE: f64 = 1e-15;
/// At most this many Rayleigh-quotient passes (each squares the relative error).
const MAX_REFINEMENTS: u32 = 3;
/// Below this `p'(lambda_max)` the root's rounding error (`~1e-15 / p'`) is no longer small
/// against the eigenvalue gap (`>= p' / 4`): QUEST falls back to the q-method. At the
/// threshold the ratio is at most 4e-3, which two refinement passes square away; QUEST alone
/// was measured still right at a ratio of about 0.1 (a pair 3e-4 rad apart) and wrong at 2.5
/// (1e-4 rad apart).
const MIN_DERIVATIVE: f64 = 1e-6;

pub(super) fn quest_impl(
    observations: &[Observation],
    params: &AttitudeParams,
    policy: Policy,
) -> Result<AttitudeSolution, AttitudeError> {
    let profile = Profile::new(observations, params)?;
    let icrs = Terms::new(&profile.b);
    let poly = CharacteristicPolynomial::new(&icrs);

    // Newton-Raphson from lambda = 1 >= lambda_max: monotone from above in exact arithmetic.
    let mut lambda = 1.0;
    let mut iterations = 0u32;
    loop {
        let (p, dp) = poly.value_and_derivative(lambda);
        let step = p / dp;
        if !(dp > 0.0 && step.is_finite()) {
            // A (numerically) double root: the refinement below takes over.
            break;
        }
        if step <= NEWTON_TOLERANCE {
            // Converged; a negative step is the rounding floor just below the root.
            if step >= -NEWTON_TOLERANCE {
                lambda -= step;
                iterations += 1;
            }
            break;
        }
        if iterations >= params.max_iterations {
            if policy.fall_back {
                return q_method_from(&profile, observations);
            }
            return Err(AttitudeError::NoConvergence { iterations });
        }
        lambda -= step;
        iterations += 1;
    }

    // Sequential rotations: gamma = p'(lambda) w^2 in each frame; keep ICRS unless w^2 < 1/4.
    let (_, dp) = poly.value_and_derivative(lambda);
    if policy.fall_back && (dp.is_nan() || dp < MIN_DERIVATIVE) {
        return q_method_from(&profile, observations);
    }
    let mut frame = (None, icrs);
    let gamma_icrs = icrs.column(lambda)[0];
    let needs_rotation = gamma_icrs.is_nan() || dp.is_nan() || gamma_icrs < 0.25 * dp;
    if policy.rotate_frames && needs_rotation {
        let mut best_gamma = gamma_icrs;
        for axis in Axis::ALL {
            let b_rotated = profile.b * Matrix3::from_diagonal(&axis.half_turn_diagonal());
            let terms = Terms::new(&b_rotated);
            let gamma = terms.column(lambda)[0];
            if gamma > best_gamma || !best_gamma.is_finite() {
                best_gamma = gamma;
                frame = (Some(axis), terms);
            }
        }
    }
    let (rotated_about, terms) = frame;

    // Rayleigh-quotient refinement of lambda, then the eigenvector in the chosen frame.
    let mut column = terms.column(lambda);
    for _ in 0..MAX_REFINEMENTS {
        let q = column.normalize();
        let rayleigh = terms.rayleigh_quotient(&q);
        if !rayleigh.is_finite() {
            break;
        }
        let moved = (rayleigh - lambda).abs();
        lambda = rayleigh;
        column = terms.column(lambda);
        if moved <= REFINEMENT_TOLERANCE {
            break;
        }
    }
    let Some(q_frame) = unit_quaternion(&column) else {
        if policy.fall_back {
            return q_method_from(&profile, observations);
        }
        return Err(AttitudeError::NoConvergence { iterations });
    };
    // Back to ICRS: A = A' R_k, so q = q' (0, e_k).
    let q = match rotated_about {
        Some(axis) => q_frame * axis.half_turn(),
        None => q_frame,
    };
    profile.finish(
        observations,
        q,
        lambda,
        Method::Quest,
        iterations,
        rotated_about,
    )
}

/// The normalised quaternion `(w, x, y, z)`, or `None` if it is zero or not finite.
pub(super) fn unit_quaternion(wxyz: &Vector4<f64>) -> Option<UnitQuaternion<f64>> {
    let norm = wxyz.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    let v = wxyz / norm;
    Some(UnitQuaternion::new_unchecked(Quaternion::new(
        v[0], v[1], v[2], v[3],
    )))
}

/// `S = B + B^T`, `s = tr B` and `z` of one reference frame.
#[derive(Debug, Clone, Copy)]
struct Terms {
    s: Matrix3<f64>,
    sigma: f64,
    z: Vector3<f64>,
}

impl Terms {
    fn new(b: &Matrix3<f64>) -> Self {
        // z = sum a_i r_i x b_i, read off the antisymmetric part of B = sum a_i b_i r_i^T.
        Self {
            s: b + b.transpose(),
            sigma: b.trace(),
            z: Vector3::new(
                b[(2, 1)] - b[(1, 2)],
                b[(0, 2)] - b[(2, 0)],
                b[(1, 0)] - b[(0, 1)],
            ),
        }
    }

    /// The first column of `adj(lambda I - K)`: `(gamma, X) = (det M, adj(M) z)` with
    /// `M = (lambda + s) I - S`, proportional to the eigenvector `(w, x, y, z)` at
    /// `lambda_max`.
    fn column(&self, lambda: f64) -> Vector4<f64> {
        let m = Matrix3::identity() * (lambda + self.sigma) - self.s;
        let adj = symmetric_adjugate(&m);
        let gamma = m[(0, 0)] * adj[(0, 0)] + m[(0, 1)] * adj[(1, 0)] + m[(0, 2)] * adj[(2, 0)];
        let x = adj * self.z;
        Vector4::new(gamma, x[0], x[1], x[2])
    }

    /// `q^T K q` for a unit quaternion `q = (w, v)`:
    /// `s (w^2 - |v|^2) + 2 w z.v + v^T S v`.
    fn rayleigh_quotient(&self, q: &Vector4<f64>) -> f64 {
        let w = q[0];
        let v = Vector3::new(q[1], q[2], q[3]);
        self.sigma * (w * w - v.norm_squared()) + 2.0 * w * self.z.dot(&v) + v.dot(&(self.s * v))
    }
}

/// Shuster's characteristic polynomial of `K`,
/// `p(l) = l^4 - (a + b) l^2 - c l + (a b + c s - d)`, with `a = s^2 - kappa`,
/// `b = s^2 + z.z`, `c = det S + z^T S z`, `d = z^T S^2 z` and `kappa = tr adj S`.
#[derive(Debug, Clone, Copy)]
struct CharacteristicPolynomial {
    c2: f64,
    c1: f64,
    c0: f64,
}

impl CharacteristicPolynomial {
    fn new(t: &Terms) -> Self {
        let s = &t.s;
        let kappa = s[(1, 1)] * s[(2, 2)] - s[(1, 2)] * s[(2, 1)] + s[(0, 0)] * s[(2, 2)]
            - s[(0, 2)] * s[(2, 0)]
            + s[(0, 0)] * s[(1, 1)]
            - s[(0, 1)] * s[(1, 0)];
        let delta = s.determinant();
        let sz = s * t.z;
        let sigma2 = t.sigma * t.sigma;
        let a = sigma2 - kappa;
        let b = sigma2 + t.z.norm_squared();
        let c = delta + t.z.dot(&sz);
        let d = sz.norm_squared();
        Self {
            c2: -(a + b),
            c1: -c,
            c0: a * b + c * t.sigma - d,
        }
    }

    /// `(p(l), p'(l))`, by Horner's rule.
    fn value_and_derivative(&self, l: f64) -> (f64, f64) {
        let p = ((l * l + self.c2) * l + self.c1) * l + self.c0;
        let dp = (4.0 * l * l + 2.0 * self.c2) * l + self.c1;
        (p, dp)
    }
}

/// The adjugate of a symmetric 3x3 matrix (only the upper triangle is read).
fn symmetric_adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b, c) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (d, e) = (m[(1, 1)], m[(1, 2)]);
    let f = m[(2, 2)];
    let c00 = d * f - e * e;
    let c01 = c * e - b * f;
    let c02 = b * e - c * d;
    let c11 = a * f - c * c;
    let c12 = b * c - a * e;
    let c22 = a * d - b * b;
    Matrix3::new(c00, c01, c02, c01, c11, c12, c02, c12, c22)
}
