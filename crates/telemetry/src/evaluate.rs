//! Scoring predicted camera attitudes against the truth: what `boresight evaluate` runs.
//!
//! Predictions ([`crate::predict::Prediction`]) and truth attitudes ([`TruthAttitude`]) are
//! joined by `frame_id`. For each prediction with a truth row, the error is the rotation
//! vector of `predicted * truth^-1` in the camera frame, arcsec: `(x, y, roll)`, the same
//! convention as the calibration's residuals. The boresight error is `sqrt(x^2 + y^2)`, the
//! angle between the predicted and true optical axes to first order; the roll error is `roll`.
//!
//! Nothing is dropped silently: predictions without a truth row and truth rows never predicted
//! are counted and listed by `frame_id` in the [`Evaluation`]. A truth `frame_id` given twice is
//! an error ([`EvaluateError::DuplicateTruth`]); a prediction given twice is scored twice.

use std::collections::HashMap;

use serde::Serialize;

use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation};

use crate::predict::Prediction;

/// The true camera attitude of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthAttitude {
    /// The row's `frame_id`.
    pub frame_id: u64,
    /// The true ICRS to camera attitude.
    pub camera: Rotation<Icrs, Camera>,
}

/// The error of one prediction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RowError {
    /// The prediction's row in the predictions file (0-based, data rows only).
    pub row: usize,
    /// Its `frame_id`.
    pub frame_id: u64,
    /// Rotation vector of `predicted * truth^-1`, camera axes `(x, y, roll)`, arcsec.
    pub error_arcsec: (f64, f64, f64),
    /// `sqrt(x^2 + y^2)`, arcsec.
    pub boresight_arcsec: f64,
    /// The prediction's boresight 1-sigma for this kind of truth, arcsec, when it has one.
    pub boresight_sigma_arcsec: Option<f64>,
    /// The prediction's roll 1-sigma for this kind of truth, arcsec, when it has one.
    pub roll_sigma_arcsec: Option<f64>,
}

/// Whether the predictions' sigmas describe their errors: RMS error over RMS sigma (1 when
/// honest), over the scored rows that have the sigma.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SigmaCalibration {
    /// Rows with a boresight sigma.
    pub boresight_rows: usize,
    /// RMS(boresight error) / RMS(boresight sigma).
    pub boresight_ratio: Option<f64>,
    /// Rows with a roll sigma.
    pub roll_rows: usize,
    /// RMS(roll error) / RMS(roll sigma).
    pub roll_ratio: Option<f64>,
}

impl SigmaCalibration {
    fn of(rows: &[RowError]) -> Self {
        let ratio = |pairs: Vec<(f64, f64)>| -> (usize, Option<f64>) {
            let n = pairs.len();
            let e: f64 = pairs.iter().map(|p| p.0 * p.0).sum();
            let s: f64 = pairs.iter().map(|p| p.1 * p.1).sum();
            (n, (n > 0 && s > 0.0).then(|| (e / s).sqrt()))
        };
        let (boresight_rows, boresight_ratio) = ratio(
            rows.iter()
                .filter_map(|r| Some((r.boresight_arcsec, r.boresight_sigma_arcsec?)))
                .collect(),
        );
        let (roll_rows, roll_ratio) = ratio(
            rows.iter()
                .filter_map(|r| Some((r.error_arcsec.2, r.roll_sigma_arcsec?)))
                .collect(),
        );
        Self {
            boresight_rows,
            boresight_ratio,
            roll_rows,
            roll_ratio,
        }
    }
}

/// The scores of a set of predictions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Predictions read.
    pub predictions: usize,
    /// Truth rows read.
    pub truth_rows: usize,
    /// Predictions scored (with a truth row).
    pub scored: usize,
    /// RMS of the error per camera axis `(x, y, roll)` over the scored rows, arcsec.
    pub rms_arcsec: (f64, f64, f64),
    /// RMS of the boresight error, arcsec.
    pub boresight_rms_arcsec: f64,
    /// RMS of the roll error, arcsec (the third of `rms_arcsec`).
    pub roll_rms_arcsec: f64,
    /// Largest boresight error, arcsec.
    pub boresight_max_arcsec: f64,
    /// Largest absolute roll error, arcsec.
    pub roll_max_arcsec: f64,
    /// Whether the predictions' sigmas describe their errors.
    pub sigma_calibration: SigmaCalibration,
    /// The rows of largest boresight error, largest first (ties: in row order).
    pub worst: Vec<RowError>,
    /// `frame_id`s of the predictions without a truth row, in row order.
    pub without_truth: Vec<u64>,
    /// `frame_id`s of the truth rows that no prediction has, in truth order.
    pub never_predicted: Vec<u64>,
    /// Every scored row, in row order (not in `evaluation.json`: it is the predictions file
    /// again, with errors; the plot draws it).
    #[serde(skip)]
    pub rows: Vec<RowError>,
}

/// Why predictions could not be scored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EvaluateError {
    /// Two truth rows have the same `frame_id`.
    #[error("truth: frame_id {frame_id} appears twice; one truth row per frame is expected")]
    DuplicateTruth {
        /// The repeated `frame_id`.
        frame_id: u64,
    },
    /// No prediction has a truth row.
    #[error(
        "none of the {predictions} predictions has a truth row (of {truth_rows}): are they of \
         the same campaign?"
    )]
    NothingToScore {
        /// Predictions read.
        predictions: usize,
        /// Truth rows read.
        truth_rows: usize,
    },
}

/// Which sigmas of the predictions describe an error against the truth given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthKind {
    /// The true camera: the total sigmas (parameters, tracker, jitter).
    TrueCamera,
    /// What a perfect calibration predicts from the same row: the calibration's part alone.
    PerfectCalibration,
}

/// Scores `predictions` against `truth` (of kind `kind`), keeping the `worst` rows of
/// largest boresight error.
pub fn evaluate(
    predictions: &[Prediction],
    truth: &[TruthAttitude],
    kind: TruthKind,
    worst: usize,
) -> Result<Evaluation, EvaluateError> {
    let mut by_id: HashMap<u64, usize> = HashMap::with_capacity(truth.len());
    for (k, t) in truth.iter().enumerate() {
        if by_id.insert(t.frame_id, k).is_some() {
            return Err(EvaluateError::DuplicateTruth {
                frame_id: t.frame_id,
            });
        }
    }
    let mut predicted = vec![false; truth.len()];
    let mut rows = Vec::with_capacity(predictions.len());
    let mut without_truth = Vec::new();
    for (row, p) in predictions.iter().enumerate() {
        let Some(&k) = by_id.get(&p.frame_id) else {
            without_truth.push(p.frame_id);
            continue;
        };
        predicted[k] = true;
        rows.push(row_error(row, p, &truth[k], kind));
    }
    if rows.is_empty() {
        return Err(EvaluateError::NothingToScore {
            predictions: predictions.len(),
            truth_rows: truth.len(),
        });
    }
    let n = rows.len() as f64;
    let mean_sq = |f: &dyn Fn(&RowError) -> f64| rows.iter().map(|r| f(r).powi(2)).sum::<f64>() / n;
    let rms = (
        mean_sq(&|r| r.error_arcsec.0).sqrt(),
        mean_sq(&|r| r.error_arcsec.1).sqrt(),
        mean_sq(&|r| r.error_arcsec.2).sqrt(),
    );
    let mut order: Vec<usize> = (0..rows.len()).collect();
    // Stable: ties keep row order.
    order.sort_by(|&a, &b| {
        rows[b]
            .boresight_arcsec
            .total_cmp(&rows[a].boresight_arcsec)
    });
    Ok(Evaluation {
        predictions: predictions.len(),
        truth_rows: truth.len(),
        scored: rows.len(),
        rms_arcsec: rms,
        boresight_rms_arcsec: mean_sq(&|r| r.boresight_arcsec).sqrt(),
        roll_rms_arcsec: rms.2,
        boresight_max_arcsec: rows.iter().map(|r| r.boresight_arcsec).fold(0.0, f64::max),
        roll_max_arcsec: rows
            .iter()
            .map(|r| r.error_arcsec.2.abs())
            .fold(0.0, f64::max),
        sigma_calibration: SigmaCalibration::of(&rows),
        worst: order.iter().take(worst).map(|&i| rows[i]).collect(),
        without_truth,
        never_predicted: truth
            .iter()
            .zip(&predicted)
            .filter(|(_, p)| !**p)
            .map(|(t, _)| t.frame_id)
            .collect(),
        rows,
    })
}

fn row_error(row: usize, p: &Prediction, t: &TruthAttitude, kind: TruthKind) -> RowError {
    let v = (p.camera * t.camera.inverse()).rotation_vector() * ARCSEC_PER_RAD;
    RowError {
        row,
        frame_id: p.frame_id,
        error_arcsec: (v.x, v.y, v.z),
        boresight_arcsec: v.x.hypot(v.y),
        boresight_sigma_arcsec: match kind {
            TruthKind::TrueCamera => p.boresight_sigma_arcsec,
            TruthKind::PerfectCalibration => p.model_boresight_sigma_arcsec,
        },
        roll_sigma_arcsec: match kind {
            TruthKind::TrueCamera => p.roll_sigma_arcsec,
            TruthKind::PerfectCalibration => p.model_roll_sigma_arcsec,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};
    use rand::{RngExt, SeedableRng};

    /// A random attitude and a small known error on it.
    fn case(n: usize, seed: u64) -> (Vec<Prediction>, Vec<TruthAttitude>, Vec<[f64; 3]>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut preds, mut truth, mut injected) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            let q = [0, 1, 2, 3].map(|_| rng.random_range(-1.0..1.0));
            let norm = q.iter().map(|v: &f64| v * v).sum::<f64>().sqrt();
            let t = Rotation::<Icrs, Camera>::from_wxyz(q.map(|v| v / norm)).unwrap();
            // Errors up to 100 arcsec per axis.
            let e = [0, 1, 2].map(|_| rng.random_range(-100.0..100.0));
            let err =
                Rotation::<Camera, Camera>::from_rotation_vector(Vector3::from(e) / ARCSEC_PER_RAD)
                    .unwrap();
            preds.push(Prediction {
                frame_id: 10 + k as u64,
                camera: err * t,
                boresight_sigma_arcsec: None,
                roll_sigma_arcsec: None,
                model_boresight_sigma_arcsec: None,
                model_roll_sigma_arcsec: None,
                outside_range_deg: None,
            });
            truth.push(TruthAttitude {
                frame_id: 10 + k as u64,
                camera: t,
            });
            injected.push(e);
        }
        (preds, truth, injected)
    }

    #[test]
    fn the_scores_are_those_of_a_direct_computation() {
        let (preds, truth, injected) = case(300, 5);
        let ev = evaluate(&preds, &truth, TruthKind::TrueCamera, 5).unwrap();
        assert_eq!((ev.predictions, ev.truth_rows, ev.scored), (300, 300, 300));
        // Oracle: nalgebra's quaternions directly, the sums written out.
        let (mut sx, mut sy, mut sz, mut sb) = (0.0, 0.0, 0.0, 0.0);
        let mut boresight = Vec::new();
        for (p, t) in preds.iter().zip(&truth) {
            let [w, x, y, z] = p.camera.to_wxyz();
            let qp = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            let [w, x, y, z] = t.camera.to_wxyz();
            let qt = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            let v = (qp * qt.inverse()).scaled_axis() * ARCSEC_PER_RAD;
            sx += v.x * v.x;
            sy += v.y * v.y;
            sz += v.z * v.z;
            sb += v.x * v.x + v.y * v.y;
            boresight.push((v.x * v.x + v.y * v.y).sqrt());
        }
        let n = 300.0;
        // 1e-9 relative: the two compute the same rotation vector through different roundings
        // (errors of 100 arcsec are 5e-4 rad; a quaternion's rounding is 1e-16).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(close(ev.rms_arcsec.0, (sx / n).sqrt()), "{ev:?}");
        assert!(close(ev.rms_arcsec.1, (sy / n).sqrt()));
        assert!(close(ev.roll_rms_arcsec, (sz / n).sqrt()));
        assert!(close(ev.boresight_rms_arcsec, (sb / n).sqrt()));
        // And the errors are the injected ones (to 1e-6 arcsec: rounding of a 1e-4 rad angle).
        for (r, e) in ev.rows.iter().zip(&injected) {
            let got = [r.error_arcsec.0, r.error_arcsec.1, r.error_arcsec.2];
            assert!(
                got.iter().zip(e).all(|(a, b)| (a - b).abs() < 1e-6),
                "{got:?} {e:?}"
            );
        }
        // Worst rows: the 5 largest boresight errors, by a full sort.
        boresight.sort_by(|a, b| b.total_cmp(a));
        for (w, b) in ev.worst.iter().zip(&boresight) {
            assert!(close(w.boresight_arcsec, *b));
        }
        assert_eq!(ev.worst.len(), 5);
        assert!(close(ev.boresight_max_arcsec, boresight[0]));
    }

    #[test]
    fn unmatched_rows_are_counted_and_named_never_dropped() {
        let (mut preds, truth, _) = case(50, 9);
        // Predictions of frames 10..40 only, plus two frames the truth does not have.
        preds.truncate(30);
        let stray = Prediction {
            frame_id: 999,
            ..preds[0]
        };
        preds.insert(3, stray);
        preds.push(Prediction {
            frame_id: 1000,
            ..stray
        });
        let ev = evaluate(&preds, &truth, TruthKind::TrueCamera, 3).unwrap();
        assert_eq!(ev.scored, 30);
        assert_eq!(ev.without_truth, [999, 1000]);
        assert_eq!(ev.never_predicted, (40..60).collect::<Vec<u64>>());
        assert_eq!(ev.sigma_calibration.boresight_rows, 0);
        assert_eq!(ev.sigma_calibration.boresight_ratio, None);
        // Rows are numbered in the predictions file, the stray one included.
        assert_eq!(ev.rows[3].row, 4);
        // Errors: a duplicate truth frame, nothing in common.
        let mut dup = truth.clone();
        dup.push(truth[7]);
        assert_eq!(
            evaluate(&preds, &dup, TruthKind::TrueCamera, 3).unwrap_err(),
            EvaluateError::DuplicateTruth { frame_id: 17 }
        );
        assert!(matches!(
            evaluate(&[stray], &truth, TruthKind::TrueCamera, 3).unwrap_err(),
            EvaluateError::NothingToScore {
                predictions: 1,
                truth_rows: 50
            }
        ));
    }
}
