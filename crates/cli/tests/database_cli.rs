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
