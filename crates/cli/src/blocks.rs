//! A campaign's blocks and their integrity: beside each `blocks/NNNNNNNNNN.csv` (the rows of
//! frames `1024 N ..`, no header) is `blocks/NNNNNNNNNN.sum`, one line written after the block:
//! `frames FIRST..END rows R bytes B crc32 C`. A block is complete when its sum file exists,
//! names the block's own frame range, and its rows' bytes, count, CRC-32 and first and last
//! frame ids agree ([`check`]). `--resume` reruns a block that is not (and says why); `merge`
//! refuses it by name, and a block given by two shard folders with different bytes.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Frames per block.
pub(crate) const BLOCK: u64 = 1024;

/// The rows of block `k`.
pub(crate) fn block_path(dir: &Path, k: u64) -> PathBuf {
    dir.join("blocks").join(format!("{k:010}.csv"))
}

/// The sum of block `k`.
pub(crate) fn sum_path(dir: &Path, k: u64) -> PathBuf {
    dir.join("blocks").join(format!("{k:010}.sum"))
}

/// The frame range `[first, end)` of block `k` of a campaign of `frames` frames.
pub(crate) fn range(k: u64, frames: u64) -> (u64, u64) {
    (k * BLOCK, ((k + 1) * BLOCK).min(frames))
}

/// The sum line of a block's `bytes` for frames `[first, end)`.
pub(crate) fn sum_line(first: u64, end: u64, bytes: &[u8]) -> String {
    let rows = bytes.iter().filter(|&&b| b == b'\n').count();
    format!(
        "frames {first}..{end} rows {rows} bytes {} crc32 {:08x}\n",
        bytes.len(),
        crc32fast::hash(bytes)
    )
}

/// Writes block `k`'s rows, then its sum (each atomically).
pub(crate) fn write(dir: &Path, k: u64, frames: u64, bytes: &[u8]) -> anyhow::Result<()> {
    let (first, end) = range(k, frames);
    crate::atomic::write(&block_path(dir, k), bytes)?;
    crate::atomic::write(&sum_path(dir, k), sum_line(first, end, bytes).as_bytes())
}

/// The leading `frame` field of a block row.
fn frame_of(line: &[u8]) -> Option<u64> {
    let end = line.iter().position(|&b| b == b',').unwrap_or(line.len());
    std::str::from_utf8(&line[..end]).ok()?.trim().parse().ok()
}

/// Whether block `k` of a campaign of `frames` frames in `dir` is complete: `Ok(None)`, or
/// `Ok(Some(why not))`; an error only when the files cannot be read.
pub(crate) fn check(dir: &Path, k: u64, frames: u64) -> anyhow::Result<Option<String>> {
    let (path, sum) = (block_path(dir, k), sum_path(dir, k));
    if !path.exists() {
        return Ok(Some("missing".into()));
    }
    let Ok(written) = fs::read_to_string(&sum) else {
        return Ok(Some(format!("no checksum ({} absent)", sum.display())));
    };
    let (first, end) = range(k, frames);
    let bytes = fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let expected = sum_line(first, end, &bytes);
    if written != expected {
        return Ok(Some(format!(
            "damaged: its checksum file says `{}`, its rows give `{}`",
            boresight_telemetry::limits::echo(written.trim()),
            expected.trim()
        )));
    }
    let mut lines = bytes.split(|&b| b == b'\n').filter(|l| !l.is_empty());
    let first_id = lines.next().and_then(frame_of);
    let last_id = lines.next_back().and_then(frame_of).or(first_id);
    let count = bytes.iter().filter(|&&b| b == b'\n').count() as u64;
    if first_id != Some(first) || last_id != Some(end - 1) || count != end - first {
        return Ok(Some(format!(
            "holds frames {first_id:?}..={last_id:?} ({count} rows), expected {first}..={} ({} rows)",
            end - 1,
            end - first
        )));
    }
    Ok(None)
}

/// Removes the temporary files a killed writer left in `blocks/` (the caller holds the
/// campaign folder's lock, so no writer is running).
pub(crate) fn clean_temporaries(dir: &Path) -> anyhow::Result<usize> {
    let blocks = dir.join("blocks");
    let Ok(entries) = fs::read_dir(&blocks) else {
        return Ok(0);
    };
    let mut removed = 0;
    for entry in entries.filter_map(Result::ok) {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".tmp") {
            fs::remove_file(entry.path())
                .with_context(|| format!("removing {}", entry.path().display()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_truncated_garbage_or_foreign_block_is_named() {
        let dir = std::env::temp_dir().join(format!("boresight-blocks-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("blocks")).unwrap_or_else(|e| panic!("{e}"));
        let rows = |a: u64, b: u64| -> Vec<u8> {
            (a..b)
                .flat_map(|i| format!("{i},x,y\n").into_bytes())
                .collect()
        };
        let frames = 2 * BLOCK + 10;
        for k in 0..3 {
            let (a, b) = range(k, frames);
            write(&dir, k, frames, &rows(a, b)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                check(&dir, k, frames).unwrap_or_else(|e| panic!("{e}")),
                None
            );
        }
        assert_eq!(range(2, frames), (2048, 2058));
        // Truncated.
        let b0 = fs::read(block_path(&dir, 0)).unwrap_or_default();
        fs::write(block_path(&dir, 0), &b0[..b0.len() / 2]).unwrap_or_else(|e| panic!("{e}"));
        let why = check(&dir, 0, frames).unwrap_or_else(|e| panic!("{e}"));
        assert!(why.is_some_and(|w| w.contains("damaged")));
        // Another block's rows with that block's sum: the range gives it away.
        fs::copy(block_path(&dir, 1), block_path(&dir, 0)).unwrap_or_else(|e| panic!("{e}"));
        fs::copy(sum_path(&dir, 1), sum_path(&dir, 0)).unwrap_or_else(|e| panic!("{e}"));
        let why = check(&dir, 0, frames).unwrap_or_else(|e| panic!("{e}"));
        assert!(why.is_some_and(|w| w.contains("damaged")));
        // Rows without a sum, and a missing block.
        fs::remove_file(sum_path(&dir, 1)).unwrap_or_else(|e| panic!("{e}"));
        let why = check(&dir, 1, frames).unwrap_or_else(|e| panic!("{e}"));
        assert!(why.is_some_and(|w| w.contains("no checksum")));
        fs::remove_file(block_path(&dir, 2)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            check(&dir, 2, frames).unwrap_or_default().as_deref(),
            Some("missing")
        );
        // Leftover temporaries are removed.
        fs::write(dir.join("blocks/.0000000003.csv.abc.tmp"), "x")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(clean_temporaries(&dir).unwrap_or(0), 1);
        let _ = fs::remove_dir_all(&dir);
    }
}
