//! `Rotation<From, To>`: a frame-tagged unit quaternion.

use std::fmt;
use std::marker::PhantomData;
use std::ops::Mul;

use nalgebra::{Matrix3, Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::{Camera, Frame, FrameError, NominalCamera, UnitVector};

/// Tolerance on the norm of a quaternion given as raw numbers.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;
/// Tolerance on `max |M^T M - I|` for a matrix given as raw numbers.
const MATRIX_ORTHONORMALITY_TOLERANCE: f64 = 1e-9;

/// A rotation that maps the components of a vector in frame `From` to its components in
/// frame `To`: `v_to = R(q) v_from`.
///
/// The stored quaternion `q` is Hamilton, unit norm, and is read and written scalar first
/// `(w, x, y, z)`. `R(q)` is the usual rotation matrix of `q`, so for an attitude such as
/// `Rotation<Icrs, StarTracker>` the matrix is the paper's attitude matrix `A0`.
///
/// Compose right to left, like matrices: `b_to_c * a_to_b` is `a_to_c`. Only rotations that
/// share the middle frame compose:
///
/// ```compile_fail
/// use boresight_frames::{Body, Camera, Icrs, Rotation, StarTracker};
/// let a = Rotation::<Icrs, StarTracker>::from_axis_angle([1.0, 0.0, 0.0], 0.1).unwrap();
/// let b = Rotation::<Body, Camera>::from_axis_angle([1.0, 0.0, 0.0], 0.1).unwrap();
/// let _ = b * a; // StarTracker is not Body
/// ```
///
/// The inverse swaps the frames, so it cannot stand where the rotation itself is expected:
///
/// ```compile_fail
/// use boresight_frames::{Icrs, Rotation, StarTracker};
/// let icrs_to_tracker = Rotation::<Icrs, StarTracker>::from_axis_angle([1.0, 0.0, 0.0], 0.1).unwrap();
/// let again: Rotation<Icrs, StarTracker> = icrs_to_tracker.inverse();
/// ```
///
/// A rotation applies only to a vector of its `From` frame:
///
/// ```compile_fail
/// use boresight_frames::{Camera, Icrs, Rotation, UnitVector};
/// let icrs_to_camera = Rotation::<Icrs, Camera>::from_axis_angle([1.0, 0.0, 0.0], 0.1).unwrap();
/// let in_camera = UnitVector::<Camera>::try_new([0.0, 0.0, 1.0]).unwrap();
/// let _ = icrs_to_camera * in_camera; // the vector is already in the camera frame
/// ```
pub struct Rotation<From: Frame, To: Frame> {
    /// Maps `From` components to `To` components: `v_to = q * v_from`.
    q: UnitQuaternion<f64>,
    frames: PhantomData<(From, To)>,
}

impl<From: Frame, To: Frame> Rotation<From, To> {
    /// From a quaternion given as raw numbers, scalar first. The norm must be within 1e-6 of 1
    /// (the quaternion is then renormalised); NaN and infinity are refused.
    pub fn from_quaternion_wxyz(w: f64, x: f64, y: f64, z: f64) -> Result<Self, FrameError> {
        if ![w, x, y, z].iter().all(|c| c.is_finite()) {
            return Err(FrameError::NotFinite { what: "quaternion" });
        }
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(FrameError::NonUnitQuaternion {
                norm,
                tolerance: QUATERNION_NORM_TOLERANCE,
            });
        }
        Ok(Self::tagged(UnitQuaternion::new_normalize(q)))
    }

    /// From a `[w, x, y, z]` array; see [`Rotation::from_quaternion_wxyz`].
    pub fn from_wxyz(wxyz: [f64; 4]) -> Result<Self, FrameError> {
        Self::from_quaternion_wxyz(wxyz[0], wxyz[1], wxyz[2], wxyz[3])
    }

    /// From a 3x3 matrix `M` with `v_to = M v_from`. `M` must be orthonormal within 1e-9
    /// (`max |M^T M - I|`) and have determinant +1; NaN and infinity are refused.
    pub fn from_matrix(m: &Matrix3<f64>) -> Result<Self, FrameError> {
        if !m.iter().all(|c| c.is_finite()) {
            return Err(FrameError::NotFinite { what: "matrix" });
        }
        let deviation = (m.transpose() * m - Matrix3::identity()).abs().max();
        if deviation > MATRIX_ORTHONORMALITY_TOLERANCE {
            return Err(FrameError::NotOrthonormal {
                deviation,
                tolerance: MATRIX_ORTHONORMALITY_TOLERANCE,
            });
        }
        let determinant = m.determinant();
        if determinant < 0.0 {
            return Err(FrameError::Reflection { determinant });
        }
        let rotation = Rotation3::from_matrix_unchecked(*m);
        Ok(Self::tagged(UnitQuaternion::from_rotation_matrix(
            &rotation,
        )))
    }

    /// The rotation by `angle` (radians, right hand) about `axis`, whose components are the
    /// same in both frames. The axis is normalised; a zero or non-finite axis is refused.
    ///
    /// As a map of components, `v_to = R v_from` where `R` is the active rotation matrix of
    /// this axis and angle (for the y axis, `[[c, 0, s], [0, 1, 0], [-s, 0, c]]`).
    pub fn from_axis_angle(axis: [f64; 3], angle: f64) -> Result<Self, FrameError> {
        if !angle.is_finite() {
            return Err(FrameError::NotFinite { what: "angle" });
        }
        let axis = UnitVector::<From>::try_new(axis)?;
        Ok(Self::tagged(UnitQuaternion::from_axis_angle(
            &Unit::new_unchecked(*axis.as_vector()),
            angle,
        )))
    }

    /// The exponential map: the rotation whose rotation vector (axis times angle, radians) is
    /// `v`. Inverse of [`Rotation::rotation_vector`] for angles below pi.
    pub fn from_rotation_vector(v: Vector3<f64>) -> Result<Self, FrameError> {
        if !v.iter().all(|c| c.is_finite()) {
            return Err(FrameError::NotFinite {
                what: "rotation vector",
            });
        }
        Ok(Self::tagged(UnitQuaternion::from_scaled_axis(v)))
    }

    /// From a nalgebra unit quaternion with `v_to = q * v_from`, **unchecked in its frames**:
    /// nalgebra's type carries the unit norm, but nothing checks that `q` maps `From` to `To`.
    /// That is the caller's promise, so the name says so at every call site.
    ///
    /// For algorithms that produce a rotation from measurements (QUEST, least squares, a
    /// simulator's truth) and hand it over; keep it rare. Raw numbers go through the checked
    /// constructors ([`Rotation::from_quaternion_wxyz`], [`Rotation::from_matrix`], ...); a
    /// relabelling of one frame as another goes through a named function such as
    /// [`Rotation::assume_aligned_camera`].
    pub fn from_quaternion_unchecked(q: UnitQuaternion<f64>) -> Self {
        Self::tagged(q)
    }

    /// The crate's own tagging, where the frames follow from the algebra (composition,
    /// inverse, the gimbal's encoder rotations).
    pub(crate) fn tagged(q: UnitQuaternion<f64>) -> Self {
        Self {
            q,
            frames: PhantomData,
        }
    }

    /// A rotation drawn uniformly from all rotations (Haar measure), from the caller's
    /// generator: Shoemake's method, a unit quaternion from three uniform numbers.
    ///
    /// The one random rotation of the workspace: campaign truths, random camera attitudes,
    /// benches and sky statistics call it, so that a seed gives the same rotation everywhere.
    /// It draws exactly three `f64` from `rng`.
    pub fn uniform<R: rand::Rng + ?Sized>(rng: &mut R) -> Self {
        use rand::RngExt;
        let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
        Self::tagged(UnitQuaternion::new_normalize(Quaternion::new(
            b * t3.cos(),
            a * t2.sin(),
            a * t2.cos(),
            b * t3.sin(),
        )))
    }

    /// The quaternion, with `v_to = q * v_from`.
    pub fn quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }

    /// The quaternion as `[w, x, y, z]`, with `w >= 0` (the two signs are the same rotation;
    /// this one is written to files).
    pub fn to_wxyz(&self) -> [f64; 4] {
        let q = self.q.quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    /// The rotation matrix `R` with `v_to = R v_from`.
    pub fn matrix(&self) -> Matrix3<f64> {
        *self.q.to_rotation_matrix().matrix()
    }

    /// The inverse rotation, `To -> From`.
    pub fn inverse(&self) -> Rotation<To, From> {
        Rotation::tagged(self.q.inverse())
    }

    /// `self` followed by `next`: `next * self`.
    pub fn then<Next: Frame>(&self, next: &Rotation<To, Next>) -> Rotation<From, Next> {
        Rotation::tagged(next.q * self.q)
    }

    /// The components in `To` of a direction given in `From`.
    pub fn apply(&self, v: &UnitVector<From>) -> UnitVector<To> {
        UnitVector::from_unit_unchecked(self.q * v.as_vector())
    }

    /// The angle (radians, in `[0, pi]`) of the rotation itself.
    pub fn angle(&self) -> f64 {
        // 2 atan2(|v|, |w|) is accurate at small and large angles alike.
        let q = self.q.quaternion();
        2.0 * q.imag().norm().atan2(q.w.abs())
    }

    /// The angle (radians, in `[0, pi]`) between two rotations of the same frames: the angle of
    /// `other * self^-1`.
    pub fn angle_to(&self, other: &Self) -> f64 {
        Rotation::<To, To>::tagged(other.q * self.q.inverse()).angle()
    }

    /// The logarithm map: the rotation vector (unit axis times angle in `[0, pi]`, radians).
    /// The axis is an eigenvector of the rotation, so its components are the same in `From`
    /// and `To`.
    pub fn rotation_vector(&self) -> Vector3<f64> {
        log_map(&self.q)
    }
}

/// The logarithm map of a bare unit quaternion: its rotation vector (unit axis times angle in
/// `[0, pi]`, radians), accurate at small and large angles. For kernels that work on untyped
/// quaternions; typed code calls [`Rotation::rotation_vector`].
pub fn log_map(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = q.quaternion();
    // Choose the hemisphere w >= 0 so the angle lies in [0, pi].
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    let angle = 2.0 * s.atan2(w);
    // angle / s -> 2 as s -> 0; this form has no cancellation.
    v * (angle / s)
}

impl<F: Frame> Rotation<F, F> {
    /// The identity rotation of a frame onto itself.
    pub fn identity() -> Self {
        Self::tagged(UnitQuaternion::identity())
    }
}

impl<F: Frame> Rotation<F, NominalCamera> {
    /// The same numbers as a rotation to the true [`Camera`]: the nominal camera taken for the
    /// camera, i.e. the misalignment `T` assumed to be the identity.
    ///
    /// Valid only where the misalignment is small against the tolerance of the use: a prior
    /// cone for the identification (the cone radius must cover the misalignment, degrees at
    /// most), or a first guess that a fit then refines. Never for a measured camera attitude.
    ///
    /// Without it, a nominal camera attitude does not stand for the camera:
    ///
    /// ```compile_fail
    /// use boresight_frames::{Camera, Icrs, NominalCamera, Rotation};
    /// let predicted = Rotation::<Icrs, NominalCamera>::from_axis_angle([0.0, 0.0, 1.0], 0.1).unwrap();
    /// let camera: Rotation<Icrs, Camera> = predicted;
    /// ```
    ///
    /// ```
    /// use boresight_frames::{Camera, Icrs, NominalCamera, Rotation};
    /// let predicted = Rotation::<Icrs, NominalCamera>::from_axis_angle([0.0, 0.0, 1.0], 0.1).unwrap();
    /// let prior: Rotation<Icrs, Camera> = predicted.assume_aligned_camera();
    /// assert_eq!(prior.to_wxyz(), predicted.to_wxyz());
    /// ```
    pub fn assume_aligned_camera(&self) -> Rotation<F, Camera> {
        Rotation::tagged(self.q)
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Rotation<A, B>> for Rotation<B, C> {
    type Output = Rotation<A, C>;
    fn mul(self, rhs: Rotation<A, B>) -> Rotation<A, C> {
        Rotation::tagged(self.q * rhs.q)
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<&Rotation<A, B>> for &Rotation<B, C> {
    type Output = Rotation<A, C>;
    fn mul(self, rhs: &Rotation<A, B>) -> Rotation<A, C> {
        Rotation::tagged(self.q * rhs.q)
    }
}

impl<A: Frame, B: Frame> Mul<UnitVector<A>> for Rotation<A, B> {
    type Output = UnitVector<B>;
    fn mul(self, rhs: UnitVector<A>) -> UnitVector<B> {
        self.apply(&rhs)
    }
}

impl<A: Frame, B: Frame> Mul<&UnitVector<A>> for &Rotation<A, B> {
    type Output = UnitVector<B>;
    fn mul(self, rhs: &UnitVector<A>) -> UnitVector<B> {
        self.apply(rhs)
    }
}

// Manual impls: derives would demand `From: Clone` and so on, which the markers satisfy but
// which would leak into every bound downstream.
impl<From: Frame, To: Frame> Clone for Rotation<From, To> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<From: Frame, To: Frame> Copy for Rotation<From, To> {}

impl<From: Frame, To: Frame> PartialEq for Rotation<From, To> {
    /// Exact equality of the stored quaternions (note `q` and `-q` compare unequal; use
    /// [`Rotation::angle_to`] for a tolerance).
    fn eq(&self, other: &Self) -> bool {
        self.q == other.q
    }
}

impl<From: Frame, To: Frame> fmt::Debug for Rotation<From, To> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [w, x, y, z] = self.to_wxyz();
        write!(
            f,
            "Rotation<{} -> {}>(w: {w}, x: {x}, y: {y}, z: {z})",
            From::NAME,
            To::NAME
        )
    }
}

impl<From: Frame, To: Frame> serde::Serialize for Rotation<From, To> {
    /// Written as `[w, x, y, z]` with `w >= 0`.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.to_wxyz().serialize(s)
    }
}

impl<'de, From: Frame, To: Frame> serde::Deserialize<'de> for Rotation<From, To> {
    /// Read as `[w, x, y, z]`, checked like [`Rotation::from_quaternion_wxyz`].
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let wxyz = <[f64; 4]>::deserialize(d)?;
        Self::from_wxyz(wxyz).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Body, Icrs, StarTracker};
    use proptest::prelude::*;

    fn rotation<A: Frame, B: Frame>() -> impl Strategy<Value = Rotation<A, B>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("non-degenerate", |(w, x, y, z)| {
                w * w + x * x + y * y + z * z > 1e-3
            })
            .prop_map(|(w, x, y, z)| {
                Rotation::tagged(UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)))
            })
    }

    #[test]
    fn then_applies_self_first() {
        // a.then(b) turns a vector by a, then by b: the product b * a, not a * b or b / a.
        let a = Rotation::<Icrs, Body>::from_axis_angle([1.0, 0.0, 0.0], 0.4).unwrap();
        let b = Rotation::<Body, StarTracker>::from_axis_angle([0.0, 1.0, 0.0], -1.1).unwrap();
        let v = UnitVector::<Icrs>::from_lon_lat(0.3, 0.2);
        let expected = b.apply(&a.apply(&v));
        // Two quaternion products of unit quaternions: 1e-15 rad.
        assert!(a.then(&b).apply(&v).angle_to(&expected) < 1e-15);
        assert!(a.then(&b).angle_to(&(b * a)) < 1e-15);
    }

    #[test]
    fn log_map_takes_either_sign_the_short_way_and_references_compose() {
        // q and -q are one rotation: the same rotation vector, angle in [0, pi] (1e-14 rad).
        let axis = Vector3::new(0.48, -0.6, 0.64);
        let q = UnitQuaternion::from_scaled_axis(axis * 2.5);
        let minus = UnitQuaternion::new_unchecked(-q.into_inner());
        for r in [q, minus] {
            assert!(
                (log_map(&r) - axis * 2.5).norm() < 1e-14,
                "{:?}",
                log_map(&r)
            );
        }
        // Products by reference are the products by value; equality is of the stored
        // quaternion.
        let a = Rotation::<Icrs, Body>::from_axis_angle([1.0, 0.0, 0.0], 0.4).unwrap();
        let b = Rotation::<Body, StarTracker>::from_axis_angle([0.0, 1.0, 0.0], -1.1).unwrap();
        // The by-reference product is what is tested here.
        #[allow(clippy::op_ref)]
        let by_reference = &b * &a;
        assert_eq!(by_reference, b * a);
        assert!(
            a == a
                && a != a
                    .then(&Rotation::<Body, Body>::from_axis_angle([0.0, 0.0, 1.0], 0.1).unwrap())
        );
    }

    #[test]
    fn to_wxyz_writes_w_non_negative_and_the_same_rotation() {
        // Both signs of one quaternion: the written one has w >= 0 and the same components up
        // to the common sign (exactly: a negation), and reads back to the same rotation.
        let q = [0.3, -0.5, 0.7, 0.1];
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        let unit = q.map(|c| c / norm);
        for sign in [1.0, -1.0] {
            let r = Rotation::<Icrs, Body>::tagged(UnitQuaternion::new_unchecked(Quaternion::new(
                sign * unit[0],
                sign * unit[1],
                sign * unit[2],
                sign * unit[3],
            )));
            let w = r.to_wxyz();
            assert!(w[0] > 0.0, "{w:?}");
            assert_eq!(w, unit, "sign {sign}");
            assert!(Rotation::<Icrs, Body>::from_wxyz(w).unwrap().angle_to(&r) < 1e-15);
        }
    }

    proptest! {
        #[test]
        fn composition_is_associative(
            a in rotation::<Icrs, StarTracker>(),
            b in rotation::<StarTracker, Body>(),
            c in rotation::<Body, Icrs>(),
        ) {
            let left = (c * b) * a;
            let right = c * (b * a);
            // Two quaternion products in f64: a few ulp of 1.
            prop_assert!(left.angle_to(&right) < 1e-14);
        }

        #[test]
        fn inverse_gives_identity(a in rotation::<Icrs, StarTracker>()) {
            prop_assert!((a.inverse() * a).angle() < 1e-14);
            prop_assert!((a * a.inverse()).angle() < 1e-14);
        }

        #[test]
        fn log_exp_round_trip(
            axis in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
                .prop_filter("axis", |(x, y, z)| x * x + y * y + z * z > 1e-2),
            angle in 0.0..(std::f64::consts::PI - 1e-6),
        ) {
            let axis = Vector3::new(axis.0, axis.1, axis.2).normalize();
            let v = axis * angle;
            let r = Rotation::<Icrs, StarTracker>::from_rotation_vector(v).unwrap();
            let back = r.rotation_vector();
            // Near pi the log map conditions as 1/(pi - angle) in w; 1e-9 rad holds to pi - 1e-6.
            prop_assert!((back - v).norm() < 1e-9, "v {v:?} back {back:?}");
        }

        #[test]
        fn matrix_round_trip(a in rotation::<Icrs, StarTracker>()) {
            let m = a.matrix();
            let b = Rotation::<Icrs, StarTracker>::from_matrix(&m).unwrap();
            prop_assert!(a.angle_to(&b) < 1e-12);
        }

        #[test]
        fn apply_matches_matrix(a in rotation::<Icrs, StarTracker>(),
                                v in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
                                    .prop_filter("v", |(x, y, z)| x * x + y * y + z * z > 1e-2)) {
            let u = UnitVector::<Icrs>::try_new([v.0, v.1, v.2]).unwrap();
            let by_q = a.apply(&u);
            let by_m = a.matrix() * u.as_vector();
            prop_assert!((by_q.as_vector() - by_m).norm() < 1e-14);
        }
    }

    #[test]
    fn checked_constructors_refuse_bad_numbers() {
        type R = Rotation<Icrs, StarTracker>;
        assert!(matches!(
            R::from_quaternion_wxyz(1.0, 0.0, 0.0, 0.01),
            Err(FrameError::NonUnitQuaternion { .. })
        ));
        assert!(R::from_quaternion_wxyz(1.0 + 5e-7, 0.0, 0.0, 0.0).is_ok());
        assert!(matches!(
            R::from_quaternion_wxyz(f64::NAN, 0.0, 0.0, 0.0),
            Err(FrameError::NotFinite { .. })
        ));
        let mut m = Matrix3::identity();
        m[(0, 1)] = 1e-8;
        assert!(matches!(
            R::from_matrix(&m),
            Err(FrameError::NotOrthonormal { .. })
        ));
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(matches!(
            R::from_matrix(&reflection),
            Err(FrameError::Reflection { .. })
        ));
        assert!(matches!(
            R::from_axis_angle([0.0, 0.0, 0.0], 1.0),
            Err(FrameError::ZeroLength { .. })
        ));
        assert!(matches!(
            R::from_axis_angle([0.0, 0.0, 1.0], f64::INFINITY),
            Err(FrameError::NotFinite { .. })
        ));
    }

    /// Kolmogorov-Smirnov distance of `samples` (sorted in place) against the CDF `cdf`.
    fn ks_distance(samples: &mut [f64], cdf: impl Fn(f64) -> f64) -> f64 {
        samples.sort_by(f64::total_cmp);
        let n = samples.len() as f64;
        samples
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let f = cdf(x);
                (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn uniform_rotations_have_the_haar_angle_and_axis_distributions() {
        use rand::SeedableRng;
        // Under the Haar measure the rotation angle has density (1 - cos t) / pi on [0, pi],
        // CDF (t - sin t) / pi, and the image of any fixed axis is uniform on the sphere (its
        // z component uniform on [-1, 1]). 20 000 seeded draws; the KS critical distance at
        // the 0.1 % level is 1.95 / sqrt(n) = 0.0138.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
        let n = 20_000;
        let critical = 1.95 / f64::from(n).sqrt();
        let (mut angles, mut zs) = (Vec::new(), Vec::new());
        let z = UnitVector::<Icrs>::try_new([0.0, 0.0, 1.0]).unwrap();
        for _ in 0..n {
            let r = Rotation::<Icrs, StarTracker>::uniform(&mut rng);
            angles.push(r.angle());
            zs.push(r.apply(&z).as_vector().z);
        }
        let d_angle = ks_distance(&mut angles, |t| (t - t.sin()) / std::f64::consts::PI);
        let d_axis = ks_distance(&mut zs, |z| (z + 1.0) / 2.0);
        assert!(d_angle < critical, "angle KS {d_angle} >= {critical}");
        assert!(d_axis < critical, "axis KS {d_axis} >= {critical}");
        // The test can fail: angles uniform on [0, pi] (a common wrong sampler) are far off.
        let mut wrong: Vec<f64> = (0..n)
            .map(|i| std::f64::consts::PI * (f64::from(i) + 0.5) / f64::from(n))
            .collect();
        assert!(
            ks_distance(&mut wrong, |t| (t - t.sin()) / std::f64::consts::PI) > 10.0 * critical
        );
    }

    #[test]
    fn uniform_is_the_campaigns_shoemake_stream() {
        use rand::{RngExt, SeedableRng};
        // Pins the algorithm and its component order, which the seeded campaign outputs
        // (frames.csv of the presets) depend on: three uniforms, then
        // q = (sqrt(u1) cos 2pi u3, sqrt(1-u1) sin 2pi u2, sqrt(1-u1) cos 2pi u2, sqrt(u1) sin 2pi u3).
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut b = a.clone();
        let r = Rotation::<Icrs, StarTracker>::uniform(&mut a);
        let (u1, u2, u3): (f64, f64, f64) = (b.random(), b.random(), b.random());
        let tau = std::f64::consts::TAU;
        let expected = [
            u1.sqrt() * (tau * u3).cos(),
            (1.0 - u1).sqrt() * (tau * u2).sin(),
            (1.0 - u1).sqrt() * (tau * u2).cos(),
            u1.sqrt() * (tau * u3).sin(),
        ];
        let q = r.quaternion().quaternion();
        let got = [q.w, q.i, q.j, q.k];
        for k in 0..4 {
            assert!(
                (got[k] - expected[k]).abs() < 1e-15,
                "{got:?} vs {expected:?}"
            );
        }
        // Exactly three draws: both generators are at the same place afterwards.
        assert_eq!(a.random::<u64>(), b.random::<u64>());
    }

    #[test]
    fn convention_matches_the_paper_matrix() {
        // About y by t, as a map of components, is the paper's C3 = [[c,0,s],[0,1,0],[-s,0,c]].
        let t = 0.3f64;
        let r = Rotation::<Icrs, StarTracker>::from_axis_angle([0.0, 1.0, 0.0], t).unwrap();
        let (s, c) = t.sin_cos();
        let expected = Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
        assert!((r.matrix() - expected).abs().max() < 1e-15);
    }

    #[test]
    fn serde_round_trip_checks_the_norm() {
        let r = Rotation::<Icrs, StarTracker>::from_axis_angle([1.0, 2.0, 3.0], 0.7).unwrap();
        let text = ron::to_string(&r).unwrap();
        let back: Rotation<Icrs, StarTracker> = ron::from_str(&text).unwrap();
        assert!(r.angle_to(&back) < 1e-15);
        assert!(ron::from_str::<Rotation<Icrs, StarTracker>>("(1.0, 0.5, 0.0, 0.0)").is_err());
    }
}
