//! Star extraction from an image: background and noise, threshold, connected components,
//! sub-pixel centroids, fluxes, brightest first.
//!
//! # Steps
//!
//! 1. **Background and noise.** The image is cut into square cells
//!    ([`ExtractParams::cell_px`]); in each, a regular subsample of pixels (every 4th column
//!    and row) gives a median and a MAD-based scale, then a 3-sigma-clipped mean and standard
//!    deviation: the cell's background level and noise. The noise of a cell is not allowed
//!    below half the median noise of all cells (a cell filled by a bright star's halo would
//!    otherwise have a tiny clipped spread).
//! 2. **Threshold.** A pixel is *lit* when it exceeds its cell's level by
//!    [`ExtractParams::threshold_sigma`] times the cell's noise.
//! 3. **Connected components.** Lit pixels are grouped 8-connected. A group of fewer than
//!    [`ExtractParams::min_pixels`] pixels (a hot pixel, a cosmic-ray hit) is dropped, as is a
//!    group larger than [`ExtractParams::max_pixels`]; the counts are in [`ExtractStats`].
//! 4. **Centroid.** The intensity-weighted centre of gravity of the group (background
//!    subtracted: the bilinear interpolation between cell centres, taken at the group's
//!    position for the window) starts a Gaussian-windowed
//!    centroid: the position `c` where `sum_i v_i W_i (x_i - c) = 0`,
//!    `W_i = exp(-|x_i - c|^2 / (2 w^2))`, solved by Newton's method over the pixels within
//!    `4 w` of `c`. With `w` equal to the PSF's width this reaches the Cramer-Rao bound in the
//!    background-limited regime, where the plain centre of gravity of a fixed window is
//!    several times worse (see `docs/detector.md` and [`crate::sensor`]). Should Newton's
//!    method not settle (a blend, a very faint group) the centre of gravity is kept and
//!    [`Detection::windowed`] is false. For saturated stars `w` grows to the group's own
//!    width.
//! 5. **Flux.** The background-subtracted sum over a square aperture of half-width
//!    `max(3 w, group extent)` around the centroid.
//! 6. Detections are sorted by flux, brightest first, and cut to
//!    [`ExtractParams::max_detections`].
//!
//! The window width `w` is [`ExtractParams::window_sigma_px`], or, when that is `None`, the
//! PSF width estimated from the image: for each unsaturated group peaking above 20 noise
//! sigmas, the Gaussian-weighted second moment `q^2` with a weight of 2 px gives the profile
//! variance `p^2 = 2^2 q^2 / (2^2 - q^2)`; `w` is the median `p` (clamped to 0.5..5 px).

use crate::GreyImage;

/// Tuning of the extractor. `Default` suits the paper's camera and the real images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractParams {
    /// Detection threshold above the background, in noise sigmas.
    pub threshold_sigma: f64,
    /// Smallest group of lit pixels that counts as a star.
    pub min_pixels: usize,
    /// Largest group of lit pixels that counts as a star (larger: glare, the Moon, ground).
    pub max_pixels: usize,
    /// Gaussian window sigma of the centroid, pixels; `None` estimates the PSF width from the
    /// image.
    pub window_sigma_px: Option<f64>,
    /// Side of the background cells, pixels.
    pub cell_px: u32,
    /// Pixels at or above this value count as saturated; `None` uses the image's largest
    /// representable value.
    pub saturation: Option<u16>,
    /// Most detections returned (the brightest).
    pub max_detections: usize,
}

impl Default for ExtractParams {
    fn default() -> Self {
        Self {
            threshold_sigma: 5.0,
            min_pixels: 2,
            max_pixels: 20_000,
            window_sigma_px: None,
            cell_px: 64,
            saturation: None,
            max_detections: 500,
        }
    }
}

/// One extracted star.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Centroid, pixels (x right, origin at the image's top-left corner).
    pub x: f64,
    /// Centroid, pixels (y down).
    pub y: f64,
    /// Background-subtracted aperture sum, image units (ADU).
    pub flux: f64,
    /// Highest background-subtracted pixel, ADU.
    pub peak: f64,
    /// Lit pixels in the group.
    pub pixels: usize,
    /// Whether a pixel of the group reached the saturation level.
    pub saturated: bool,
    /// Whether the windowed centroid converged (else the centre of gravity is given).
    pub windowed: bool,
    /// The local background noise, ADU RMS.
    pub noise: f64,
}

/// What the last extraction saw.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExtractStats {
    /// Median background level over the cells, ADU.
    pub background: f64,
    /// Median background noise over the cells, ADU RMS.
    pub noise: f64,
    /// The window sigma used, pixels.
    pub window_sigma_px: f64,
    /// Groups of lit pixels found.
    pub groups: usize,
    /// Groups dropped as smaller than `min_pixels`.
    pub too_small: usize,
    /// Groups dropped as larger than `max_pixels`.
    pub too_large: usize,
    /// Detections before the cut to `max_detections`.
    pub detections: usize,
}

/// A group of lit pixels with its centre of gravity.
#[derive(Debug, Clone, Copy)]
struct Group {
    cog: [f64; 2],
    peak: f64,
    pixels: usize,
    saturated: bool,
    half_extent: f64,
    second_moment: f64,
    noise: f64,
}

/// The extractor, with buffers reused between images.
#[derive(Debug, Clone, Default)]
pub struct Extractor {
    params: ExtractParams,
    level: Vec<f64>,
    sigma: Vec<f64>,
    threshold: Vec<u16>,
    cells_x: usize,
    cells_y: usize,
    samples: Vec<u16>,
    deviations: Vec<u16>,
    visited: Vec<bool>,
    /// Every pixel marked in `visited` by the last extraction, to unmark them.
    lit: Vec<u32>,
    stack: Vec<u32>,
    group: Vec<u32>,
    groups: Vec<Group>,
    detections: Vec<Detection>,
    stats: ExtractStats,
}

impl Extractor {
    /// An extractor with `params`.
    pub fn new(params: ExtractParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ExtractParams {
        &self.params
    }

    /// What the last extraction saw.
    pub fn stats(&self) -> &ExtractStats {
        &self.stats
    }

    /// Extracts the stars of `image`, brightest first.
    pub fn extract(&mut self, image: &GreyImage) -> &[Detection] {
        self.stats = ExtractStats::default();
        self.estimate_background(image);
        self.find_groups(image);
        let w = match self.params.window_sigma_px {
            Some(w) if w.is_finite() && w > 0.0 => w,
            _ => self.estimate_psf_sigma(image),
        };
        self.stats.window_sigma_px = w;
        self.detections.clear();
        for k in 0..self.groups.len() {
            let g = self.groups[k];
            let det = self.measure(image, &g, w);
            self.detections.push(det);
        }
        self.detections
            .sort_by(|a, b| b.flux.total_cmp(&a.flux).then(a.y.total_cmp(&b.y)));
        self.stats.detections = self.detections.len();
        self.detections.truncate(self.params.max_detections);
        &self.detections
    }

    fn cell_of(&self, x: usize, y: usize) -> usize {
        let c = self.params.cell_px.max(1) as usize;
        (y / c).min(self.cells_y - 1) * self.cells_x + (x / c).min(self.cells_x - 1)
    }

    fn estimate_background(&mut self, image: &GreyImage) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let c = self.params.cell_px.max(8) as usize;
        self.params.cell_px = c as u32;
        self.cells_x = w.div_ceil(c);
        self.cells_y = h.div_ceil(c);
        let n = self.cells_x * self.cells_y;
        self.level.clear();
        self.sigma.clear();
        let px = image.pixels();
        let stride = 4.min(c / 4).max(1);
        for cy in 0..self.cells_y {
            for cx in 0..self.cells_x {
                self.samples.clear();
                let (x0, y0) = (cx * c, cy * c);
                let (x1, y1) = ((x0 + c).min(w), (y0 + c).min(h));
                // A cell at the image's right or bottom edge can be narrower than the
                // sampling offset (a 1 px cell of a 65 px wide image): the offsets are
                // clamped into the cell, so every cell has at least one sample.
                let (sx0, sy0) = ((x0 + stride / 2).min(x1 - 1), (y0 + stride / 2).min(y1 - 1));
                for y in (sy0..y1).step_by(stride) {
                    let row = &px[y * w..y * w + w];
                    self.samples.extend(row[sx0..x1].iter().step_by(stride));
                }
                if self.samples.is_empty() {
                    self.samples.push(px[y0 * w + x0]);
                }
                let (level, sigma) = clipped_stats(&mut self.samples, &mut self.deviations);
                self.level.push(level);
                self.sigma.push(sigma);
            }
        }
        let mut sorted = self.sigma.clone();
        sorted.sort_by(f64::total_cmp);
        let median_sigma = sorted[sorted.len() / 2];
        let mut levels = self.level.clone();
        levels.sort_by(f64::total_cmp);
        self.stats.background = levels[levels.len() / 2];
        self.stats.noise = median_sigma;
        // Integer images: never below the quantisation noise of 1/sqrt(12) ADU.
        let floor = (0.5 * median_sigma).max(0.29);
        self.threshold.clear();
        for i in 0..n {
            self.sigma[i] = self.sigma[i].max(floor);
            let t = self.level[i] + self.params.threshold_sigma * self.sigma[i];
            self.threshold
                .push(t.floor().clamp(0.0, f64::from(u16::MAX)) as u16);
        }
    }

    /// The background at pixel centre `(x + 0.5, y + 0.5)`: bilinear between cell centres.
    fn background_at(&self, x: usize, y: usize) -> f64 {
        let c = self.params.cell_px as f64;
        let fx = ((x as f64 + 0.5) / c - 0.5).clamp(0.0, (self.cells_x - 1) as f64);
        let fy = ((y as f64 + 0.5) / c - 0.5).clamp(0.0, (self.cells_y - 1) as f64);
        let (ix, iy) = (fx.floor() as usize, fy.floor() as usize);
        let (ix1, iy1) = (
            (ix + 1).min(self.cells_x - 1),
            (iy + 1).min(self.cells_y - 1),
        );
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let l = |i: usize, j: usize| self.level[j * self.cells_x + i];
        (1.0 - ty) * ((1.0 - tx) * l(ix, iy) + tx * l(ix1, iy))
            + ty * ((1.0 - tx) * l(ix, iy1) + tx * l(ix1, iy1))
    }

    /// The background at the pixel containing `c` (clamped onto the image).
    fn background_near(&self, c: [f64; 2]) -> f64 {
        let x = c[0].max(0.0) as usize;
        let y = c[1].max(0.0) as usize;
        let c = self.params.cell_px as usize;
        self.background_at(x.min(self.cells_x * c - 1), y.min(self.cells_y * c - 1))
    }

    fn find_groups(&mut self, image: &GreyImage) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let px = image.pixels();
        if self.visited.len() == w * h {
            for &i in &self.lit {
                self.visited[i as usize] = false;
            }
        } else {
            self.visited.clear();
            self.visited.resize(w * h, false);
        }
        self.lit.clear();
        self.groups.clear();
        let saturation = self.params.saturation.unwrap_or(image.max_value());
        let c = self.params.cell_px as usize;
        for y in 0..h {
            let row = &px[y * w..(y + 1) * w];
            for cx in 0..self.cells_x {
                let thr = self.threshold[(y / c).min(self.cells_y - 1) * self.cells_x + cx];
                let (x0, x1) = (cx * c, ((cx + 1) * c).min(w));
                // Skip runs of 16 unlit pixels with one (vectorised) maximum.
                let mut x = x0;
                while x < x1 {
                    let end = (x + 16).min(x1);
                    if row[x..end].iter().copied().max().unwrap_or(0) <= thr {
                        x = end;
                        continue;
                    }
                    let value = row[x];
                    x += 1;
                    let x = x - 1;
                    if value <= thr || self.visited[y * w + x] {
                        continue;
                    }
                    self.flood(image, x, y);
                    self.stats.groups += 1;
                    let n = self.group.len();
                    if n < self.params.min_pixels {
                        self.stats.too_small += 1;
                        continue;
                    }
                    if n > self.params.max_pixels {
                        self.stats.too_large += 1;
                        continue;
                    }
                    let g = self.summarise(px, w, saturation);
                    self.groups.push(g);
                }
            }
        }
    }

    /// Collects the 8-connected lit pixels around `(x, y)` into `self.group`.
    fn flood(&mut self, image: &GreyImage, x: usize, y: usize) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let px = image.pixels();
        self.group.clear();
        self.stack.clear();
        let start = y * w + x;
        self.visited[start] = true;
        self.stack.push(start as u32);
        while let Some(i) = self.stack.pop() {
            self.group.push(i);
            self.lit.push(i);
            let i = i as usize;
            let (x, y) = (i % w, i / w);
            for dy in -1i64..=1 {
                let ny = y as i64 + dy;
                if ny < 0 || ny >= h as i64 {
                    continue;
                }
                for dx in -1i64..=1 {
                    let nx = x as i64 + dx;
                    if nx < 0 || nx >= w as i64 || (dx == 0 && dy == 0) {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !self.visited[j]
                        && px[j] > self.threshold[self.cell_of(nx as usize, ny as usize)]
                    {
                        self.visited[j] = true;
                        self.stack.push(j as u32);
                    }
                }
            }
        }
    }

    fn summarise(&self, px: &[u16], w: usize, saturation: u16) -> Group {
        let (mut s0, mut sx, mut sy, mut peak) = (0.0, 0.0, 0.0, f64::NEG_INFINITY);
        let mut saturated = false;
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (usize::MAX, 0, usize::MAX, 0);
        for &i in &self.group {
            let i = i as usize;
            let (x, y) = (i % w, i / w);
            let v = f64::from(px[i]) - self.background_at(x, y);
            saturated |= px[i] >= saturation;
            peak = peak.max(v);
            let v = v.max(0.0);
            s0 += v;
            sx += v * (x as f64 + 0.5);
            sy += v * (y as f64 + 0.5);
            (xmin, xmax, ymin, ymax) = (xmin.min(x), xmax.max(x), ymin.min(y), ymax.max(y));
        }
        let cog = if s0 > 0.0 {
            [sx / s0, sy / s0]
        } else {
            [
                0.5 * (xmin + xmax + 1) as f64,
                0.5 * (ymin + ymax + 1) as f64,
            ]
        };
        let mut m2 = 0.0;
        if s0 > 0.0 {
            for &i in &self.group {
                let i = i as usize;
                let (x, y) = (i % w, i / w);
                let v = (f64::from(px[i]) - self.background_at(x, y)).max(0.0);
                let (dx, dy) = (x as f64 + 0.5 - cog[0], y as f64 + 0.5 - cog[1]);
                m2 += v * (dx * dx + dy * dy);
            }
            m2 /= 2.0 * s0;
        }
        let first = self.group.first().map_or(0, |&i| i as usize);
        Group {
            cog,
            peak,
            pixels: self.group.len(),
            saturated,
            half_extent: 0.5 * ((xmax - xmin).max(ymax - ymin) + 1) as f64,
            second_moment: m2,
            noise: self.sigma[self.cell_of(first % w, first / w)],
        }
    }

    /// The median PSF sigma from the bright unsaturated groups (module docs), or 1.2 px
    /// when there are none.
    fn estimate_psf_sigma(&self, image: &GreyImage) -> f64 {
        const W: f64 = 2.0;
        let mut estimates: Vec<f64> = self
            .groups
            .iter()
            .filter(|g| !g.saturated && g.peak > 20.0 * g.noise)
            .filter_map(|g| {
                let bg = self.background_near(g.cog);
                let (s0, _, _, sxx, syy) = Self::window_sums(image, g.cog, W, bg);
                if s0 <= 0.0 {
                    return None;
                }
                let q2 = 0.5 * (sxx + syy) / s0;
                (q2 > 0.0 && q2 < 0.9 * W * W).then(|| (W * W * q2 / (W * W - q2)).sqrt())
            })
            .collect();
        if estimates.is_empty() {
            return 1.2;
        }
        estimates.sort_by(f64::total_cmp);
        estimates[estimates.len() / 2].clamp(0.5, 5.0)
    }

    /// Gaussian-weighted sums about `c` with window sigma `w` over the background-subtracted
    /// pixels (`bg`: the background near `c`, constant over the window):
    /// `(S0, Sx, Sy, Sxx, Syy)` of `W v`, `W v dx`, `W v dy`, `W v dx^2`, `W v dy^2`, over the
    /// pixels within `4 w` (at most 60 px). The weight is separable, so it costs one `exp` per
    /// row and column.
    fn window_sums(image: &GreyImage, c: [f64; 2], w: f64, bg: f64) -> (f64, f64, f64, f64, f64) {
        const MAX: usize = 128;
        let (iw, ih) = (image.width() as i64, image.height() as i64);
        let px = image.pixels();
        let r = (4.0 * w).clamp(2.0, 60.0);
        let x0 = ((c[0] - r).floor() as i64).max(0);
        let x1 = ((c[0] + r).ceil() as i64).min(iw).min(x0 + MAX as i64);
        let y0 = ((c[1] - r).floor() as i64).max(0);
        let y1 = ((c[1] + r).ceil() as i64).min(ih);
        let k = -0.5 / (w * w);
        let mut wx = [0.0f64; MAX];
        let mut dxs = [0.0f64; MAX];
        let n = (x1 - x0).max(0) as usize;
        for (i, (wxi, dxi)) in wx.iter_mut().zip(dxs.iter_mut()).take(n).enumerate() {
            let dx = (x0 + i as i64) as f64 + 0.5 - c[0];
            *dxi = dx;
            *wxi = (k * dx * dx).exp();
        }
        let (mut s0, mut sx, mut sy, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for y in y0..y1 {
            let dy = y as f64 + 0.5 - c[1];
            let wy = (k * dy * dy).exp();
            let row = &px[y as usize * iw as usize + x0 as usize..][..n];
            let (mut r0, mut rx, mut rxx) = (0.0, 0.0, 0.0);
            for ((&p, &wxi), &dx) in row.iter().zip(&wx[..n]).zip(&dxs[..n]) {
                let v = (f64::from(p) - bg) * wxi;
                r0 += v;
                rx += v * dx;
                rxx += v * dx * dx;
            }
            s0 += wy * r0;
            sx += wy * rx;
            sxx += wy * rxx;
            sy += wy * r0 * dy;
            syy += wy * r0 * dy * dy;
        }
        (s0, sx, sy, sxx, syy)
    }

    fn measure(&self, image: &GreyImage, g: &Group, w: f64) -> Detection {
        let w_eff = if g.saturated {
            w.max(g.second_moment.sqrt())
        } else {
            w
        };
        let mut c = g.cog;
        let mut windowed = false;
        let limit = (2.0 * w_eff).max(2.0);
        let bg = self.background_near(c);
        for _ in 0..30 {
            let (s0, sx, sy, sxx, syy) = Self::window_sums(image, c, w_eff, bg);
            if s0 <= 0.0 {
                break;
            }
            let iw2 = 1.0 / (w_eff * w_eff);
            // Newton on F(c) = sum W v (x - c); fall back to the classic factor-2 step
            // (exact for a Gaussian profile of width w) where the derivative is poorly
            // conditioned.
            let dx_den = s0 - sxx * iw2;
            let dy_den = s0 - syy * iw2;
            let step_x = if dx_den > 0.2 * s0 {
                sx / dx_den
            } else {
                2.0 * sx / s0
            };
            let step_y = if dy_den > 0.2 * s0 {
                sy / dy_den
            } else {
                2.0 * sy / s0
            };
            c = [c[0] + step_x, c[1] + step_y];
            // A windowed centroid that left the image (a star cut by the edge of a 2 px high
            // image) is not a measurement: keep the centre of gravity, which lies inside.
            let inside = (0.0..=f64::from(image.width())).contains(&c[0])
                && (0.0..=f64::from(image.height())).contains(&c[1]);
            if !inside || (c[0] - g.cog[0]).hypot(c[1] - g.cog[1]) > limit {
                break;
            }
            if step_x.hypot(step_y) < 1e-6 {
                windowed = true;
                break;
            }
        }
        if !windowed {
            c = g.cog;
        }
        let half = (3.0 * w_eff).max(g.half_extent + 1.0).ceil();
        let flux = Self::box_sum(image, c, half, bg);
        Detection {
            x: c[0],
            y: c[1],
            flux,
            peak: g.peak,
            pixels: g.pixels,
            saturated: g.saturated,
            windowed,
            noise: g.noise,
        }
    }

    fn box_sum(image: &GreyImage, c: [f64; 2], half: f64, bg: f64) -> f64 {
        let (iw, ih) = (image.width() as i64, image.height() as i64);
        let px = image.pixels();
        let x0 = ((c[0] - half).floor() as i64).max(0);
        let x1 = ((c[0] + half).ceil() as i64).min(iw);
        let y0 = ((c[1] - half).floor() as i64).max(0);
        let y1 = ((c[1] + half).ceil() as i64).min(ih);
        let mut s = 0.0;
        for y in y0..y1 {
            let row = &px[y as usize * iw as usize..][x0 as usize..x1 as usize];
            s += row.iter().map(|&p| f64::from(p) - bg).sum::<f64>();
        }
        s
    }
}

/// Median-started, 3-sigma-clipped mean and standard deviation of `samples` (reordered;
/// `scratch` holds the absolute deviations).
fn clipped_stats(samples: &mut [u16], scratch: &mut Vec<u16>) -> (f64, f64) {
    let mid = samples.len() / 2;
    let (_, &mut median_value, _) = samples.select_nth_unstable(mid);
    let median = f64::from(median_value);
    // MAD: the median absolute deviation (integers, since the median is a sample).
    scratch.clear();
    scratch.extend(samples.iter().map(|&v| v.abs_diff(median_value)));
    let (_, &mut mad, _) = scratch.select_nth_unstable(mid);
    let hi = f64::from(mad);
    let mut centre = median;
    let mut scale = (1.4826 * hi).max(1.0);
    for _ in 0..3 {
        let (mut s, mut ss, mut k) = (0.0, 0.0, 0usize);
        for &v in samples.iter() {
            let d = f64::from(v) - centre;
            if d.abs() <= 3.0 * scale {
                s += d;
                ss += d * d;
                k += 1;
            }
        }
        if k < 2 {
            break;
        }
        let mean = s / k as f64;
        let var = (ss / k as f64 - mean * mean).max(0.0);
        centre += mean;
        // A Gaussian clipped at +-3 sigma keeps 97.3 % of its variance: undo that.
        scale = (var / 0.9733).sqrt();
        if scale <= 0.0 {
            scale = 0.29;
            break;
        }
    }
    (centre, scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RenderStar, Renderer, Sensor};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn finds_rendered_stars_brightest_first() {
        let sensor = Sensor {
            hot_pixels_per_frame: 20.0,
            ..Sensor::paper()
        };
        let mut r = Renderer::new(sensor, 256, 200).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let stars = [
            RenderStar {
                pixel: [40.3, 50.7],
                electrons: 5000.0,
            },
            RenderStar {
                pixel: [200.9, 20.2],
                electrons: 20000.0,
            },
            RenderStar {
                pixel: [120.5, 150.5],
                electrons: 1500.0,
            },
        ];
        let mut img = GreyImage::filled(1, 1, 16, 0).unwrap();
        r.render(&stars, &mut rng, &mut img);
        let mut ex = Extractor::new(ExtractParams::default());
        let det = ex.extract(&img).to_vec();
        assert_eq!(det.len(), 3, "{det:?} {:?}", ex.stats());
        // Brightest first: the 20 000 e- star, then 5000, then 1500.
        for (d, k) in det.iter().zip([1, 0, 2]) {
            let t = stars[k].pixel;
            // SNR >= 50 here: centroid sigma < 0.05 px; 0.25 px is 5 sigma and more.
            assert!((d.x - t[0]).hypot(d.y - t[1]) < 0.25, "{d:?} vs {t:?}");
            assert!(d.windowed);
        }
        // Hot pixels are single pixels: dropped as too small.
        assert!(ex.stats().too_small >= 10, "{:?}", ex.stats());
        // The PSF estimate: sqrt(1 + 1/12) = 1.04 px profile; 10 % for noise.
        let w = ex.stats().window_sigma_px;
        assert!((w - 1.04).abs() < 0.1, "{w}");
        // Background 64 + 0.9 e- / 2.5 = 64.36 ADU; noise sqrt(25.9) / 2.5 + quantisation
        // = 2.05 ADU. Per-image estimates to 0.1 ADU.
        assert!(
            (ex.stats().background - 64.36).abs() < 0.1,
            "{:?}",
            ex.stats()
        );
        assert!((ex.stats().noise - 2.05).abs() < 0.15, "{:?}", ex.stats());
    }

    /// A noisy background with a bright blob centred at `(cx, cy)` (possibly off the image).
    fn blob_image(w: u32, h: u32, cx: f64, cy: f64) -> GreyImage {
        let mut px = Vec::with_capacity(w as usize * h as usize);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
                let star = 3000.0 * (-(dx * dx + dy * dy) / 2.0).exp();
                // A fixed pseudo-random pattern of 0..7 ADU: a background with a spread.
                let noise = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)) % 7;
                px.push((100.0 + f64::from(noise) + star) as u16);
            }
        }
        GreyImage::from_pixels(w, h, 16, px).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Every size of 1..=300 on one side (the other 1, 2, 3, 64 or 65), and 2^k - 1, 2^k,
    /// 2^k + 1 up to the decoder's 16,384 px: no panic, and every centroid inside the image.
    #[test]
    fn every_image_size_gives_centroids_inside_the_image() {
        let mut sizes: Vec<(u32, u32)> = Vec::new();
        for a in 1..=300 {
            for b in [1, 2, 3, 64, 65] {
                sizes.push((a, b));
                sizes.push((b, a));
            }
        }
        for k in 1..=14 {
            for a in [(1u32 << k) - 1, 1 << k, (1 << k) + 1] {
                sizes.push((a, 3));
                sizes.push((3, a));
            }
        }
        let mut ex = Extractor::new(ExtractParams::default());
        for (w, h) in sizes {
            // The blob near the bottom-right corner, where the narrowest background cell is.
            let img = blob_image(w, h, f64::from(w) - 0.7, f64::from(h) - 0.4);
            for d in ex.extract(&img) {
                assert!(
                    (0.0..=f64::from(w)).contains(&d.x) && (0.0..=f64::from(h)).contains(&d.y),
                    "{w} x {h}: {d:?}"
                );
            }
        }
    }

    /// The case (`centroids` wrote y = -0.016 on a 100 x 2 image): images of
    /// uniform random pixels, where the background-subtracted values are as often negative as
    /// positive and Newton's method can walk off the image.
    #[test]
    fn centroids_of_random_small_images_stay_inside() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut ex = Extractor::new(ExtractParams::default());
        for i in 0..4000 {
            let (w, h) = [(100, 2), (2, 100), (65, 3), (5, 5)][i % 4];
            let top: u16 = [255, 4095, 65535][i % 3];
            let px = (0..w * h).map(|_| rng.random_range(0..=top)).collect();
            let img = GreyImage::from_pixels(w, h, 16, px).unwrap_or_else(|e| panic!("{e}"));
            for d in ex.extract(&img) {
                assert!(
                    (0.0..=f64::from(w)).contains(&d.x) && (0.0..=f64::from(h)).contains(&d.y),
                    "case {i}, {w} x {h}: {d:?}"
                );
            }
        }
    }

    #[test]
    fn empty_and_flat_images() {
        let mut ex = Extractor::new(ExtractParams::default());
        let img = GreyImage::filled(1, 1, 8, 0).unwrap();
        assert!(ex.extract(&img).is_empty());
        let img = GreyImage::filled(300, 100, 16, 1000).unwrap();
        assert!(ex.extract(&img).is_empty());
    }
}
