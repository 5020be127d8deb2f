//! Sky statistics: how many stars a circular field holds at random pointings.

use boresight_frames::{Icrs, UnitVector};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use crate::StarIndex;

/// Counts of stars in a circular field over random pointings, uniform on the sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldCounts {
    /// Stars in the index (the whole sky to its magnitude limit).
    pub stars: usize,
    /// Pointings drawn.
    pub pointings: usize,
    /// The field's radius, radians (half the field's diameter).
    pub radius_rad: f64,
    /// Mean stars per field.
    pub mean: f64,
    /// `histogram[k]` = pointings with exactly `k` stars (the last bin holds `k` and more).
    pub histogram: Vec<usize>,
}

impl FieldCounts {
    /// Fraction of pointings with at least `k` stars.
    pub fn fraction_at_least(&self, k: usize) -> f64 {
        let n: usize = self.histogram.iter().skip(k).sum();
        n as f64 / self.pointings.max(1) as f64
    }
}

/// A direction uniform on the sphere (z uniform in [-1, 1], longitude uniform).
pub fn random_direction(rng: &mut ChaCha8Rng) -> UnitVector<Icrs> {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let lon: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    UnitVector::from_unit_unchecked(nalgebra::Vector3::new(r * lon.cos(), r * lon.sin(), z))
}

/// Draws `pointings` directions from `ChaCha8Rng::seed_from_u64(seed)` and counts the
/// stars of `index` within `radius_rad` of each.
pub fn field_counts(
    index: &StarIndex,
    radius_rad: f64,
    pointings: usize,
    seed: u64,
) -> FieldCounts {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut histogram = vec![0usize; 1];
    let mut total = 0usize;
    for _ in 0..pointings {
        let centre = random_direction(&mut rng);
        index.cone_into(&centre, radius_rad, &mut out);
        let k = out.len();
        if histogram.len() <= k {
            histogram.resize(k + 1, 0);
        }
        histogram[k] += 1;
        total += k;
    }
    FieldCounts {
        stars: index.len(),
        pointings,
        radius_rad,
        mean: total as f64 / pointings.max(1) as f64,
        histogram,
    }
}
