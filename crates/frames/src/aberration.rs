//! Relativistic stellar aberration, and the attitude correction of a sensor that does not
//! remove it.
//!
//! An observer moving at velocity `v` (relative to the solar-system barycentre, ICRS
//! components) sees a star whose natural (geometric, catalogue) direction is `p` at the
//! apparent direction
//!
//! ```text
//! p' = normalise( bm1 p + (1 + p.b / (1 + bm1)) b ),   b = v / c,   bm1 = sqrt(1 - |b|^2)
//! ```
//!
//! which is SOFA's `iauAb` without its light-deflection term (the Sun's deflection is a
//! separate effect, 4 mas at 90 degrees from the Sun). It is exact special relativity: the
//! tests check it against the Lorentz transformation of the photon's direction
//! (`cos t' = (cos t + b) / (1 + b cos t)` in the plane of `p` and `v`) and against the classic
//! annual figure, `b sin t` = 20.49 arcsec for Earth's 29.78 km/s.
//!
//! # A sensor that reports apparent attitudes
//!
//! A star sensor that matches the apparent directions of its stars to their catalogue
//! directions without correcting aberration reports `A_meas = A_true R` with `R` the rotation
//! that best maps catalogue directions onto apparent ones over its field (`A` maps ICRS to
//! sensor components). To first order in `b` the apparent shift of a direction `p` is
//! `d(p) = b - (p.b) p`; the least-squares rotation `w` (`d(p) ~ w x p`) over the directions of
//! a field is `w = (sum (I - p p^T))^-1 (sum p) x b`. For a circular field of half-width `f`
//! about the boresight `u` (directions uniform on the cap) this is
//!
//! ```text
//! w = k(f) u x b,   k(f) = 3 (1 + cos f) / (4 + cos f + cos^2 f) = 1 - f^4 / 24 + ...
//! ```
//!
//! so to within `f^4 / 24` (4e-5 of 20 arcsec, under 1 mas, for a 10 degree half-width) the
//! best rotation is the one that moves the boresight by its own aberration, with no roll about
//! it. [`field_correction`] is that rotation, exact in `b` at the boresight; the tests compare
//! it with a brute-force q-method over a grid of the field's directions.

use nalgebra::{UnitQuaternion, Vector3};

use crate::{Frame, Icrs, Rotation, UnitVector};

/// The speed of light, km/s (exact, SI).
pub const SPEED_OF_LIGHT_KM_S: f64 = 299_792.458;

/// The apparent direction of a star of natural direction `natural` (ICRS components, unit)
/// seen by an observer moving at `beta = v / c` (ICRS components, `|beta| < 1`).
pub fn aberrate(natural: &Vector3<f64>, beta: &Vector3<f64>) -> Vector3<f64> {
    let bm1 = (1.0 - beta.norm_squared()).sqrt();
    let pdv = natural.dot(beta);
    let w1 = 1.0 + pdv / (1.0 + bm1);
    (natural * bm1 + beta * w1).normalize()
}

/// The natural direction whose apparent direction is `apparent`: the inverse of [`aberrate`]
/// (an observer moving at `-beta` sees the apparent direction back at its natural one).
pub fn unaberrate(apparent: &Vector3<f64>, beta: &Vector3<f64>) -> Vector3<f64> {
    aberrate(apparent, &-beta)
}

/// The rotation (ICRS to ICRS) that maps the apparent directions of a field whose apparent
/// centre is `apparent_boresight` back onto their natural directions: the minimal rotation
/// taking the centre's apparent direction to its natural one (see the module's derivation).
pub fn field_correction(
    apparent_boresight: &Vector3<f64>,
    beta: &Vector3<f64>,
) -> Rotation<Icrs, Icrs> {
    let natural = unaberrate(apparent_boresight, beta);
    let q = UnitQuaternion::rotation_between(apparent_boresight, &natural)
        .unwrap_or_else(UnitQuaternion::identity);
    Rotation::from_quaternion_unchecked(q)
}

/// The geometric (aberration-free) attitude of a sensor whose reported attitude `reported`
/// (ICRS to sensor) was solved from apparent directions without correcting aberration;
/// `boresight` is the sensor's boresight axis in its own components.
///
/// The reported attitude believes the boresight points at `n = reported^-1 u`, the natural
/// direction of the star seen there; the boresight truly points at that star's apparent
/// direction `aberrate(n)`, and `A_true = A_meas C` with `C` the rotation taking
/// `aberrate(n)` to `n` ([`field_correction`]).
pub fn correct_attitude<F: Frame>(
    reported: &Rotation<Icrs, F>,
    boresight: &UnitVector<F>,
    beta: &Vector3<f64>,
) -> Rotation<Icrs, F> {
    let n = reported.inverse().apply(boresight);
    let apparent = aberrate(n.as_vector(), beta);
    let q = UnitQuaternion::rotation_between(&apparent, n.as_vector())
        .unwrap_or_else(UnitQuaternion::identity);
    let c: Rotation<Icrs, Icrs> = Rotation::from_quaternion_unchecked(q);
    *reported * c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ARCSEC_PER_RAD, Camera, RAD_PER_DEG};
    use nalgebra::{Matrix3, Matrix4, SymmetricEigen};

    fn unit(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z).normalize()
    }

    /// The Lorentz transformation of the photon's direction, written independently: the
    /// angle `t` from the velocity transforms as `cos t' = (cos t + b) / (1 + b cos t)`, the
    /// direction staying in the plane of `p` and `v`.
    fn lorentz(p: &Vector3<f64>, beta: &Vector3<f64>) -> Vector3<f64> {
        let b = beta.norm();
        let e = beta / b;
        let cos_t = p.dot(&e);
        let perp = p - e * cos_t;
        let cos_tp = (cos_t + b) / (1.0 + b * cos_t);
        let sin_tp = (1.0 - cos_tp * cos_tp).max(0.0).sqrt();
        e * cos_tp + perp.normalize() * sin_tp
    }

    #[test]
    fn sofa_form_equals_the_lorentz_transformation() {
        // From Earth's speed to 0.5 c, at many angles from the velocity: the two forms agree to
        // rounding (1e-15 rad, a few ulps of a unit vector).
        let mut worst: f64 = 0.0;
        for speed_km_s in [7.7, 29.78, 30_000.0, 150_000.0] {
            let beta = unit(0.3, -0.8, 0.2) * (speed_km_s / SPEED_OF_LIGHT_KM_S);
            for k in 1..60 {
                let t = k as f64 * std::f64::consts::PI / 60.0;
                let e = beta.normalize();
                let other = e.cross(&Vector3::z()).normalize();
                let p = e * t.cos() + other * t.sin();
                let a = aberrate(&p, &beta);
                let b = lorentz(&p, &beta);
                worst = worst.max((a - b).norm());
                // And the inverse.
                assert!((unaberrate(&a, &beta) - p).norm() < 1e-14);
            }
        }
        assert!(worst < 1e-14, "worst {worst}");
    }

    #[test]
    fn the_annual_figure_is_20_5_arcsec() {
        // 29.78 km/s at 90 degrees from the apex: b = 9.934e-5 rad = 20.49 arcsec; the
        // second-order term (b^2 sin 2t / 4) vanishes at 90 degrees and the relativistic one is
        // b^3 order: agreement with b sin t to 1e-6 arcsec.
        let beta = Vector3::new(29.78 / SPEED_OF_LIGHT_KM_S, 0.0, 0.0);
        let p = Vector3::new(0.0, 1.0, 0.0);
        let shift = aberrate(&p, &beta).angle(&p) * ARCSEC_PER_RAD;
        assert!((shift - 20.489).abs() < 1e-3, "{shift}");
        // At 30 degrees from the apex: b sin t - b^2 sin(2t) / 4, the series to second order;
        // what is left is the third-order term (b^3 = 1e-12 rad times a coefficient of order
        // 1), so 1e-11 rad.
        let t = 30.0 * RAD_PER_DEG;
        let p = Vector3::new(t.cos(), t.sin(), 0.0);
        let b = beta.x;
        let series = b * t.sin() - b * b * (2.0 * t).sin() / 4.0;
        let a = aberrate(&p, &beta);
        let exact = a.cross(&p).norm().atan2(a.dot(&p));
        assert!((exact - series).abs() < 1e-11, "{exact} {series}");
    }

    /// The best rotation mapping `from[i]` onto `to[i]` by Davenport's q-method (largest
    /// eigenvector of K), written here so that the check does not lean on the code it checks.
    fn q_method(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> UnitQuaternion<f64> {
        let mut b = Matrix3::zeros();
        for (r, m) in from.iter().zip(to) {
            b += m * r.transpose();
        }
        let s = b + b.transpose();
        let z = Vector3::new(
            b[(1, 2)] - b[(2, 1)],
            b[(2, 0)] - b[(0, 2)],
            b[(0, 1)] - b[(1, 0)],
        );
        let sigma = b.trace();
        let mut k = Matrix4::zeros();
        k[(0, 0)] = sigma;
        for i in 0..3 {
            k[(0, i + 1)] = z[i];
            k[(i + 1, 0)] = z[i];
            for j in 0..3 {
                k[(i + 1, j + 1)] = s[(i, j)] - if i == j { sigma } else { 0.0 };
            }
        }
        let eig = SymmetricEigen::new(k);
        let i = eig.eigenvalues.imax();
        let v = eig.eigenvectors.column(i);
        // K's eigenvector is the attitude quaternion (x, y, z, w) of the matrix A with
        // to = A from in the vector-first convention; its conjugate is the active rotation.
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]));
        let rotation = q.inverse();
        // Pick the sign convention that maps `from` onto `to`, whichever K's layout gives.
        let err = |r: &UnitQuaternion<f64>| (r * from[0] - to[0]).norm();
        if err(&rotation) <= err(&q) {
            rotation
        } else {
            q
        }
    }

    #[test]
    fn field_correction_is_the_q_method_rotation_over_the_field() {
        // A 10 degree half-width field (grid over the disc) about a boresight at several angles
        // from a 37.5 km/s velocity (Earth's annual plus a fast orbit): the q-method rotation
        // of apparent onto natural directions and `field_correction` differ by less than
        // 2 mas (the f^4 / 24 term is 0.8 mas of the 25 arcsec shift; the grid is not a
        // uniform cap).
        let beta = unit(0.2, 0.9, -0.3) * (37.5 / SPEED_OF_LIGHT_KM_S);
        let f = 10.0 * RAD_PER_DEG;
        for boresight in [
            unit(1.0, 0.0, 0.0),
            unit(0.3, 0.4, 0.8),
            unit(-0.2, 0.9, -0.3),
        ] {
            let e1 = boresight.cross(&Vector3::z()).normalize();
            let e2 = boresight.cross(&e1);
            let (mut natural, mut apparent) = (Vec::new(), Vec::new());
            let n = 20;
            for i in -n..=n {
                for j in -n..=n {
                    let (x, y) = (i as f64 / n as f64 * f, j as f64 / n as f64 * f);
                    if x.hypot(y) > f {
                        continue;
                    }
                    let p = (boresight + e1 * x.tan() + e2 * y.tan()).normalize();
                    natural.push(p);
                    apparent.push(aberrate(&p, &beta));
                }
            }
            let best = q_method(&apparent, &natural);
            let apparent_centre = aberrate(&boresight, &beta);
            let ours = field_correction(&apparent_centre, &beta);
            let diff = best.angle_to(ours.quaternion()) * ARCSEC_PER_RAD;
            let shift = apparent_centre.angle(&boresight) * ARCSEC_PER_RAD;
            assert!(
                diff < 2e-3,
                "difference {diff} arcsec for a {shift} arcsec shift"
            );
            // The correction is no small matter: the identity is off by the shift itself.
            assert!(best.angle() * ARCSEC_PER_RAD > 0.5 * shift);
        }
    }

    #[test]
    fn correct_attitude_removes_what_an_uncorrected_sensor_reports() {
        // An uncorrected camera's solution is the q-method fit of catalogue directions to the
        // apparent directions it sees; the corrected attitude equals the true one to 2 mas.
        let beta = unit(-0.5, 0.1, 0.85) * (30.0 / SPEED_OF_LIGHT_KM_S);
        let truth: Rotation<Icrs, Camera> =
            Rotation::from_axis_angle([0.3, -0.2, 0.9], 2.1).unwrap();
        let boresight_icrs = truth
            .inverse()
            .apply(&UnitVector::from_unit_unchecked(Vector3::z()));
        let u = *boresight_icrs.as_vector();
        let e1 = u.cross(&Vector3::x()).normalize();
        let e2 = u.cross(&e1);
        let (mut catalogue, mut seen) = (Vec::new(), Vec::new());
        for i in -5..=5 {
            for j in -5..=5 {
                let p = (u + e1 * (i as f64 * 0.015) + e2 * (j as f64 * 0.015)).normalize();
                catalogue.push(p);
                // What the camera measures: the apparent direction in its true frame.
                seen.push(truth.matrix() * aberrate(&p, &beta));
            }
        }
        let reported: Rotation<Icrs, Camera> =
            Rotation::from_quaternion_unchecked(q_method(&catalogue, &seen));
        let before = reported.angle_to(&truth) * ARCSEC_PER_RAD;
        let corrected = correct_attitude(
            &reported,
            &UnitVector::from_unit_unchecked(Vector3::z()),
            &beta,
        );
        let after = corrected.angle_to(&truth) * ARCSEC_PER_RAD;
        assert!(before > 10.0, "{before}");
        assert!(after < 2e-3, "{after} arcsec (uncorrected {before})");
    }
}
