//! Where the real night-sky images are, and whether their absence is a failure: the one
//! policy of the real-sky tests (detector's and plate's, which includes this file).
//!
//! - The folder is `BORESIGHT_REAL_SKY` when set, else `../shared/real-sky` next to the
//!   workspace (the project's layout: the images live outside the repository).
//! - The images are *expected*, and a test fails without them, when
//!   `BORESIGHT_REQUIRE_REAL_SKY=1`, or when the workspace sits in the project's layout (its
//!   sibling `../shared/` exists) but `real-sky/` is not in it.
//! - Elsewhere (a lone clone, a git worktree) the test prints `SKIPPED` with the reason and
//!   returns; `cargo xtask test` prints the same notice once, where it is seen.

use std::path::{Path, PathBuf};

/// The real-sky folder, or `None` (reason printed) when it is absent and not expected.
///
/// # Panics
/// When the images are expected (see the module docs) and absent.
pub(crate) fn real_sky_dir() -> Option<PathBuf> {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let shared = workspace.join("../shared");
    let dir = std::env::var_os("BORESIGHT_REAL_SKY")
        .map_or_else(|| shared.join("real-sky"), PathBuf::from);
    if dir.join("reference.json").is_file() {
        return Some(dir);
    }
    let required = std::env::var("BORESIGHT_REQUIRE_REAL_SKY").is_ok_and(|v| v == "1");
    assert!(
        !required && !shared.is_dir(),
        "{} has no reference.json, and the real-sky images are expected (BORESIGHT_REQUIRE_REAL_SKY=1, \
         or {} exists); set BORESIGHT_REAL_SKY to their folder",
        dir.display(),
        shared.display()
    );
    eprintln!(
        "SKIPPED: {} has no reference.json (the real-sky images live outside the repo; set \
         BORESIGHT_REAL_SKY)",
        dir.display()
    );
    None
}
