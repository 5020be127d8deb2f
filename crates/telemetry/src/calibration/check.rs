//! [`Calibration::new`]: every value of a calibration file checked (finite numbers, unit
//! quaternions, correlations square and within [-1, 1], counts consistent), each error at the
//! line of its field.

use boresight_calib::{CalibratedModel, TermValues};
use boresight_frames::gimbal::Mounts;
use boresight_frames::{Body, GimbalBase, Rotation, StarTracker};

use super::file::{
    CalibrationFile, FORMAT_VERSION, ModelKind, NoiseFound, OffsetStep, StreamsFound, q4,
};
use super::{Calibration, CalibrationError};
use crate::system::line_of;

/// Slack on the bounds of a correlation coefficient (rounding of `c_ij / sqrt(c_ii c_jj)`).
const CORRELATION_SLACK: f64 = 1e-9;

impl Calibration {
    /// Checks a calibration file's content and builds its model.
    pub fn new(
        file: CalibrationFile,
        source_name: &str,
        text: &str,
    ) -> Result<Self, CalibrationError> {
        let fail = |field: &str, message: String| CalibrationError {
            source_name: source_name.to_owned(),
            line: line_of(text, field),
            column: 1,
            message: format!("{field}: {message}"),
        };
        if file.format_version != FORMAT_VERSION {
            return Err(fail(
                "format_version",
                format!(
                    "expected {FORMAT_VERSION}, found {} (written by another version)",
                    file.format_version
                ),
            ));
        }
        let tracker_to_body = Rotation::<StarTracker, Body>::from_wxyz(q4(file.tracker_to_body))
            .map_err(|e| fail("tracker_to_body", e.to_string()))?;
        let body_to_gimbal_base =
            Rotation::<Body, GimbalBase>::from_wxyz(q4(file.body_to_gimbal_base))
                .map_err(|e| fail("body_to_gimbal_base", e.to_string()))?;
        let chain = file.chain.to_array();
        if !chain.iter().all(|v| v.is_finite()) {
            return Err(fail(
                "chain",
                format!("expected finite angles in arcsec, found {chain:?}"),
            ));
        }
        let n = file.parameters.len();
        if n == 0 || n > 7 {
            return Err(fail(
                "parameters",
                format!("expected 1 to 7 parameters, found {n}"),
            ));
        }
        for p in &file.parameters {
            let sigma_ok = p.sigma_arcsec.is_none_or(|s| s.is_finite() && s >= 0.0);
            if !p.value_arcsec.is_finite() || !sigma_ok || p.name.is_empty() {
                return Err(fail(
                    "parameters",
                    format!(
                        "parameter `{}`: expected a name, a finite value and a finite sigma >= 0, found {} +- {:?}",
                        crate::limits::echo(&p.name),
                        p.value_arcsec,
                        p.sigma_arcsec
                    ),
                ));
            }
        }
        if let Some(c) = &file.correlations {
            let square = c.len() == n && c.iter().all(|row| row.len() == n);
            if !square {
                return Err(fail(
                    "correlations",
                    format!("expected a {n} x {n} matrix (one row and column per parameter)"),
                ));
            }
            let bound = 1.0 + CORRELATION_SLACK;
            if let Some(v) = c
                .iter()
                .flatten()
                .find(|v| !(v.is_finite() && v.abs() <= bound))
            {
                return Err(fail(
                    "correlations",
                    format!("expected coefficients within [-1, 1], found {v}"),
                ));
            }
        }
        let o = &file.observability;
        // The observability is over every parameter: the model's and its terms'.
        let n = n + file.terms.as_ref().map_or(0, |t| t.parameters.len());
        if o.rank > n {
            return Err(fail(
                "observability",
                format!("rank {} exceeds the {n} parameters", o.rank),
            ));
        }
        if let Some(c) = o.condition_number
            && !(c.is_finite() && c >= 1.0)
        {
            return Err(fail(
                "condition_number",
                format!("expected a finite number >= 1, found {c}"),
            ));
        }
        if let Some(u) = o
            .unobservable
            .iter()
            .find(|u| u.coefficients.len() != n || !u.coefficients.iter().all(|v| v.is_finite()))
        {
            return Err(fail(
                "unobservable",
                format!(
                    "`{}`: expected {n} finite coefficients, found {:?}",
                    u.description, u.coefficients
                ),
            ));
        }
        if let Some(c) = o.observable.iter().find(|c| {
            c.coefficients.len() != n
                || !c.coefficients.iter().all(|v| v.is_finite())
                || !(c.sigma_arcsec.is_finite() && c.sigma_arcsec >= 0.0)
        }) {
            return Err(fail(
                "observable",
                format!(
                    "`{}`: expected {n} finite coefficients and a finite sigma >= 0, found {:?}                      and {}",
                    c.description, c.coefficients, c.sigma_arcsec
                ),
            ));
        }
        let r = &file.residuals;
        let stats = [
            r.rms_arcsec.0,
            r.rms_arcsec.1,
            r.rms_arcsec.2,
            r.boresight_rms_arcsec,
            r.boresight_max_arcsec,
            r.variance_factor.unwrap_or(0.0),
        ];
        if !stats.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(fail(
                "residuals",
                format!("expected finite statistics >= 0, found {stats:?}"),
            ));
        }
        let f = &file.frames;
        if f.with_camera > f.rows || f.used > f.with_camera {
            return Err(fail(
                "frames",
                format!(
                    "expected used ({}) <= with_camera ({}) <= rows ({})",
                    f.used, f.with_camera, f.rows
                ),
            ));
        }
        if f.without_camera_count() != f.rows - f.with_camera {
            return Err(fail(
                "without_camera",
                format!(
                    "{} frame ids listed and {} counted, expected rows - with_camera = {}",
                    f.without_camera.len(),
                    f.unlisted.without_camera,
                    f.rows - f.with_camera
                ),
            ));
        }
        if f.rejected_count() > f.with_camera - f.used {
            return Err(fail(
                "rejected",
                format!(
                    "{} frames listed and {} counted, at most with_camera - used = {}",
                    f.rejected.len(),
                    f.unlisted.rejected,
                    f.with_camera - f.used
                ),
            ));
        }
        if let Some(range) = &file.gimbal_range {
            range.check().map_err(|m| fail("gimbal_range", m))?;
        }
        if let Some(noise) = &file.noise
            && let Err((field, message)) = noise_valid(noise)
        {
            return Err(fail(field, message));
        }
        let (terms, values) = match &file.terms {
            None => (Default::default(), Default::default()),
            Some(_) if file.model != ModelKind::Full => {
                return Err(fail(
                    "terms",
                    format!(
                        "only a full-model calibration has optional terms, this one is {}",
                        file.model.cli_name()
                    ),
                ));
            }
            Some(t) => (t.model, t.values().map_err(|m| fail("terms", m))?),
        };
        if let Some(st) = &file.streams
            && let Err((field, message)) = streams_consistent(st, &file, &values)
        {
            return Err(fail(field, message));
        }
        if let Err((field, message)) = consistent(&file) {
            return Err(fail(field, message));
        }
        let model = CalibratedModel {
            terms,
            values,
            mounts: Mounts {
                tracker_to_body,
                body_to_gimbal_base,
            },
            chain: file.chain.to_chain(),
        };
        Ok(Self { file, model })
    }
}

/// The stream section's counts and offsets against each other and the terms: the frames
/// read are the observations plus the skipped ones, the counts by reason add up, the loop's
/// figures are finite, a converged loop's last corrections are within its tolerance, and the
/// offsets the model predicts with are the last sampled ones plus their corrections.
fn streams_consistent(
    st: &StreamsFound,
    file: &CalibrationFile,
    values: &TermValues,
) -> Result<(), (&'static str, String)> {
    let rows = file.frames.rows;
    if st.camera_frames != rows + st.skipped_frames.len() {
        return Err((
            "camera_frames",
            format!(
                "{} camera frames, but {rows} frames used plus {} skipped",
                st.camera_frames,
                st.skipped_frames.len()
            ),
        ));
    }
    if st.skip_counts.total() != st.skipped_frames.len() {
        return Err((
            "skip_counts",
            format!(
                "the counts add up to {}, but {} skipped frames are listed",
                st.skip_counts.total(),
                st.skipped_frames.len()
            ),
        ));
    }
    let l = &st.offsets;
    if !(l.tolerance_ms.is_finite() && l.tolerance_ms > 0.0) {
        return Err((
            "tolerance_ms",
            format!("expected a positive tolerance, found {}", l.tolerance_ms),
        ));
    }
    let Some(last) = l.steps.last() else {
        return Err(("steps", "expected at least one fit".to_owned()));
    };
    let figures = |s: &OffsetStep| {
        [
            s.camera_sampled_ms,
            s.tracker_sampled_ms,
            s.camera_correction_ms,
            s.tracker_correction_ms,
        ]
    };
    if let Some(s) = l
        .steps
        .iter()
        .find(|s| !figures(s).iter().all(|v| v.is_finite()))
    {
        return Err((
            "steps",
            format!("expected finite offsets, found {:?}", figures(s)),
        ));
    }
    let within = last.camera_correction_ms.abs() < l.tolerance_ms
        && last.tracker_correction_ms.abs() < l.tolerance_ms;
    if l.converged && !within {
        return Err((
            "converged",
            format!(
                "the loop is said to have converged, but its last corrections {} and {} ms \
                 exceed its tolerance {} ms",
                last.camera_correction_ms, last.tracker_correction_ms, l.tolerance_ms
            ),
        ));
    }
    let totals = [
        (
            "camera",
            values.camera_time_offset_s * 1e3,
            last.camera_sampled_ms + last.camera_correction_ms,
        ),
        (
            "tracker",
            values.tracker_time_offset_s * 1e3,
            last.tracker_sampled_ms + last.tracker_correction_ms,
        ),
    ];
    for (which, term, total) in totals {
        if (term - total).abs() > 1e-9 * (1.0 + total.abs()) {
            return Err((
                "offsets",
                format!(
                    "the {which} time offset of the terms, {term} ms, is not the last sampled \
                     offset plus its correction, {total} ms"
                ),
            ));
        }
    }
    Ok(())
}

/// The noise a fit found, from which `predict` makes its sigmas: the covariance factors, the
/// jitters, their standard errors and the sandwich ratios finite and >= 0.
fn noise_valid(n: &NoiseFound) -> Result<(), (&'static str, String)> {
    let values = [
        ("camera_factor", Some(n.camera_factor)),
        ("tracker_factor", Some(n.tracker_factor)),
        ("outer_jitter_arcsec", Some(n.outer_jitter_arcsec)),
        ("inner_jitter_arcsec", Some(n.inner_jitter_arcsec)),
        ("jitter_se_arcsec", n.jitter_se_arcsec.0),
        ("jitter_se_arcsec", n.jitter_se_arcsec.1),
    ];
    let ratios = n.sandwich_ratio.iter().map(|r| ("sandwich_ratio", *r));
    for (field, v) in values.into_iter().chain(ratios) {
        if let Some(v) = v
            && !(v.is_finite() && v >= 0.0)
        {
            return Err((field, format!("expected a finite number >= 0, found {v}")));
        }
    }
    Ok(())
}

/// How far a written value may differ from the one it must equal, arcsec (the files write
/// 17 significant digits; this is rounding of the conversions only).
const CONSISTENCY_ARCSEC: f64 = 1e-6;

/// The checks across fields that a hand edit can break: the full model's `chain` is its first
/// seven `parameters` in order (optional terms follow them); a constant-`T` model (paper, two-angle) has no base misalignment and
/// no non-orthogonality (its `T` is the mounting); the correlation matrix is symmetric with a
/// unit diagonal.
fn consistent(file: &CalibrationFile) -> Result<(), (&'static str, String)> {
    let chain = file.chain.to_array();
    match file.model {
        ModelKind::Full => {
            let values: Vec<f64> = file.parameters.iter().map(|p| p.value_arcsec).collect();
            let differs = values.len() < 7
                || values
                    .iter()
                    .zip(chain)
                    .any(|(p, c)| (p - c).abs() > CONSISTENCY_ARCSEC * (1.0 + c.abs()));
            if differs {
                return Err((
                    "chain",
                    format!(
                        "the full model's chain {chain:?} differs from its parameters {values:?}: \
                         the file was edited or damaged"
                    ),
                ));
            }
        }
        ModelKind::TwoAngle | ModelKind::Paper => {
            if chain[..4].iter().any(|v| v.abs() > CONSISTENCY_ARCSEC) {
                return Err((
                    "chain",
                    format!(
                        "a {} model has no base misalignment or non-orthogonality, found {:?}: \
                         the file was edited or damaged",
                        file.model.cli_name(),
                        &chain[..4]
                    ),
                ));
            }
        }
    }
    if let Some(c) = &file.correlations {
        for (i, row) in c.iter().enumerate() {
            if (row[i] - 1.0).abs() > CORRELATION_SLACK {
                return Err((
                    "correlations",
                    format!("diagonal {i} is {}, expected 1", row[i]),
                ));
            }
            for (j, v) in row.iter().enumerate() {
                if (v - c[j][i]).abs() > CORRELATION_SLACK {
                    return Err((
                        "correlations",
                        format!(
                            "not symmetric: [{i}][{j}] = {v} but [{j}][{i}] = {}",
                            c[j][i]
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}
