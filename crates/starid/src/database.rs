//! The triangle database: every catalogue star pair closer than the field's diagonal, and every
//! triangle of stars that fits in one field, indexed by its three sorted sides in a `kiddo`
//! k-d tree.
//!
//! A triangle is stored once, with its vertices in a canonical order: vertex 0 is opposite the
//! shortest side `a`, vertex 1 opposite the middle side `b`, vertex 2 opposite the longest side
//! `c` (`a <= b <= c`). Its key in the tree is `[a, b, c]` in radians (f32: one ulp is below
//! 1e-8 rad, a thousandth of an arcsecond, far inside any tolerance); the exact sides are
//! recomputed in f64 from the stored star directions when a candidate is examined.
//!
//! "Fits in one field" is taken as "all three sides shorter than the field's diagonal": a
//! superset of the triangles a rectangular field can hold, so no true triangle is missing.
//! Wide fields can cap the sides lower ([`DatabaseParams::max_triangle_side_rad`]): a 10 degree
//! field at V 6.5 holds 22.6 million triangles up to its diagonal (567 MB), 1.6 million with
//! sides below 7.07 degrees, and its frames show about 20 stars, so small triangles abound.

use kiddo::{Chebyshev, ImmutableKdTree, QueryScratch};
use nalgebra::Vector3;

use boresight_frames::{Icrs, UnitVector};

use crate::{FieldOfView, StarIdError};

/// The largest number of stars a database can hold (vertex indices are stored as `u16`).
pub const MAX_DATABASE_STARS: usize = u16::MAX as usize;

/// One catalogue star as the database takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceStar {
    /// Hipparcos number.
    pub hip: u32,
    /// Direction at the epoch of observation, ICRS.
    pub direction: UnitVector<Icrs>,
    /// Johnson V magnitude.
    pub v_mag: f64,
}

impl From<&boresight_catalog::Star> for ReferenceStar {
    /// The star's HIP number, direction (at the catalogue's epoch: propagate the catalogue to
    /// the epoch of observation first) and V magnitude.
    fn from(star: &boresight_catalog::Star) -> Self {
        Self {
            hip: star.hip,
            direction: star.direction,
            v_mag: star.v_mag,
        }
    }
}

/// What a database is built for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DatabaseParams {
    /// The camera's field: pairs and triangles are kept up to its diagonal.
    pub field: FieldOfView,
    /// Faintest V magnitude kept (inclusive).
    pub mag_limit: f64,
    /// Longest triangle side kept, radians (at most the field's diagonal; star pairs are kept
    /// up to the diagonal regardless, for verification).
    pub max_triangle_side_rad: f64,
}

/// The default cap on triangle sides: the diagonal of a 5 degree square field (7.07 degrees),
/// which keeps the V 6.5 database near 1.6 million triangles and 40 MB.
pub const DEFAULT_MAX_TRIANGLE_SIDE_RAD: f64 = 0.123_335_3;

impl DatabaseParams {
    /// Triangles up to the field's diagonal or [`DEFAULT_MAX_TRIANGLE_SIDE_RAD`], whichever
    /// is smaller.
    pub fn new(field: FieldOfView, mag_limit: f64) -> Self {
        Self {
            field,
            mag_limit,
            max_triangle_side_rad: field.diagonal_rad().min(DEFAULT_MAX_TRIANGLE_SIDE_RAD),
        }
    }
}

/// Sizes of a built database.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DatabaseStats {
    /// Catalogue stars kept (brighter than the limit).
    pub stars: usize,
    /// Unordered star pairs closer than the field's diagonal.
    pub pairs: usize,
    /// Triangles with all three sides shorter than the side cap.
    pub triangles: usize,
    /// Heap bytes held by the database (the k-d tree's share counted from its points and items).
    pub heap_bytes: usize,
}

/// A catalogue star as stored: index order is brightest first.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StoredStar {
    pub(crate) hip: u32,
    pub(crate) direction: Vector3<f64>,
    pub(crate) v_mag: f64,
}

type TriangleTree = ImmutableKdTree<f32, 3>;

/// Reusable traversal scratch for triangle range queries, so that a query allocates nothing.
pub struct TriangleScratch {
    stack: QueryScratch<kiddo::Eytzinger, f32, 3>,
}

impl std::fmt::Debug for TriangleScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TriangleScratch")
    }
}

impl Default for TriangleScratch {
    fn default() -> Self {
        Self {
            stack: QueryScratch::new(),
        }
    }
}

/// The star-pair and triangle database of one field of view and magnitude limit.
///
/// Immutable once built, and `Sync`: share one database between threads, each with its own
/// [`crate::Solver`].
pub struct Database {
    params: DatabaseParams,
    stars: Vec<StoredStar>,
    /// Neighbours of star `i` (closer than the diagonal) are
    /// `neighbours[neighbour_start[i]..neighbour_start[i + 1]]`, in index order.
    neighbour_start: Vec<u32>,
    neighbours: Vec<u16>,
    triangles: Vec<[u16; 3]>,
    tree: TriangleTree,
}

impl std::fmt::Debug for Database {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Database")
            .field("params", &self.params)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

/// The angle between two unit vectors, accurate at every separation (chord formula).
pub(crate) fn separation(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let chord = (a - b).norm();
    if chord < 1.0 {
        2.0 * (chord / 2.0).asin()
    } else {
        a.cross(b).norm().atan2(a.dot(b))
    }
}

impl Database {
    /// Builds the database from catalogue stars (any order; they are sorted brightest first,
    /// ties broken by HIP number, so the build is deterministic).
    pub fn build(stars: &[ReferenceStar], params: DatabaseParams) -> Result<Self, StarIdError> {
        if !params.mag_limit.is_finite() {
            return Err(StarIdError::InvalidParameter {
                name: "mag_limit",
                expected: "a finite magnitude",
                value: params.mag_limit,
            });
        }
        let mut kept: Vec<StoredStar> = Vec::new();
        for (index, star) in stars.iter().enumerate() {
            if !star.v_mag.is_finite() {
                return Err(StarIdError::BadStar {
                    index,
                    hip: star.hip,
                    reason: "V magnitude is not finite",
                });
            }
            if star.v_mag <= params.mag_limit {
                kept.push(StoredStar {
                    hip: star.hip,
                    direction: *star.direction.as_vector(),
                    v_mag: star.v_mag,
                });
            }
        }
        kept.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)));
        if kept.len() > MAX_DATABASE_STARS {
            return Err(StarIdError::TooManyStars {
                stars: kept.len(),
                max: MAX_DATABASE_STARS,
            });
        }
        if !(params.max_triangle_side_rad.is_finite() && params.max_triangle_side_rad > 0.0) {
            return Err(StarIdError::InvalidParameter {
                name: "max_triangle_side_rad",
                expected: "finite and positive",
                value: params.max_triangle_side_rad,
            });
        }
        let max_sep = params.field.diagonal_rad();
        let cos_max = max_sep.cos();
        let max_side = params.max_triangle_side_rad.min(max_sep);
        let cos_side = max_side.cos();
        let n = kept.len();

        // Neighbour lists by a declination-sorted sweep: stars within max_sep in angle are
        // within max_sep in declination.
        let mut by_dec: Vec<(f64, usize)> = kept
            .iter()
            .enumerate()
            .map(|(i, s)| (s.direction.z.clamp(-1.0, 1.0).asin(), i))
            .collect();
        by_dec.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut lists: Vec<Vec<u16>> = vec![Vec::new(); n];
        for (pos, &(dec_i, i)) in by_dec.iter().enumerate() {
            for &(dec_j, j) in &by_dec[pos + 1..] {
                if dec_j - dec_i > max_sep {
                    break;
                }
                if kept[i].direction.dot(&kept[j].direction) > cos_max {
                    // Indices fit in u16: checked against MAX_DATABASE_STARS above.
                    lists[i].push(j as u16);
                    lists[j].push(i as u16);
                }
            }
        }
        let mut neighbour_start = Vec::with_capacity(n + 1);
        let mut neighbours = Vec::new();
        neighbour_start.push(0u32);
        for list in &mut lists {
            list.sort_unstable();
            neighbours.extend_from_slice(list);
            neighbour_start.push(neighbours.len() as u32);
        }
        drop(lists);

        // Triangles i < j < k with all sides below the cap.
        let mut triangles: Vec<[u16; 3]> = Vec::new();
        let mut keys: Vec<[f32; 3]> = Vec::new();
        for i in 0..n {
            let ni = &neighbours[neighbour_start[i] as usize..neighbour_start[i + 1] as usize];
            let di = kept[i].direction;
            let higher = &ni[ni.partition_point(|&j| (j as usize) <= i)..];
            for (p, &j) in higher.iter().enumerate() {
                let dj = kept[j as usize].direction;
                if di.dot(&dj) <= cos_side {
                    continue;
                }
                for &k in &higher[p + 1..] {
                    let dk = kept[k as usize].direction;
                    if dj.dot(&dk) <= cos_side || di.dot(&dk) <= cos_side {
                        continue;
                    }
                    let (vertices, sides) = canonical(&kept, [i as u16, j, k]);
                    triangles.push(vertices);
                    keys.push([sides[0] as f32, sides[1] as f32, sides[2] as f32]);
                }
            }
        }
        if triangles.len() > u32::MAX as usize {
            return Err(StarIdError::TooManyStars {
                stars: kept.len(),
                max: MAX_DATABASE_STARS,
            });
        }
        let tree = TriangleTree::new_from_slice(&keys).map_err(|e| StarIdError::TreeBuild {
            reason: format!("{e:?}"),
        })?;
        Ok(Self {
            params,
            stars: kept,
            neighbour_start,
            neighbours,
            triangles,
            tree,
        })
    }

    /// What the database was built for.
    pub fn params(&self) -> &DatabaseParams {
        &self.params
    }

    /// The field of view the database was built for.
    pub fn field(&self) -> &FieldOfView {
        &self.params.field
    }

    /// Sizes and memory.
    pub fn stats(&self) -> DatabaseStats {
        let heap_bytes = self.stars.capacity() * std::mem::size_of::<StoredStar>()
            + self.neighbour_start.capacity() * 4
            + self.neighbours.capacity() * 2
            + self.triangles.capacity() * 6
            // kiddo stores each point (3 x f32) and its item (u32), plus stems (a small share).
            + self.tree.size() * (12 + 4);
        DatabaseStats {
            stars: self.stars.len(),
            pairs: self.neighbours.len() / 2,
            triangles: self.triangles.len(),
            heap_bytes,
        }
    }

    /// Number of catalogue stars kept.
    pub fn star_count(&self) -> usize {
        self.stars.len()
    }

    /// HIP number of the star at database index `index` (brightest first).
    pub fn hip(&self, index: usize) -> Option<u32> {
        self.stars.get(index).map(|s| s.hip)
    }

    /// Direction of the star at database index `index`.
    pub fn direction(&self, index: usize) -> Option<UnitVector<Icrs>> {
        self.stars
            .get(index)
            .map(|s| UnitVector::from_unit_unchecked(s.direction))
    }

    /// V magnitude of the star at database index `index`.
    pub fn v_mag(&self, index: usize) -> Option<f64> {
        self.stars.get(index).map(|s| s.v_mag)
    }

    /// The stars of triangle `id` (database indices, canonical vertex order: opposite the
    /// shortest, middle and longest side).
    pub fn triangle(&self, id: u32) -> Option<[usize; 3]> {
        self.triangles
            .get(id as usize)
            .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
    }

    /// Calls `visit` with the id of every triangle whose sorted sides `[a, b, c]` are each within
    /// `half_width_rad` of `sorted_sides` (a box query, Chebyshev metric). Allocates nothing
    /// beyond what `scratch` already holds.
    pub fn visit_triangles_near(
        &self,
        sorted_sides: [f64; 3],
        half_width_rad: f64,
        scratch: &mut TriangleScratch,
        mut visit: impl FnMut(u32),
    ) {
        let query = [
            sorted_sides[0] as f32,
            sorted_sides[1] as f32,
            sorted_sides[2] as f32,
        ];
        // Widen by two f32 ulps of the largest coordinate so rounding never drops an edge case.
        let radius = half_width_rad as f32 + 2.0 * f32::EPSILON * query[2].abs();
        self.tree
            .query(&query)
            .within::<Chebyshev<f32>>(radius)
            .unsorted()
            .with_scratch(&mut scratch.stack)
            .visit(|item| visit(item.item));
    }

    pub(crate) fn stored(&self, index: usize) -> &StoredStar {
        &self.stars[index]
    }

    pub(crate) fn stored_direction(&self, index: usize) -> &Vector3<f64> {
        &self.stars[index].direction
    }

    /// Neighbours of star `index` (closer than the field's diagonal), by index.
    pub(crate) fn neighbours(&self, index: usize) -> &[u16] {
        let start = self.neighbour_start[index] as usize;
        let end = self.neighbour_start[index + 1] as usize;
        &self.neighbours[start..end]
    }

    pub(crate) fn triangle_vertices(&self, id: u32) -> [usize; 3] {
        let t = self.triangles[id as usize];
        [t[0] as usize, t[1] as usize, t[2] as usize]
    }
}

/// Orders a triangle's vertices canonically (opposite the shortest, middle, longest side) and
/// returns them with the sorted sides. Ties are broken by vertex index, deterministically.
fn canonical(stars: &[StoredStar], v: [u16; 3]) -> ([u16; 3], [f64; 3]) {
    let d = |i: u16| &stars[i as usize].direction;
    // Side opposite vertex m joins the other two.
    let opposite = [
        separation(d(v[1]), d(v[2])),
        separation(d(v[0]), d(v[2])),
        separation(d(v[0]), d(v[1])),
    ];
    let mut order = [0usize, 1, 2];
    order.sort_by(|&x, &y| opposite[x].total_cmp(&opposite[y]).then(v[x].cmp(&v[y])));
    (
        [v[order[0]], v[order[1]], v[order[2]]],
        [opposite[order[0]], opposite[order[1]], opposite[order[2]]],
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A synthetic sky of `n` uniformly random stars with magnitudes in [1, 6.5].
    pub(crate) fn random_sky(n: usize, seed: u64) -> Vec<ReferenceStar> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let z: f64 = rng.random_range(-1.0..1.0);
                let lon: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                ReferenceStar {
                    hip: i as u32 + 1,
                    direction: UnitVector::from_lon_lat(lon, z.asin()),
                    v_mag: rng.random_range(1.0..6.5),
                }
            })
            .collect()
    }

    fn params() -> DatabaseParams {
        let field = FieldOfView::pinhole(1024.0, 1024.0, 10.0).unwrap();
        DatabaseParams {
            field,
            mag_limit: 6.0,
            max_triangle_side_rad: field.diagonal_rad(),
        }
    }

    #[test]
    fn pairs_and_triangles_equal_a_brute_force_count() {
        let sky = random_sky(1500, 7);
        let db = Database::build(&sky, params()).unwrap();
        let stars: Vec<&ReferenceStar> = sky.iter().filter(|s| s.v_mag <= 6.0).collect();
        let max_sep = params().field.diagonal_rad();
        let close =
            |a: &ReferenceStar, b: &ReferenceStar| a.direction.angle_to(&b.direction) < max_sep;
        let mut pairs = 0;
        let mut triangles = 0;
        for i in 0..stars.len() {
            for j in i + 1..stars.len() {
                if !close(stars[i], stars[j]) {
                    continue;
                }
                pairs += 1;
                for k in j + 1..stars.len() {
                    if close(stars[i], stars[k]) && close(stars[j], stars[k]) {
                        triangles += 1;
                    }
                }
            }
        }
        let stats = db.stats();
        assert_eq!(stats.stars, stars.len());
        // Exact counts: a pair at exactly the diagonal has probability zero with random stars.
        assert_eq!(stats.pairs, pairs);
        assert_eq!(stats.triangles, triangles);
        assert!(
            triangles > 1000,
            "the test sky must be dense enough to mean something"
        );
    }

    #[test]
    fn range_query_equals_brute_force() {
        let sky = random_sky(1500, 11);
        let db = Database::build(&sky, params()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut scratch = TriangleScratch::default();
        let mut found = Vec::new();
        for _ in 0..50 {
            // Centre the query on a real triangle so that hits exist.
            let id = rng.random_range(0..db.stats().triangles as u32);
            let t = db.triangle_vertices(id);
            let d = |m: usize| db.stored_direction(t[m]);
            let sides = [
                separation(d(1), d(2)),
                separation(d(0), d(2)),
                separation(d(0), d(1)),
            ];
            let half = rng.random_range(1e-5..3e-3);
            found.clear();
            db.visit_triangles_near(sides, half, &mut scratch, |i| found.push(i));
            found.sort_unstable();
            let mut brute: Vec<u32> = (0..db.stats().triangles as u32)
                .filter(|&i| {
                    let t = db.triangle_vertices(i);
                    let d = |m: usize| db.stored_direction(t[m]);
                    let s = [
                        separation(d(1), d(2)),
                        separation(d(0), d(2)),
                        separation(d(0), d(1)),
                    ];
                    (0..3).all(|k| (s[k] - sides[k]).abs() <= half)
                })
                .collect();
            brute.sort_unstable();
            // The tree holds f32 keys and widens by 2 ulps: it may return a triangle within
            // 1e-7 rad outside the box, never miss one inside.
            for i in &brute {
                assert!(found.contains(i), "triangle {i} missed");
            }
            for i in &found {
                let t = db.triangle_vertices(*i);
                let d = |m: usize| db.stored_direction(t[m]);
                let s = [
                    separation(d(1), d(2)),
                    separation(d(0), d(2)),
                    separation(d(0), d(1)),
                ];
                assert!((0..3).all(|k| (s[k] - sides[k]).abs() <= half + 1e-7));
            }
            assert!(found.contains(&id));
        }
    }

    #[test]
    fn canonical_order_sorts_sides_and_build_is_deterministic() {
        let sky = random_sky(800, 5);
        let a = Database::build(&sky, params()).unwrap();
        let mut reversed = sky.clone();
        reversed.reverse();
        let b = Database::build(&reversed, params()).unwrap();
        assert_eq!(a.triangles, b.triangles);
        for id in 0..a.stats().triangles as u32 {
            let t = a.triangle_vertices(id);
            let d = |m: usize| a.stored_direction(t[m]);
            let s = [
                separation(d(1), d(2)),
                separation(d(0), d(2)),
                separation(d(0), d(1)),
            ];
            assert!(s[0] <= s[1] && s[1] <= s[2]);
        }
    }

    #[test]
    fn bad_catalogue_input_is_a_typed_error() {
        let mut sky = random_sky(10, 1);
        sky[3].v_mag = f64::NAN;
        let err = Database::build(&sky, params()).unwrap_err();
        assert!(
            matches!(err, StarIdError::BadStar { index: 3, .. }),
            "{err}"
        );
    }

    #[test]
    fn separation_is_accurate_at_small_and_large_angles() {
        let a = Vector3::new(1.0, 0.0, 0.0);
        for angle in [1e-9, 1e-5, 0.1, 1.0, 2.0, 3.1] {
            let b = Vector3::new(f64::cos(angle), f64::sin(angle), 0.0);
            // Relative accuracy of a few ulps: the chord formula does not lose digits.
            assert!((separation(&a, &b) - angle).abs() <= 1e-15 * angle.max(1e-3));
        }
    }
}
