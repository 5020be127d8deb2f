//! The summary builder against the rows it was fed: counts, the estimators' inputs, the
//! spilled and in-memory ways, the sweep's K.

use super::*;

use boresight_calib::{Observation, PaperParams};
use boresight_frames::DEG_PER_RAD;

use crate::pipeline::Campaign;
use crate::record::CameraStatus;
use crate::scenario::FrameCount;

fn preset(name: &str, frames: u64) -> Scenario {
    let text = crate::preset(name).unwrap();
    let mut s = Scenario::parse(text, name).unwrap();
    s.frames = FrameCount::new(frames).unwrap();
    s
}

/// Rows of a known-attitude campaign (no sky needed), with a synthetic identification
/// outcome: frame i has i % 7 stars, fewer than 3 are not solved, every 11th solved frame
/// is 100 arcsec off (false); frames 5 and 17 carry a tracker quaternion of zeros and
/// frame 23 a NaN encoder angle (not observations).
fn rows(scenario: &Scenario) -> Vec<FrameRecord> {
    let c = Campaign::new(scenario.clone(), None).unwrap();
    let mut scratch = c.scratch().unwrap();
    (0..scenario.frames.get())
        .map(|i| {
            let mut r = c.run_frame(i, &mut scratch);
            r.stars_in_view = (i % 7) as u32;
            if r.stars_in_view < 3 {
                r.status = CameraStatus::TooFewStars;
                r.camera_qw = None;
            } else {
                r.status = CameraStatus::Solved;
                if i % 11 == 3 {
                    r.camera_boresight_error_arcsec = Some(100.0);
                }
            }
            if i == 5 || i == 17 {
                (r.tracker_qw, r.tracker_qx, r.tracker_qy, r.tracker_qz) = (0.0, 0.0, 0.0, 0.0);
            }
            if i == 23 {
                r.outer_deg = f64::NAN;
            }
            r
        })
        .collect()
}

#[test]
fn the_builder_counts_every_row_and_runs_the_estimators_on_the_valid_ones() {
    let scenario = preset("paper-3.1.1", 250);
    let records = rows(&scenario);
    let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
    let s = Summary::compute(&scenario, &mounts, &records);
    // Counts, recomputed directly from the rows.
    assert_eq!(s.frames, 250);
    assert_eq!(s.status.values().sum::<u64>(), 250);
    let solved = records.iter().filter(|r| r.status.has_attitude()).count() as u64;
    assert_eq!(s.with_attitude, solved);
    let wrong = records.iter().filter(|r| r.is_false_solution()).count() as u64;
    assert!(wrong > 0);
    assert_eq!(s.false_solutions, wrong);
    for row in &s.stars_in_view {
        let n = records
            .iter()
            .filter(|r| r.stars_in_view == row.stars)
            .count() as u64;
        assert_eq!(row.frames, n, "{} stars", row.stars);
    }
    // The three bad rows are counted, the first named, never dropped silently.
    assert_eq!(s.rows_not_observations, 3);
    let first = s.first_row_not_observation.as_deref().unwrap();
    assert!(
        first.starts_with("frame 5: tracker_qw..tracker_qz"),
        "{first}"
    );
    // The estimator saw exactly the other rows: the same estimate as on them directly
    // (bit for bit: the same observations in the same order).
    let tracker_cov = tracker_covariance(&scenario);
    let valid: Vec<Observation> = records
        .iter()
        .filter_map(|r| observation(r, &tracker_cov).ok())
        .collect();
    assert_eq!(valid.len(), 247);
    let direct = boresight_calib::paper_estimate(&mounts, &valid, &PaperParams::default()).unwrap();
    let paper = s.paper.unwrap();
    assert_eq!(paper.d_alpha_deg, direct.misalignment.d_alpha * DEG_PER_RAD);
    assert_eq!(paper.d_beta_deg, direct.misalignment.d_beta * DEG_PER_RAD);
    assert_eq!(paper.kept, direct.kept as u64);
}

/// The campaign's way (inputs that spill to files, here at their first chunk of 4,096
/// frames, medians by histogram passes) gives the summary of the in-memory way exactly:
/// 10,000 rows, the three estimators, and rows that are not observations.
#[test]
fn a_builder_that_spills_gives_the_in_memory_summary_exactly() {
    let scenario = preset("paper-3.1.1", 10_000);
    let records = rows(&scenario);
    let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
    let in_memory = Summary::compute(&scenario, &mounts, &records);
    let mut builder = SummaryBuilder::new(&scenario, &mounts, &Storage::spill_above(1, None));
    for r in &records {
        builder.push(r);
    }
    let spilled = builder.finish(&scenario);
    assert_eq!(spilled, in_memory);
    // All three ran: the comparison is not of three empty answers.
    assert!(in_memory.paper.is_some() && in_memory.two_angle.is_some());
    assert!(in_memory.full.is_some(), "{:?}", in_memory.estimator_errors);
}

#[test]
fn the_sweep_k_is_the_largest_over_the_rows() {
    let scenario = preset("paper-3.1.3", 120);
    let c = Campaign::new(scenario.clone(), None).unwrap();
    let mut scratch = c.scratch().unwrap();
    let records: Vec<FrameRecord> = (0..120).map(|i| c.run_frame(i, &mut scratch)).collect();
    let mounts = crate::truth::mounts(&scenario.mounts).unwrap();
    let k = Summary::compute(&scenario, &mounts, &records)
        .sweep_max_abs_k
        .unwrap();
    // Exactly (a maximum of the same numbers): recomputed over the rows directly.
    let largest = |value: fn(&FrameRecord) -> Option<f64>,
                   truth: fn(&FrameRecord) -> Option<f64>| {
        records
            .iter()
            .filter_map(|r| {
                let t = truth(r)?;
                Some(((value(r)? - t) / t).abs())
            })
            .fold(0.0, f64::max)
    };
    assert_eq!(
        k.paper.0,
        largest(|r| r.paper_d_alpha_deg, |r| r.injected_d_alpha_deg)
    );
    assert_eq!(
        k.paper.1,
        largest(|r| r.paper_d_beta_deg, |r| r.injected_d_beta_deg)
    );
    assert_eq!(
        k.exact.0,
        largest(|r| r.exact_d_alpha_deg, |r| r.injected_d_alpha_deg)
    );
    assert_eq!(
        k.exact.1,
        largest(|r| r.exact_d_beta_deg, |r| r.injected_d_beta_deg)
    );
    assert!(k.paper.0 > 0.0);
}
