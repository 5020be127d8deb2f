//! `cargo xtask campaign SCENARIO.ron --export-telemetry DIR`: a campaign's frames as telemetry.
//!
//! Writes `DIR/system.ron`, `DIR/telemetry.csv` and `DIR/truth.ron` atomically, in the formats
//! of `boresight-telemetry` (the conversion is `boresight_sim::export`), so that
//! `cargo xtask calibrate --system DIR/system.ron --telemetry DIR/telemetry.csv` runs on them.

use std::path::Path;

use boresight_sim::export::export;
use boresight_sim::pipeline::Campaign;
use boresight_sim::record::FrameRecord;
use boresight_telemetry::telemetry::write_telemetry;

use crate::atomic;

/// Writes the three files for a finished campaign.
pub(crate) fn export_telemetry(
    campaign: &Campaign,
    records: &[FrameRecord],
    dir: &Path,
) -> anyhow::Result<()> {
    let e = export(campaign, records)?;
    let s = campaign.scenario();
    let comment = format!(
        "Synthetic telemetry of campaign `{}` (seed {}, {} frames), written by \
         cargo xtask campaign --export-telemetry.\nThe truth is in truth.ron beside this file.",
        s.name.as_str(),
        s.seed,
        records.len()
    );
    atomic::write(&dir.join("system.ron"), e.system.to_ron().as_bytes())?;
    atomic::write(
        &dir.join("telemetry.csv"),
        write_telemetry(&e.rows, &comment).as_bytes(),
    )?;
    atomic::write(&dir.join("truth.ron"), e.truth.to_ron().as_bytes())?;
    let with_camera = e.rows.iter().filter(|r| r.camera.is_some()).count();
    eprintln!(
        "exported {} rows ({with_camera} with a camera solution) to {}",
        e.rows.len(),
        dir.display()
    );
    Ok(())
}
