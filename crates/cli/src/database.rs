//! The star-identification database of a command (`identify`, `solve-image`): read from
//! `--db FILE`, else from the cache folder, else built and saved to the cache.
//!
//! The cache folder is `$BORESIGHT_CACHE_DIR` when set, else `boresight` in the user's cache
//! folder (`$XDG_CACHE_HOME` or `~/.cache` on Linux, `~/Library/Caches` on macOS,
//! `%LOCALAPPDATA%` on Windows). A database is cached under its key's file name
//! (`boresight_starid::DatabaseKey::cache_file_name`: format version and a digest of the
//! parameters and the catalogue fingerprint), written atomically (a unique temporary file
//! beside it, renamed), so concurrent runs are safe: each renames a whole file onto the name.
//! A cache file that cannot be read or is not the database asked for is reported on stderr,
//! rebuilt and replaced; a cache folder that cannot be written is reported, and the command
//! goes on with the database it built. `--db FILE` is strict: a file that cannot be read or
//! was built for other parameters or stars is an error naming the file and the field.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use anyhow::Context;

use boresight_catalog::Catalog;
use boresight_starid::{Database, FieldOfView, IdentificationSky, SkyPlan};

/// The environment variable naming the cache folder (overrides the user's cache folder).
pub const CACHE_DIR_ENV: &str = "BORESIGHT_CACHE_DIR";

/// Flags of the commands that use a star-identification database.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DbArgs {
    /// Read the star-identification database from this file (written by `--save-db`) instead
    /// of the cache or a build; an error if it was built for another field, magnitude limit,
    /// catalogue or epoch than this command's.
    #[arg(long, value_name = "FILE")]
    db: Option<PathBuf>,
    /// Write the database this command uses to this file (atomically; an existing file is
    /// replaced).
    #[arg(long, value_name = "FILE")]
    save_db: Option<PathBuf>,
    /// Neither read nor write the database cache ($BORESIGHT_CACHE_DIR, else the user's cache
    /// folder): always build.
    #[arg(long)]
    no_db_cache: bool,
}

impl DbArgs {
    /// Always build, no cache, no file (what `bench-identify` times).
    pub fn build_only() -> Self {
        Self {
            no_db_cache: true,
            ..Self::default()
        }
    }
}

/// The cache folder: `$BORESIGHT_CACHE_DIR` when set and not empty, else `boresight` in the
/// user's cache folder (`None` where the platform has none).
pub fn cache_dir() -> Option<PathBuf> {
    match std::env::var_os(CACHE_DIR_ENV) {
        Some(dir) if !dir.is_empty() => Some(PathBuf::from(dir)),
        _ => dirs::cache_dir().map(|d| d.join("boresight")),
    }
}

/// Why a database file was not read.
enum ReadError {
    /// There is no such file.
    Missing,
    /// It exists but cannot be used (the message names the file and the field).
    Unusable(anyhow::Error),
}

/// Reads the database file at `path`.
fn read(path: &Path) -> Result<Database, ReadError> {
    let shown = path.display().to_string();
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(ReadError::Missing),
        Err(e) => {
            return Err(ReadError::Unusable(
                anyhow::Error::new(e).context(format!("opening {shown}")),
            ));
        }
    };
    let len = file
        .metadata()
        .with_context(|| format!("reading the size of {shown}"))
        .map_err(ReadError::Unusable)?
        .len();
    Database::read_from(&file, len, &shown).map_err(|e| ReadError::Unusable(e.into()))
}

/// Writes `database` to `path` atomically.
pub fn save(database: &Database, path: &Path) -> anyhow::Result<()> {
    crate::atomic::write_with(path, |f| {
        database.write_to(BufWriter::with_capacity(1 << 20, f))?;
        Ok(())
    })
}

/// The identification sky of the stars of `catalog` to `mag_limit` at `epoch_year` for
/// `field`, its database from `--db`, the cache or a build (the module's rules); what was done
/// and how long it took go to stderr.
pub fn sky(
    catalog: &Catalog,
    epoch_year: f64,
    mag_limit: f64,
    field: FieldOfView,
    args: &DbArgs,
) -> anyhow::Result<IdentificationSky> {
    let plan = IdentificationSky::plan(catalog, epoch_year, mag_limit, field)
        .context("building the star-identification database")?;
    let sky = if let Some(path) = &args.db {
        let start = Instant::now();
        let shown = path.display().to_string();
        let database = match read(path) {
            Ok(d) => d,
            Err(ReadError::Missing) => anyhow::bail!("--db {shown}: no such file"),
            Err(ReadError::Unusable(e)) => return Err(e.context(format!("--db {shown}"))),
        };
        let sky = plan.with_database(database, &shown)?;
        report(&sky, &format!("read from {shown}"), start);
        sky
    } else if let Some(dir) = cache_dir().filter(|_| !args.no_db_cache) {
        from_cache(plan, &dir)?
    } else {
        build(plan)?
    };
    if let Some(path) = &args.save_db {
        save(sky.database(), path).with_context(|| format!("--save-db {}", path.display()))?;
        eprintln!("database: saved to {}", path.display());
    }
    Ok(sky)
}

/// The sky with its database from the cache folder `dir`, else built and saved there.
fn from_cache(plan: SkyPlan, dir: &Path) -> anyhow::Result<IdentificationSky> {
    let path = dir.join(plan.key().cache_file_name());
    let shown = path.display().to_string();
    let start = Instant::now();
    let plan = match read(&path) {
        Ok(database) => {
            let key = *plan.key();
            match database.check_key(&key, &shown) {
                Ok(()) => {
                    let sky = plan.with_database(database, &shown)?;
                    report(&sky, &format!("loaded from the cache, {shown}"), start);
                    // Its time of use, for the pruning (least recently used first).
                    if let Err(e) = touch(&path) {
                        eprintln!("warning: could not mark {shown} as used: {e}");
                    }
                    return Ok(sky);
                }
                Err(e) => {
                    eprintln!("warning: {e}; rebuilding it");
                    plan
                }
            }
        }
        Err(ReadError::Missing) => plan,
        Err(ReadError::Unusable(e)) => {
            eprintln!("warning: cached database unusable: {e:#}; rebuilding it");
            plan
        }
    };
    let sky = build(plan)?;
    match save(sky.database(), &path) {
        Ok(()) => {
            eprintln!("database: cached as {shown}");
            prune(dir, &path, cache_budget_bytes());
        }
        Err(e) => eprintln!("warning: could not cache the database: {e:#}"),
    }
    Ok(sky)
}

/// The environment variable bounding the cache folder's databases, MB (default
/// [`DEFAULT_CACHE_MAX_MB`]).
pub const CACHE_MAX_MB_ENV: &str = "BORESIGHT_CACHE_MAX_MB";

/// The default bound on the cache folder's databases, MB: about 15 databases of a 5 to 30
/// degree field.
pub const DEFAULT_CACHE_MAX_MB: u64 = 1024;

/// A cache temporary (`.starid-v*.db.*.tmp`, left by a killed run) older than this is removed.
const STALE_TEMPORARY: Duration = Duration::from_secs(3600);

/// The bound of the cache folder, bytes: `$BORESIGHT_CACHE_MAX_MB` when it is a whole number
/// of MB from 1 to 10^6, else (with a warning when set) [`DEFAULT_CACHE_MAX_MB`].
fn cache_budget_bytes() -> u64 {
    let mb = match std::env::var(CACHE_MAX_MB_ENV) {
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(mb) if (1..=1_000_000).contains(&mb) => mb,
            _ => {
                eprintln!(
                    "warning: {CACHE_MAX_MB_ENV}={}: expected a whole number of MB from 1 to \
                     1000000; using {DEFAULT_CACHE_MAX_MB}",
                    boresight_telemetry::limits::echo(&v)
                );
                DEFAULT_CACHE_MAX_MB
            }
        },
        Err(_) => DEFAULT_CACHE_MAX_MB,
    };
    mb * 1_000_000
}

/// Marks `path` as just used (its modification time), for [`prune`].
fn touch(path: &Path) -> std::io::Result<()> {
    File::options()
        .write(true)
        .open(path)?
        .set_modified(SystemTime::now())
}

/// Whether `name` is a cache database (`starid-v<version>-<digest>.db`), what the pruning may
/// remove; any other file in the folder is the user's and is never touched.
fn is_cache_database(name: &str) -> bool {
    name.strip_prefix("starid-v")
        .and_then(|rest| rest.strip_suffix(".db"))
        .is_some_and(|rest| {
            rest.split_once('-').is_some_and(|(version, digest)| {
                !version.is_empty()
                    && version.bytes().all(|b| b.is_ascii_digit())
                    && !digest.is_empty()
                    && digest.bytes().all(|b| b.is_ascii_hexdigit())
            })
        })
}

/// Keeps the cache folder's databases within `budget` bytes: newest used first, `keep` (just
/// written) always kept, the rest removed once the total would exceed the budget; cache
/// temporaries of killed runs older than an hour removed. What is removed goes to stderr;
/// nothing here fails the command.
fn prune(dir: &Path, keep: &Path, budget: u64) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let now = SystemTime::now();
    let mut databases: Vec<(SystemTime, u64, PathBuf)> = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let Ok(meta) = entry.metadata() else { continue };
        if !meta.is_file() {
            continue;
        }
        let modified = meta.modified().unwrap_or(now);
        let path = entry.path();
        if is_cache_database(name) {
            databases.push((modified, meta.len(), path));
        } else if name
            .strip_prefix('.')
            .and_then(|n| n.split_once(".db."))
            .is_some_and(|(db, tail)| {
                is_cache_database(&format!("{db}.db")) && tail.ends_with(".tmp")
            })
            && now.duration_since(modified).unwrap_or_default() > STALE_TEMPORARY
            && std::fs::remove_file(&path).is_ok()
        {
            eprintln!(
                "database: removed the stale cache temporary {}",
                path.display()
            );
        }
    }
    // The file just written first, then the most recently used.
    databases.sort_by(|a, b| (b.2 == keep).cmp(&(a.2 == keep)).then(b.0.cmp(&a.0)));
    let mut total = 0u64;
    let (mut removed, mut freed) = (0usize, 0u64);
    for (_, len, path) in &databases {
        total = total.saturating_add(*len);
        if total > budget && path != keep && std::fs::remove_file(path).is_ok() {
            total -= len;
            removed += 1;
            freed += len;
        }
    }
    if removed > 0 {
        eprintln!(
            "database: cache pruned: {removed} least recently used file(s) removed ({:.1} MB) to \
             keep {} under {} MB (${CACHE_MAX_MB_ENV})",
            freed as f64 / 1e6,
            dir.display(),
            budget / 1_000_000
        );
    }
}

fn build(plan: SkyPlan) -> anyhow::Result<IdentificationSky> {
    let start = Instant::now();
    let sky = plan
        .build()
        .context("building the star-identification database")?;
    report(&sky, "built", start);
    Ok(sky)
}

/// The database line on stderr: its sizes, where it came from and in how long.
fn report(sky: &IdentificationSky, how: &str, start: Instant) {
    let stats = sky.database().stats();
    let params = sky.database().params();
    eprintln!(
        "database: {} stars to V {}, {} pairs, {} triangles, {:.1} MB, {how} in {:.3} s",
        stats.stars,
        params.mag_limit,
        stats.pairs,
        stats.triangles,
        stats.heap_bytes as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
}
