//! `UnitVector<F>`: a direction with its components in frame `F`.

use std::fmt;
use std::marker::PhantomData;

use nalgebra::Vector3;

use crate::{Frame, FrameError};

/// A unit vector whose components are given in frame `F`: a star direction in [`crate::Icrs`],
/// a boresight in [`crate::Camera`].
pub struct UnitVector<F: Frame> {
    v: Vector3<f64>,
    frame: PhantomData<F>,
}

impl<F: Frame> UnitVector<F> {
    /// Normalises `v`; refuses non-finite components and vectors shorter than 1e-150.
    pub fn try_new(v: [f64; 3]) -> Result<Self, FrameError> {
        Self::try_from_vector(Vector3::from(v))
    }

    /// Normalises `v`; refuses non-finite components and vectors shorter than 1e-150.
    pub fn try_from_vector(v: Vector3<f64>) -> Result<Self, FrameError> {
        if !v.iter().all(|c| c.is_finite()) {
            return Err(FrameError::NotFinite { what: "vector" });
        }
        let norm = v.norm();
        if norm < 1e-150 {
            return Err(FrameError::ZeroLength {
                what: "vector",
                norm,
            });
        }
        Ok(Self::from_unit_unchecked(v / norm))
    }

    /// Wraps a vector the caller knows to be of unit norm (for example the output of a
    /// rotation). Not checked.
    pub fn from_unit_unchecked(v: Vector3<f64>) -> Self {
        Self {
            v,
            frame: PhantomData,
        }
    }

    /// The direction of longitude `lon` and latitude `lat` (radians) in `F`:
    /// `(cos lat cos lon, cos lat sin lon, sin lat)`. For [`crate::Icrs`] these are right
    /// ascension and declination.
    pub fn from_lon_lat(lon: f64, lat: f64) -> Self {
        let (sl, cl) = lon.sin_cos();
        let (sb, cb) = lat.sin_cos();
        Self::from_unit_unchecked(Vector3::new(cb * cl, cb * sl, sb))
    }

    /// Longitude in `[0, 2 pi)` and latitude in `[-pi/2, pi/2]`, radians.
    pub fn to_lon_lat(&self) -> (f64, f64) {
        let lon = self.v.y.atan2(self.v.x).rem_euclid(std::f64::consts::TAU);
        let lat = self.v.z.atan2(self.v.xy().norm());
        (lon, lat)
    }

    /// The components.
    pub fn as_vector(&self) -> &Vector3<f64> {
        &self.v
    }

    /// The components as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.v.x, self.v.y, self.v.z]
    }

    /// The dot product, the cosine of the angle between the two directions.
    pub fn dot(&self, other: &Self) -> f64 {
        self.v.dot(&other.v)
    }

    /// The angle (radians, `[0, pi]`) between two directions of the same frame, accurate at
    /// all angles (atan2 of the cross and dot products, not arccos).
    pub fn angle_to(&self, other: &Self) -> f64 {
        self.v.cross(&other.v).norm().atan2(self.v.dot(&other.v))
    }
}

impl<F: Frame> Clone for UnitVector<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F: Frame> Copy for UnitVector<F> {}

impl<F: Frame> PartialEq for UnitVector<F> {
    fn eq(&self, other: &Self) -> bool {
        self.v == other.v
    }
}

impl<F: Frame> fmt::Debug for UnitVector<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "UnitVector<{}>({}, {}, {})",
            F::NAME,
            self.v.x,
            self.v.y,
            self.v.z
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Icrs;

    #[test]
    fn lon_lat_round_trip() {
        for &(lon, lat) in &[(0.1, 0.2), (6.0, -1.5), (3.0, 1.5)] {
            let u = UnitVector::<Icrs>::from_lon_lat(lon, lat);
            let (lo, la) = u.to_lon_lat();
            // Trigonometric round trip: a few ulp.
            assert!((lo - lon).abs() < 1e-12 && (la - lat).abs() < 1e-12);
        }
    }

    #[test]
    fn small_angles_are_accurate() {
        let a = UnitVector::<Icrs>::from_lon_lat(1.0, 0.5);
        let b = UnitVector::<Icrs>::from_lon_lat(1.0, 0.5 + 1e-10);
        // arccos of the dot product would give ~1.5e-8 here; atan2 keeps 1e-10 to 1e-6 relative.
        assert!((a.angle_to(&b) - 1e-10).abs() < 1e-16);
    }

    #[test]
    fn try_new_normalises_and_the_accessors_read_the_components() {
        // (3, 0, 4) has norm 5 exactly: (0.6, 0, 0.8) to an ulp.
        let u = UnitVector::<Icrs>::try_new([3.0, 0.0, 4.0]).unwrap();
        let [x, y, z] = u.to_array();
        assert!((x - 0.6).abs() < 1e-15 && y == 0.0 && (z - 0.8).abs() < 1e-15);
        assert_eq!(
            u.to_array(),
            [u.as_vector().x, u.as_vector().y, u.as_vector().z]
        );
        // A direction with three distinct components, read back from the defining formula.
        let (lon, lat) = (0.3_f64, -0.4_f64);
        let v = UnitVector::<Icrs>::from_lon_lat(lon, lat);
        let expected = [lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()];
        for (got, want) in v.to_array().iter().zip(expected) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
    }

    #[test]
    fn dot_is_the_cosine_and_equality_is_componentwise() {
        // Two directions 0.5 rad apart on the equator: the dot product is cos 0.5 to an ulp.
        let a = UnitVector::<Icrs>::from_lon_lat(0.2, 0.0);
        let b = UnitVector::<Icrs>::from_lon_lat(0.7, 0.0);
        assert!((a.dot(&b) - 0.5_f64.cos()).abs() < 1e-15, "{}", a.dot(&b));
        assert!((a.dot(&a) - 1.0).abs() < 1e-15);
        // Equal to a copy of itself, not to another direction.
        let copy = a;
        assert!(a == copy);
        assert!(a != b);
    }

    #[test]
    fn refuses_bad_vectors() {
        assert!(UnitVector::<Icrs>::try_new([0.0, 0.0, 0.0]).is_err());
        assert!(UnitVector::<Icrs>::try_new([f64::NAN, 0.0, 1.0]).is_err());
    }
}
