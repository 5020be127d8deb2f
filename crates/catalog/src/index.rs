//! `StarIndex`: a `kiddo` k-d tree over the unit vectors of the stars brighter than a limit,
//! for cone searches and for the stars inside a camera field.

use boresight_frames::{Frame, Icrs, Rotation, UnitVector};
use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::{Catalog, Star};

/// The stars of a catalogue with `v_mag <= max_v`, sorted brightest first (ties by HIP
/// number), with a k-d tree over their unit vectors. Indices returned by the searches are
/// indices into [`StarIndex::stars`], so index order is brightness order.
///
/// A cone of angular radius `r` around `c` holds the stars `s` with `angle(s, c) <= r`; in
/// the tree this is the ball of squared chord `|s - c|^2 <= (2 sin(r/2))^2`, which is the
/// same set for `r` in `[0, pi]`.
#[derive(Debug)]
pub struct StarIndex {
    stars: Vec<Star>,
    points: Vec<[f64; 3]>,
    tree: Option<ImmutableKdTree<f64, 3>>,
    max_v: f64,
    epoch_year: f64,
}

impl StarIndex {
    /// Indexes the stars of `catalog` with `v_mag <= max_v`.
    pub fn new(catalog: &Catalog, max_v: f64) -> StarIndex {
        let mut stars: Vec<Star> = catalog
            .stars()
            .iter()
            .filter(|s| s.v_mag <= max_v)
            .copied()
            .collect();
        stars.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)));
        let points: Vec<[f64; 3]> = stars.iter().map(|s| s.direction.to_array()).collect();
        // Construction fails only when the item count overflows u32 (4e9 stars); an empty
        // catalogue builds fine. Should it ever fail, searches fall back to a linear scan.
        let tree = if points.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(&points).ok()
        };
        StarIndex {
            stars,
            points,
            tree,
            max_v,
            epoch_year: catalog.epoch_year(),
        }
    }

    /// The indexed stars, brightest first.
    pub fn stars(&self) -> &[Star] {
        &self.stars
    }

    /// The number of indexed stars.
    pub fn len(&self) -> usize {
        self.stars.len()
    }

    /// Whether no star is indexed.
    pub fn is_empty(&self) -> bool {
        self.stars.is_empty()
    }

    /// The magnitude limit the index was built with.
    pub fn max_v(&self) -> f64 {
        self.max_v
    }

    /// The epoch (Julian year, TT) of the indexed directions.
    pub fn epoch_year(&self) -> f64 {
        self.epoch_year
    }

    /// Indices into [`StarIndex::stars`] of the stars within `radius_rad` of `centre`,
    /// brightest first. A negative or NaN radius gives none; a radius of pi or more, all.
    pub fn cone(&self, centre: &UnitVector<Icrs>, radius_rad: f64) -> Vec<usize> {
        let mut out = Vec::new();
        self.cone_into(centre, radius_rad, &mut out);
        out
    }

    /// As [`StarIndex::cone`], into `out` (cleared first): no allocation once `out` has grown
    /// to the largest result.
    pub fn cone_into(&self, centre: &UnitVector<Icrs>, radius_rad: f64, out: &mut Vec<usize>) {
        out.clear();
        if radius_rad.is_nan() || radius_rad < 0.0 {
            return;
        }
        if radius_rad >= std::f64::consts::PI {
            out.extend(0..self.stars.len());
            return;
        }
        let chord = 2.0 * (0.5 * radius_rad).sin();
        let chord_sq = chord * chord;
        let c = centre.to_array();
        match &self.tree {
            Some(tree) => {
                tree.query(&c)
                    .within::<SquaredEuclidean<f64>>(chord_sq)
                    .unsorted()
                    .visit(|n| out.push(n.item as usize));
            }
            None => {
                out.extend(
                    self.points
                        .iter()
                        .enumerate()
                        .filter(|(_, p)| squared_distance(p, &c) <= chord_sq)
                        .map(|(i, _)| i),
                );
            }
        }
        out.sort_unstable();
    }

    /// Indices (brightest first) of the stars inside a rectangular pinhole field: with
    /// `icrs_to_frame` the attitude of a frame whose +z is the optical axis (as
    /// [`boresight_frames::Camera`]), a star is in the field when its direction `d` in that
    /// frame has `d.z > 0`, `|d.x / d.z| <= tan(half_x_rad)` and `|d.y / d.z| <=
    /// tan(half_y_rad)`. Half-angles must be in `[0, pi/2)`; others give no stars.
    pub fn field_into<F: Frame>(
        &self,
        icrs_to_frame: &Rotation<Icrs, F>,
        half_x_rad: f64,
        half_y_rad: f64,
        out: &mut Vec<usize>,
    ) {
        let quarter = std::f64::consts::FRAC_PI_2;
        if !((0.0..quarter).contains(&half_x_rad) && (0.0..quarter).contains(&half_y_rad)) {
            out.clear();
            return;
        }
        let (tx, ty) = (half_x_rad.tan(), half_y_rad.tan());
        // The corner of the field is the farthest point from the axis.
        let corner = (tx * tx + ty * ty).sqrt().atan();
        let axis = icrs_to_frame
            .inverse()
            .apply(&UnitVector::<F>::from_unit_unchecked(nalgebra::Vector3::z()));
        self.cone_into(&axis, corner, out);
        let m = icrs_to_frame.matrix();
        out.retain(|&i| {
            let d = m * self.stars[i].direction.as_vector();
            d.z > 0.0 && d.x.abs() <= tx * d.z && d.y.abs() <= ty * d.z
        });
    }
}

fn squared_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{field_counts, random_direction};
    use boresight_frames::Camera;
    use proptest::prelude::*;
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::SeedableRng;
    use std::sync::OnceLock;

    fn index(max_v: f64) -> &'static StarIndex {
        static BRIGHT: OnceLock<StarIndex> = OnceLock::new();
        static ALL: OnceLock<StarIndex> = OnceLock::new();
        let cell = if max_v == 6.5 { &BRIGHT } else { &ALL };
        cell.get_or_init(|| StarIndex::new(&Catalog::bundled().expect("bundled"), max_v))
    }

    /// The brute-force oracle: every star with angle <= radius, by `angle_to`.
    fn brute(index: &StarIndex, centre: &UnitVector<Icrs>, radius: f64) -> Vec<(usize, f64)> {
        index
            .stars()
            .iter()
            .enumerate()
            .map(|(i, s)| (i, s.direction.angle_to(centre)))
            .filter(|&(_, a)| a <= radius + 1e-12)
            .collect()
    }

    #[track_caller]
    fn check_cone(index: &StarIndex, centre: &UnitVector<Icrs>, radius: f64) {
        let got = index.cone(centre, radius);
        // Sorted ascending (brightest first) and unique.
        assert!(got.windows(2).all(|w| w[0] < w[1]));
        assert!(
            got.windows(2)
                .all(|w| index.stars()[w[0]].v_mag <= index.stars()[w[1]].v_mag)
        );
        // The chord test and the angle test differ only by rounding: ~1e-16 relative, so a
        // star within 1e-12 rad (2e-7 arcsec) of the edge may fall either way.
        let oracle = brute(index, centre, radius);
        let must: Vec<usize> = oracle
            .iter()
            .filter(|(_, a)| *a <= radius - 1e-12)
            .map(|&(i, _)| i)
            .collect();
        let may: Vec<usize> = oracle.iter().map(|&(i, _)| i).collect();
        for i in &must {
            assert!(
                got.binary_search(i).is_ok(),
                "missed star {i} at radius {radius}"
            );
        }
        for i in &got {
            assert!(may.contains(i), "star {i} is outside radius {radius}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn cone_equals_brute_force(
            lon in 0.0..std::f64::consts::TAU,
            z in -1.0f64..=1.0,
            radius_deg in 0.1f64..20.0,
            bright in any::<bool>(),
        ) {
            let centre = UnitVector::<Icrs>::from_lon_lat(lon, z.asin());
            check_cone(index(if bright { 6.5 } else { 7.5 }), &centre, radius_deg.to_radians());
        }
    }

    #[test]
    fn cone_at_poles_and_edges() {
        let idx = index(6.5);
        for centre in [
            UnitVector::<Icrs>::from_lon_lat(0.0, std::f64::consts::FRAC_PI_2),
            UnitVector::<Icrs>::from_lon_lat(0.0, -std::f64::consts::FRAC_PI_2),
            UnitVector::<Icrs>::from_lon_lat(0.0, 0.0),
        ] {
            for r in [0.0, 1e-6, 0.01, 0.5, 2.0, 3.0] {
                check_cone(idx, &centre, r);
            }
            assert_eq!(idx.cone(&centre, std::f64::consts::PI).len(), idx.len());
            assert!(idx.cone(&centre, -0.1).is_empty());
            assert!(idx.cone(&centre, f64::NAN).is_empty());
        }
        // A star's own direction at radius 0 finds the star.
        let first = idx.stars()[0].direction;
        assert!(idx.cone(&first, 0.0).contains(&0));
    }

    #[test]
    fn index_is_brightest_first_and_filtered() {
        let idx = index(6.5);
        assert!(idx.stars().iter().all(|s| s.v_mag <= 6.5));
        assert!(
            idx.stars()
                .windows(2)
                .all(|w| (w[0].v_mag, w[0].hip) <= (w[1].v_mag, w[1].hip))
        );
        // Sirius is the brightest star of the sky.
        assert_eq!(idx.stars()[0].hip, 32349);
        let expected = Catalog::bundled()
            .expect("bundled")
            .stars()
            .iter()
            .filter(|s| s.v_mag <= 6.5)
            .count();
        assert_eq!(idx.len(), expected);
    }

    #[test]
    fn empty_index_finds_nothing() {
        let empty = Catalog::from_stars(Vec::new(), 2000.0).expect("empty catalogue");
        let idx = StarIndex::new(&empty, 6.5);
        let c = UnitVector::<Icrs>::from_lon_lat(1.0, 0.2);
        assert!(idx.is_empty() && idx.cone(&c, 0.5).is_empty() && idx.cone(&c, 4.0).is_empty());
    }

    #[test]
    fn field_equals_brute_force() {
        let idx = index(7.5);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut out = Vec::new();
        for _ in 0..200 {
            let axis = random_direction(&mut rng);
            let roll = random_direction(&mut rng);
            let icrs_to_camera = camera_looking_at(&axis, &roll);
            let (hx, hy) = (2.5f64.to_radians(), 1.8f64.to_radians());
            idx.field_into(&icrs_to_camera, hx, hy, &mut out);
            let m = icrs_to_camera.matrix();
            // Oracle: project every star; 1e-12 of slack at the edges as in the cone test.
            for (i, s) in idx.stars().iter().enumerate() {
                let d = m * s.direction.as_vector();
                let inside = d.z > 0.0
                    && (d.x / d.z).abs() <= hx.tan() - 1e-12
                    && (d.y / d.z).abs() <= hy.tan() - 1e-12;
                let outside = d.z <= 0.0
                    || (d.x / d.z).abs() > hx.tan() + 1e-12
                    || (d.y / d.z).abs() > hy.tan() + 1e-12;
                if inside {
                    assert!(out.contains(&i), "missed star {i}");
                }
                if outside {
                    assert!(!out.contains(&i), "star {i} is outside the field");
                }
            }
        }
    }

    /// A rotation ICRS -> Camera whose +z is `axis`, x towards `roll` projected off the axis.
    fn camera_looking_at(
        axis: &UnitVector<Icrs>,
        roll: &UnitVector<Icrs>,
    ) -> Rotation<Icrs, Camera> {
        let z = *axis.as_vector();
        let x = (roll.as_vector() - z * z.dot(roll.as_vector())).normalize();
        let y = z.cross(&x);
        let m = nalgebra::Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Rotation::from_matrix(&m).expect("orthonormal")
    }

    #[test]
    fn mean_field_count_matches_the_star_density() {
        // Oracle independent of the tree: with N stars on the sphere, a cap of radius r
        // holds N (1 - cos r) / 2 of them on average over uniform pointings. Over 20,000
        // pointings the sample mean's standard error is sqrt(var / 20000); stars cluster
        // (Milky Way), var ~ 2-3x Poisson's 4.2, so the s.e. is ~0.02 and 0.1 is 5 s.e.
        let idx = index(6.5);
        let r = 2.5f64.to_radians();
        let counts = field_counts(idx, r, 20_000, 2026);
        let expected = idx.len() as f64 * (1.0 - r.cos()) / 2.0;
        assert!(
            (counts.mean - expected).abs() < 0.1,
            "mean {} vs {expected}",
            counts.mean
        );
        assert_eq!(counts.histogram.iter().sum::<usize>(), 20_000);
        let ge3 = counts.fraction_at_least(3);
        assert!(ge3 > counts.fraction_at_least(4) && ge3 < 1.0);
        // A square field of side 2 h holds on average N * (its solid angle) / (4 pi); the
        // solid angle of a pinhole rectangle of half-angles a, b is 4 asin(sin a sin b). Same standard-error budget as above.
        let h = 2.5f64.to_radians();
        let square = crate::square_field_counts(idx, h, 20_000, 2027);
        let omega = 4.0 * (h.sin() * h.sin()).asin();
        let expected = idx.len() as f64 * omega / (4.0 * std::f64::consts::PI);
        assert!(
            (square.mean - expected).abs() < 0.12,
            "square mean {} vs {expected}",
            square.mean
        );
    }
}
