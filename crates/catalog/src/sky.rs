//! Sky statistics: how many stars a circular field holds at random pointings.

use boresight_frames::{Camera, Icrs, Rotation, UnitVector};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use crate::StarIndex;

/// Counts of stars in a field over random pointings, uniform on the sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldCounts {
    /// Stars in the index (the whole sky to its magnitude limit).
    pub stars: usize,
    /// Pointings drawn.
    pub pointings: usize,
    /// The field's radius (circular field) or half-width (square field), radians.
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
    tally(index, radius_rad, pointings, seed, |rng, out| {
        index.cone_into(&random_direction(rng), radius_rad, out);
    })
}

/// Runs `search` (which fills its output with the stars of one random field) `pointings`
/// times and tallies the counts.
fn tally(
    index: &StarIndex,
    radius_rad: f64,
    pointings: usize,
    seed: u64,
    mut search: impl FnMut(&mut ChaCha8Rng, &mut Vec<usize>),
) -> FieldCounts {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut histogram = vec![0usize; 1];
    let mut total = 0usize;
    for _ in 0..pointings {
        search(&mut rng, &mut out);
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

/// As [`field_counts`] for a square pinhole field of half-width `half_width_rad` (a 5 degree
/// square field has half-width 2.5 degrees) at random attitudes (`Rotation::uniform`, uniform over rotations).
pub fn square_field_counts(
    index: &StarIndex,
    half_width_rad: f64,
    pointings: usize,
    seed: u64,
) -> FieldCounts {
    tally(index, half_width_rad, pointings, seed, |rng, out| {
        index.field_into(
            &Rotation::<Icrs, Camera>::uniform(rng),
            half_width_rad,
            half_width_rad,
            out,
        );
    })
}
