//! `cargo xtask reproduce`: runs every bundled preset as it is (its own frames and seed) and
//! regenerates `docs/reproduction.md` from their summaries. This is the one command that
//! writes the tracked document; `boresight campaign` and `cargo xtask campaign` never do.
//!
//! The campaigns go to `<workspace>/target/reproduce/<preset>/` (a developer's build tree, not a
//! user's folder), written over on every run unless `--resume`.

use std::path::{Path, PathBuf};

/// Flags of `cargo xtask reproduce`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Where the campaigns go. Default: <workspace>/target/reproduce.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Keep the finished blocks of an interrupted reproduction and do only the rest.
    #[arg(long)]
    resume: bool,
}

/// The workspace root (this crate is `xtask`, one level below it).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

pub(crate) fn run(args: &Args) -> anyhow::Result<()> {
    let root = workspace_root();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| root.join("target").join("reproduce"));
    let campaign = boresight_cli::campaign::Args::every_preset(out, args.threads, args.resume);
    let finished = boresight_cli::campaign::run_campaigns(&campaign)?;
    let doc = root.join("docs").join("reproduction.md");
    boresight_cli::campaign::write_reproduction(&doc, &finished)?;
    eprintln!("rewrote {}", doc.display());
    Ok(())
}
