//! `boresight.run_campaign`: a planning campaign, run by the command's own operation
//! (`boresight_cli::campaign::run_campaigns`, the flags parsed by its clap definition), its
//! `summary.json` and `frames.csv` read back as a dict and columns.

use std::path::PathBuf;

use clap::Parser;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::array1;
use crate::error::{bad, py_err};

/// `boresight campaign`'s flags, parsed as the command parses them.
#[derive(Debug, Parser)]
#[command(name = "campaign")]
struct Command {
    #[command(flatten)]
    args: boresight_cli::campaign::Args,
}

/// The columns of `frames.csv`: each a float64 array when every cell parses as a number (an
/// empty cell is NaN), else a list of strings.
fn columns<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let mut cells: Vec<Vec<&str>> = vec![Vec::new(); header.len()];
    for line in lines {
        for (column, cell) in cells.iter_mut().zip(line.split(',')) {
            column.push(cell);
        }
    }
    let out = PyDict::new(py);
    for (name, column) in header.iter().zip(cells) {
        let numbers: Option<Vec<f64>> = column
            .iter()
            .map(|c| {
                if c.is_empty() {
                    Some(f64::NAN)
                } else {
                    c.parse().ok()
                }
            })
            .collect();
        match numbers {
            Some(v) => out.set_item(name, array1(py, v))?,
            None => out.set_item(name, column)?,
        }
    }
    Ok(out)
}

/// Runs the campaign of `scenario` (a scenario file's path, or a bundled preset's name such
/// as `paper-3.3.1`) as `boresight campaign` does, into `out/<scenario name>/` (a temporary
/// folder, removed afterwards, when `out` is None). `frames` and `seed` override the
/// scenario's; `threads` defaults to every core; `export_telemetry` (a folder) also writes
/// the frames as telemetry (`system.ron`, `telemetry.csv`, `truth.ron`, `truth.json`).
/// Returns a dict: `summary` (the parsed `summary.json` as JSON text), `frames` (the columns
/// of `frames.csv`), `folder` (the campaign folder, None when temporary).
#[pyfunction]
#[pyo3(signature = (scenario, *, out = None, frames = None, seed = None, threads = None,
                    export_telemetry = None, force = true))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_campaign<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: Option<PathBuf>,
    frames: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    export_telemetry: Option<PathBuf>,
    force: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let temporary = match out {
        Some(_) => None,
        None => Some(tempfile::tempdir().map_err(|e| bad(format!("a temporary folder: {e}")))?),
    };
    let root = out
        .or_else(|| temporary.as_ref().map(|t| t.path().to_path_buf()))
        .ok_or_else(|| bad("no output folder"))?;
    let mut argv: Vec<std::ffi::OsString> = vec!["campaign".into(), scenario.into()];
    argv.extend(["--out".into(), root.clone().into()]);
    if let Some(n) = frames {
        argv.extend(["--frames".into(), n.to_string().into()]);
    }
    if let Some(s) = seed {
        argv.extend(["--seed".into(), s.to_string().into()]);
    }
    if let Some(t) = threads {
        argv.extend(["--threads".into(), t.to_string().into()]);
    }
    if let Some(dir) = export_telemetry {
        argv.extend(["--export-telemetry".into(), dir.into()]);
    }
    if force {
        argv.push("--force".into());
    }
    let command = Command::try_parse_from(argv).map_err(|e| bad(e.render().to_string()))?;
    let (summary, frames_csv, folder) = py
        .detach(|| -> anyhow::Result<(String, String, PathBuf)> {
            let dirs = boresight_cli::campaign::run_campaigns(&command.args)?;
            let dir = dirs
                .into_iter()
                .next()
                .ok_or_else(|| anyhow::anyhow!("the campaign wrote no folder"))?;
            let read = |name: &str| {
                let path = dir.join(name);
                std::fs::read_to_string(&path)
                    .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))
            };
            Ok((read("summary.json")?, read("frames.csv")?, dir))
        })
        .map_err(py_err)?;
    let result = PyDict::new(py);
    result.set_item("summary", summary)?;
    result.set_item("frames", columns(py, &frames_csv)?)?;
    result.set_item(
        "folder",
        temporary.is_none().then(|| folder.display().to_string()),
    )?;
    Ok(result)
}
