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
