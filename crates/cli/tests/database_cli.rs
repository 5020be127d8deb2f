//! The star-identification database of `identify` through the built binary: built and cached
//! on the first run, loaded from the cache on the second, a corrupt cache file reported and
//! rebuilt, an unwritable cache folder reported, `--save-db` / `--db` and their refusals.

// Test helpers: an unwrap that fails is a test failure with its message.
#![allow(clippy::unwrap_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A FRAMES.json without frames: `identify` builds (or loads) its database and stops.
const EMPTY_FRAMES: &str = r#"{"fov_deg": 5.0, "width_px": 1024, "height_px": 1024, "frames": []}"#;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("database-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("frames.json"), EMPTY_FRAMES).unwrap();
    dir
}

/// Runs `boresight identify ARGS` (with `--frames frames.json` unless ARGS name frames) in
/// `dir` with the cache folder `cache`; returns (success, stderr).
fn identify(dir: &Path, cache: &Path, args: &[&str]) -> (bool, String) {
    let frames: &[&str] = if args.contains(&"--frames") {
        &[]
    } else {
        &["--frames", "frames.json"]
    };
    let out = Command::new(env!("CARGO_BIN_EXE_boresight"))
        .arg("identify")
        .args(frames)
        .args(args)
        .current_dir(dir)
        .env("BORESIGHT_CACHE_DIR", cache)
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    (out.status.success(), err)
}

#[track_caller]
fn ok(dir: &Path, cache: &Path, args: &[&str]) -> String {
    let (success, err) = identify(dir, cache, args);
    assert!(success, "{err}");
    err
}

/// The one database file in the cache folder.
fn cached_file(cache: &Path) -> PathBuf {
    let files: Vec<PathBuf> = fs::read_dir(cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

#[test]
fn the_second_run_loads_the_cache_and_a_corrupt_cache_is_rebuilt() {
    let dir = scratch("cache");
    let cache = dir.join("cache");
    let first = ok(&dir, &cache, &[]);
    assert!(
        first.contains("built in") && first.contains("cached as"),
        "{first}"
    );
    let file = cached_file(&cache);
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("starid-v1-") && name.ends_with(".db"),
        "{name}"
    );
    let second = ok(&dir, &cache, &[]);
    assert!(
        second.contains("loaded from the cache") && !second.contains("built in"),
        "{second}"
    );
    // Another magnitude limit: another key, another file.
    let other = ok(&dir, &cache, &["--mag-limit", "6.0"]);
    assert!(other.contains("built in"), "{other}");
    assert_eq!(fs::read_dir(&cache).unwrap().count(), 2);
    fs::remove_file(
        cache.join(
            fs::read_dir(&cache)
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .find(|n| *n != *name)
                .unwrap(),
        ),
    )
    .unwrap();
    // One payload byte flipped: reported, rebuilt, replaced; the next run loads it.
    let mut bytes = fs::read(&file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    fs::write(&file, &bytes).unwrap();
    let third = ok(&dir, &cache, &[]);
    assert!(
        third.contains("warning: cached database unusable")
            && third.contains(&name)
            && third.contains("payload_crc32")
            && third.contains("built in")
            && third.contains("cached as"),
        "{third}"
    );
    bytes[middle] ^= 0x40;
    assert_eq!(
        fs::read(&file).unwrap(),
        bytes,
        "the rebuilt file is the original"
    );
    let fourth = ok(&dir, &cache, &[]);
    assert!(fourth.contains("loaded from the cache"), "{fourth}");
    // Truncated: likewise.
    fs::write(&file, &bytes[..1000]).unwrap();
    let fifth = ok(&dir, &cache, &[]);
    assert!(
        fifth.contains("warning: cached database unusable") && fifth.contains("payload_length"),
        "{fifth}"
    );
    // --no-db-cache: built, the cache neither read nor written.
    fs::remove_file(&file).unwrap();
    let none = ok(&dir, &cache, &["--no-db-cache"]);
    assert!(
        none.contains("built in") && !none.contains("cache"),
        "{none}"
    );
    assert_eq!(fs::read_dir(&cache).unwrap().count(), 0);
    // No temporary file is left beside the cache file.
    ok(&dir, &cache, &[]);
    assert_eq!(fs::read_dir(&cache).unwrap().count(), 1);
}

#[test]
fn an_unwritable_cache_folder_is_reported_and_the_command_still_runs() {
    let dir = scratch("unwritable");
    let err = ok(&dir, Path::new("/proc/boresight-none"), &[]);
    assert!(
        err.contains("built in") && err.contains("warning: could not cache the database"),
        "{err}"
    );
}

#[test]
fn a_saved_database_is_read_with_db_and_a_mismatching_one_is_refused() {
    let dir = scratch("db-flag");
    let cache = dir.join("cache");
    let saved = ok(&dir, &cache, &["--no-db-cache", "--save-db", "five.db"]);
    assert!(saved.contains("saved to five.db"), "{saved}");
    let read = ok(&dir, &cache, &["--db", "five.db"]);
    assert!(
        read.contains("read from five.db") && !read.contains("built in"),
        "{read}"
    );
    // Built for V 6.5: refused for 6.0, naming the file and the field.
    let (success, err) = identify(&dir, &cache, &["--db", "five.db", "--mag-limit", "6.0"]);
    assert!(!success);
    assert!(
        err.contains("five.db") && err.contains("`mag_limit` is V 6.5"),
        "{err}"
    );
    // Another epoch: the same parameters, other star directions.
    let (success, err) = identify(&dir, &cache, &["--db", "five.db", "--epoch-year", "2000"]);
    assert!(!success);
    assert!(err.contains("`catalog_fingerprint`"), "{err}");
    // Another field.
    fs::write(dir.join("wide.json"), EMPTY_FRAMES.replace("5.0", "10.0")).unwrap();
    let (success, err) = identify(&dir, &cache, &["--frames", "wide.json", "--db", "five.db"]);
    assert!(!success);
    assert!(err.contains("`field`"), "{err}");
    // Not a database, and no file at all.
    fs::write(dir.join("junk.db"), "not a database").unwrap();
    let (success, err) = identify(&dir, &cache, &["--db", "junk.db"]);
    assert!(
        !success && err.contains("junk.db") && err.contains("header"),
        "{err}"
    );
    let (success, err) = identify(&dir, &cache, &["--db", "none.db"]);
    assert!(!success && err.contains("none.db: no such file"), "{err}");
    // --db never touches the cache.
    assert!(!cache.exists() || fs::read_dir(&cache).unwrap().count() == 0);
}

/// A 256 x 256 16-bit FITS image of a flat background: `solve-image` sets up its database
/// before it finds no star in it.
fn blank_fits(path: &Path) {
    let cards = [
        "SIMPLE  =                    T".to_owned(),
        "BITPIX  =                   16".to_owned(),
        "NAXIS   =                    2".to_owned(),
        format!("NAXIS1  = {:>20}", 256),
        format!("NAXIS2  = {:>20}", 256),
        "END".to_owned(),
    ];
    let mut bytes: Vec<u8> = cards
        .iter()
        .flat_map(|c| format!("{c:<80}").into_bytes())
        .collect();
    bytes.resize(2880, b' ');
    for _ in 0..256 * 256 {
        bytes.extend_from_slice(&100i16.to_be_bytes());
    }
    bytes.resize(bytes.len().div_ceil(2880) * 2880, 0);
    fs::write(path, bytes).unwrap();
}

/// Runs `boresight solve-image blank.fits --fov-deg 5 ARGS` in `dir` with the cache folder
/// `cache`; returns stderr (the blank image is never solved: exit 1 either way).
fn solve_blank(dir: &Path, cache: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_boresight"))
        .args([
            "solve-image",
            "blank.fits",
            "--fov-deg",
            "5",
            "--out",
            "s.json",
        ])
        .args(["--force"])
        .args(args)
        .current_dir(dir)
        .env("BORESIGHT_CACHE_DIR", cache)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn solve_image_caches_its_database_and_reads_one_with_db() {
    // The same cache and file rules as identify's, through solve-image: built and cached on
    // the first run, loaded on the second, saved with --save-db and read with --db (the
    // cache untouched), and a database of identify's 10 degree field refused naming `field`.
    let dir = scratch("solve-image");
    let cache = dir.join("cache");
    blank_fits(&dir.join("blank.fits"));
    let first = solve_blank(&dir, &cache, &[]);
    assert!(
        first.contains("built in") && first.contains("cached as"),
        "{first}"
    );
    let cached = cached_file(&cache);
    let second = solve_blank(&dir, &cache, &[]);
    assert!(
        second.contains("loaded from the cache") && !second.contains("built in"),
        "{second}"
    );
    assert!(second.contains("0 centroids"), "{second}");
    let saved = solve_blank(&dir, &cache, &["--no-db-cache", "--save-db", "plate.db"]);
    assert!(saved.contains("saved to plate.db"), "{saved}");
    // The file saved is the cached one, byte for byte (one key, one file).
    assert_eq!(
        fs::read(dir.join("plate.db")).unwrap(),
        fs::read(&cached).unwrap()
    );
    let read = solve_blank(&dir, &cache, &["--db", "plate.db"]);
    assert!(
        read.contains("read from plate.db") && !read.contains("built in"),
        "{read}"
    );
    fs::write(dir.join("wide.json"), EMPTY_FRAMES.replace("5.0", "10.0")).unwrap();
    ok(
        &dir,
        &cache,
        &[
            "--frames",
            "wide.json",
            "--no-db-cache",
            "--save-db",
            "wide.db",
        ],
    );
    let refused = solve_blank(&dir, &cache, &["--db", "wide.db"]);
    assert!(
        refused.contains("wide.db") && refused.contains("`field`"),
        "{refused}"
    );
    assert_eq!(fs::read_dir(&cache).unwrap().count(), 1);
}

/// Runs `boresight identify --frames frames.json` in `dir` with the cache `cache` bounded to
/// `max_mb`; returns stderr.
fn identify_bounded(dir: &Path, cache: &Path, max_mb: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_boresight"))
        .args(["identify", "--frames", "frames.json"])
        .current_dir(dir)
        .env("BORESIGHT_CACHE_DIR", cache)
        .env("BORESIGHT_CACHE_MAX_MB", max_mb)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success() && !err.contains("panicked"), "{err}");
    err
}

/// A sparse file of `mb` MB last modified `days` ago.
fn aged_file(path: &Path, mb: u64, days: u64) {
    let f = fs::File::create(path).unwrap();
    f.set_len(mb * 1_000_000).unwrap();
    f.set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(days * 86_400))
        .unwrap();
}

#[test]
fn the_cache_is_pruned_least_recently_used_first_and_a_users_file_is_kept() {
    // Oracle: the sizes and ages written. The 5 degree database is 36.4 MB; with two older
    // cache databases of 10 MB (2 and 3 days old), a user's file, a stale cache temporary and
    // a bound of 50 MB, the new file and the 2-day-old one fit (46.4 MB), the 3-day-old one
    // is removed, the user's files are untouched. A cache hit marks the file used: its
    // modification time is set back 5 days, the next run loads it and it is recent again.
    let dir = scratch("prune");
    let cache = dir.join("cache");
    fs::create_dir_all(&cache).unwrap();
    let (old2, old3) = (
        cache.join("starid-v1-00000000000000a2.db"),
        cache.join("starid-v1-00000000000000a3.db"),
    );
    aged_file(&old2, 10, 2);
    aged_file(&old3, 10, 3);
    aged_file(&cache.join("notes.db"), 30, 9);
    aged_file(&cache.join("starid-v1-mine.db"), 30, 9);
    let stale = cache.join(".starid-v1-00000000000000a4.db.Xy12ab.tmp");
    aged_file(&stale, 1, 1);
    let err = identify_bounded(&dir, &cache, "50");
    assert!(err.contains("cached as"), "{err}");
    assert!(
        err.contains("cache pruned: 1 least recently used file(s) removed (10.0 MB)"),
        "{err}"
    );
    assert!(!old3.exists() && old2.exists() && !stale.exists(), "{err}");
    assert!(cache.join("notes.db").exists() && cache.join("starid-v1-mine.db").exists());
    // Within the default bound nothing more is removed, and a hit refreshes the time.
    let new = cache.join(
        fs::read_dir(&cache)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .find(|n| {
                n.starts_with("starid-v1-") && n != "starid-v1-mine.db" && !n.ends_with("a2.db")
            })
            .unwrap(),
    );
    let five_days = std::time::Duration::from_secs(5 * 86_400);
    fs::File::options()
        .write(true)
        .open(&new)
        .unwrap()
        .set_modified(std::time::SystemTime::now() - five_days)
        .unwrap();
    let err = identify_bounded(&dir, &cache, "50");
    assert!(
        err.contains("loaded from the cache") && !err.contains("pruned"),
        "{err}"
    );
    let age = fs::metadata(&new)
        .unwrap()
        .modified()
        .unwrap()
        .elapsed()
        .unwrap();
    assert!(age < std::time::Duration::from_secs(3600), "{age:?}");
    // A bound that is not a number: the default, said so, and nothing removed.
    fs::remove_file(&new).unwrap();
    let err = identify_bounded(&dir, &cache, "junk");
    assert!(
        err.contains("BORESIGHT_CACHE_MAX_MB=junk") && err.contains("using 1024"),
        "{err}"
    );
    assert!(!err.contains("pruned") && old2.exists(), "{err}");
}
