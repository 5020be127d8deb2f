//! The triangle database: every catalogue star pair closer than the field's diagonal, and every
//! triangle of stars that fits in one field, indexed by its three sorted sides in a static k-d
//! tree (`tree`). The `file` submodule saves and reads it back.
//!
//! A triangle is stored once, with its vertices in a canonical order: vertex 0 is opposite the
//! shortest side `a`, vertex 1 opposite the middle side `b`, vertex 2 opposite the longest side
//! `c` (`a <= b <= c`). Its key in the tree is `[a, b, c]` in radians (f32: one ulp is below
//! 1e-8 rad, a thousandth of an arcsecond, far inside any tolerance); the exact sides are
//! recomputed in f64 from the stored star directions when a candidate is examined.
//!
//! "Fits in one field" is taken as "all three sides shorter than the field's diagonal": a
//! superset of the triangles a rectangular field can hold, so no true triangle is missing.
//! Wide fields cap the sides of triangles among all stars lower
//! ([`DatabaseParams::max_triangle_side_rad`], 7.07 degrees): a 10 degree field at V 6.5 holds
//! 22.6 million triangles up to its diagonal (567 MB), 1.6 million with sides below 7.07
//! degrees. A 20 degree field's brightest stars are often further apart than that, so wide
//! fields add the triangles up to the full diagonal among the *pattern stars*
//! ([`PatternStars`]): the locally brightest stars, a few per field wherever it points
//! (tetra3's idea). Verification still uses every star to the magnitude limit.

use nalgebra::Vector3;

use boresight_frames::{Icrs, UnitVector};

use crate::{FieldOfView, StarIdError};

mod file;
mod tree;

pub use file::{DATABASE_FORMAT_VERSION, DatabaseFileError, DatabaseFileErrorKind, DatabaseKey};
use tree::TriangleTree;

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
    /// Longest triangle side kept among all stars, radians (at most the field's diagonal; star
    /// pairs are kept up to the diagonal regardless, for verification).
    pub max_triangle_side_rad: f64,
    /// Wide triangles: every triangle of pattern stars with all sides shorter than the field's
    /// diagonal is kept as well (`None`: none beyond `max_triangle_side_rad`).
    pub pattern: Option<PatternStars>,
}

/// The default cap on triangle sides: the diagonal of a 5 degree square field (7.07 degrees),
/// which keeps the V 6.5 database near 1.6 million triangles and 40 MB.
pub const DEFAULT_MAX_TRIANGLE_SIDE_RAD: f64 = 0.123_335_3;

/// Which stars are pattern stars: brightest first, a star is one when fewer than `per_disc`
/// (brighter) pattern stars lie within `radius_rad` of it. So every star that is not a pattern
/// star has `per_disc` brighter pattern stars within `radius_rad`, and the pattern stars are
/// spread over the sky by local brightness, not by one magnitude limit (the galactic plane is
/// several times denser than the poles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatternStars {
    /// Radius of the disc, radians.
    pub radius_rad: f64,
    /// Most pattern stars within `radius_rad` of a star for it to become one too.
    pub per_disc: usize,
}

/// [`PatternStars::for_field`]'s number per disc of half the field's shorter side. A field
/// then holds about 14 pattern stars on average (14.1 at 20 degrees, 14.5 at 30, over 2,000
/// random pointings: `tests::wide_fields_hold_a_triangle_of_their_brightest_stars`): enough
/// that the 8 brightest stars of every one of those pointings hold a database triangle, and
/// few enough that a V 6.5 database stays near 2.6 million triangles.
pub const PATTERN_STARS_PER_DISC: usize = 8;

impl PatternStars {
    /// `per_disc` = [`PATTERN_STARS_PER_DISC`] within half the field's shorter side.
    pub fn for_field(field: &FieldOfView) -> Self {
        Self {
            radius_rad: field.tan_half_x().min(field.tan_half_y()).atan(),
            per_disc: PATTERN_STARS_PER_DISC,
        }
    }
}

/// [`DatabaseParams::new`] adds pattern stars to fields whose diagonal exceeds this many
/// [`DEFAULT_MAX_TRIANGLE_SIDE_RAD`] (a 10 degree square field's diagonal is 1.99 of them).
const WIDE_FIELD_CAPS: f64 = 2.0;

impl DatabaseParams {
    /// Triangles among all stars up to the field's diagonal or
    /// [`DEFAULT_MAX_TRIANGLE_SIDE_RAD`], whichever is smaller; a field whose diagonal is more
    /// than twice that cap (wider than about 10 degrees square) adds the triangles of
    /// [`PatternStars::for_field`] up to its diagonal.
    ///
    /// Fields up to 10 degrees keep the database they had before pattern stars: their frames
    /// show 20 stars or more (at V 6.5), so triangles under 7.07 degrees abound (10 degrees:
    /// every frame solved in `bench-identify`), and pattern triangles would more than double
    /// a 10 degree database (3.9 million triangles against 1.6 million).
    pub fn new(field: FieldOfView, mag_limit: f64) -> Self {
        let diagonal = field.diagonal_rad();
        Self {
            field,
            mag_limit,
            max_triangle_side_rad: diagonal.min(DEFAULT_MAX_TRIANGLE_SIDE_RAD),
            pattern: (diagonal > WIDE_FIELD_CAPS * DEFAULT_MAX_TRIANGLE_SIDE_RAD)
                .then(|| PatternStars::for_field(&field)),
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
    /// Triangles: all three sides shorter than the side cap, or three pattern stars.
    pub triangles: usize,
    /// Pattern stars (0 without [`DatabaseParams::pattern`]).
    pub pattern_stars: usize,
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

/// Scratch for triangle range queries. The tree's traversal recurses (at most 31 levels) and
/// allocates nothing; the scratch keeps the work meter of the queries that take it.
#[derive(Debug, Default)]
pub struct TriangleScratch {
    /// Tree keys compared against a query box so far (leaf keys tested): the cost of the
    /// walks, whatever they returned.
    keys_examined: u64,
}

impl TriangleScratch {
    /// Tree keys compared against query boxes since this scratch was made or reset.
    pub fn keys_examined(&self) -> u64 {
        self.keys_examined
    }

    /// Resets the meter.
    pub fn reset(&mut self) {
        self.keys_examined = 0;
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
    /// Whether star `i` is a pattern star.
    pattern: Vec<bool>,
    /// [`DatabaseKey::catalog_fingerprint`] of `stars`.
    fingerprint: u64,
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
        let kept = stored_stars(stars, params.mag_limit)?;
        if !(params.max_triangle_side_rad.is_finite() && params.max_triangle_side_rad > 0.0) {
            return Err(StarIdError::InvalidParameter {
                name: "max_triangle_side_rad",
                expected: "finite and positive",
                value: params.max_triangle_side_rad,
            });
        }
        if let Some(p) = params.pattern {
            if !(p.radius_rad.is_finite() && p.radius_rad > 0.0) {
                return Err(StarIdError::InvalidParameter {
                    name: "pattern.radius_rad",
                    expected: "finite and positive",
                    value: p.radius_rad,
                });
            }
            if p.per_disc == 0 {
                return Err(StarIdError::InvalidParameter {
                    name: "pattern.per_disc",
                    expected: "at least 1",
                    value: 0.0,
                });
            }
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
        let pattern = select_pattern_stars(&kept, &neighbour_start, &neighbours, params.pattern);

        // Triangles i < j < k with all sides below the cap, or of three pattern stars (all
        // sides below the diagonal). Without pattern stars the second branch never runs.
        let mut triangles: Vec<[u16; 3]> = Vec::new();
        let mut keys: Vec<[f32; 3]> = Vec::new();
        for i in 0..n {
            let ni = &neighbours[neighbour_start[i] as usize..neighbour_start[i + 1] as usize];
            let di = kept[i].direction;
            let higher = &ni[ni.partition_point(|&j| (j as usize) <= i)..];
            for (p, &j) in higher.iter().enumerate() {
                let dj = kept[j as usize].direction;
                let small_ij = di.dot(&dj) > cos_side;
                // i and j are neighbours: closer than the diagonal.
                let wide_ij = pattern[i] && pattern[j as usize];
                if !small_ij && !wide_ij {
                    continue;
                }
                for &k in &higher[p + 1..] {
                    let dk = kept[k as usize].direction;
                    if wide_ij && pattern[k as usize] {
                        // i-k are neighbours too; j-k must be closer than the diagonal.
                        if dj.dot(&dk) <= cos_max {
                            continue;
                        }
                    } else if !small_ij || dj.dot(&dk) <= cos_side || di.dot(&dk) <= cos_side {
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
        let tree = TriangleTree::build(&keys);
        drop(keys);
        // Exact sizes: the memory figure is then what a database read from a file holds too.
        neighbours.shrink_to_fit();
        triangles.shrink_to_fit();
        Ok(Self {
            params,
            fingerprint: catalog_fingerprint(&kept),
            stars: kept,
            neighbour_start,
            neighbours,
            triangles,
            tree,
            pattern,
        })
    }

    /// The longest triangle side the database holds, radians: the field's diagonal with
    /// pattern stars, [`DatabaseParams::max_triangle_side_rad`] (at most the diagonal)
    /// without. A measured triangle with a longer side cannot be in the database.
    pub fn max_triangle_side_rad(&self) -> f64 {
        let diagonal = self.params.field.diagonal_rad();
        if self.params.pattern.is_some() {
            diagonal
        } else {
            self.params.max_triangle_side_rad.min(diagonal)
        }
    }

    /// Whether the star at database index `index` is a pattern star
    /// ([`DatabaseParams::pattern`]).
    pub fn is_pattern_star(&self, index: usize) -> bool {
        self.pattern.get(index).copied().unwrap_or(false)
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
            + self.pattern.capacity()
            + self.tree.heap_bytes();
        DatabaseStats {
            stars: self.stars.len(),
            pairs: self.neighbours.len() / 2,
            triangles: self.triangles.len(),
            pattern_stars: self.pattern.iter().filter(|&&p| p).count(),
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
        visit: impl FnMut(u32),
    ) {
        let _ = self.visit_triangles_near_at_most(
            sorted_sides,
            half_width_rad,
            usize::MAX,
            scratch,
            visit,
        );
    }

    /// [`Self::visit_triangles_near`] with at most `max` triangles: returns `false`, having
    /// visited the first `max`, as soon as the query holds more (the walk stops there, so an
    /// unselective query costs what `max` triangles cost, not what the whole box holds).
    pub fn visit_triangles_near_at_most(
        &self,
        sorted_sides: [f64; 3],
        half_width_rad: f64,
        max: usize,
        scratch: &mut TriangleScratch,
        mut visit: impl FnMut(u32),
    ) -> bool {
        let query = sorted_sides.map(|s| s as f32);
        // Widen by two f32 ulps of the largest coordinate so rounding never drops an edge case.
        let radius = half_width_rad as f32 + 2.0 * f32::EPSILON * query[2].abs();
        let mut seen = 0usize;
        self.tree
            .visit_within_until(query, radius, &mut scratch.keys_examined, &mut |id| {
                if seen == max {
                    return std::ops::ControlFlow::Break(());
                }
                seen += 1;
                visit(id);
                std::ops::ControlFlow::Continue(())
            })
            .is_continue()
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

/// The stars of `stars` to `mag_limit` as the database stores them: brightest first, ties by HIP
/// number (so the result does not depend on the input order).
fn stored_stars(stars: &[ReferenceStar], mag_limit: f64) -> Result<Vec<StoredStar>, StarIdError> {
    if !mag_limit.is_finite() {
        return Err(StarIdError::InvalidParameter {
            name: "mag_limit",
            expected: "a finite magnitude",
            value: mag_limit,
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
        if star.v_mag <= mag_limit {
            kept.push(StoredStar {
                hip: star.hip,
                direction: *star.direction.as_vector(),
                v_mag: star.v_mag,
            });
        }
    }
    kept.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)));
    kept.shrink_to_fit();
    if kept.len() > MAX_DATABASE_STARS {
        return Err(StarIdError::TooManyStars {
            stars: kept.len(),
            max: MAX_DATABASE_STARS,
        });
    }
    Ok(kept)
}

/// 64-bit FNV-1a of the stored stars (count, then each star's HIP number, direction and V
/// magnitude as little-endian bits): which catalogue, epoch and magnitude limit a database
/// was built from. Not a defence against a crafted file, a guard against using the database
/// of another catalogue or epoch by mistake (two different star lists collide with
/// probability about 2^-64).
fn catalog_fingerprint(stars: &[StoredStar]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut hash = OFFSET;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            hash = (hash ^ u64::from(b)).wrapping_mul(PRIME);
        }
    };
    eat(&(stars.len() as u64).to_le_bytes());
    for s in stars {
        eat(&s.hip.to_le_bytes());
        for x in s.direction.iter() {
            eat(&x.to_bits().to_le_bytes());
        }
        eat(&s.v_mag.to_bits().to_le_bytes());
    }
    hash
}

/// The pattern stars of [`PatternStars`] (all `false` for `None`): `stars` brightest first, a
/// star is one when fewer than `per_disc` earlier pattern stars lie within `radius_rad` of it.
/// The radius is at most the diagonal in use (`neighbours` holds every closer pair); a larger
/// one is taken as the diagonal.
fn select_pattern_stars(
    stars: &[StoredStar],
    neighbour_start: &[u32],
    neighbours: &[u16],
    params: Option<PatternStars>,
) -> Vec<bool> {
    let mut pattern = vec![false; stars.len()];
    let Some(p) = params else {
        return pattern;
    };
    let cos_radius = p.radius_rad.cos();
    for i in 0..stars.len() {
        let ni = &neighbours[neighbour_start[i] as usize..neighbour_start[i + 1] as usize];
        let brighter = &ni[..ni.partition_point(|&j| (j as usize) < i)];
        let di = &stars[i].direction;
        let close = brighter
            .iter()
            .filter(|&&j| pattern[j as usize] && di.dot(&stars[j as usize].direction) > cos_radius)
            .take(p.per_disc)
            .count();
        pattern[i] = close < p.per_disc;
    }
    pattern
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
            pattern: None,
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

    /// Brute-force pattern selection: brightest first (the database's order), a star is a
    /// pattern star when fewer than `per_disc` earlier pattern stars lie within the radius.
    fn brute_pattern(stars: &[&ReferenceStar], p: PatternStars) -> Vec<bool> {
        let mut pattern = vec![false; stars.len()];
        for i in 0..stars.len() {
            let close = (0..i)
                .filter(|&j| {
                    pattern[j] && stars[i].direction.angle_to(&stars[j].direction) < p.radius_rad
                })
                .count();
            pattern[i] = close < p.per_disc;
        }
        pattern
    }

    #[test]
    fn pattern_stars_and_wide_triangles_equal_a_brute_force_selection() {
        let sky = random_sky(1500, 13);
        let field = FieldOfView::pinhole(1024.0, 1024.0, 20.0).unwrap();
        let pattern = PatternStars {
            radius_rad: 10f64.to_radians(),
            per_disc: 4,
        };
        let cap = 5f64.to_radians();
        let p = DatabaseParams {
            field,
            mag_limit: 6.0,
            max_triangle_side_rad: cap,
            pattern: Some(pattern),
        };
        let db = Database::build(&sky, p).unwrap();
        let mut stars: Vec<&ReferenceStar> = sky.iter().filter(|s| s.v_mag <= 6.0).collect();
        stars.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)));
        let brute = brute_pattern(&stars, pattern);
        for (i, &is_pattern) in brute.iter().enumerate() {
            assert_eq!(db.is_pattern_star(i), is_pattern, "star {i}");
        }
        let n_pattern = brute.iter().filter(|&&b| b).count();
        assert_eq!(db.stats().pattern_stars, n_pattern);
        assert!(
            n_pattern > 20 && n_pattern < stars.len() / 2,
            "the selection must keep some and drop most: {n_pattern}"
        );
        let sep = |i: usize, j: usize| stars[i].direction.angle_to(&stars[j].direction);
        let diagonal = field.diagonal_rad();
        let mut triangles = 0;
        for i in 0..stars.len() {
            for j in i + 1..stars.len() {
                for k in j + 1..stars.len() {
                    let s = [sep(i, j), sep(i, k), sep(j, k)];
                    let small = s.iter().all(|&x| x < cap);
                    let wide = brute[i] && brute[j] && brute[k] && s.iter().all(|&x| x < diagonal);
                    triangles += usize::from(small || wide);
                }
            }
        }
        assert_eq!(db.stats().triangles, triangles);
        assert!(db.max_triangle_side_rad() == diagonal);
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

    /// The real sky at V 6.5 (bundled catalogue at 2025.0) and its database for a square
    /// 1024 px field `fov_deg` wide.
    fn real_database(fov_deg: f64) -> Database {
        let catalog = boresight_catalog::Catalog::bundled().unwrap();
        let field = FieldOfView::pinhole(1024.0, 1024.0, fov_deg).unwrap();
        crate::IdentificationSky::build(&catalog, 2025.0, 6.5, field)
            .unwrap()
            .into_database()
    }

    #[test]
    fn the_ten_degree_database_keeps_small_triangles_only() {
        // Before pattern stars (2026-12-24, bench-identify fov-10deg): the same triangles as 5
        // degrees, pairs to the 14.1 degree diagonal.
        let db = real_database(10.0);
        let stats = db.stats();
        assert_eq!(stats.pairs, 665_628);
        assert_eq!(stats.triangles, 1_583_970);
        assert_eq!(stats.pattern_stars, 0);
        assert!(db.max_triangle_side_rad() == DEFAULT_MAX_TRIANGLE_SIDE_RAD);
    }

    #[test]
    fn the_five_degree_database_is_unchanged() {
        // Counted before pattern stars existed (2026-12-24, bench-identify's `database:` line):
        // the 5 degree figures and tests were validated on this database.
        let db = real_database(5.0);
        let stats = db.stats();
        assert_eq!(stats.stars, 8874);
        assert_eq!(stats.pairs, 171_980);
        assert_eq!(stats.triangles, 1_583_970);
        assert_eq!(stats.pattern_stars, 0);
        assert_eq!(db.params().pattern, None);
        assert!(db.max_triangle_side_rad() == db.params().max_triangle_side_rad);
        assert!(db.params().max_triangle_side_rad <= DEFAULT_MAX_TRIANGLE_SIDE_RAD);
        // The diagonal of a 5 degree square field is the cap, to the constant's 7 digits.
        assert!((db.field().diagonal_rad() - DEFAULT_MAX_TRIANGLE_SIDE_RAD).abs() < 1e-7);
    }

    /// Over `pointings` seeded random attitudes of a square `fov_deg` field: the mean number of
    /// pattern stars in the field, and the pointings with 3 or more catalogue stars whose
    /// 8 brightest hold no database triangle.
    fn wide_field_census(db: &Database, pointings: usize, seed: u64) -> (f64, usize, usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let field = *db.field();
        let mut pattern_total = 0usize;
        let mut with_three = 0usize;
        let mut without_triangle = 0usize;
        let mut scratch = TriangleScratch::default();
        let mut in_field: Vec<usize> = Vec::new();
        for _ in 0..pointings {
            let q = boresight_frames::Rotation::<Icrs, boresight_frames::Camera>::uniform(&mut rng);
            let rot = q.quaternion().to_rotation_matrix();
            in_field.clear();
            // Brute force over every star, brightest first.
            in_field.extend(
                (0..db.star_count()).filter(|&i| field.contains(&(rot * db.stored_direction(i)))),
            );
            pattern_total += in_field.iter().filter(|&&i| db.is_pattern_star(i)).count();
            if in_field.len() < 3 {
                continue;
            }
            with_three += 1;
            let top = &in_field[..in_field.len().min(8)];
            let mut found = false;
            'search: for a in 0..top.len() {
                for b in a + 1..top.len() {
                    for c in b + 1..top.len() {
                        let d = |i: usize| db.stored_direction(i);
                        let mut sides = [
                            separation(d(top[b]), d(top[c])),
                            separation(d(top[a]), d(top[c])),
                            separation(d(top[a]), d(top[b])),
                        ];
                        sides.sort_by(f64::total_cmp);
                        let mut want = [top[a], top[b], top[c]];
                        want.sort_unstable();
                        db.visit_triangles_near(sides, 1e-7, &mut scratch, |id| {
                            let mut t = db.triangle_vertices(id);
                            t.sort_unstable();
                            found |= t == want;
                        });
                        if found {
                            break 'search;
                        }
                    }
                }
            }
            without_triangle += usize::from(!found);
        }
        (
            pattern_total as f64 / pointings as f64,
            with_three,
            without_triangle,
        )
    }

    #[test]
    fn wide_fields_hold_a_triangle_of_their_brightest_stars() {
        // The documented mean of about 14 pattern stars per field (PATTERN_STARS_PER_DISC),
        // within +- 1.5 (2,000 pointings: the standard error of the mean is about 0.1); 10
        // degrees has none and relies on small triangles.
        for (fov_deg, mean_lo, mean_hi) in
            [(10.0, 0.0, 0.0), (20.0, 12.5, 15.5), (30.0, 12.5, 15.5)]
        {
            let db = real_database(fov_deg);
            let (mean, with_three, without) = wide_field_census(&db, 2000, 42);
            eprintln!(
                "{fov_deg} deg: {} pattern stars, {} triangles, mean {mean:.2} pattern stars per field, {without} of {with_three} pointings without a triangle",
                db.stats().pattern_stars,
                db.stats().triangles
            );
            assert!(
                mean >= mean_lo && mean <= mean_hi,
                "{fov_deg} deg: mean {mean}"
            );
            assert_eq!(without, 0, "{fov_deg} deg");
        }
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
