//! Reading inputs: every file a command reads whole goes through [`read_text`] or
//! [`read_bytes`], each with the size bound of its kind ([`Kind`]), so that no input (a huge
//! file, `/dev/zero`, a FIFO that never ends) makes a command allocate without bound. Streamed
//! CSV inputs (telemetry, predictions) are opened by [`open`] and bounded per line by their
//! readers (`boresight_telemetry::limits`). A leading UTF-8 byte-order mark is dropped from
//! every text input, as the CSV readers drop it, so that all formats treat it alike.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use anyhow::Context;
use boresight_telemetry::limits::LineLimited;

/// A kind of input and the largest file of that kind read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Kind {
    /// What the file is, for messages ("system file").
    pub(crate) what: &'static str,
    /// The largest accepted size, bytes.
    pub(crate) max_bytes: u64,
}

const MIB: u64 = 1024 * 1024;

/// A system file (RON; a few hundred bytes).
pub(crate) const SYSTEM: Kind = Kind {
    what: "system file",
    max_bytes: MIB,
};
/// A scenario file (RON; a few kilobytes).
pub(crate) const SCENARIO: Kind = Kind {
    what: "scenario file",
    max_bytes: MIB,
};
/// A calibration file (RON or JSON; kilobytes, plus the listed skipped rows).
pub(crate) const CALIBRATION: Kind = Kind {
    what: "calibration file",
    max_bytes: 64 * MIB,
};
/// A FRAMES.json file (centroids of every frame).
pub(crate) const FRAMES: Kind = Kind {
    what: "FRAMES.json file",
    max_bytes: 512 * MIB,
};
/// A truth file (RON or JSON, a row per frame).
pub(crate) const TRUTH: Kind = Kind {
    what: "truth file",
    max_bytes: 512 * MIB,
};
/// A telemetry file read whole (`split`).
pub(crate) const TELEMETRY_TEXT: Kind = Kind {
    what: "telemetry file",
    max_bytes: 1024 * MIB,
};
/// An image (PNG or TIFF): its decoded pixels are bounded by the decoder
/// (`boresight_detector::MAX_DECODE_BYTES`); the file by that and 16 MiB of headers.
pub(crate) const IMAGE: Kind = Kind {
    what: "image",
    max_bytes: boresight_detector::MAX_DECODE_BYTES + 16 * MIB,
};
/// A draws or manifest file of an earlier run (`monte-carlo --resume`).
pub(crate) const STATE: Kind = Kind {
    what: "run state file",
    max_bytes: 256 * MIB,
};

/// Opens `path` for reading, the error naming it.
pub(crate) fn open(path: &Path) -> anyhow::Result<File> {
    File::open(path).with_context(|| format!("opening {}", path.display()))
}

/// The bytes of `path`, at most `kind.max_bytes` of them (a larger file is an error naming the
/// file, the kind and the bound; nothing beyond the bound is read).
pub(crate) fn read_bytes(path: &Path, kind: Kind) -> anyhow::Result<Vec<u8>> {
    read_bounded(path, kind, false)
}

/// [`read_bytes`], and each line at most `boresight_telemetry::limits::MAX_LINE_BYTES` (for the
/// line-oriented formats read whole: `/dev/zero` is refused after 64 KiB, not after the file
/// bound).
fn read_bounded(path: &Path, kind: Kind, lines: bool) -> anyhow::Result<Vec<u8>> {
    let name = path.display();
    let file = open(path)?;
    let hint = file.metadata().map_or(0, |m| m.len()).min(kind.max_bytes);
    let mut bytes = Vec::with_capacity(usize::try_from(hint).unwrap_or(0));
    let mut limited = file.take(kind.max_bytes + 1);
    if lines {
        LineLimited::new(limited).read_to_end(&mut bytes)
    } else {
        limited.read_to_end(&mut bytes)
    }
    .with_context(|| format!("reading {name}"))?;
    if bytes.len() as u64 > kind.max_bytes {
        anyhow::bail!(
            "{name}: larger than {} MiB, the largest {} accepted",
            kind.max_bytes / MIB,
            kind.what
        );
    }
    Ok(bytes)
}

/// The text of `path` (UTF-8, a leading byte-order mark dropped), bounded as [`read_bytes`].
pub(crate) fn read_text(path: &Path, kind: Kind) -> anyhow::Result<String> {
    text(path, kind, read_bytes(path, kind)?)
}

/// [`read_text`] for a line-oriented format: each line bounded too.
pub(crate) fn read_lines_text(path: &Path, kind: Kind) -> anyhow::Result<String> {
    text(path, kind, read_bounded(path, kind, true)?)
}

fn text(path: &Path, kind: Kind, mut bytes: Vec<u8>) -> anyhow::Result<String> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        bytes.drain(..3);
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{}: byte {} is not UTF-8 text; expected a {} in UTF-8",
            path.display(),
            e.utf8_error().valid_up_to(),
            kind.what
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_its_bound_is_refused_and_a_bom_dropped() {
        let dir = std::env::temp_dir().join(format!("boresight-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let small = Kind {
            what: "test file",
            max_bytes: 10,
        };
        let path = dir.join("a.txt");
        std::fs::write(&path, "\u{feff}0123456").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            read_text(&path, small).unwrap_or_else(|e| panic!("{e}")),
            "0123456"
        );
        std::fs::write(&path, "0123456789x").unwrap_or_else(|e| panic!("{e}"));
        let e = read_text(&path, small).unwrap_err().to_string();
        assert!(e.contains("a.txt") && e.contains("test file"), "{e}");
        std::fs::write(&path, b"ab\xFFcd").unwrap_or_else(|e| panic!("{e}"));
        let e = read_text(&path, small).unwrap_err().to_string();
        assert!(e.contains("byte 2"), "{e}");
        // An endless device: refused at the bound.
        let e = read_text(Path::new("/dev/zero"), small)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
