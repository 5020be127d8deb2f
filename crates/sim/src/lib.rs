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
mod locate;
pub mod monte_carlo;
pub mod pipeline;
pub mod record;
pub mod scenario;
pub mod sky;
pub mod summary;
pub mod timed;
pub mod truth;

/// The bundled presets, `(file name, RON text)`: one per section of the paper, `beyond`, and
/// `beyond-time` (sensor streams in time, `docs/simulation.md`).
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
    (
        "beyond-time.ron",
        include_str!("../presets/beyond-time.ron"),
    ),
];

/// The RON text of the preset called `name`, with or without `.ron` (`paper-3.3.1`,
/// `beyond.ron`); `None` when no preset has that name.
pub fn preset(name: &str) -> Option<&'static str> {
    let file = name.strip_suffix(".ron").unwrap_or(name);
    PRESETS
        .iter()
        .find(|(f, _)| f.strip_suffix(".ron") == Some(file))
        .map(|(_, text)| *text)
}

/// The preset names without `.ron`, in the order of [`PRESETS`].
pub fn preset_names() -> impl Iterator<Item = &'static str> {
    PRESETS
        .iter()
        .map(|(f, _)| f.strip_suffix(".ron").unwrap_or(f))
}

/// A preset's one-line description: the first sentence of the comment at the top of its text
/// (`The paper's 3.1.1: the gimbal scans the full sky, ...`), cut at a word boundary to at most
/// 100 characters (ending in `...` when cut).
pub fn preset_description(text: &str) -> String {
    let comment: Vec<&str> = text
        .lines()
        .map_while(|l| l.trim_start().strip_prefix("//"))
        .map(str::trim)
        .collect();
    let joined = comment.join(" ");
    // The first sentence: up to ". " or the end of the comment.
    let sentence = joined
        .find(". ")
        .map_or(joined.as_str(), |end| &joined[..end]);
    let sentence = sentence.trim_end_matches('.');
    if sentence.chars().count() <= 100 {
        return sentence.to_owned();
    }
    let mut cut = String::new();
    for word in sentence.split(' ') {
        if cut.chars().count() + word.chars().count() + 1 > 97 {
            break;
        }
        if !cut.is_empty() {
            cut.push(' ');
        }
        cut.push_str(word);
    }
    cut.push_str("...");
    cut
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_preset_parses() {
        for (file, text) in super::PRESETS {
            let s = super::scenario::Scenario::parse(text, file).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(format!("{}.ron", s.name.as_str()), *file);
        }
    }

    #[test]
    fn presets_are_found_by_name_with_or_without_the_extension() {
        for (file, text) in super::PRESETS {
            let name = file.strip_suffix(".ron").unwrap();
            assert_eq!(super::preset(name), Some(*text));
            assert_eq!(super::preset(file), Some(*text));
            let d = super::preset_description(text);
            assert!(!d.is_empty() && d.chars().count() <= 100, "{file}: {d:?}");
        }
        assert_eq!(super::preset_names().count(), super::PRESETS.len());
        for unknown in ["", ".ron", "paper", "beyond.ron.ron", "presets/beyond.ron"] {
            assert_eq!(super::preset(unknown), None, "{unknown}");
        }
    }
}
