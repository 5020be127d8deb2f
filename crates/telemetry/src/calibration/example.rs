//! [`Calibration::example`]: a small calibration that fills every field of the file.

use boresight_frames::misalignment::ChainErrors;

use super::file::*;
use super::range::GimbalRange;
use super::{Calibration, CalibrationError};

impl Calibration {
    /// A small calibration that fills every field of the file (a deficient verdict, a
    /// rejected and a down-weighted frame, a skipped row): for documentation and for tests of
    /// the reader.
    pub fn example() -> Result<Self, CalibrationError> {
        let file = CalibrationFile {
            format_version: FORMAT_VERSION,
            model: ModelKind::Full,
            telemetry: "train.csv".into(),
            tracker_to_body: (1.0, 0.0, 0.0, 0.0),
            body_to_gimbal_base: (0.5, 0.5, 0.5, 0.5),
            chain: ChainArcsec {
                base_arcsec: (120.5, -80.25, 200.0),
                nonorthogonality_arcsec: 45.0,
                mounting_arcsec: (-300.0, 150.0, 600.125),
            },
            parameters: ChainErrors::PARAMETER_NAMES
                .iter()
                .enumerate()
                .zip([120.5, -80.25, 200.0, 45.0, -300.0, 150.0, 600.125])
                .map(|((i, name), value_arcsec)| Parameter {
                    name: (*name).into(),
                    // The chain's values: a full model's parameters are its chain.
                    value_arcsec,
                    sigma_arcsec: (i != 3).then_some(0.25 + i as f64),
                })
                .collect(),
            correlations: Some(
                (0..7)
                    .map(|i| (0..7).map(|j| if i == j { 1.0 } else { -0.3 }).collect())
                    .collect(),
            ),
            observability: Observability {
                verdict: ObservableVerdict::Deficient,
                rank: 6,
                condition_number: Some(42.5),
                unobservable: vec![Unobservable {
                    description: "nonorthogonality - mounting_z".into(),
                    coefficients: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0],
                }],
                observable: vec![Observable {
                    description: "nonorthogonality + mounting_z".into(),
                    coefficients: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
                    sigma_arcsec: 2.5,
                }],
                diagnosis: "the inner angle did not vary".into(),
            },
            residuals: ResidualStats {
                rms_arcsec: (1.5, 1.25, 20.0),
                boresight_rms_arcsec: 1.9,
                boresight_max_arcsec: 7.5,
                variance_factor: Some(1.05),
            },
            frames: FrameAccount {
                rows: 6,
                with_camera: 5,
                used: 3,
                without_camera: vec![4],
                rejected: vec![FrameNote {
                    frame_id: 2,
                    line: 4,
                    reason: "rejected: scaled distance 40 > 6".into(),
                }],
                down_weighted: vec![FrameNote {
                    frame_id: 3,
                    line: 5,
                    reason: "Huber weight 0.8".into(),
                }],
                unlisted: Default::default(),
            },
            gimbal_range: Some(GimbalRange {
                outer_deg: (-90.0, 89.75),
                inner_deg: (-30.0, 60.0),
            }),
            skipped_rows: vec![SkippedRow {
                line: 9,
                column: "outer_deg".into(),
                value: "abc".into(),
                reason: "expected a number".into(),
            }],
            skipped_rows_unlisted: 0,
            noise: Some(NoiseFound {
                covariance: "components".into(),
                camera_factor: 1.02,
                tracker_factor: 0.97,
                outer_jitter_arcsec: 3.5,
                inner_jitter_arcsec: 0.0,
                jitter_se_arcsec: (Some(0.4), None),
                held: vec!["inner jitter".into()],
                sandwich_ratio: vec![Some(1.01); 7],
            }),
            terms: None,
            streams: None,
        };
        Calibration::new(file, "example.ron", "")
    }
}
