//! The centroid-level simulator: each star in view becomes a noisy centroid, without
//! rendering an image. Fast enough for million-frame campaigns.
//!
//! Per frame, in this order (every random draw from the caller's generator):
//! 1. the catalogue stars on the image with `V <= limiting_mag + 4 rolloff_mag`
//!    ([`SkyView`]);
//! 2. detection: a star of magnitude `V` is detected with probability
//!    `0.5 erfc((V - limiting_mag) / (sqrt 2 rolloff_mag))` (a hard cut at the limit when
//!    `rolloff_mag` is 0), then dropped with probability `drop_probability` (occultation,
//!    a missed detection for any other reason);
//! 3. centroid noise, per axis: a fixed sigma, or the theoretical sigma of the image-level
//!    extractor for the star's signal ([`Sensor::centroid_sigma_px`]); a centroid pushed
//!    off the image by the noise is lost, as it would be on a real detector;
//! 4. false stars (hot pixels, debris): a Poisson number with mean `false_stars_per_frame`,
//!    uniform on the image, with magnitudes uniform in `false_star_mag`;
//! 5. magnitude noise: each centroid's measured magnitude is its true one plus a Gaussian of
//!    `mag_sigma`; centroids are sorted by measured magnitude, brightest first, so the noise
//!    can reorder the brightness ranking.

use boresight_catalog::StarIndex;
use boresight_frames::{Camera, Icrs, Rotation};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use crate::view::{SkyView, StarInView};
use crate::{DetectorError, Photometry, Sensor};

/// How the centroid noise is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CentroidNoise {
    /// The same per-axis sigma (pixels) for every star: the paper's simpler case.
    FixedPx(f64),
    /// The per-axis sigma of the image-level extractor's windowed centroid for the star's
    /// signal, with this sensor and window sigma (pixels).
    FromSensor {
        /// The sensor.
        sensor: Sensor,
        /// The extractor's window sigma, pixels (the PSF's profile width is optimal).
        window_sigma_px: f64,
    },
}

/// The settings of the centroid-level simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentroidSimParams {
    /// Centroid noise.
    pub noise: CentroidNoise,
    /// Magnitude at which half the stars are detected (all of them when `rolloff_mag` is 0).
    pub limiting_mag: f64,
    /// Width (magnitudes) of the detection roll-off; 0 for a hard cut.
    pub rolloff_mag: f64,
    /// Probability that a detected star is dropped anyway.
    pub drop_probability: f64,
    /// Mean number of false stars per frame.
    pub false_stars_per_frame: f64,
    /// Magnitude range `[min, max]` of false stars.
    pub false_star_mag: [f64; 2],
    /// Gaussian noise on the measured magnitude.
    pub mag_sigma: f64,
}

impl CentroidSimParams {
    /// The paper's case: 0.1 px fixed noise, a hard cut at V 6.5, nothing dropped, no false
    /// stars, exact magnitudes.
    pub fn paper() -> Self {
        Self {
            noise: CentroidNoise::FixedPx(0.1),
            limiting_mag: crate::camera::PAPER_LIMITING_MAG,
            rolloff_mag: 0.0,
            drop_probability: 0.0,
            false_stars_per_frame: 0.0,
            false_star_mag: [2.0, crate::camera::PAPER_LIMITING_MAG],
            mag_sigma: 0.0,
        }
    }

    /// The faintest magnitude that can be detected: `limiting_mag + 4 rolloff_mag` (the
    /// detection probability there is 3e-5).
    pub fn faintest_mag(&self) -> f64 {
        self.limiting_mag + 4.0 * self.rolloff_mag
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectorError> {
        let bad = |field, value, expected| {
            Err(DetectorError::BadParameter {
                field,
                value,
                expected,
            })
        };
        match self.noise {
            CentroidNoise::FixedPx(s) if !(s.is_finite() && s >= 0.0) => {
                return bad("noise.FixedPx", s, "a finite sigma >= 0 pixels");
            }
            CentroidNoise::FromSensor {
                sensor,
                window_sigma_px,
            } => {
                sensor.validate()?;
                if !(window_sigma_px.is_finite() && window_sigma_px > 0.0) {
                    return bad("window_sigma_px", window_sigma_px, "a finite number > 0");
                }
            }
            CentroidNoise::FixedPx(_) => {}
        }
        if !self.limiting_mag.is_finite() {
            return bad("limiting_mag", self.limiting_mag, "a finite magnitude");
        }
        if !(self.rolloff_mag.is_finite() && self.rolloff_mag >= 0.0) {
            return bad("rolloff_mag", self.rolloff_mag, "a finite number >= 0");
        }
        if !(0.0..=1.0).contains(&self.drop_probability) {
            return bad(
                "drop_probability",
                self.drop_probability,
                "a probability in [0, 1]",
            );
        }
        if !(self.false_stars_per_frame.is_finite() && self.false_stars_per_frame >= 0.0) {
            return bad(
                "false_stars_per_frame",
                self.false_stars_per_frame,
                "a finite mean >= 0",
            );
        }
        let [lo, hi] = self.false_star_mag;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return bad(
                "false_star_mag",
                hi - lo,
                "[min, max] with min <= max (value: max - min)",
            );
        }
        if !(self.mag_sigma.is_finite() && self.mag_sigma >= 0.0) {
            return bad("mag_sigma", self.mag_sigma, "a finite number >= 0");
        }
        Ok(())
    }
}

/// One simulated centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimCentroid {
    /// Measured position, pixels.
    pub pixel: [f64; 2],
    /// True position, pixels (for a false star, the same as `pixel`).
    pub true_pixel: [f64; 2],
    /// Measured magnitude (true magnitude plus magnitude noise).
    pub mag: f64,
    /// Measured signal, e-, from the measured magnitude.
    pub electrons: f64,
    /// Per-axis centroid sigma used, pixels (0 for a false star).
    pub sigma_px: f64,
    /// Hipparcos number of the star, `None` for a false star.
    pub hip: Option<u32>,
}

/// One simulated frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimFrame {
    /// Centroids, brightest measured magnitude first.
    pub centroids: Vec<SimCentroid>,
    /// Catalogue stars on the image with `V <= limiting_mag` (before detection, drops and
    /// noise): what a perfect camera with a hard cut would see.
    pub in_view: usize,
    /// False stars added.
    pub false_stars: usize,
}

impl SimFrame {
    /// The centroids' measured positions, in order.
    pub fn positions(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.centroids.iter().map(|c| c.pixel)
    }

    /// The frame as a FRAMES.json entry: centroids, fluxes (e-), the optional prior, and a
    /// `truth` object `{"hip": [..], "n_true_in_view": n, "n_false": k}` with `-1` for a
    /// false star (the layout `make_frames.py` writes).
    pub fn to_frame_entry(
        &self,
        id: u64,
        prior_q: Option<[f64; 4]>,
    ) -> crate::frames_file::FrameEntry {
        let hips: Vec<i64> = self
            .centroids
            .iter()
            .map(|c| c.hip.map_or(-1, i64::from))
            .collect();
        crate::frames_file::FrameEntry {
            id,
            centroids: self.positions().collect(),
            flux: Some(self.centroids.iter().map(|c| c.electrons).collect()),
            prior_q,
            truth: Some(serde_json::json!({
                "hip": hips,
                "n_true_in_view": self.in_view,
                "n_false": self.false_stars,
            })),
            time: None,
            exposure_s: None,
        }
    }
}

/// The centroid-level simulator for one camera and catalogue index; reuses its buffers.
#[derive(Debug)]
pub struct CentroidSimulator<'a> {
    view: SkyView,
    index: &'a StarIndex,
    params: CentroidSimParams,
    scratch: Vec<usize>,
    in_view: Vec<StarInView>,
    frame: SimFrame,
}

impl<'a> CentroidSimulator<'a> {
    /// Validates `params`, and that `index` holds every star that can be detected (its
    /// limit at least [`CentroidSimParams::faintest_mag`]).
    pub fn new(
        view: SkyView,
        index: &'a StarIndex,
        params: CentroidSimParams,
    ) -> Result<Self, DetectorError> {
        params.validate()?;
        if index.max_v() < params.faintest_mag() {
            return Err(DetectorError::BadParameter {
                field: "index.max_v",
                value: index.max_v(),
                expected: "a catalogue index built to at least limiting_mag + 4 rolloff_mag",
            });
        }
        Ok(Self {
            view,
            index,
            params,
            scratch: Vec::new(),
            in_view: Vec::new(),
            frame: SimFrame::default(),
        })
    }

    /// The settings.
    pub fn params(&self) -> &CentroidSimParams {
        &self.params
    }

    /// The camera and photometry.
    pub fn view(&self) -> &SkyView {
        &self.view
    }

    /// Simulates the frame seen at attitude `icrs_to_camera`.
    pub fn simulate(
        &mut self,
        icrs_to_camera: &Rotation<Icrs, Camera>,
        rng: &mut impl Rng,
    ) -> &SimFrame {
        let p = self.params;
        self.view.stars_in_view_into(
            self.index,
            icrs_to_camera,
            p.faintest_mag(),
            &mut self.scratch,
            &mut self.in_view,
        );
        let camera = *self.view.camera();
        let photometry: Photometry = *self.view.photometry();
        let frame = &mut self.frame;
        frame.centroids.clear();
        frame.in_view = self
            .in_view
            .iter()
            .filter(|s| s.v_mag <= p.limiting_mag)
            .count();
        for s in &self.in_view {
            let detected = if p.rolloff_mag > 0.0 {
                let z = (s.v_mag - p.limiting_mag) / (std::f64::consts::SQRT_2 * p.rolloff_mag);
                rng.random::<f64>() < 0.5 * libm::erfc(z)
            } else {
                s.v_mag <= p.limiting_mag
            };
            if !detected {
                continue;
            }
            if p.drop_probability > 0.0 && rng.random::<f64>() < p.drop_probability {
                continue;
            }
            let sigma = match p.noise {
                CentroidNoise::FixedPx(sigma) => sigma,
                CentroidNoise::FromSensor {
                    sensor,
                    window_sigma_px,
                } => sensor.centroid_sigma_px(s.electrons, window_sigma_px),
            };
            let zx: f64 = StandardNormal.sample(rng);
            let zy: f64 = StandardNormal.sample(rng);
            let pixel = [s.pixel[0] + sigma * zx, s.pixel[1] + sigma * zy];
            if !camera.in_image(pixel) {
                continue;
            }
            frame.centroids.push(SimCentroid {
                pixel,
                true_pixel: s.pixel,
                mag: s.v_mag,
                electrons: s.electrons,
                sigma_px: sigma,
                hip: Some(s.hip),
            });
        }
        frame.false_stars = 0;
        if p.false_stars_per_frame > 0.0 {
            let n = crate::render::poisson(p.false_stars_per_frame, rng) as usize;
            let (w, h) = (f64::from(camera.width_px()), f64::from(camera.height_px()));
            let [lo, hi] = p.false_star_mag;
            for _ in 0..n {
                let pixel = [rng.random::<f64>() * w, rng.random::<f64>() * h];
                let mag = lo + (hi - lo) * rng.random::<f64>();
                frame.centroids.push(SimCentroid {
                    pixel,
                    true_pixel: pixel,
                    mag,
                    electrons: photometry.electrons(mag),
                    sigma_px: 0.0,
                    hip: None,
                });
            }
            frame.false_stars = n;
        }
        if p.mag_sigma > 0.0 {
            for c in &mut frame.centroids {
                let z: f64 = StandardNormal.sample(rng);
                c.mag += p.mag_sigma * z;
                c.electrons = photometry.electrons(c.mag);
            }
        }
        // Stable: equal magnitudes keep catalogue (brightness, then HIP) order.
        frame.centroids.sort_by(|a, b| a.mag.total_cmp(&b.mag));
        &self.frame
    }
}
