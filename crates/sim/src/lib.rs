//! Campaigns: scenario files, seeded truth generation, and the per-frame pipeline.
//!
//! # Primer
//!
//! A [`scenario::Scenario`] (read from RON) says what to simulate: attitude and gimbal
//! schedules, noise, the camera, the injected misalignment, how the camera attitude is
//! obtained, the estimators, the number of frames and the seed. [`truth::frame_truth`] turns
//! (scenario, frame index) into the truth and sensor readings of that frame, drawing only from
//! [`truth::frame_rng`]`(seed, index)`, so a frame is the same whatever thread runs it.
//! [`export::export`] turns a campaign's frame records into telemetry (the formats of
//! `boresight-telemetry`) and its truth.

#![deny(missing_docs)]

pub mod export;
pub mod pipeline;
pub mod record;
pub mod scenario;
pub mod sky;
pub mod summary;
pub mod truth;

/// The bundled presets, `(file name, RON text)`: one per section of the paper, and `beyond`.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper-3.1.1.ron",
        include_str!("../presets/paper-3.1.1.ron"),
    ),
    (
        "paper-3.1.2.ron",
        include_str!("../presets/paper-3.1.2.ron"),
    ),
    (
        "paper-3.1.3.ron",
        include_str!("../presets/paper-3.1.3.ron"),
    ),
    ("paper-3.2.ron", include_str!("../presets/paper-3.2.ron")),
    (
        "paper-3.3.1.ron",
        include_str!("../presets/paper-3.3.1.ron"),
    ),
    (
        "paper-3.3.2.ron",
        include_str!("../presets/paper-3.3.2.ron"),
    ),
    ("beyond.ron", include_str!("../presets/beyond.ron")),
];

#[cfg(test)]
mod tests {
    #[test]
    fn every_preset_parses() {
        for (file, text) in super::PRESETS {
            let s = super::scenario::Scenario::parse(text, file).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(format!("{}.ron", s.name.as_str()), *file);
        }
    }
}
