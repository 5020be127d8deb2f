//! The sensor and optics blur: PSF, background, dark signal, read noise, ADC; and the
//! theoretical centroid error that follows from them.
//!
//! # Noise model
//!
//! A pixel collects `star + background + dark` photo-electrons, each a Poisson variable, plus
//! Gaussian read noise of `read_noise_e`; the ADC converts `value / gain + bias` to an integer,
//! clipped at `0` and `2^adc_bits - 1`, and the well saturates at `full_well_e`. So the
//! per-pixel noise variance without the star is
//! `b = background + dark + read_noise^2 + gain^2 / 12` (e-^2), the last term the ADC's
//! quantisation.
//!
//! # Centroid error
//!
//! The PSF is a circular Gaussian of standard deviation `s` px; integrated over square pixels
//! its profile is close to a Gaussian of variance `p^2 = s^2 + 1/12`. The extractor's
//! estimator ([`crate::extract`]) is the Gaussian-windowed centroid: the position `c` where
//! `sum_i I_i W_i (x_i - c) = 0` with `W_i = exp(-|x_i - c|^2 / (2 w^2))`. Propagating the
//! pixel noise (`N g_i + b` for a star of `N` e- and profile `g`) through that equation to
//! first order gives, per axis,
//!
//! `sigma^2 = [ N u^4 / p^2 + b pi w^4 / 2 ] / [ N (w^2 / (p^2 + w^2))^2 ]^2`,
//! `u^2 = p^2 w^2 / (w^2 + 2 p^2)`.
//!
//! With `w = p` this is `16 p^2 / (9 N) + 8 pi p^4 b / N^2`: the background term equals the
//! Cramer-Rao bound `8 pi p^4 b / N^2`, the shot-noise term is 16/9 of the bound `p^2 / N`.
//! [`Sensor::centroid_sigma_px`] evaluates it; [`Sensor::cramer_rao_sigma_px`] gives the
//! bound for comparison.

use serde::{Deserialize, Serialize};

use crate::DetectorError;

/// The sensor and blur of a camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// Standard deviation of the Gaussian point-spread function, pixels (> 0).
    pub psf_sigma_px: f64,
    /// Sky and stray-light background per pixel per exposure, e- (>= 0).
    pub background_e: f64,
    /// Dark signal per pixel per exposure, e- (>= 0).
    pub dark_e: f64,
    /// Read noise, e- RMS (>= 0).
    pub read_noise_e: f64,
    /// Conversion gain, e- per ADU (> 0).
    pub gain_e_per_adu: f64,
    /// Offset added by the ADC, ADU (>= 0), so that negative noise is not clipped.
    pub bias_adu: f64,
    /// ADC resolution, bits (1..=16).
    pub adc_bits: u32,
    /// Full-well capacity, e- (> 0).
    pub full_well_e: f64,
    /// Mean number of hot pixels per frame (Poisson), each a single pixel with extra signal.
    pub hot_pixels_per_frame: f64,
    /// Extra signal of a hot pixel, e-: uniform in `[min, max]`.
    pub hot_pixel_e: [f64; 2],
}

impl Sensor {
    /// The paper's camera as chosen here (the paper gives none of these): PSF sigma 1.0 px
    /// (a slightly defocused star-tracker lens), 0.5 e- of background and 0.4 e- of dark
    /// signal per pixel per 20 ms exposure, 5 e- read noise, 2.5 e-/ADU, 12-bit ADC with a
    /// 64 ADU bias (so the 10 000 e- full well maps to 4064 ADU, just inside the ADC's
    /// 4095), no hot pixels.
    pub fn paper() -> Self {
        Self {
            psf_sigma_px: 1.0,
            background_e: 0.5,
            dark_e: 0.4,
            read_noise_e: 5.0,
            gain_e_per_adu: 2.5,
            bias_adu: 64.0,
            adc_bits: 12,
            full_well_e: 10_000.0,
            hot_pixels_per_frame: 0.0,
            hot_pixel_e: [200.0, 2000.0],
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectorError> {
        let positive = "a finite number > 0";
        let non_negative = "a finite number >= 0";
        let checks: [(&'static str, f64, bool, &'static str); 9] = [
            (
                "psf_sigma_px",
                self.psf_sigma_px,
                self.psf_sigma_px > 0.0,
                positive,
            ),
            (
                "background_e",
                self.background_e,
                self.background_e >= 0.0,
                non_negative,
            ),
            ("dark_e", self.dark_e, self.dark_e >= 0.0, non_negative),
            (
                "read_noise_e",
                self.read_noise_e,
                self.read_noise_e >= 0.0,
                non_negative,
            ),
            (
                "gain_e_per_adu",
                self.gain_e_per_adu,
                self.gain_e_per_adu > 0.0,
                positive,
            ),
            (
                "bias_adu",
                self.bias_adu,
                self.bias_adu >= 0.0,
                non_negative,
            ),
            (
                "full_well_e",
                self.full_well_e,
                self.full_well_e > 0.0,
                positive,
            ),
            (
                "hot_pixels_per_frame",
                self.hot_pixels_per_frame,
                self.hot_pixels_per_frame >= 0.0,
                non_negative,
            ),
            (
                "hot_pixel_e",
                self.hot_pixel_e[1] - self.hot_pixel_e[0],
                self.hot_pixel_e[0] >= 0.0 && self.hot_pixel_e[1] >= self.hot_pixel_e[0],
                "[min, max] with 0 <= min <= max (value shown: max - min)",
            ),
        ];
        crate::error::check_fields(&checks)?;
        if !(1..=16).contains(&self.adc_bits) {
            return Err(DetectorError::BadParameter {
                field: "adc_bits",
                value: f64::from(self.adc_bits),
                expected: "1 to 16 bits",
            });
        }
        Ok(())
    }

    /// The largest ADC output, ADU.
    pub fn max_adu(&self) -> u16 {
        // adc_bits is 1..=16 once validated; clamp so an unvalidated value cannot overflow.
        let bits = self.adc_bits.clamp(1, 16);
        ((1u32 << bits) - 1) as u16
    }

    /// Per-pixel noise variance without a star, e-^2: background, dark, read noise and
    /// ADC quantisation.
    pub fn pixel_variance_e2(&self) -> f64 {
        self.background_e
            + self.dark_e
            + self.read_noise_e * self.read_noise_e
            + self.gain_e_per_adu * self.gain_e_per_adu / 12.0
    }

    /// Variance of the pixel-integrated PSF profile, px^2: `s^2 + 1/12`.
    pub fn profile_variance_px2(&self) -> f64 {
        self.psf_sigma_px * self.psf_sigma_px + 1.0 / 12.0
    }

    /// Signal-to-noise ratio of a star of `electrons` e-: `N / sqrt(N + 4 pi p^2 b)`, where
    /// `4 pi p^2` is the noise-equivalent area of the Gaussian profile.
    pub fn snr(&self, electrons: f64) -> f64 {
        let area = 4.0 * std::f64::consts::PI * self.profile_variance_px2();
        electrons / (electrons + area * self.pixel_variance_e2()).sqrt()
    }

    /// The star signal (e-) that gives signal-to-noise ratio `snr` (the inverse of
    /// [`Sensor::snr`]).
    pub fn electrons_for_snr(&self, snr: f64) -> f64 {
        let area = 4.0 * std::f64::consts::PI * self.profile_variance_px2();
        let s2 = snr * snr;
        // N^2 = s2 (N + a b): the positive root.
        0.5 * (s2 + (s2 * s2 + 4.0 * s2 * area * self.pixel_variance_e2()).sqrt())
    }

    /// Theoretical per-axis centroid error (px RMS) of the Gaussian-windowed centroid with
    /// window sigma `window_sigma_px`, for a star of `electrons` e- (module docs).
    pub fn centroid_sigma_px(&self, electrons: f64, window_sigma_px: f64) -> f64 {
        let p2 = self.profile_variance_px2();
        let w2 = window_sigma_px * window_sigma_px;
        let u2 = p2 * w2 / (w2 + 2.0 * p2);
        let d = electrons * (w2 / (p2 + w2)).powi(2);
        let num = electrons * u2 * u2 / p2
            + self.pixel_variance_e2() * std::f64::consts::PI * w2 * w2 / 2.0;
        num.sqrt() / d
    }

    /// The Cramer-Rao bound on the per-axis centroid error (px), in the usual approximation
    /// `p^2 / N + 8 pi p^4 b / N^2`.
    pub fn cramer_rao_sigma_px(&self, electrons: f64) -> f64 {
        let p2 = self.profile_variance_px2();
        (p2 / electrons
            + 8.0 * std::f64::consts::PI * p2 * p2 * self.pixel_variance_e2()
                / (electrons * electrons))
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theory_limits() {
        let s = Sensor::paper();
        s.validate().unwrap();
        let w = s.profile_variance_px2().sqrt();
        let p2 = s.profile_variance_px2();
        // Bright limit: background negligible, sigma^2 -> 16 p^2 / (9 N) (closed form above);
        // at N = 1e9 the background term is 1e-6 of it.
        let n = 1e9;
        let sig = s.centroid_sigma_px(n, w);
        assert!((sig * sig / (16.0 * p2 / (9.0 * n)) - 1.0).abs() < 1e-5);
        // Faint limit: the background term equals the Cramer-Rao bound's (2e-3 relative: the
        // shot-noise terms are ~1e-4 of the total at N = 1).
        let n = 1.0;
        let ratio = s.centroid_sigma_px(n, w) / s.cramer_rao_sigma_px(n);
        assert!((ratio - 1.0).abs() < 2e-3, "{ratio}");
        // SNR inverse, exact to rounding.
        for snr in [5.0, 50.0, 500.0] {
            assert!((s.snr(s.electrons_for_snr(snr)) - snr).abs() < 1e-9 * snr);
        }
    }

    #[test]
    fn bad_values_are_named() {
        let bad = Sensor {
            adc_bits: 20,
            ..Sensor::paper()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("adc_bits"));
        let bad = Sensor {
            psf_sigma_px: -1.0,
            ..Sensor::paper()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("psf_sigma_px")
        );
    }
}
