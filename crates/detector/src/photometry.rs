//! Photometry: from a star's V magnitude to the photo-electrons it puts on the detector.
//!
//! `electrons = Z * 10^(-0.4 V) * A * t * T * QE`, with
//! - `Z` the zero point, the photon rate of a V = 0 star per square metre of aperture over the
//!   sensor's band. The default [`ZERO_POINT_PHOTONS_PER_S_M2`] = 1.9e10 photons s^-1 m^-2 comes
//!   from the V = 0 flux density 3.64e-11 W m^-2 nm^-1 at 550 nm (Bessell 1998), that is
//!   1.0e8 photons s^-1 m^-2 nm^-1, times an effective bandwidth of 190 nm for a silicon sensor
//!   and a solar-type star (the same figure as the star-tracker literature's "19 100 photons per
//!   mm^2 per second for a magnitude 0 star");
//! - `A = pi D^2 / 4 (1 - obstruction)` the collecting area, `t` the exposure time, `T` the
//!   optics transmission and `QE` the quantum efficiency averaged over the band.

use serde::{Deserialize, Serialize};

use crate::DetectorError;

/// Photon rate of a V = 0 star per square metre over the band (see the module docs).
pub const ZERO_POINT_PHOTONS_PER_S_M2: f64 = 1.9e10;

/// The photometric parameters of a camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Photometry {
    /// Photons per second per square metre from a V = 0 star over the band.
    pub zero_point_photons_per_s_m2: f64,
    /// Entrance-aperture diameter, metres.
    pub aperture_m: f64,
    /// Fraction of the aperture's area blocked by a central obstruction, `[0, 1)`.
    pub obstruction: f64,
    /// Exposure time, seconds.
    pub exposure_s: f64,
    /// Optics transmission, `(0, 1]`.
    pub transmission: f64,
    /// Quantum efficiency averaged over the band, `(0, 1]`.
    pub quantum_efficiency: f64,
}

impl Photometry {
    /// The paper's camera as chosen here (the paper gives no photometry): a 25 mm aperture
    /// (f/2.6 with the 64.5 mm focal length of [`crate::CameraModel::paper`]), 20 ms exposure,
    /// transmission 0.8, QE 0.6. A V = 6.5 star gives 225 e-, which with
    /// [`crate::Sensor::paper`] is a signal-to-noise ratio of about 9.6: the camera sees
    /// stars to about V 6.5 at a 5-sigma peak threshold, as the paper says.
    pub fn paper() -> Self {
        Self {
            zero_point_photons_per_s_m2: ZERO_POINT_PHOTONS_PER_S_M2,
            aperture_m: 0.025,
            obstruction: 0.0,
            exposure_s: 0.02,
            transmission: 0.8,
            quantum_efficiency: 0.6,
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectorError> {
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "zero_point_photons_per_s_m2",
                self.zero_point_photons_per_s_m2,
                self.zero_point_photons_per_s_m2 > 0.0,
                "a finite number > 0",
            ),
            (
                "aperture_m",
                self.aperture_m,
                self.aperture_m > 0.0,
                "a finite number > 0",
            ),
            (
                "obstruction",
                self.obstruction,
                (0.0..1.0).contains(&self.obstruction),
                "a fraction in [0, 1)",
            ),
            (
                "exposure_s",
                self.exposure_s,
                self.exposure_s > 0.0,
                "a finite number > 0",
            ),
            (
                "transmission",
                self.transmission,
                self.transmission > 0.0 && self.transmission <= 1.0,
                "a fraction in (0, 1]",
            ),
            (
                "quantum_efficiency",
                self.quantum_efficiency,
                self.quantum_efficiency > 0.0 && self.quantum_efficiency <= 1.0,
                "a fraction in (0, 1]",
            ),
        ];
        crate::error::check_fields(&checks)
    }

    /// Photo-electrons collected from a V = 0 star in one exposure.
    pub fn zero_mag_electrons(&self) -> f64 {
        let area = std::f64::consts::PI * self.aperture_m * self.aperture_m / 4.0
            * (1.0 - self.obstruction);
        self.zero_point_photons_per_s_m2
            * area
            * self.exposure_s
            * self.transmission
            * self.quantum_efficiency
    }

    /// Photo-electrons collected from a star of magnitude `v_mag` in one exposure.
    pub fn electrons(&self, v_mag: f64) -> f64 {
        self.zero_mag_electrons() * 10f64.powf(-0.4 * v_mag)
    }

    /// The magnitude of a star giving `electrons` photo-electrons (the inverse of
    /// [`Photometry::electrons`]); infinite for zero or negative signal.
    pub fn magnitude(&self, electrons: f64) -> f64 {
        // The instrumental magnitude of the signal in units of a zero-magnitude star's.
        crate::flux_magnitude(electrons / self.zero_mag_electrons()).unwrap_or(f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_signal() {
        let p = Photometry::paper();
        p.validate().unwrap();
        // 1.9e10 * pi 0.0125^2 * 0.02 * 0.8 * 0.6 * 10^-2.6 = 224.90 e-, by hand; 0.01 e-
        // covers the rounding of the hand computation.
        assert!(
            (p.electrons(6.5) - 224.90).abs() < 0.01,
            "{}",
            p.electrons(6.5)
        );
        // Five magnitudes are a factor 100, exactly in the formula (1e-12 relative rounding).
        assert!((p.electrons(1.5) / p.electrons(6.5) - 100.0).abs() < 1e-10);
        for v in [-1.0, 3.3, 6.5, 9.0] {
            assert!((p.magnitude(p.electrons(v)) - v).abs() < 1e-12);
        }
        assert!(p.magnitude(0.0).is_infinite());
    }

    #[test]
    fn bad_values_are_named() {
        let bad = Photometry {
            exposure_s: 0.0,
            ..Photometry::paper()
        };
        let e = bad.validate().unwrap_err();
        assert!(e.to_string().contains("exposure_s"), "{e}");
        let bad = Photometry {
            transmission: f64::NAN,
            ..Photometry::paper()
        };
        assert!(bad.validate().is_err());
    }
}
