//! The image-level simulator: renders a frame from star positions and signals.
//!
//! Each star is a circular Gaussian PSF of [`Sensor::psf_sigma_px`] integrated exactly over
//! every pixel (a product of two differences of `erf`, out to 6 sigma), drawn with Poisson shot
//! noise. Every pixel receives background plus dark signal and read noise: the sum of a
//! Poisson variable of mean `background + dark` and a Gaussian of sigma `read_noise` is drawn
//! as one Gaussian of variance `background + dark + read_noise^2` (for the paper's sensor,
//! 0.9 e- of Poisson mean under 5 e- of read noise: the excess kurtosis of the sum is 0.001).
//! Hot pixels add a uniform extra signal to single pixels. The well saturates at
//! [`Sensor::full_well_e`]; the ADC gives `round(e / gain + bias)` clipped to its range.
//!
//! Speed: a pixel without star signal has a discrete distribution of ADC values (the
//! quantised Gaussian). [`Renderer::new`] tabulates its inverse CDF at 2^-32 resolution, so a
//! background pixel costs 32 random bits and a table look-up; values beyond about 6.2 sigma
//! (probability below 5e-10 per pixel) are not produced. Pixels with star signal are drawn
//! in full (Gaussian plus Poisson, then the well and the ADC).
//!
//! Randomness: the caller's generator seeds a `Xoshiro256PlusPlus` for the per-pixel noise
//! (a million draws per frame), so a frame depends only on the caller's generator state.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::{Distribution, Poisson, StandardNormal};

use crate::{DetectorError, GreyImage, Sensor};

/// A star to render: its true position (pixels, the crate's convention) and mean signal (e-).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderStar {
    /// True centroid, pixels.
    pub pixel: [f64; 2],
    /// Mean photo-electrons of the whole PSF (before saturation).
    pub electrons: f64,
}

/// Renders frames of one size with one sensor, reusing its buffers between frames.
#[derive(Debug, Clone)]
pub struct Renderer {
    sensor: Sensor,
    width: u32,
    height: u32,
    /// Mean star signal per pixel (e-), zero outside the star windows.
    star_mean: Vec<f32>,
    /// The windows written into `star_mean`, to clear them afterwards: (x0, y0, x1, y1).
    touched: Vec<[usize; 4]>,
    /// Per-column and per-row pixel fractions of one star.
    fx: Vec<f64>,
    fy: Vec<f64>,
    background: BackgroundSampler,
}

/// Inverse-CDF sampler of the ADC value of a pixel without star signal.
#[derive(Debug, Clone)]
struct BackgroundSampler {
    /// Smallest ADC value with non-zero probability (at 2^-32 resolution).
    lowest: u16,
    /// `cdf[k]`: P(value <= lowest + k) * 2^32, rounded; the last entry is 2^32.
    cdf: Vec<u64>,
    /// For each top-16-bit bin of the uniform, the value at the bin's start (65 537 entries:
    /// the last is the largest value). Where a bin's start differs from the next one's, the
    /// value may change inside the bin and the CDF is searched.
    bins: Vec<u16>,
}

impl BackgroundSampler {
    fn new(sensor: &Sensor) -> Self {
        let base = sensor.background_e + sensor.dark_e;
        let sd = (base + sensor.read_noise_e * sensor.read_noise_e).sqrt();
        let gain = sensor.gain_e_per_adu;
        let max = sensor.max_adu();
        let to_adu = |e: f64| {
            (e / gain + sensor.bias_adu)
                .round()
                .clamp(0.0, f64::from(max))
        };
        // P(e <= t) for the Gaussian; a zero sd is a step.
        let cdf_e = |t: f64| {
            if sd > 0.0 {
                0.5 * libm::erfc(-(t - base) / (sd * std::f64::consts::SQRT_2))
            } else if t >= base {
                1.0
            } else {
                0.0
            }
        };
        let scale = 4_294_967_296.0; // 2^32
        let lo = to_adu(base - 8.0 * sd) as u16;
        let hi = to_adu(base + 8.0 * sd) as u16;
        let mut lowest = lo;
        let mut cdf = Vec::new();
        for v in lo..=hi {
            // value <= v  <=>  e <= (v + 0.5 - bias) gain (and the clip at 0 and max).
            let p = if v >= max || v == hi {
                1.0
            } else {
                cdf_e((f64::from(v) + 0.5 - sensor.bias_adu) * gain)
            };
            let c = (p * scale).round() as u64;
            if c == 0 {
                lowest = v + 1;
                continue;
            }
            cdf.push(c.min(1 << 32));
            if c >= 1 << 32 {
                break;
            }
        }
        if cdf.is_empty() {
            cdf.push(1 << 32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1 << 32;
        }
        let value_at = |u: u64| -> u16 {
            let k = cdf.partition_point(|&c| c <= u);
            lowest + k.min(cdf.len() - 1) as u16
        };
        let mut bins: Vec<u16> = (0..1u64 << 16).map(|b| value_at(b << 16)).collect();
        bins.push(value_at((1 << 32) - 1));
        Self { lowest, cdf, bins }
    }

    #[inline]
    fn sample(&self, u: u32) -> u16 {
        let k = (u >> 16) as usize;
        let v = self.bins[k];
        if v == self.bins[k + 1] {
            return v;
        }
        let u = u64::from(u);
        let k = self.cdf.partition_point(|&c| c <= u);
        self.lowest + k.min(self.cdf.len() - 1) as u16
    }
}

/// Pixel fraction of a unit Gaussian (`sigma`, centre `c`) between `a` and `b`.
fn gauss_fraction(a: f64, b: f64, c: f64, sigma: f64) -> f64 {
    let k = 1.0 / (sigma * std::f64::consts::SQRT_2);
    0.5 * (libm::erf((b - c) * k) - libm::erf((a - c) * k))
}

impl Renderer {
    /// A renderer for `width x height` frames; validates the sensor.
    pub fn new(sensor: Sensor, width: u32, height: u32) -> Result<Self, DetectorError> {
        sensor.validate()?;
        if width == 0 || height == 0 {
            return Err(DetectorError::BadParameter {
                field: "width_px/height_px",
                value: 0.0,
                expected: "an image of at least 1 x 1 pixels",
            });
        }
        Ok(Self {
            sensor,
            width,
            height,
            star_mean: vec![0.0; (width as usize) * (height as usize)],
            touched: Vec::new(),
            fx: Vec::new(),
            fy: Vec::new(),
            background: BackgroundSampler::new(&sensor),
        })
    }

    /// The sensor.
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// The mean (noise-free) star signal, e-, that [`Renderer::render`] would put into pixel
    /// `(x, y)` for `stars` (no background): for tests and the theory of the centroid error.
    pub fn expected_star_signal(&self, stars: &[RenderStar], x: u32, y: u32) -> f64 {
        let s = self.sensor.psf_sigma_px;
        let (x0, y0) = (f64::from(x), f64::from(y));
        stars
            .iter()
            .map(|st| {
                st.electrons
                    * gauss_fraction(x0, x0 + 1.0, st.pixel[0], s)
                    * gauss_fraction(y0, y0 + 1.0, st.pixel[1], s)
            })
            .sum()
    }

    /// Renders `stars` into `out` (resized to the renderer's size, 16-bit deep if the ADC has
    /// more than 8 bits, else 8). Stars off the image contribute the part of their PSF that
    /// falls on it.
    pub fn render(&mut self, stars: &[RenderStar], rng: &mut impl Rng, out: &mut GreyImage) {
        let (w, h) = (self.width as usize, self.height as usize);
        let sensor = self.sensor;
        let bits = if sensor.adc_bits > 8 { 16 } else { 8 };
        if out.width() != self.width || out.height() != self.height || out.bit_depth() != bits {
            // Sizes were validated in `new`, so this cannot fail; keep `out` if it did.
            if let Ok(img) = GreyImage::filled(self.width, self.height, bits, 0) {
                *out = img;
            }
        }
        let mut noise_rng = Xoshiro256PlusPlus::seed_from_u64(rng.next_u64());

        // Star means, separable: fraction per column times fraction per row.
        let s = sensor.psf_sigma_px;
        let reach = (6.0 * s).ceil() + 1.0;
        for st in stars {
            if !(st.electrons > 0.0 && st.pixel[0].is_finite() && st.pixel[1].is_finite()) {
                continue;
            }
            let x0 = (st.pixel[0] - reach).floor().max(0.0);
            let x1 = (st.pixel[0] + reach).ceil().min(w as f64);
            let y0 = (st.pixel[1] - reach).floor().max(0.0);
            let y1 = (st.pixel[1] + reach).ceil().min(h as f64);
            if x0 >= x1 || y0 >= y1 {
                continue;
            }
            let (x0, x1, y0, y1) = (x0 as usize, x1 as usize, y0 as usize, y1 as usize);
            self.fx.clear();
            self.fx.extend((x0..x1).map(|i| {
                let a = i as f64;
                gauss_fraction(a, a + 1.0, st.pixel[0], s)
            }));
            self.fy.clear();
            self.fy.extend((y0..y1).map(|j| {
                let a = j as f64;
                gauss_fraction(a, a + 1.0, st.pixel[1], s)
            }));
            for (j, fy) in (y0..y1).zip(&self.fy) {
                let row = &mut self.star_mean[j * w + x0..j * w + x1];
                for (m, fx) in row.iter_mut().zip(&self.fx) {
                    *m += (st.electrons * fx * fy) as f32;
                }
            }
            self.touched.push([x0, y0, x1, y1]);
        }

        // Every pixel: background + dark + read noise (one Gaussian), plus the star's shot
        // noise where there is star signal, then saturation and the ADC.
        let base = sensor.background_e + sensor.dark_e;
        let sd = (base + sensor.read_noise_e * sensor.read_noise_e).sqrt();
        let full = sensor.full_well_e;
        let inv_gain = 1.0 / sensor.gain_e_per_adu;
        let bias = sensor.bias_adu;
        let max_adu = f64::from(sensor.max_adu());
        let to_adu = |e: f64| -> u16 {
            let e = e.min(full);
            (e * inv_gain + bias).round().clamp(0.0, max_adu) as u16
        };
        let pixels = out.pixels_mut();
        let background = &self.background;
        // Every pixel from the background table (two per 64 random bits) ...
        let mut pairs = pixels.chunks_exact_mut(2);
        for p in &mut pairs {
            let bits = noise_rng.next_u64();
            p[0] = background.sample(bits as u32);
            p[1] = background.sample((bits >> 32) as u32);
        }
        for p in pairs.into_remainder() {
            *p = background.sample(noise_rng.next_u64() as u32);
        }
        // ... then the pixels with star signal drawn in full; clearing `star_mean` on the way
        // marks a pixel done where windows overlap, and leaves the buffer zero for the next
        // frame.
        for &[x0, y0, x1, y1] in &self.touched {
            for j in y0..y1 {
                let row = j * w + x0..j * w + x1;
                for (p, m) in pixels[row.clone()].iter_mut().zip(&mut self.star_mean[row]) {
                    if *m > 0.0 {
                        let z: f64 = StandardNormal.sample(&mut noise_rng);
                        *p = to_adu(base + sd * z + poisson(f64::from(*m), &mut noise_rng));
                        *m = 0.0;
                    }
                }
            }
        }
        self.touched.clear();

        // Hot pixels.
        if sensor.hot_pixels_per_frame > 0.0 {
            let n = poisson(sensor.hot_pixels_per_frame, &mut noise_rng) as usize;
            let [lo, hi] = sensor.hot_pixel_e;
            for _ in 0..n {
                let i = noise_rng.random_range(0..w * h);
                let extra = if hi > lo {
                    noise_rng.random_range(lo..=hi)
                } else {
                    lo
                };
                let e = (f64::from(pixels[i]) - bias) * sensor.gain_e_per_adu + extra;
                pixels[i] = to_adu(e);
            }
        }
    }
}

/// A Poisson variate of mean `mean` (0 for a non-positive or non-finite mean).
pub(crate) fn poisson(mean: f64, rng: &mut impl Rng) -> f64 {
    if !(mean > 0.0 && mean.is_finite()) {
        return 0.0;
    }
    // `Poisson::new` fails only for a non-positive, non-finite or astronomically large mean.
    match Poisson::new(mean) {
        Ok(d) => d.sample(rng),
        Err(_) => mean,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn flux_and_noise_statistics() {
        let sensor = Sensor {
            bias_adu: 100.0,
            gain_e_per_adu: 1.0,
            adc_bits: 16,
            full_well_e: 1e9,
            ..Sensor::paper()
        };
        let mut r = Renderer::new(sensor, 64, 64).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut img = GreyImage::filled(1, 1, 16, 0).unwrap();
        let star = RenderStar {
            pixel: [30.3, 31.8],
            electrons: 50_000.0,
        };
        let mut sums = Vec::new();
        let mut bg = Vec::new();
        for _ in 0..200 {
            r.render(&[star], &mut rng, &mut img);
            let mut total = 0.0;
            for y in 20..44 {
                for x in 20..44 {
                    total += f64::from(img.get(x, y).unwrap()) - 100.0 - 0.9;
                }
            }
            sums.push(total);
            // Background far from the star.
            for x in 0..10 {
                bg.push(f64::from(img.get(x, 2).unwrap()) - 100.0);
            }
        }
        let mean = sums.iter().sum::<f64>() / sums.len() as f64;
        // The star's mean: 50 000 e- inside the 24 x 24 box (it holds 1 - 1e-30 of the PSF).
        // Noise of the mean of 200 sums: sqrt(50 000 + 576 * 26) / sqrt(200) = 18 e-; 4 sigma.
        assert!((mean - 50_000.0).abs() < 72.0, "{mean}");
        let bmean = bg.iter().sum::<f64>() / bg.len() as f64;
        let bvar = bg.iter().map(|v| (v - bmean).powi(2)).sum::<f64>() / (bg.len() - 1) as f64;
        // Background: mean 0.9 e-, variance 0.9 + 25 + 1/12 (quantisation) = 25.98 e-^2;
        // 2000 samples: standard error of the variance ~ 26 sqrt(2/2000) = 0.8; 4 sigma.
        assert!((bmean - 0.9).abs() < 0.5, "{bmean}");
        assert!((bvar - 25.98).abs() < 3.3, "{bvar}");
    }

    #[test]
    fn background_table_matches_the_quantised_gaussian() {
        // The tabulated sampler against its definition: P(value = v) for the quantised
        // Gaussian, from erfc. 400 000 draws: each probability to ~1e-3 absolute (4 sigma).
        let sensor = Sensor::paper();
        let sampler = BackgroundSampler::new(&sensor);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut counts = std::collections::BTreeMap::new();
        let n = 400_000u32;
        for _ in 0..n {
            *counts
                .entry(sampler.sample(rng.next_u64() as u32))
                .or_insert(0usize) += 1;
        }
        let base = sensor.background_e + sensor.dark_e;
        let sd = (base + sensor.read_noise_e.powi(2)).sqrt();
        let cdf = |v: f64| {
            let t = (v + 0.5 - sensor.bias_adu) * sensor.gain_e_per_adu;
            0.5 * libm::erfc(-(t - base) / (sd * std::f64::consts::SQRT_2))
        };
        for v in 56u16..74 {
            let p = cdf(f64::from(v)) - cdf(f64::from(v) - 1.0);
            let got = *counts.get(&v).unwrap_or(&0) as f64 / f64::from(n);
            assert!(
                (got - p).abs() < 4.0 * (p / f64::from(n)).sqrt() + 1e-4,
                "{v}: {got} vs {p}"
            );
        }
    }

    #[test]
    fn expected_signal_integrates_to_flux() {
        let r = Renderer::new(Sensor::paper(), 32, 32).unwrap();
        let star = RenderStar {
            pixel: [16.25, 15.6],
            electrons: 1000.0,
        };
        let mut total = 0.0;
        for y in 0..32 {
            for x in 0..32 {
                total += r.expected_star_signal(&[star], x, y);
            }
        }
        // erf differences telescope: the sum is the fraction inside the image, 1 - 1e-50.
        assert!((total - 1000.0).abs() < 1e-9, "{total}");
    }

    #[test]
    fn saturation_and_hot_pixels() {
        let sensor = Sensor {
            hot_pixels_per_frame: 5.0,
            hot_pixel_e: [3000.0, 3000.0],
            ..Sensor::paper()
        };
        let mut r = Renderer::new(sensor, 128, 128).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut img = GreyImage::filled(1, 1, 16, 0).unwrap();
        let bright = RenderStar {
            pixel: [64.5, 64.5],
            electrons: 1e7,
        };
        let mut hot_total = 0;
        for _ in 0..20 {
            r.render(&[bright], &mut rng, &mut img);
            // The peak is clipped at the full well: 10 000 e- / 2.5 e-/ADU + 64 ADU bias.
            assert_eq!(img.get(64, 64), Some(4064));
            hot_total += img
                .pixels()
                .iter()
                .filter(|&&p| (1150..1350).contains(&p))
                .count();
        }
        // 20 frames at a Poisson mean of 5: 100 expected, sd 10; the star's wings can add a
        // few pixels in that band too. 5 sigma.
        assert!((50..=160).contains(&hot_total), "{hot_total}");
    }
}
