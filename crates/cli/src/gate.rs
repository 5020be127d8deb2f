//! The gates a run passes before its result counts: a plausible fit
//! (`boresight_telemetry::plausibility`), and not too many skipped rows. A fit that fails the
//! first ends with [`PoorFit`], exit code 3 (`docs/cli.md`), unless `--accept-poor-fit`.

use boresight_telemetry::calibrate::CalibrateParams;
use boresight_telemetry::plausibility::{Gate, assess, diagnose};
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{BadRow, Telemetry};

/// The exit code of an implausible fit.
pub const POOR_FIT_EXIT_CODE: u8 = 3;

/// The most bad rows listed on standard error (the rest are counted).
const LISTED: usize = 20;

/// A fit (or a calibration file) that is not plausible: what is wrong and the likely causes.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PoorFit(pub String);

/// The likely causes named when no single mistake explains a poor fit.
const CAUSES: &str = "encoder angles in radians instead of degrees, quaternions scalar-last \
    instead of scalar-first, a quaternion in the opposite direction (camera-to-ICRS), or an \
    encoder axis of the opposite sign";

/// Whether the fit of `calibration` passes the gate (what [`check_fit`] checks first).
pub(crate) fn plausible(calibration: &boresight_telemetry::calibration::CalibrationFile) -> bool {
    assess(calibration, &Gate::default()).is_empty()
}

/// Checks the fit of `calibration`; on failure, refits with each convention mistake undone
/// and names the ones that explain it.
pub(crate) fn check_fit(
    calibration: &boresight_telemetry::calibration::CalibrationFile,
    refit: Option<(&System, &Telemetry, &str, &CalibrateParams)>,
    accept: bool,
) -> Result<(), PoorFit> {
    let gate = Gate::default();
    let problems = assess(calibration, &gate);
    if problems.is_empty() {
        return Ok(());
    }
    let mut message = format!(
        "implausible {} fit: {}",
        calibration.model.cli_name(),
        problems.join("; ")
    );
    let found = refit
        .map(|(system, telemetry, name, params)| diagnose(system, telemetry, name, params, &gate));
    match found.as_deref() {
        Some([]) | None => message.push_str(&format!(". Likely causes: {CAUSES}")),
        Some(found) => {
            let named: Vec<&str> = found.iter().map(|m| m.describe()).collect();
            message.push_str(&format!(
                ". The fit is plausible if {}: most likely {}",
                named.join(", or if "),
                named[0]
            ));
        }
    }
    message.push_str(" (see docs/conventions.md; --accept-poor-fit to accept it)");
    if accept {
        eprintln!("warning: {message}");
        Ok(())
    } else {
        Err(PoorFit(message))
    }
}

/// The error of a fit that failed: [`PoorFit`] naming the convention mistakes under which it
/// succeeds and is plausible, when there are any; else the failure itself.
pub(crate) fn failed_fit(
    error: boresight_telemetry::calibrate::CalibrateError,
    system: &System,
    telemetry: Option<&Telemetry>,
    name: &str,
    params: &CalibrateParams,
) -> anyhow::Error {
    let found = telemetry
        .map(|t| diagnose(system, t, name, params, &Gate::default()))
        .unwrap_or_default();
    // A fit that does not converge, or a paper estimator whose filters reject (nearly) every
    // frame, is the fit of data that no misalignment explains: implausible, whatever the
    // mistake.
    let diverged = ["no convergence", "survived the outlier filters"]
        .iter()
        .any(|m| error.message.contains(m));
    if found.is_empty() && !diverged {
        return error.into();
    }
    let named: Vec<&str> = found.iter().map(|m| m.describe()).collect();
    let why = match named.first() {
        Some(first) => format!(
            "The fit succeeds and is plausible if {}: most likely {first}",
            named.join(", or if ")
        ),
        None => format!("Likely causes: {CAUSES}"),
    };
    PoorFit(format!(
        "implausible fit: {error}. {why} (see docs/conventions.md)"
    ))
    .into()
}

/// Refuses to predict from a calibration whose fit was implausible or whose parameters were
/// not all observable (rank below full: its predictions away from the calibration's poses are
/// unconstrained), unless `accept`.
pub(crate) fn check_calibration(
    file: &boresight_telemetry::calibration::CalibrationFile,
    name: &str,
    accept: bool,
) -> Result<(), PoorFit> {
    use boresight_telemetry::calibration::ObservableVerdict;
    if file.observability.verdict != ObservableVerdict::Full {
        let message = format!(
            "{name}: the calibration is rank-deficient (rank {} of {} parameters: {}); its              predictions are not constrained away from its frames (--accept-poor-fit to use it)",
            file.observability.rank,
            file.parameters.len(),
            boresight_telemetry::limits::echo(&file.observability.diagnosis)
        );
        if !accept {
            return Err(PoorFit(message));
        }
        eprintln!("warning: {message}");
    }
    check_fit(file, None, accept).map_err(|PoorFit(m)| PoorFit(format!("{name}: {m}")))
}

/// Lists the skipped rows (the first few of `listed`, then a count) and refuses a file of
/// which more than `max_fraction` of the rows were skipped: `skipped` of them, besides the
/// `rows` good ones.
pub(crate) fn check_skipped(
    listed: &[BadRow],
    skipped: usize,
    rows: usize,
    name: &str,
    max_fraction: f64,
) -> anyhow::Result<()> {
    for bad in listed.iter().take(LISTED) {
        eprintln!("skipped {bad}");
    }
    if skipped > LISTED {
        eprintln!("skipped {} more bad rows", skipped - LISTED);
    }
    let total = skipped + rows;
    let fraction = skipped as f64 / total.max(1) as f64;
    if fraction > max_fraction {
        anyhow::bail!(
            "{name}: {skipped} of {total} rows skipped ({:.1} %), more than --max-skipped-fraction \
             {max_fraction}: the file is probably not telemetry in this format",
            100.0 * fraction
        );
    }
    Ok(())
}
