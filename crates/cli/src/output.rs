//! Where a command writes: the one output policy of every `boresight` command.
//!
//! - Outputs go where the user says (`--out`), or under the current folder:
//!   `./boresight-out/<command>/<name>/`, where `<name>` is the input's file stem (campaigns: the
//!   scenario's name). Never into the build tree.
//! - An existing output folder that is not empty is refused unless the user passes `--force`
//!   (campaigns: or `--resume`), and an existing output file likewise.
//! - An output that is one of the command's inputs is refused whatever the flags
//!   ([`OutputError::IsInput`]): paths are compared after canonicalisation, so `./a.csv` and
//!   `a.csv` (or a symbolic link to it) are the same file. Inside an output folder, each file
//!   the command writes is compared with the inputs too, and so is the file identity (device
//!   and inode) of an existing output, so that a hard link to an input is caught as well.
//! - Every file is written by [`crate::atomic`] (a unique temporary file beside it, renamed;
//!   symbolic links written through, devices and FIFOs refused), and every output folder of a
//!   one-shot command by [`crate::folder::Folder`] (written whole, renamed into place, locked).

use std::path::{Path, PathBuf};

/// The folder under the current directory that holds every default output.
pub(crate) const DEFAULT_ROOT: &str = "boresight-out";

/// What to do with an output that already exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Existing {
    /// Refuse an existing non-empty folder or an existing file (the default).
    Refuse,
    /// Write over it (`--force`, or `--resume` for a campaign).
    Overwrite,
}

impl Existing {
    /// `Overwrite` when the flag was given.
    pub(crate) fn from_force(force: bool) -> Self {
        if force { Self::Overwrite } else { Self::Refuse }
    }
}

/// Why an output was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(crate) enum OutputError {
    /// The output folder exists and holds files.
    #[error(
        "output folder {} is not empty; pass {flag} to write over it, or choose another --out",
        path.display()
    )]
    NotEmpty {
        /// The folder.
        path: PathBuf,
        /// The flag that allows it (`--force`, or `--force or --resume`).
        flag: &'static str,
    },
    /// The output file exists.
    #[error("output file {} exists; pass --force to write over it, or choose another --out", path.display())]
    FileExists {
        /// The file.
        path: PathBuf,
    },
    /// The output folder is a file.
    #[error("output folder {} is a file; choose a folder with --out", path.display())]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// An output would overwrite an input.
    #[error(
        "output {} is the input {} ({input_flag}); choose another --out",
        output.display(),
        input.display()
    )]
    IsInput {
        /// The output path, as the command would write it.
        output: PathBuf,
        /// The input path, as given.
        input: PathBuf,
        /// The flag (or argument) that named the input.
        input_flag: String,
    },
}

/// The default output folder of `command` for an input named `name` (a file stem or a scenario
/// name): `./boresight-out/<command>/<name>`.
pub(crate) fn default_dir(command: &str, name: &str) -> PathBuf {
    Path::new(DEFAULT_ROOT).join(command).join(name)
}

/// The file stem of `input` (`telemetry` for `data/telemetry.csv`), or `fallback`.
pub(crate) fn stem_of(input: &Path, fallback: &str) -> String {
    input
        .file_stem()
        .map_or_else(|| fallback.to_owned(), |s| s.to_string_lossy().into_owned())
}

/// The inputs of a command: each path with the flag that named it.
#[derive(Debug, Default, Clone)]
pub(crate) struct Inputs {
    paths: Vec<(String, PathBuf)>,
}

impl Inputs {
    /// No inputs yet.
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// Adds `path`, named by `flag` in errors.
    pub(crate) fn with(mut self, flag: &str, path: &Path) -> Self {
        self.paths.push((flag.to_owned(), path.to_path_buf()));
        self
    }

    /// Adds `path` when there is one.
    pub(crate) fn with_opt(self, flag: &str, path: Option<&Path>) -> Self {
        match path {
            Some(p) => self.with(flag, p),
            None => self,
        }
    }

    /// Refuses `output` when it is one of the inputs (compared canonicalised, and by device
    /// and inode when both exist).
    pub(crate) fn check(&self, output: &Path) -> Result<(), OutputError> {
        let Some(out) = canonical(output) else {
            return Ok(());
        };
        let out_id = identity(output);
        for (flag, input) in &self.paths {
            let same_id = out_id.is_some() && identity(input) == out_id;
            if same_id || canonical(input).as_deref() == Some(out.as_path()) {
                return Err(OutputError::IsInput {
                    output: output.to_path_buf(),
                    input: input.clone(),
                    input_flag: flag.clone(),
                });
            }
        }
        Ok(())
    }
}

/// The device and inode of the file at `path` (links followed), if it exists.
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// `path` canonicalised; for a path that does not exist yet, its nearest existing ancestor
/// canonicalised with the rest appended (so that a new file is compared where it will be).
fn canonical(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let absolute = std::path::absolute(path).ok()?;
    let mut rest = Vec::new();
    let mut at = absolute.as_path();
    loop {
        if let Ok(base) = at.canonicalize() {
            let mut p = base;
            for part in rest.iter().rev() {
                p.push(part);
            }
            return Some(p);
        }
        rest.push(at.file_name()?.to_owned());
        at = at.parent()?;
    }
}

/// Checks an output folder: not an input, not a file, and empty (or absent) unless
/// `existing` is `Overwrite`; `writes` are the names of the files the command writes inside
/// it, each checked against the inputs too. `flag` names what allows writing over it.
pub(crate) fn check_dir(
    dir: &Path,
    inputs: &Inputs,
    existing: Existing,
    flag: &'static str,
    writes: &[&str],
) -> Result<(), OutputError> {
    inputs.check(dir)?;
    for name in writes {
        inputs.check(&dir.join(name))?;
    }
    if dir.exists() && !dir.is_dir() {
        return Err(OutputError::NotAFolder {
            path: dir.to_path_buf(),
        });
    }
    if existing == Existing::Refuse && !is_empty_dir(dir) {
        return Err(OutputError::NotEmpty {
            path: dir.to_path_buf(),
            flag,
        });
    }
    Ok(())
}

/// The output folder of a command: `out` if given, else `default`; checked by [`check_dir`]
/// with `--force` as the flag that allows writing over it.
pub(crate) fn dir(
    out: Option<&Path>,
    default: impl FnOnce() -> PathBuf,
    inputs: &Inputs,
    force: bool,
    writes: &[&str],
) -> Result<PathBuf, OutputError> {
    let dir = out.map_or_else(default, Path::to_path_buf);
    check_dir(&dir, inputs, Existing::from_force(force), "--force", writes)?;
    Ok(dir)
}

/// The output folder of a one-shot command, checked as [`dir`], locked and staged
/// ([`crate::folder::Folder`]): the command writes into [`crate::folder::Folder::path`] and
/// commits at the end.
pub(crate) fn folder(
    out: Option<&Path>,
    default: impl FnOnce() -> PathBuf,
    inputs: &Inputs,
    force: bool,
    writes: &[&str],
) -> anyhow::Result<crate::folder::Folder> {
    let dir = dir(out, default, inputs, force, writes)?;
    crate::folder::Folder::begin(&dir, writes)
}

/// An output file, checked ([`check_file`]) and opened for writing at once
/// ([`crate::atomic::Pending`]), so that a missing or unwritable folder is found before the
/// work; the command commits it at the end.
pub(crate) fn file(
    path: &Path,
    inputs: &Inputs,
    force: bool,
) -> anyhow::Result<crate::atomic::Pending> {
    check_file(path, inputs, force)?;
    crate::atomic::Pending::new(path)
}

/// Checks an output file: not an input, and absent unless `force`.
pub(crate) fn check_file(path: &Path, inputs: &Inputs, force: bool) -> Result<(), OutputError> {
    inputs.check(path)?;
    if path.is_dir() {
        return Err(OutputError::FileExists {
            path: path.to_path_buf(),
        });
    }
    if !force && path.exists() {
        return Err(OutputError::FileExists {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Whether `dir` is absent or an empty folder.
fn is_empty_dir(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(mut entries) => entries.next().is_none(),
        Err(_) => !dir.exists(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("boresight-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        dir
    }

    #[test]
    fn a_non_empty_folder_is_refused_unless_overwrite() {
        let dir = scratch("nonempty");
        let out = dir.join("out");
        let none = Inputs::new();
        // Absent, then empty: fine.
        check_dir(&out, &none, Existing::Refuse, "--force", &[]).unwrap_or_else(|e| panic!("{e}"));
        std::fs::create_dir_all(&out).unwrap_or_else(|e| panic!("{e}"));
        check_dir(&out, &none, Existing::Refuse, "--force", &[]).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(out.join("x"), "x").unwrap_or_else(|e| panic!("{e}"));
        let e = check_dir(&out, &none, Existing::Refuse, "--force", &[]).unwrap_err();
        assert!(matches!(e, OutputError::NotEmpty { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        check_dir(&out, &none, Existing::Overwrite, "--force", &[])
            .unwrap_or_else(|e| panic!("{e}"));
        // A file where a folder should be.
        let e = check_dir(&out.join("x"), &none, Existing::Overwrite, "--force", &[]).unwrap_err();
        assert!(matches!(e, OutputError::NotAFolder { .. }), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_output_that_is_an_input_is_refused_whatever_the_spelling() {
        let dir = scratch("input");
        let input = dir.join("t.csv");
        std::fs::write(&input, "a\n").unwrap_or_else(|e| panic!("{e}"));
        let inputs = Inputs::new().with("--telemetry", &input);
        // The same file spelt through `sub/..`, and a folder whose written file is the input.
        std::fs::create_dir_all(dir.join("sub")).unwrap_or_else(|e| panic!("{e}"));
        let other = dir.join("sub").join("..").join("t.csv");
        let e = check_file(&other, &inputs, true).unwrap_err();
        assert!(
            e.to_string().contains("t.csv") && e.to_string().contains("--telemetry"),
            "{e}"
        );
        let e = check_dir(&dir, &inputs, Existing::Overwrite, "--force", &["t.csv"]).unwrap_err();
        assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
        // A new file beside it is fine, and an existing one only with force.
        check_file(&dir.join("new.csv"), &inputs, false).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(dir.join("old.csv"), "b\n").unwrap_or_else(|e| panic!("{e}"));
        assert!(check_file(&dir.join("old.csv"), &inputs, false).is_err());
        check_file(&dir.join("old.csv"), &inputs, true).unwrap_or_else(|e| panic!("{e}"));
        // A path below a folder that does not exist yet compares where it will be.
        check_file(&dir.join("a/b/c.csv"), &inputs, false).unwrap_or_else(|e| panic!("{e}"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
