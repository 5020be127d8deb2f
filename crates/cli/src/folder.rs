//! An output folder written as a whole, and locked against a concurrent run.
//!
//! [`Folder::begin`] takes the folder's lock (the file `.<name>.lock` beside the folder, locked
//! exclusively with `flock`; a second run on the same folder fails at once instead of mixing its
//! files with the first's) and makes a temporary folder beside the target, into which the
//! command writes. [`Folder::commit`] renames it into place: onto the target when that is absent
//! or empty, otherwise after moving the old folder aside (removed once the new one is in
//! place). A kill, a full disk or an error before the commit leaves the old folder as it was
//! (the temporary folder is removed on every failure path but a kill), so that
//! `calibration.ron` and `report.md` always come from the same run. An existing folder holding
//! files the command does not write is refused even with `--force`: it is somebody's folder,
//! not an earlier output. The lock file stays (removing it would let two runs hold locks on
//! different files of one name).

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// An exclusive lock on an output path, held while the value lives.
#[derive(Debug)]
pub(crate) struct Lock {
    _file: fs::File,
}

/// Locks `target` (a folder or file path) through `.<name>.lock` beside it.
pub(crate) fn lock(target: &Path) -> anyhow::Result<Lock> {
    let (parent, name) = split(target)?;
    fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
    let path = parent.join(format!(".{name}.lock"));
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("creating the lock file {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(Lock { _file: file }),
        Err(fs::TryLockError::WouldBlock) => bail!(
            "{} is being written by another boresight run (lock {}); wait for it, or choose \
             another --out",
            target.display(),
            path.display()
        ),
        Err(fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("locking {}", path.display()))
        }
    }
}

/// The parent folder and the file name of `target`.
fn split(target: &Path) -> anyhow::Result<(PathBuf, String)> {
    let absolute =
        std::path::absolute(target).with_context(|| format!("resolving {}", target.display()))?;
    let name = absolute
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| anyhow::anyhow!("{}: not a folder name", target.display()))?;
    let parent = absolute
        .parent()
        .map_or_else(|| PathBuf::from("/"), Path::to_path_buf);
    Ok((parent, name))
}

/// An output folder being written (module docs).
#[derive(Debug)]
pub(crate) struct Folder {
    target: PathBuf,
    shown: PathBuf,
    staging: tempfile::TempDir,
    _lock: Lock,
}

impl Folder {
    /// Locks `dir`, checks that an existing `dir` holds only files named in `writes`, and
    /// makes the temporary folder beside it. A symbolic link to a folder is written through.
    pub(crate) fn begin(dir: &Path, writes: &[&str]) -> anyhow::Result<Self> {
        let target = if fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
            fs::canonicalize(dir).with_context(|| format!("resolving output {}", dir.display()))?
        } else {
            dir.to_path_buf()
        };
        let lock = lock(&target)?;
        if target.is_dir() {
            let foreign = fs::read_dir(&target)
                .with_context(|| format!("reading {}", target.display()))?
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .find(|n| !writes.contains(&n.as_str()));
            if let Some(name) = foreign {
                bail!(
                    "output folder {} holds {name}, which this command does not write; it is \
                     not an earlier output: choose another --out",
                    dir.display()
                );
            }
        }
        let (parent, name) = split(&target)?;
        let staging = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".tmp")
            .tempdir_in(&parent)
            .with_context(|| format!("creating a temporary folder in {}", parent.display()))?;
        Ok(Self {
            target,
            shown: dir.to_path_buf(),
            staging,
            _lock: lock,
        })
    }

    /// Where the command writes its files until the commit.
    pub(crate) fn path(&self) -> &Path {
        self.staging.path()
    }

    /// The folder as the user named it, for messages.
    pub(crate) fn shown(&self) -> &Path {
        &self.shown
    }

    /// Renames the written folder into place (module docs).
    pub(crate) fn commit(self) -> anyhow::Result<()> {
        let shown = self.shown.display().to_string();
        let staged = self.staging.keep();
        let empty = fs::read_dir(&self.target).map_or(true, |mut e| e.next().is_none());
        if empty {
            // rename(2) replaces an empty folder.
            return fs::rename(&staged, &self.target).map_err(|e| {
                let _ = fs::remove_dir_all(&staged);
                anyhow::anyhow!("moving the new output into {shown}: {e}")
            });
        }
        let (parent, name) = split(&self.target)?;
        let old = tempfile::Builder::new()
            .prefix(&format!(".{name}.old."))
            .tempdir_in(&parent)
            .with_context(|| format!("creating a temporary folder in {}", parent.display()))?;
        if let Err(e) = fs::rename(&self.target, old.path()) {
            let _ = fs::remove_dir_all(&staged);
            bail!("moving the old {shown} aside: {e}");
        }
        if let Err(e) = fs::rename(&staged, &self.target) {
            let _ = fs::rename(old.path(), &self.target);
            let _ = fs::remove_dir_all(&staged);
            bail!("moving the new output into {shown}: {e}");
        }
        // `old` (now the previous output) is removed on drop.
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-folder-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        dir
    }

    #[test]
    fn a_folder_is_replaced_whole_or_not_at_all() {
        let dir = scratch("whole");
        let out = dir.join("cal");
        let writes = ["a.txt", "b.txt"];
        // First run: a new folder.
        let f = Folder::begin(&out, &writes).unwrap_or_else(|e| panic!("{e}"));
        fs::write(f.path().join("a.txt"), "1").unwrap_or_else(|e| panic!("{e}"));
        fs::write(f.path().join("b.txt"), "1").unwrap_or_else(|e| panic!("{e}"));
        f.commit().unwrap_or_else(|e| panic!("{e}"));
        // A second run that fails after one file: nothing of it is seen.
        let f = Folder::begin(&out, &writes).unwrap_or_else(|e| panic!("{e}"));
        fs::write(f.path().join("a.txt"), "2").unwrap_or_else(|e| panic!("{e}"));
        drop(f);
        assert_eq!(
            fs::read_to_string(out.join("a.txt")).unwrap_or_default(),
            "1"
        );
        // A run while another holds the lock is refused.
        let first = Folder::begin(&out, &writes).unwrap_or_else(|e| panic!("{e}"));
        let e = Folder::begin(&out, &writes).unwrap_err().to_string();
        assert!(e.contains("another boresight run"), "{e}");
        fs::write(first.path().join("a.txt"), "3").unwrap_or_else(|e| panic!("{e}"));
        first.commit().unwrap_or_else(|e| panic!("{e}"));
        // The folder now holds only the last run's files, and nothing is left beside it but
        // the lock file.
        assert_eq!(
            fs::read_to_string(out.join("a.txt")).unwrap_or_default(),
            "3"
        );
        assert!(!out.join("b.txt").exists());
        let mut names: Vec<String> = fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{e}"))
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, [".cal.lock", "cal"]);
        // A folder with a file the command does not write is somebody's: refused.
        fs::write(out.join("thesis.tex"), "x").unwrap_or_else(|e| panic!("{e}"));
        let e = Folder::begin(&out, &writes).unwrap_err().to_string();
        assert!(e.contains("thesis.tex"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}
