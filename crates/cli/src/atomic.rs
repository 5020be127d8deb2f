//! Atomic file output, the one way every command writes a file: a temporary file with a unique
//! name beside the target (created exclusively, so no user file such as `<out>.tmp` is touched),
//! filled, flushed to disk and renamed onto the target. The temporary file is removed on every
//! failure path (an error, a panic; a kill leaves a `.<name>.*.tmp` dot-file that campaign
//! resumes clean up), and a killed or failed run never leaves a truncated file under the
//! final name.
//!
//! The target is resolved first ([`resolve`]): a symbolic link is written through (its final
//! target is replaced, the link stays), a link to nothing is refused, and an existing target
//! that is not a regular file (a folder, a device such as `/dev/null`, a FIFO) is refused rather
//! than replaced by a regular file.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `bytes` to `path` atomically.
pub(crate) fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_with(path, |f| f.write_all(bytes).map_err(Into::into))
}

/// Creates `path` atomically from what `fill` writes.
pub(crate) fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut pending = Pending::new(path)?;
    fill(pending.file()).with_context(|| format!("writing {}", path.display()))?;
    pending.commit()
}

/// An output file being written: the temporary file beside its target. Dropped without
/// [`Pending::commit`], the temporary file is removed and the target left as it was.
#[derive(Debug)]
pub(crate) struct Pending {
    target: PathBuf,
    shown: PathBuf,
    tmp: tempfile::NamedTempFile,
}

impl Pending {
    /// Resolves `path` ([`resolve`]) and creates the temporary file beside the target (which
    /// also proves, before any work, that the folder exists or can be made and is writable).
    pub(crate) fn new(path: &Path) -> anyhow::Result<Self> {
        let target = resolve(path)?;
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".tmp")
            .permissions(permissions())
            .tempfile_in(&dir)
            .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
        Ok(Self {
            target,
            shown: path.to_path_buf(),
            tmp,
        })
    }

    /// The temporary file to fill.
    pub(crate) fn file(&mut self) -> &mut fs::File {
        self.tmp.as_file_mut()
    }

    /// Flushes the temporary file to disk and renames it onto the target.
    pub(crate) fn commit(self) -> anyhow::Result<()> {
        let shown = self.shown.display().to_string();
        self.tmp
            .as_file()
            .sync_all()
            .with_context(|| format!("flushing {shown}"))?;
        self.tmp.persist(&self.target).map_err(|e| {
            anyhow::anyhow!("renaming the temporary file onto {shown}: {}", e.error)
        })?;
        Ok(())
    }
}

/// Read-write for everyone before the umask, as `File::create` makes files.
fn permissions() -> fs::Permissions {
    use std::os::unix::fs::PermissionsExt;
    fs::Permissions::from_mode(0o666)
}

/// Where writing `path` writes: `path` itself when it is absent or a regular file; the final
/// target of a symbolic link (written through, the link kept); an error for a link to nothing
/// and for anything that is not a regular file.
pub(crate) fn resolve(path: &Path) -> anyhow::Result<PathBuf> {
    let shown = path.display();
    match fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(path.to_path_buf()),
        Err(e) => Err(e).with_context(|| format!("inspecting output {shown}")),
        Ok(m) if m.file_type().is_symlink() => {
            let target = fs::canonicalize(path).map_err(|_| {
                anyhow::anyhow!(
                    "output {shown} is a symbolic link to a missing file; refused (give the \
                     target's path, or remove the link)"
                )
            })?;
            regular(&target, &shown.to_string())?;
            Ok(target)
        }
        Ok(_) => {
            regular(path, &shown.to_string())?;
            Ok(path.to_path_buf())
        }
    }
}

fn regular(path: &Path, shown: &str) -> anyhow::Result<()> {
    let meta = fs::metadata(path).with_context(|| format!("inspecting output {shown}"))?;
    if meta.is_file() {
        Ok(())
    } else {
        anyhow::bail!(
            "output {shown} is not a regular file (a folder, a device or a FIFO); refused: \
             choose a file path"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-atomic-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{e}"))
            .map(|e| {
                e.unwrap_or_else(|e| panic!("{e}"))
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_user_tmp_file_is_untouched_and_a_failed_write_leaves_nothing() {
        let dir = scratch("tmp");
        let out = dir.join("out.json");
        fs::write(dir.join("out.json.tmp"), "mine").unwrap_or_else(|e| panic!("{e}"));
        fs::write(&out, "old").unwrap_or_else(|e| panic!("{e}"));
        // A fill that fails: the target keeps its bytes, no temporary file remains.
        let e = write_with(&out, |f| {
            f.write_all(b"half")?;
            anyhow::bail!("disk full")
        });
        assert!(e.is_err());
        assert_eq!(fs::read_to_string(&out).unwrap_or_default(), "old");
        assert_eq!(entries(&dir), ["out.json", "out.json.tmp"]);
        write(&out, b"new").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(fs::read_to_string(&out).unwrap_or_default(), "new");
        assert_eq!(
            fs::read_to_string(dir.join("out.json.tmp")).unwrap_or_default(),
            "mine"
        );
        assert_eq!(entries(&dir), ["out.json", "out.json.tmp"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn symlinks_are_written_through_and_devices_refused() {
        let dir = scratch("links");
        let real = dir.join("real.csv");
        fs::write(&real, "old").unwrap_or_else(|e| panic!("{e}"));
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink(&real, &link).unwrap_or_else(|e| panic!("{e}"));
        write(&link, b"new").unwrap_or_else(|e| panic!("{e}"));
        assert!(
            fs::symlink_metadata(&link)
                .map(|m| m.file_type().is_symlink())
                .unwrap_or(false)
        );
        assert_eq!(fs::read_to_string(&real).unwrap_or_default(), "new");
        // A dangling link, a device, a FIFO-like non-file (a folder here): refused, untouched.
        let dangling = dir.join("dangling.csv");
        std::os::unix::fs::symlink(dir.join("missing"), &dangling)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(write(&dangling, b"x").is_err());
        assert!(!dir.join("missing").exists());
        let e = write(Path::new("/dev/null"), b"x").unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        assert!(write(&dir, b"x").is_err());
        let _ = fs::remove_dir_all(&dir);
    }
}
