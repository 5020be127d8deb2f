//! The streamed inputs: spilled to files or counts only, they give the slice functions'
//! results; an invalid observation is refused without spoiling the input; no reweighting.

use super::*;

/// More frames than three chunks, 5 % gross errors and 10 % without a camera, through inputs
/// that spill to files at their first chunk and take their medians by histogram passes: the
/// same estimates, bit for bit, as in memory (the same sums in the same order, the same
/// median elements).
#[test]
fn spilled_inputs_give_the_in_memory_estimates_bit_for_bit() {
    let s = Scenario {
        frames: 3 * crate::store::CHUNK + 1234,
        outliers: 0.05,
        no_solution: 0.1,
        ..Scenario::issue(chain_truth())
    };
    let (frames, gross) = simulate(&s, 2026);
    let dir = tempfile::tempdir().unwrap();
    // 1 byte: the smallest budget, one chunk of records and of median keys.
    let spill = Storage::spill_above(1, Some(dir.path().to_path_buf()));

    let mut full = FullModelInput::new(&s.mounts, &spill);
    let mut two = TwoAngleInput::new(&s.mounts, &spill);
    let mut paper = PaperInput::new(&s.mounts, &spill);
    for o in &frames {
        full.push(o).unwrap();
        two.push(o).unwrap();
        paper.push(o).unwrap();
    }
    assert_eq!(full.len(), frames.len());
    let spilled_full = full
        .fit(&FullModelParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_full = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    assert_eq!(spilled_full, memory_full);
    assert!(memory_full.frames_down_weighted >= gross.len());
    let spilled_two = two
        .estimate(&TwoAngleParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_two = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    assert_eq!(spilled_two, memory_two);
    let spilled_paper = paper
        .estimate(&PaperParams::default(), PerFrame::Keep)
        .unwrap();
    let memory_paper = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    assert_eq!(spilled_paper, memory_paper);
    // Nothing left behind: the spill files have no name.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// Counts only: the same numbers, the lists empty, the counts those of the lists.
#[test]
fn counts_only_give_the_same_numbers_without_the_lists() {
    let s = Scenario {
        frames: 2000,
        outliers: 0.05,
        no_solution: 0.1,
        ..Scenario::issue(chain_truth())
    };
    let (frames, _) = simulate(&s, 7);
    let storage = Storage::memory();
    let (mut full, mut two, mut paper) = (
        FullModelInput::new(&s.mounts, &storage),
        TwoAngleInput::new(&s.mounts, &storage),
        PaperInput::new(&s.mounts, &storage),
    );
    for o in &frames {
        full.push(o).unwrap();
        two.push(o).unwrap();
        paper.push(o).unwrap();
    }
    let kept = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let counted = full
        .fit(&FullModelParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.residuals.is_empty() && counted.down_weighted.is_empty());
    assert!(counted.frames_without_camera.is_empty());
    assert_eq!(counted.frames_down_weighted, kept.down_weighted.len());
    assert_eq!(
        kept.frames_total - kept.frames_with_camera,
        kept.frames_without_camera.len()
    );
    assert_eq!(counted.frames_with_camera, kept.residuals.len());
    assert_eq!(
        FullModelFit {
            residuals: kept.residuals.clone(),
            down_weighted: kept.down_weighted.clone(),
            frames_without_camera: kept.frames_without_camera.clone(),
            ..counted
        },
        kept
    );

    let kept = two_angle_estimate(&s.mounts, &frames, &TwoAngleParams::default()).unwrap();
    let counted = two
        .estimate(&TwoAngleParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.down_weighted.is_empty());
    assert_eq!(counted.frames_down_weighted, kept.down_weighted.len());
    assert!(kept.frames_down_weighted > 0);
    assert_eq!(
        TwoAngleEstimate {
            down_weighted: kept.down_weighted.clone(),
            ..counted
        },
        kept
    );

    let kept = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
    let counted = paper
        .estimate(&PaperParams::default(), PerFrame::CountOnly)
        .unwrap();
    assert!(counted.per_frame.is_empty());
    assert_eq!(
        kept.per_frame.len(),
        kept.frames_total - kept.frames_without_camera
    );
    assert_eq!(
        PaperEstimate {
            per_frame: kept.per_frame.clone(),
            ..counted
        },
        kept
    );
}

/// An invalid observation pushed into an input is refused with its index, and the input
/// takes the next one as if the bad one had not been given.
#[test]
fn an_input_refuses_an_invalid_observation_and_stays_usable() {
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&s, 3);
    let mut full = FullModelInput::new(&s.mounts, &Storage::memory());
    let mut bad = frames[0];
    bad.time_s = f64::NAN;
    for o in &frames[..10] {
        full.push(o).unwrap();
    }
    match full.push(&bad) {
        Err(CalibError::InvalidObservation { index, field, .. }) => {
            assert_eq!((index, field), (10, "time_s"));
        }
        other => panic!("expected an invalid observation, got {other:?}"),
    }
    for o in &frames[10..] {
        full.push(o).unwrap();
    }
    let fit = full
        .fit(&FullModelParams::default(), PerFrame::Keep)
        .unwrap();
    let direct = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    assert_eq!(fit, direct);
}

/// `reweight_iterations: 0` means no robust weights at all: every frame at weight 1, gross
/// errors included (and therefore a biased answer), as documented.
#[test]
fn no_reweighting_keeps_every_frame_at_full_weight() {
    let s = Scenario {
        outliers: 0.05,
        ..Scenario::issue(chain_truth())
    };
    let (frames, gross) = simulate(&s, 99);
    assert!(!gross.is_empty());
    let params = FullModelParams {
        reweight_iterations: 0,
        ..FullModelParams::default()
    };
    let fit = fit_full_model(&s.mounts, &frames, &params).unwrap();
    assert_eq!(fit.frames_down_weighted, 0);
    assert!(fit.residuals.iter().all(|r| r.weight == 1.0));
    assert_eq!(fit.frames_used, frames.len());
    // The gross errors pull the unweighted fit, and the noise components grow to take them:
    // the sensors' factors far above 1 (the variance factor is then near 1 by construction).
    let c = fit.noise.components;
    assert!(
        c.camera_factor.max(c.tracker_factor) > 100.0,
        "{c:?}, variance factor {}",
        fit.variance_factor
    );
    let two = two_angle_estimate(
        &s.mounts,
        &frames,
        &TwoAngleParams {
            reweight_iterations: 0,
            ..TwoAngleParams::default()
        },
    )
    .unwrap();
    assert_eq!(two.frames_down_weighted, 0);
    assert_eq!(two.frames_used, frames.len());
    let c = two.noise.components;
    assert!(
        c.camera_factor.max(c.tracker_factor) > 100.0,
        "{c:?}, variance factor {}",
        two.variance_factor
    );
}
