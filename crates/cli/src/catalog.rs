//! `boresight catalog info`: the sky counts of the bundled catalogue (`docs/sky.md`). Building
//! the catalogue from its raw sources is a developer task, `cargo xtask catalog build`.

use anyhow::bail;
use boresight_catalog::{Catalog, StarIndex, field_counts, square_field_counts};

/// Where the bundled catalogue comes from (embedded in `boresight-catalog`).
const BUNDLED: &str = "catalogs/hipparcos-v7.5.csv";

/// Flags of `boresight catalog`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Print the sky counts of the bundled catalogue: stars to the limit, and the stars in a
    /// circular field at seeded random pointings.
    Info {
        /// Magnitude limit (Johnson V).
        #[arg(long, default_value_t = 6.5, value_parser = crate::flags::MAG_LIMIT.parser())]
        mag: f64,
        /// Field diameter, degrees (a circular field of radius fov/2).
        #[arg(long, default_value_t = 5.0, value_parser = crate::flags::Range::above(0.0, 180.0).parser())]
        fov_deg: f64,
        /// Number of random pointings.
        #[arg(long, default_value_t = 20_000, value_parser = crate::flags::count_usize(1, 10_000_000))]
        pointings: usize,
        /// Seed of the pointings (ChaCha8).
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// Epoch of the sky, Julian year.
        #[arg(long, default_value_t = 2000.0, value_parser = crate::flags::EPOCH_YEAR.parser())]
        epoch: f64,
    },
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.command {
        Sub::Info {
            mag,
            fov_deg,
            pointings,
            seed,
            epoch,
        } => info(*mag, *fov_deg, *pointings, *seed, *epoch),
    }
}

fn info(mag: f64, fov_deg: f64, pointings: usize, seed: u64, epoch: f64) -> anyhow::Result<()> {
    if !(fov_deg > 0.0 && fov_deg < 180.0) {
        bail!("--fov-deg must be in (0, 180), got {fov_deg}");
    }
    let catalog = Catalog::bundled()?.propagate_to(epoch);
    let index = StarIndex::new(&catalog, mag);
    let radius = (fov_deg / 2.0).to_radians();
    let counts = field_counts(&index, radius, pointings, seed);
    println!(
        "catalogue: {BUNDLED}, {} stars, epoch J{epoch}",
        catalog.len()
    );
    println!("stars to V {mag}: {}", counts.stars);
    println!(
        "circular field {fov_deg} deg across (radius {:.3} deg), {pointings} pointings uniform on the sphere, ChaCha8 seed {seed}:",
        fov_deg / 2.0
    );
    println!("  mean stars per field: {:.3}", counts.mean);
    for k in [1, 2, 3, 4, 5] {
        println!(
            "  fraction with >= {k} stars: {:.4}",
            counts.fraction_at_least(k)
        );
    }
    let shown: Vec<String> = counts
        .histogram
        .iter()
        .enumerate()
        .map(|(k, n)| format!("{k}:{n}"))
        .collect();
    println!("  histogram (stars:pointings): {}", shown.join(" "));
    let square = square_field_counts(&index, radius, pointings, seed);
    println!(
        "square field {fov_deg} x {fov_deg} deg (pinhole), {pointings} random attitudes (axis and roll), seed {seed}:"
    );
    println!("  mean stars per field: {:.3}", square.mean);
    for k in [3, 4] {
        println!(
            "  fraction with >= {k} stars: {:.4}",
            square.fraction_at_least(k)
        );
    }
    Ok(())
}
