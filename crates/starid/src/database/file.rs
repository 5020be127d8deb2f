//! The database file: a [`Database`] saved as its flat arrays, read back into them without a
//! rebuild (`docs/starid.md`, "The database file").
//!
//! Layout, all little-endian. A 112-byte header:
//!
//! | offset | field | type |
//! | --- | --- | --- |
//! | 0 | magic `BSTARDB\0` | 8 bytes |
//! | 8 | format version ([`DATABASE_FORMAT_VERSION`]) | u32 |
//! | 12 | header length (112) | u32 |
//! | 16 | `field.tan_half_x`, `field.tan_half_y` | f64, f64 |
//! | 32 | `mag_limit` | f64 |
//! | 40 | `max_triangle_side_rad` | f64 |
//! | 48 | `pattern.radius_rad` (0 without pattern stars) | f64 |
//! | 56 | `pattern.per_disc` (0: no pattern stars) | u64 |
//! | 64 | catalogue fingerprint ([`DatabaseKey::catalog_fingerprint`]) | u64 |
//! | 72 | stars, neighbour entries, triangles, tree nodes | 4 x u32 |
//! | 88 | payload length, bytes | u64 |
//! | 96 | payload CRC-32 | u32 |
//! | 100 | reserved (0) | 8 bytes |
//! | 108 | header CRC-32 (of bytes 0..108) | u32 |
//!
//! then the payload, the arrays one after the other: the stars' HIP numbers (u32), directions
//! (3 x f64), V magnitudes (f64), pattern flags (u8, 0 or 1); the neighbour list starts (u32,
//! stars + 1) and entries (u16); the triangles (3 x u16); the tree's split values (f32), split
//! axes (u8), keys in leaf order (3 x f32) and their triangle ids (u32).
//!
//! Reading is bounded: the header's own checksum is checked first, its counts against the
//! database's caps and the payload length they imply against the length the header states
//! and the file's length, all before any allocation; so no allocation exceeds the file. Each
//! array is read straight into its final vector (`bytemuck`), the payload checksum is
//! computed as it streams, and every index in the arrays (neighbours, vertices, tree items,
//! axes) is checked against its bound, so a file that passes is safe to query.

use std::io::{Read, Write};

use nalgebra::Vector3;

use super::{Database, DatabaseParams, MAX_DATABASE_STARS, PatternStars, StoredStar};
use super::{TriangleTree, catalog_fingerprint, stored_stars, tree};
use crate::{FieldOfView, ReferenceStar, StarIdError};

/// The version of the database file format this build reads and writes. A file of another
/// version is refused ([`DatabaseFileErrorKind::Version`]), and the cache keys include it.
pub const DATABASE_FORMAT_VERSION: u32 = 1;

const MAGIC: [u8; 8] = *b"BSTARDB\0";
const HEADER_LEN: usize = 112;
/// The most triangles a file may declare (the vertex ids of the tree are `u32`).
const MAX_TRIANGLES: u64 = u32::MAX as u64;

/// What a database is for: its parameters and the stars it is built from. Two databases with
/// equal keys are equal; the cache is keyed by it ([`DatabaseKey::cache_file_name`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DatabaseKey {
    /// The parameters.
    pub params: DatabaseParams,
    /// 64-bit FNV-1a of the stored stars (HIP number, direction and V magnitude bits, brightest
    /// first): which catalogue, epoch and magnitude limit it was built from.
    pub catalog_fingerprint: u64,
}

impl DatabaseKey {
    /// The key of the database [`Database::build`] makes of `stars` and `params`, without
    /// building it (the stars are filtered and sorted as the build does; milliseconds).
    pub fn of(stars: &[ReferenceStar], params: DatabaseParams) -> Result<Self, StarIdError> {
        Ok(Self {
            params,
            catalog_fingerprint: catalog_fingerprint(&stored_stars(stars, params.mag_limit)?),
        })
    }

    /// A digest of every parameter's bits, the fingerprint and [`DATABASE_FORMAT_VERSION`]
    /// (FNV-1a, 64 bits).
    pub fn digest(&self) -> u64 {
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        let header = params_bytes(&self.params);
        for b in DATABASE_FORMAT_VERSION
            .to_le_bytes()
            .iter()
            .chain(&header)
            .chain(&self.catalog_fingerprint.to_le_bytes())
        {
            hash = (hash ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
        hash
    }

    /// The file name of this database in a cache folder:
    /// `starid-v<format version>-<digest, 16 hex digits>.db`.
    pub fn cache_file_name(&self) -> String {
        format!(
            "starid-v{DATABASE_FORMAT_VERSION}-{:016x}.db",
            self.digest()
        )
    }
}

/// The parameters as the header stores them (bytes 16..64).
fn params_bytes(p: &DatabaseParams) -> [u8; 48] {
    let mut out = [0u8; 48];
    let (radius, per_disc) = p
        .pattern
        .map_or((0.0, 0u64), |q| (q.radius_rad, q.per_disc as u64));
    for (i, v) in [
        p.field.tan_half_x(),
        p.field.tan_half_y(),
        p.mag_limit,
        p.max_triangle_side_rad,
        radius,
    ]
    .iter()
    .enumerate()
    {
        out[8 * i..8 * i + 8].copy_from_slice(&v.to_le_bytes());
    }
    out[40..48].copy_from_slice(&per_disc.to_le_bytes());
    out
}

/// A database file that cannot be used: the file and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("database file {file}: {kind}")]
pub struct DatabaseFileError {
    /// The file, as the caller named it.
    pub file: String,
    /// What is wrong.
    pub kind: DatabaseFileErrorKind,
}

/// What is wrong with a database file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatabaseFileErrorKind {
    /// Reading failed, or the file ended inside `field`.
    #[error("reading `{field}`: {message}")]
    Read {
        /// The field being read.
        field: &'static str,
        /// The reader's message (`failed to fill whole buffer`: the file ends there).
        message: String,
    },
    /// Not a database file.
    #[error("`magic`: not a boresight star database (expected the bytes `BSTARDB\\0`)")]
    Magic,
    /// A format version this build does not read.
    #[error("`format_version` = {found}: this build reads version {supported} (rebuild it)")]
    Version {
        /// The file's.
        found: u32,
        /// This build's ([`DATABASE_FORMAT_VERSION`]).
        supported: u32,
    },
    /// The header's checksum does not match its bytes.
    #[error(
        "`header_crc32`: stored {stored:#010x}, computed {computed:#010x}: the header is corrupt"
    )]
    HeaderChecksum {
        /// In the file.
        stored: u32,
        /// Of the bytes read.
        computed: u32,
    },
    /// A header field outside its domain.
    #[error("`{field}` = {value}: expected {expected}")]
    Field {
        /// The field.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// The file's length is not the header's plus the payload's.
    #[error("`payload_length`: the header's counts make {expected} bytes, the file holds {found}")]
    Length {
        /// Bytes the header implies.
        expected: u64,
        /// Bytes in the file.
        found: u64,
    },
    /// The payload's checksum does not match its bytes.
    #[error(
        "`payload_crc32`: stored {stored:#010x}, computed {computed:#010x}: the payload is corrupt"
    )]
    PayloadChecksum {
        /// In the header.
        stored: u32,
        /// Of the bytes read.
        computed: u32,
    },
    /// An array of the payload is inconsistent (an index out of bounds).
    #[error("`{field}`[{index}]: expected {expected}")]
    Array {
        /// The array.
        field: &'static str,
        /// The first bad element.
        index: usize,
        /// What was expected.
        expected: &'static str,
    },
    /// The file is sound but not the database asked for.
    #[error(
        "`{field}` is {found}, the command needs {expected}: the file was built for another {what}"
    )]
    Mismatch {
        /// The header field.
        field: &'static str,
        /// The file's value.
        found: String,
        /// The value needed.
        expected: String,
        /// In words ("field of view", "catalogue or epoch", ...).
        what: &'static str,
    },
}

/// Little-endian conversion of the elements of a payload array (a no-op on little-endian
/// machines, which the compiler removes).
trait Le: bytemuck::Pod {
    fn le(self) -> Self;
}

macro_rules! le_int {
    ($($t:ty),*) => {$(impl Le for $t {
        fn le(self) -> Self {
            <$t>::from_le(self)
        }
    })*};
}
le_int!(u8, u16, u32, u64);

impl Le for f32 {
    fn le(self) -> Self {
        f32::from_bits(u32::from_le(self.to_bits()))
    }
}

impl Le for f64 {
    fn le(self) -> Self {
        f64::from_bits(u64::from_le(self.to_bits()))
    }
}

impl<T: Le, const N: usize> Le for [T; N]
where
    [T; N]: bytemuck::Pod,
{
    fn le(self) -> Self {
        self.map(Le::le)
    }
}

/// Writes the arrays of a payload, computing their checksum.
struct PayloadWriter<W> {
    out: W,
    crc: crc32fast::Hasher,
}

impl<W: Write> PayloadWriter<W> {
    fn put<T: Le>(&mut self, values: &[T]) -> std::io::Result<()> {
        if cfg!(target_endian = "little") {
            let bytes: &[u8] = bytemuck::cast_slice(values);
            self.crc.update(bytes);
            return self.out.write_all(bytes);
        }
        for chunk in values.chunks(4096) {
            let le: Vec<T> = chunk.iter().map(|v| v.le()).collect();
            let bytes: &[u8] = bytemuck::cast_slice(&le);
            self.crc.update(bytes);
            self.out.write_all(bytes)?;
        }
        Ok(())
    }
}

/// Reads the arrays of a payload into their vectors, computing their checksum.
struct PayloadReader<'a, R> {
    input: R,
    crc: crc32fast::Hasher,
    file: &'a str,
}

impl<R: Read> PayloadReader<'_, R> {
    fn get<T: Le>(
        &mut self,
        count: usize,
        field: &'static str,
    ) -> Result<Vec<T>, DatabaseFileError> {
        let mut values = vec![T::zeroed(); count];
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut values);
        self.input
            .read_exact(bytes)
            .map_err(|e| error(self.file, read_error(field, &e)))?;
        self.crc.update(bytes);
        if cfg!(target_endian = "big") {
            for v in &mut values {
                *v = v.le();
            }
        }
        Ok(values)
    }
}

fn read_error(field: &'static str, e: &std::io::Error) -> DatabaseFileErrorKind {
    DatabaseFileErrorKind::Read {
        field,
        message: e.to_string(),
    }
}

fn error(file: &str, kind: DatabaseFileErrorKind) -> DatabaseFileError {
    DatabaseFileError {
        file: file.to_string(),
        kind,
    }
}

/// The counts of the arrays, as the header states them.
#[derive(Debug, Clone, Copy)]
struct Counts {
    stars: u64,
    neighbours: u64,
    triangles: u64,
    nodes: u64,
}

impl Counts {
    fn of(db: &Database) -> Self {
        Self {
            stars: db.stars.len() as u64,
            neighbours: db.neighbours.len() as u64,
            triangles: db.triangles.len() as u64,
            nodes: db.tree.splits.len() as u64,
        }
    }

    /// The payload's bytes (no overflow: each count is below 2^32 when this is called).
    fn payload_len(&self) -> u64 {
        self.stars * (4 + 24 + 8 + 1)
            + (self.stars + 1) * 4
            + self.neighbours * 2
            + self.triangles * (6 + 12 + 4)
            + self.nodes * (4 + 1)
    }
}

impl Database {
    /// The key of this database: its parameters and catalogue fingerprint.
    pub fn key(&self) -> DatabaseKey {
        DatabaseKey {
            params: self.params,
            catalog_fingerprint: self.fingerprint,
        }
    }

    /// Writes the database file (the module's layout) to `out`. The bytes depend on the
    /// database alone: a database saved, loaded and saved again gives the same bytes.
    pub fn write_to(&self, out: impl Write) -> std::io::Result<()> {
        let counts = Counts::of(self);
        // The header holds the payload's checksum: a first pass computes it without keeping
        // the payload (it is as large as the database).
        let mut sink = PayloadWriter {
            out: std::io::sink(),
            crc: crc32fast::Hasher::new(),
        };
        self.write_payload(&mut sink)?;
        let mut writer = PayloadWriter {
            out,
            crc: crc32fast::Hasher::new(),
        };
        writer
            .out
            .write_all(&self.header(counts, sink.crc.finalize()))?;
        self.write_payload(&mut writer)?;
        writer.out.flush()
    }

    fn write_payload<W: Write>(&self, w: &mut PayloadWriter<W>) -> std::io::Result<()> {
        let hips: Vec<u32> = self.stars.iter().map(|s| s.hip).collect();
        let directions: Vec<[f64; 3]> = self
            .stars
            .iter()
            .map(|s| [s.direction.x, s.direction.y, s.direction.z])
            .collect();
        let mags: Vec<f64> = self.stars.iter().map(|s| s.v_mag).collect();
        let pattern: Vec<u8> = self.pattern.iter().map(|&p| u8::from(p)).collect();
        w.put(&hips)?;
        w.put(&directions)?;
        w.put(&mags)?;
        w.put(&pattern)?;
        w.put(&self.neighbour_start)?;
        w.put(&self.neighbours)?;
        w.put(&self.triangles)?;
        w.put(&self.tree.splits)?;
        w.put(&self.tree.axes)?;
        w.put(&self.tree.keys)?;
        w.put(&self.tree.items)
    }

    fn header(&self, counts: Counts, payload_crc: u32) -> [u8; HEADER_LEN] {
        let mut h = [0u8; HEADER_LEN];
        h[0..8].copy_from_slice(&MAGIC);
        h[8..12].copy_from_slice(&DATABASE_FORMAT_VERSION.to_le_bytes());
        h[12..16].copy_from_slice(&(HEADER_LEN as u32).to_le_bytes());
        h[16..64].copy_from_slice(&params_bytes(&self.params));
        h[64..72].copy_from_slice(&self.fingerprint.to_le_bytes());
        for (i, c) in [
            counts.stars,
            counts.neighbours,
            counts.triangles,
            counts.nodes,
        ]
        .iter()
        .enumerate()
        {
            // Each count fits in u32: the build checks stars and triangles.
            h[72 + 4 * i..76 + 4 * i].copy_from_slice(&(*c as u32).to_le_bytes());
        }
        h[88..96].copy_from_slice(&counts.payload_len().to_le_bytes());
        h[96..100].copy_from_slice(&payload_crc.to_le_bytes());
        let crc = crc32fast::hash(&h[..108]);
        h[108..112].copy_from_slice(&crc.to_le_bytes());
        h
    }

    /// Reads a database file of `file_len` bytes from `input`; `file` names it in errors.
    /// Every failure is a [`DatabaseFileError`] naming the field; nothing is allocated beyond
    /// what the file's length holds. The database is not checked against what a command
    /// needs: see [`Database::check_key`].
    pub fn read_from(
        input: impl Read,
        file_len: u64,
        file: &str,
    ) -> Result<Self, DatabaseFileError> {
        let fail = |kind| error(file, kind);
        let mut input = input;
        let mut h = [0u8; HEADER_LEN];
        input
            .read_exact(&mut h)
            .map_err(|e| fail(read_error("header", &e)))?;
        if h[0..8] != MAGIC {
            return Err(fail(DatabaseFileErrorKind::Magic));
        }
        let u32_at = |o: usize| u32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
        let u64_at = |o: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&h[o..o + 8]);
            u64::from_le_bytes(b)
        };
        let f64_at = |o: usize| f64::from_bits(u64_at(o));
        let version = u32_at(8);
        if version != DATABASE_FORMAT_VERSION {
            return Err(fail(DatabaseFileErrorKind::Version {
                found: version,
                supported: DATABASE_FORMAT_VERSION,
            }));
        }
        let stored = u32_at(108);
        let computed = crc32fast::hash(&h[..108]);
        if stored != computed {
            return Err(fail(DatabaseFileErrorKind::HeaderChecksum {
                stored,
                computed,
            }));
        }
        let field_error = |field, value: String, expected| {
            fail(DatabaseFileErrorKind::Field {
                field,
                value,
                expected,
            })
        };
        if u32_at(12) as usize != HEADER_LEN {
            return Err(field_error("header_length", u32_at(12).to_string(), "112"));
        }
        let params = params_from_header(f64_at, u64_at)
            .map_err(|(field, value, expected)| field_error(field, value, expected))?;
        let counts = Counts {
            stars: u64::from(u32_at(72)),
            neighbours: u64::from(u32_at(76)),
            triangles: u64::from(u32_at(80)),
            nodes: u64::from(u32_at(84)),
        };
        if counts.stars > MAX_DATABASE_STARS as u64 {
            return Err(field_error(
                "stars",
                counts.stars.to_string(),
                "at most 65535 (u16 vertex indices)",
            ));
        }
        if counts.neighbours > counts.stars * counts.stars.saturating_sub(1) {
            return Err(field_error(
                "neighbours",
                counts.neighbours.to_string(),
                "at most stars x (stars - 1)",
            ));
        }
        if counts.triangles > MAX_TRIANGLES {
            return Err(field_error(
                "triangles",
                counts.triangles.to_string(),
                "at most 2^32 - 1",
            ));
        }
        if counts.nodes != tree::node_count(counts.triangles as usize) as u64 {
            return Err(field_error(
                "tree_nodes",
                counts.nodes.to_string(),
                "the node count of the triangle count",
            ));
        }
        let payload_len = counts.payload_len();
        if u64_at(88) != payload_len {
            return Err(field_error(
                "payload_length",
                u64_at(88).to_string(),
                "the bytes the header's counts make",
            ));
        }
        let expected_len = HEADER_LEN as u64 + payload_len;
        if file_len != expected_len {
            return Err(fail(DatabaseFileErrorKind::Length {
                expected: expected_len,
                found: file_len,
            }));
        }
        // Counts are now bounded by the file's length: allocations are too.
        let n = counts.stars as usize;
        let t = counts.triangles as usize;
        let mut r = PayloadReader {
            input: &mut input,
            crc: crc32fast::Hasher::new(),
            file,
        };
        let hips: Vec<u32> = r.get(n, "stars.hip")?;
        let directions: Vec<[f64; 3]> = r.get(n, "stars.direction")?;
        let mags: Vec<f64> = r.get(n, "stars.v_mag")?;
        let pattern: Vec<u8> = r.get(n, "stars.pattern")?;
        let neighbour_start: Vec<u32> = r.get(n + 1, "neighbour_start")?;
        let neighbours: Vec<u16> = r.get(counts.neighbours as usize, "neighbours")?;
        let triangles: Vec<[u16; 3]> = r.get(t, "triangles")?;
        let splits: Vec<f32> = r.get(counts.nodes as usize, "tree.splits")?;
        let axes: Vec<u8> = r.get(counts.nodes as usize, "tree.axes")?;
        let keys: Vec<[f32; 3]> = r.get(t, "tree.keys")?;
        let items: Vec<u32> = r.get(t, "tree.items")?;
        let computed = r.crc.finalize();
        let stored = u32_at(96);
        if computed != stored {
            return Err(fail(DatabaseFileErrorKind::PayloadChecksum {
                stored,
                computed,
            }));
        }
        let array = |field, index, expected| {
            fail(DatabaseFileErrorKind::Array {
                field,
                index,
                expected,
            })
        };
        let stars = stars_from_arrays(&hips, &directions, &mags)
            .map_err(|(field, index, expected)| array(field, index, expected))?;
        if let Some(i) = pattern.iter().position(|&p| p > 1) {
            return Err(array("stars.pattern", i, "0 or 1"));
        }
        check_neighbours(&neighbour_start, &neighbours, n)
            .map_err(|(field, index, expected)| array(field, index, expected))?;
        if let Some(i) = triangles
            .iter()
            .position(|v| v.iter().any(|&s| usize::from(s) >= n))
        {
            return Err(array("triangles", i, "vertex indices below the star count"));
        }
        let tree = TriangleTree::from_parts(splits, axes, keys, items, t)
            .map_err(|(field, index, expected)| array(field, index, expected))?;
        let fingerprint = catalog_fingerprint(&stars);
        if fingerprint != u64_at(64) {
            return Err(array(
                "catalog_fingerprint",
                0,
                "the fingerprint of the file's own stars",
            ));
        }
        Ok(Self {
            params,
            stars,
            neighbour_start,
            neighbours,
            triangles,
            tree,
            pattern: pattern.iter().map(|&p| p == 1).collect(),
            fingerprint,
        })
    }

    /// Whether this database is the one `expected` describes: `Err` names the first field that
    /// differs (the field, the magnitude limit, the triangle cap, the pattern stars, the
    /// catalogue fingerprint), with both values, and the file.
    pub fn check_key(&self, expected: &DatabaseKey, file: &str) -> Result<(), DatabaseFileError> {
        let found = self.key();
        let p = &found.params;
        let q = &expected.params;
        let fov = |f: &FieldOfView| {
            format!(
                "{:.6} x {:.6} deg (tan_half {} x {})",
                2.0 * f.tan_half_x().atan().to_degrees(),
                2.0 * f.tan_half_y().atan().to_degrees(),
                f.tan_half_x(),
                f.tan_half_y()
            )
        };
        // Exact comparisons: a key is these bits (a database 1 ulp wider is another file).
        // The first that differs is named: (differs, field, found, expected, in words).
        let checks = [
            (
                p.field != q.field,
                "field",
                fov(&p.field),
                fov(&q.field),
                "field of view",
            ),
            (
                p.mag_limit.to_bits() != q.mag_limit.to_bits(),
                "mag_limit",
                format!("V {}", p.mag_limit),
                format!("V {}", q.mag_limit),
                "magnitude limit",
            ),
            (
                p.max_triangle_side_rad.to_bits() != q.max_triangle_side_rad.to_bits(),
                "max_triangle_side_rad",
                p.max_triangle_side_rad.to_string(),
                q.max_triangle_side_rad.to_string(),
                "triangle side cap",
            ),
            (
                p.pattern != q.pattern,
                "pattern",
                format!("{:?}", p.pattern),
                format!("{:?}", q.pattern),
                "pattern-star selection",
            ),
            (
                found.catalog_fingerprint != expected.catalog_fingerprint,
                "catalog_fingerprint",
                format!("{:016x}", found.catalog_fingerprint),
                format!("{:016x}", expected.catalog_fingerprint),
                "catalogue, epoch or star list",
            ),
        ];
        if let Some((_, field, found, expected, what)) = checks.into_iter().find(|c| c.0) {
            return Err(error(
                file,
                DatabaseFileErrorKind::Mismatch {
                    field,
                    found,
                    expected,
                    what,
                },
            ));
        }
        Ok(())
    }
}

/// The parameters of a header, each checked as [`Database::build`] checks them.
fn params_from_header(
    f64_at: impl Fn(usize) -> f64,
    u64_at: impl Fn(usize) -> u64,
) -> Result<DatabaseParams, (&'static str, String, &'static str)> {
    let field = FieldOfView::from_tan_half(f64_at(16), f64_at(24)).map_err(|_| {
        (
            "field",
            format!("tan_half {} x {}", f64_at(16), f64_at(24)),
            "finite, positive and below tan(60 deg)",
        )
    })?;
    let mag_limit = f64_at(32);
    if !mag_limit.is_finite() {
        return Err(("mag_limit", mag_limit.to_string(), "a finite magnitude"));
    }
    let side = f64_at(40);
    if !(side.is_finite() && side > 0.0) {
        return Err((
            "max_triangle_side_rad",
            side.to_string(),
            "finite and positive",
        ));
    }
    let radius = f64_at(48);
    let per_disc = u64_at(56);
    let pattern = match per_disc {
        0 if radius.to_bits() == 0 => None,
        0 => {
            return Err((
                "pattern.radius_rad",
                radius.to_string(),
                "0 without pattern stars",
            ));
        }
        _ if !(radius.is_finite() && radius > 0.0) => {
            return Err((
                "pattern.radius_rad",
                radius.to_string(),
                "finite and positive",
            ));
        }
        _ => Some(PatternStars {
            radius_rad: radius,
            per_disc: usize::try_from(per_disc)
                .map_err(|_| ("pattern.per_disc", per_disc.to_string(), "a usize"))?,
        }),
    };
    Ok(DatabaseParams {
        field,
        mag_limit,
        max_triangle_side_rad: side,
        pattern,
    })
}

/// The stored stars from their arrays: each direction a unit vector (to 1e-12), each
/// magnitude finite.
fn stars_from_arrays(
    hips: &[u32],
    directions: &[[f64; 3]],
    mags: &[f64],
) -> Result<Vec<StoredStar>, (&'static str, usize, &'static str)> {
    let mut stars = Vec::with_capacity(hips.len());
    for (i, ((&hip, d), &v_mag)) in hips.iter().zip(directions).zip(mags).enumerate() {
        let direction = Vector3::new(d[0], d[1], d[2]);
        let off_unit = (direction.norm_squared() - 1.0).abs();
        if off_unit.is_nan() || off_unit > 1e-12 {
            return Err(("stars.direction", i, "a unit vector"));
        }
        if !v_mag.is_finite() {
            return Err(("stars.v_mag", i, "a finite magnitude"));
        }
        stars.push(StoredStar {
            hip,
            direction,
            v_mag,
        });
    }
    Ok(stars)
}

/// The neighbour lists: starts from 0, non-decreasing, ending at the entry count; entries
/// below the star count.
fn check_neighbours(
    start: &[u32],
    entries: &[u16],
    stars: usize,
) -> Result<(), (&'static str, usize, &'static str)> {
    if start.first() != Some(&0) {
        return Err(("neighbour_start", 0, "0"));
    }
    if let Some(i) = start.windows(2).position(|w| w[1] < w[0]) {
        return Err(("neighbour_start", i + 1, "non-decreasing"));
    }
    if start.last().map(|&s| s as usize) != Some(entries.len()) {
        return Err((
            "neighbour_start",
            start.len() - 1,
            "the number of neighbour entries",
        ));
    }
    if let Some(i) = entries.iter().position(|&j| usize::from(j) >= stars) {
        return Err(("neighbours", i, "a star index below the star count"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::database::tests::random_sky;
    use crate::{MeasuredStar, Solver, SolverParams};
    use boresight_frames::{Camera, Icrs, Rotation, UnitVector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn bytes_of(db: &Database) -> Vec<u8> {
        let mut out = Vec::new();
        db.write_to(&mut out).unwrap();
        out
    }

    fn read(bytes: &[u8]) -> Result<Database, DatabaseFileError> {
        Database::read_from(bytes, bytes.len() as u64, "test.db")
    }

    /// Every array and the key of two databases are equal (`Database` has no `PartialEq`:
    /// its k-d tree had none).
    fn assert_same(a: &Database, b: &Database) {
        assert_eq!(a.key(), b.key());
        assert_eq!(a.stats(), b.stats());
        assert!(
            a.stars
                .iter()
                .zip(&b.stars)
                .all(|(x, y)| x.hip == y.hip && x.direction == y.direction && x.v_mag == y.v_mag)
        );
        assert_eq!(a.neighbour_start, b.neighbour_start);
        assert_eq!(a.neighbours, b.neighbours);
        assert_eq!(a.triangles, b.triangles);
        assert_eq!(a.tree, b.tree);
        assert_eq!(a.pattern, b.pattern);
    }

    /// A small database with pattern stars (so every array is non-trivial).
    fn small() -> Database {
        let field = FieldOfView::pinhole(1024.0, 1024.0, 20.0).unwrap();
        let params = DatabaseParams {
            field,
            mag_limit: 6.0,
            max_triangle_side_rad: 6f64.to_radians(),
            pattern: Some(PatternStars {
                radius_rad: 10f64.to_radians(),
                per_disc: 4,
            }),
        };
        Database::build(&random_sky(400, 17), params).unwrap()
    }

    /// Recomputes both checksums, so that a crafted change reaches the checks behind them.
    fn reseal(bytes: &mut [u8]) {
        let payload_crc = crc32fast::hash(&bytes[HEADER_LEN..]);
        bytes[96..100].copy_from_slice(&payload_crc.to_le_bytes());
        let crc = crc32fast::hash(&bytes[..108]);
        bytes[108..112].copy_from_slice(&crc.to_le_bytes());
    }

    #[test]
    fn the_real_database_saved_and_read_identifies_as_the_built_one() {
        let catalog = boresight_catalog::Catalog::bundled().unwrap();
        let field = FieldOfView::pinhole(1024.0, 1024.0, 5.0).unwrap();
        let sky = crate::IdentificationSky::build(&catalog, 2025.0, 6.5, field).unwrap();
        let built = sky.database();
        let bytes = bytes_of(built);
        let loaded = read(&bytes).unwrap();
        assert_same(built, &loaded);
        // Saved again: the same bytes.
        assert_eq!(bytes_of(&loaded), bytes);
        // Seeded frames: the same identification (outcome, attitude to the bit, diagnostics).
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let sigma = 5e-6;
        let mut a = Solver::new(built, SolverParams::default()).unwrap();
        let mut b = Solver::new(&loaded, SolverParams::default()).unwrap();
        let mut solved = 0;
        for _ in 0..40 {
            let truth = Rotation::<Icrs, Camera>::uniform(&mut rng);
            let q = truth.quaternion();
            let mut frame: Vec<(f64, MeasuredStar)> = Vec::new();
            for s in sky.stars() {
                let v = q * s.direction.as_vector();
                if !field.contains(&v) {
                    continue;
                }
                let nx: f64 = StandardNormal.sample(&mut rng);
                let ny: f64 = StandardNormal.sample(&mut rng);
                let d = nalgebra::Vector3::new(v.x / v.z + sigma * nx, v.y / v.z + sigma * ny, 1.0)
                    .normalize();
                frame.push((
                    s.v_mag,
                    MeasuredStar {
                        direction: UnitVector::from_unit_unchecked(d),
                        sigma_rad: sigma,
                        magnitude: None,
                    },
                ));
            }
            frame.sort_by(|x, y| x.0.total_cmp(&y.0));
            let frame: Vec<MeasuredStar> = frame.into_iter().map(|f| f.1).collect();
            let x = a.identify(&frame, None).unwrap();
            let y = b.identify(&frame, None).unwrap();
            solved += usize::from(x.solution().is_some());
            assert_eq!(x, y);
        }
        // The comparison means something only if most frames solve (5 deg at V 6.5: nearly
        // all frames show 4 stars or more).
        assert!(solved >= 30, "{solved} of 40 solved");
    }

    #[test]
    fn a_small_database_round_trips_to_the_same_bytes() {
        let db = small();
        assert!(db.stats().pattern_stars > 0 && db.stats().triangles > 1000);
        let bytes = bytes_of(&db);
        let loaded = read(&bytes).unwrap();
        assert_same(&db, &loaded);
        assert_eq!(bytes_of(&loaded), bytes);
        assert_eq!(
            bytes.len() as u64,
            HEADER_LEN as u64 + Counts::of(&db).payload_len()
        );
    }

    #[test]
    fn every_corrupted_or_truncated_byte_is_a_typed_error() {
        let bytes = bytes_of(&small());
        // Every header byte, and every 13th payload byte (and the last), flipped.
        let offsets = (0..HEADER_LEN)
            .chain((HEADER_LEN..bytes.len()).step_by(13))
            .chain([bytes.len() - 1]);
        for offset in offsets {
            for mask in [0x01u8, 0x80, 0xff] {
                let mut bad = bytes.clone();
                bad[offset] ^= mask;
                let e = read(&bad)
                    .err()
                    .unwrap_or_else(|| panic!("byte {offset} ^ {mask:#x} was read as a database"));
                assert_eq!(e.file, "test.db");
                let expected_kind = match offset {
                    0..8 => matches!(e.kind, DatabaseFileErrorKind::Magic),
                    8..12 => matches!(
                        e.kind,
                        DatabaseFileErrorKind::Version { .. }
                            | DatabaseFileErrorKind::HeaderChecksum { .. }
                    ),
                    12..HEADER_LEN => {
                        matches!(e.kind, DatabaseFileErrorKind::HeaderChecksum { .. })
                    }
                    _ => matches!(e.kind, DatabaseFileErrorKind::PayloadChecksum { .. }),
                };
                assert!(expected_kind, "byte {offset} ^ {mask:#x}: {e}");
            }
        }
        // Truncated anywhere (and one byte too many): the length or the read names it.
        for len in (0..bytes.len()).step_by(97).chain([bytes.len() - 1]) {
            let e = read(&bytes[..len]).err().unwrap();
            assert!(
                matches!(
                    e.kind,
                    DatabaseFileErrorKind::Read {
                        field: "header",
                        ..
                    } | DatabaseFileErrorKind::Length { .. }
                ),
                "{len}: {e}"
            );
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(
            read(&longer).unwrap_err().kind,
            DatabaseFileErrorKind::Length { .. }
        ));
        // A stated length shorter than the reader's bytes: the read stops at the header's
        // end... the length check refuses it first.
        assert!(matches!(
            Database::read_from(&bytes[..], bytes.len() as u64 - 1, "f")
                .unwrap_err()
                .kind,
            DatabaseFileErrorKind::Length { .. }
        ));
        // The reader ends before the stated length: the field it ends in is named.
        let e =
            Database::read_from(&bytes[..bytes.len() - 1], bytes.len() as u64, "f").unwrap_err();
        assert_eq!(
            e.kind,
            DatabaseFileErrorKind::Read {
                field: "tree.items",
                message: "failed to fill whole buffer".into()
            }
        );
    }

    #[test]
    fn crafted_headers_and_arrays_are_refused_by_field_without_allocating() {
        let db = small();
        let bytes = bytes_of(&db);
        let counts = Counts::of(&db);
        let put_u32 =
            |b: &mut Vec<u8>, o: usize, v: u32| b[o..o + 4].copy_from_slice(&v.to_le_bytes());
        let put_u64 =
            |b: &mut Vec<u8>, o: usize, v: u64| b[o..o + 8].copy_from_slice(&v.to_le_bytes());
        let field_of = |bad: &Vec<u8>| match read(bad).unwrap_err().kind {
            DatabaseFileErrorKind::Field { field, .. } => field,
            DatabaseFileErrorKind::Array { field, .. } => field,
            DatabaseFileErrorKind::Length { .. } => "length",
            DatabaseFileErrorKind::Version { .. } => "format_version",
            other => panic!("{other}"),
        };
        type Change<'a> = Box<dyn Fn(&mut Vec<u8>) + 'a>;
        let cases: Vec<(&str, Change<'_>)> = vec![
            ("format_version", Box::new(|b| put_u32(b, 8, 2))),
            ("header_length", Box::new(|b| put_u32(b, 12, 4096))),
            ("field", Box::new(|b| put_u64(b, 16, f64::NAN.to_bits()))),
            ("field", Box::new(|b| put_u64(b, 24, (-1.0f64).to_bits()))),
            (
                "mag_limit",
                Box::new(|b| put_u64(b, 32, f64::INFINITY.to_bits())),
            ),
            ("max_triangle_side_rad", Box::new(|b| put_u64(b, 40, 0))),
            (
                "pattern.radius_rad",
                Box::new(|b| put_u64(b, 48, f64::NAN.to_bits())),
            ),
            ("pattern.radius_rad", Box::new(|b| put_u64(b, 56, 0))),
            // Counts of billions: refused by the caps and the length, before any allocation.
            ("stars", Box::new(|b| put_u32(b, 72, u32::MAX))),
            ("neighbours", Box::new(|b| put_u32(b, 76, u32::MAX))),
            ("tree_nodes", Box::new(|b| put_u32(b, 80, u32::MAX))),
            ("tree_nodes", Box::new(|b| put_u32(b, 84, 7))),
            ("payload_length", Box::new(|b| put_u64(b, 88, u64::MAX))),
            // Consistent counts that the file does not hold.
            (
                "length",
                Box::new(move |b| {
                    let t = 100_000_000u64;
                    put_u32(b, 80, t as u32);
                    put_u32(b, 84, tree::node_count(t as usize) as u32);
                    let c = Counts {
                        triangles: t,
                        nodes: tree::node_count(t as usize) as u64,
                        ..counts
                    };
                    put_u64(b, 88, c.payload_len());
                }),
            ),
        ];
        for (field, change) in &cases {
            let mut bad = bytes.clone();
            change(&mut bad);
            reseal(&mut bad);
            assert_eq!(field_of(&bad), *field);
        }
        // Arrays with indices out of bounds, checksums resealed: named by array.
        let n = counts.stars as usize;
        let base = HEADER_LEN + n * (4 + 24 + 8);
        let neighbour_start = base + n;
        let neighbours = neighbour_start + 4 * (n + 1);
        let triangles = neighbours + 2 * counts.neighbours as usize;
        let splits = triangles + 6 * counts.triangles as usize;
        let axes = splits + 4 * counts.nodes as usize;
        let keys = axes + counts.nodes as usize;
        let items = keys + 12 * counts.triangles as usize;
        let array_cases: Vec<(&str, usize, Vec<u8>)> = vec![
            (
                "stars.direction",
                HEADER_LEN + 4 * n,
                2f64.to_le_bytes().to_vec(),
            ),
            (
                "stars.v_mag",
                HEADER_LEN + 28 * n,
                f64::NAN.to_le_bytes().to_vec(),
            ),
            ("stars.pattern", base, vec![2]),
            (
                "neighbour_start",
                neighbour_start,
                1u32.to_le_bytes().to_vec(),
            ),
            (
                "neighbour_start",
                neighbour_start + 4,
                u32::MAX.to_le_bytes().to_vec(),
            ),
            ("neighbours", neighbours, u16::MAX.to_le_bytes().to_vec()),
            ("triangles", triangles + 2, u16::MAX.to_le_bytes().to_vec()),
            ("tree.axes", axes, vec![3]),
            ("tree.items", items, u32::MAX.to_le_bytes().to_vec()),
            (
                "catalog_fingerprint",
                HEADER_LEN,
                0xdead_beefu32.to_le_bytes().to_vec(),
            ),
        ];
        for (field, offset, value) in array_cases {
            let mut bad = bytes.clone();
            bad[offset..offset + value.len()].copy_from_slice(&value);
            reseal(&mut bad);
            assert_eq!(field_of(&bad), field, "offset {offset}");
        }
    }

    #[test]
    fn the_key_changes_with_every_parameter_and_the_stars() {
        let stars = random_sky(300, 3);
        let field = FieldOfView::pinhole(1024.0, 1024.0, 20.0).unwrap();
        let base = DatabaseParams::new(field, 6.0);
        assert!(base.pattern.is_some());
        let key = |p: DatabaseParams| DatabaseKey::of(&stars, p).unwrap();
        let k0 = key(base);
        let pattern = base.pattern.unwrap();
        let variants = [
            DatabaseParams {
                field: FieldOfView::from_tan_half(field.tan_half_x() * 1.001, field.tan_half_y())
                    .unwrap(),
                ..base
            },
            DatabaseParams {
                field: FieldOfView::from_tan_half(field.tan_half_x(), field.tan_half_y() * 1.001)
                    .unwrap(),
                ..base
            },
            DatabaseParams {
                mag_limit: 5.9,
                ..base
            },
            DatabaseParams {
                max_triangle_side_rad: base.max_triangle_side_rad * 0.999,
                ..base
            },
            DatabaseParams {
                pattern: None,
                ..base
            },
            DatabaseParams {
                pattern: Some(PatternStars {
                    radius_rad: pattern.radius_rad * 0.999,
                    ..pattern
                }),
                ..base
            },
            DatabaseParams {
                pattern: Some(PatternStars {
                    per_disc: pattern.per_disc + 1,
                    ..pattern
                }),
                ..base
            },
        ];
        let mut names = vec![k0.cache_file_name()];
        for p in variants {
            let k = key(p);
            assert_ne!(k.digest(), k0.digest(), "{p:?}");
            names.push(k.cache_file_name());
        }
        // Another star list (one star moved by 1e-9 rad, one magnitude changed): another key.
        let mut moved = stars.clone();
        let d = moved[0].direction.as_vector();
        moved[0].direction = UnitVector::from_unit_unchecked(
            nalgebra::Vector3::new(d.x + 1e-9, d.y, d.z).normalize(),
        );
        let mut dimmer = stars.clone();
        dimmer[1].v_mag += 0.01;
        for other in [moved, dimmer] {
            let k = DatabaseKey::of(&other, base).unwrap();
            assert_ne!(k.catalog_fingerprint, k0.catalog_fingerprint);
            names.push(k.cache_file_name());
        }
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 10, "every key its own file name");
        assert!(k0.cache_file_name().starts_with("starid-v1-"));
        // The key of a built database is the key computed without building it, and does not
        // depend on the order of the stars.
        let mut reversed = stars.clone();
        reversed.reverse();
        assert_eq!(Database::build(&reversed, base).unwrap().key(), k0);
    }

    #[test]
    fn a_database_of_other_parameters_or_stars_is_refused_naming_the_field() {
        let db = small();
        let key = db.key();
        assert_eq!(db.check_key(&key, "x.db"), Ok(()));
        let mut other = key;
        other.params.mag_limit = 5.5;
        let e = db.check_key(&other, "x.db").unwrap_err();
        assert!(matches!(
            e.kind,
            DatabaseFileErrorKind::Mismatch {
                field: "mag_limit",
                ..
            }
        ));
        assert!(
            e.to_string()
                .starts_with("database file x.db: `mag_limit` is V 6"),
            "{e}"
        );
        let mut other = key;
        other.catalog_fingerprint ^= 1;
        let e = db.check_key(&other, "x.db").unwrap_err();
        assert!(matches!(
            e.kind,
            DatabaseFileErrorKind::Mismatch {
                field: "catalog_fingerprint",
                ..
            }
        ));
        let mut other = key;
        other.params.field = FieldOfView::pinhole(1024.0, 1024.0, 5.0).unwrap();
        let e = db.check_key(&other, "x.db").unwrap_err();
        assert!(e.to_string().contains("20.000000 x 20.000000 deg"), "{e}");
        let mut other = key;
        other.params.pattern = None;
        assert!(matches!(
            db.check_key(&other, "x.db").unwrap_err().kind,
            DatabaseFileErrorKind::Mismatch {
                field: "pattern",
                ..
            }
        ));
        let mut other = key;
        other.params.max_triangle_side_rad *= 2.0;
        assert!(matches!(
            db.check_key(&other, "x.db").unwrap_err().kind,
            DatabaseFileErrorKind::Mismatch {
                field: "max_triangle_side_rad",
                ..
            }
        ));
    }
}
