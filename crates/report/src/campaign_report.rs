//! The text of a campaign's `report.md`: [`campaign_report`].

use std::fmt::Write as _;

use boresight_sim::record::{FALSE_BORESIGHT_ARCSEC, FALSE_ROTATION_ARCSEC};
use boresight_sim::scenario::{
    AttitudeSchedule, CameraAttitudeSource, EstimatorKind, GimbalNoise, GimbalSchedule, Scenario,
    TruthSpec,
};
use boresight_sim::summary::Summary;

use crate::paper::paper_section;
use crate::reproduction::{COMPARISON_HEADER, comparison_row, inputs_note, three_plus};
use crate::result::EstimatorResult;
use crate::section::parameters_table;
use crate::text::{fmt_k, pct, squash};

/// One figure of a campaign, as rendered (or not).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotFile {
    /// File stem: `<stem>.svg`, `<stem>.png`.
    pub stem: &'static str,
    /// What it shows.
    pub title: &'static str,
    /// How to read it, one or two sentences.
    pub how_to_read: &'static str,
    /// Whether the SVG was rendered.
    pub svg: bool,
    /// Whether the PNG was rendered.
    pub png: bool,
}

fn describe_attitude(a: &AttitudeSchedule) -> String {
    match a {
        AttitudeSchedule::Fixed {
            yaw_deg,
            pitch_deg,
            roll_deg,
        } => format!(
            "fixed: yaw {} deg, pitch {} deg, roll {} deg (A0 = Rz(roll) Ry(pitch) Rx(yaw))",
            yaw_deg.get(),
            pitch_deg.get(),
            roll_deg.get()
        ),
        AttitudeSchedule::SkyScan { roll_deg } => format!(
            "full-sky scan: the tracker boresight visits a Fibonacci lattice, one point per frame, roll {} deg",
            roll_deg.get()
        ),
        AttitudeSchedule::Random => "uniformly random attitudes, one per frame".to_owned(),
        AttitudeSchedule::Spin {
            yaw_deg,
            pitch_deg,
            roll_deg,
            rate_deg_s: (x, y, z),
        } => format!(
            "steady turn from yaw {} deg, pitch {} deg, roll {} deg at ({x}, {y}, {z}) deg/s (tracker axes)",
            yaw_deg.get(),
            pitch_deg.get(),
            roll_deg.get()
        ),
    }
}

fn describe_gimbal(g: &GimbalSchedule) -> String {
    match g {
        GimbalSchedule::Fixed {
            outer_deg,
            inner_deg,
        } => format!(
            "fixed at outer {} deg, inner {} deg",
            outer_deg.get(),
            inner_deg.get()
        ),
        GimbalSchedule::Raster {
            outer_deg,
            outer_steps,
            inner_deg,
            inner_steps,
        } => format!(
            "raster: outer {} to {} deg in {} steps, inner {} to {} deg in {} steps",
            outer_deg.min,
            outer_deg.max,
            outer_steps.get(),
            inner_deg.min,
            inner_deg.max,
            inner_steps.get()
        ),
        GimbalSchedule::SkyScan => {
            "full-sky scan: the camera boresight visits a Fibonacci lattice around the gimbal base"
                .to_owned()
        }
        GimbalSchedule::Random {
            outer_deg,
            inner_deg,
        } => format!(
            "uniformly random: outer {} to {} deg, inner {} to {} deg",
            outer_deg.min, outer_deg.max, inner_deg.min, inner_deg.max
        ),
        GimbalSchedule::Scan {
            outer_deg,
            inner_deg,
            max_rate_deg_s,
        } => format!(
            "continuous scans: outer {} to {} deg, inner {} to {} deg, at up to {} deg/s",
            outer_deg.min,
            outer_deg.max,
            inner_deg.min,
            inner_deg.max,
            max_rate_deg_s.get()
        ),
    }
}

fn describe_noise(n: &GimbalNoise) -> String {
    match n {
        GimbalNoise::None => "none".to_owned(),
        GimbalNoise::Uniform {
            outer_deg,
            inner_deg,
        } => format!(
            "unseen by the encoders: outer {} deg x U(0,1), inner {} deg x U(0,1) (means {:.3} and {:.3} deg: not removable by averaging)",
            outer_deg.get(),
            inner_deg.get(),
            0.5 * outer_deg.get(),
            0.5 * inner_deg.get(),
        ),
        GimbalNoise::Symmetric {
            outer_deg,
            inner_deg,
        } => format!(
            "unseen by the encoders: outer {} deg x U(-1,1), inner {} deg x U(-1,1) (zero mean)",
            outer_deg.get(),
            inner_deg.get()
        ),
        GimbalNoise::Gaussian {
            outer_arcsec,
            inner_arcsec,
        } => format!(
            "unseen by the encoders: Gaussian, 1-sigma outer {} arcsec, inner {} arcsec",
            outer_arcsec.get(),
            inner_arcsec.get()
        ),
    }
}

fn describe_truth(t: &TruthSpec) -> String {
    match t {
        TruthSpec::Paper {
            d_alpha_deg,
            d_beta_deg,
        } => format!(
            "the paper's constant T = R_in(d_beta) R_out(d_alpha) in the camera frame: d_alpha = {} deg, d_beta = {} deg",
            d_alpha_deg.get(),
            d_beta_deg.get()
        ),
        TruthSpec::PaperSweep {
            d_alpha_deg,
            d_beta_deg,
        } => format!(
            "the paper's T with offsets swept evenly over the frames: d_alpha {} to {} deg, d_beta {} to {} deg",
            d_alpha_deg.min, d_alpha_deg.max, d_beta_deg.min, d_beta_deg.max
        ),
        TruthSpec::Chain {
            base_arcsec,
            nonorthogonality_arcsec,
            mounting_arcsec,
            encoder_offsets_arcsec,
        } => format!(
            "the physical chain: base misalignment {base_arcsec:?} arcsec, inner-axis non-orthogonality {nonorthogonality_arcsec} arcsec, camera mounting {mounting_arcsec:?} arcsec, encoder offsets (outer, inner) {encoder_offsets_arcsec:?} arcsec"
        ),
    }
}

fn describe_source(c: &CameraAttitudeSource) -> String {
    match c {
        CameraAttitudeSource::Known { noise_arcsec: n } => format!(
            "assumed known each frame (no star identification), error 1-sigma ({}, {}, {}) arcsec",
            n.x, n.y, n.z
        ),
        CameraAttitudeSource::LostInSpace => {
            "star identification lost in space on each frame's centroids".to_owned()
        }
        CameraAttitudeSource::PriorCone { radius_deg } => format!(
            "star identification within a {} deg cone around the predicted attitude",
            radius_deg.get()
        ),
    }
}

fn estimator_name(e: &EstimatorKind) -> &'static str {
    match e {
        EstimatorKind::Paper => "the paper's (arccos/arcsin per frame, two filters, mean)",
        EstimatorKind::TwoAngle => "two-angle (atan2, weighted, robust, with roll)",
        EstimatorKind::Full => "full physical model",
    }
}

/// The text of a campaign's `report.md`: what was run, identification, every estimator that
/// ran against the injected truth, the paper's figures beside ours, and the figures in
/// `plots` (with the `warnings` met rendering them).
pub fn campaign_report(
    scenario: &Scenario,
    s: &Summary,
    plots: &[PlotFile],
    warnings: &[String],
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Campaign `{}`\n", s.name);
    if !scenario.description.is_empty() {
        let _ = writeln!(o, "{}\n", scenario.description);
    }
    if let Some(sec) = &s.paper_section {
        let _ = writeln!(
            o,
            "Reproduces section {sec} of Gao et al. 2019 (`shared/paper/METHOD.md`).\n"
        );
    }
    let _ = writeln!(o, "## What was run\n");
    let c = &scenario.camera;
    let t = &scenario.tracker_noise;
    let lines = [
        format!(
            "Frames: {}, seed {}, one frame every {} s.",
            scenario.frames.get(),
            scenario.seed,
            scenario.frame_interval_s.get()
        ),
        format!(
            "Satellite attitude: {}.",
            describe_attitude(&scenario.attitude)
        ),
        format!("Gimbal: {}.", describe_gimbal(&scenario.gimbal)),
        format!("Gimbal noise: {}.", describe_noise(&scenario.gimbal_noise)),
        format!(
            "Star tracker error, 1-sigma (x, y, roll): ({}, {}, {}) arcsec.",
            t.x, t.y, t.z
        ),
        format!(
            "Camera: {} deg field, {} x {} px, stars to V {}, centroid noise {} px, magnitude noise {}, {} % of stars dropped, {} false stars per frame.",
            c.fov_deg.get(),
            c.width_px.get(),
            c.height_px.get(),
            c.mag_limit,
            c.centroid_sigma_px.get(),
            c.mag_sigma.get(),
            100.0 * c.drop_fraction.get(),
            c.false_stars_per_frame.get()
        ),
        format!(
            "Injected misalignment: {}.",
            describe_truth(&scenario.truth)
        ),
        format!(
            "Camera attitude: {}.",
            describe_source(&scenario.camera_attitude)
        ),
        format!(
            "Estimators: {}.",
            if scenario.estimators.is_empty() {
                "none (per-frame extraction only)".to_owned()
            } else {
                scenario
                    .estimators
                    .iter()
                    .map(estimator_name)
                    .collect::<Vec<_>>()
                    .join("; ")
            }
        ),
    ];
    for l in lines {
        let _ = writeln!(o, "- {l}");
    }

    let _ = writeln!(o, "\n## Camera attitude and identification\n");
    let _ = writeln!(o, "| outcome | frames | share |\n|---|---:|---:|");
    for (name, n) in &s.status {
        let _ = writeln!(
            o,
            "| {} | {n} | {} |",
            name.replace('_', " "),
            pct(*n, s.frames)
        );
    }
    let _ = writeln!(
        o,
        "\n- Frames with a camera attitude: {} of {} ({}).",
        s.with_attitude,
        s.frames,
        pct(s.with_attitude, s.frames)
    );
    let _ = writeln!(
        o,
        "- False solutions (boresight more than {FALSE_BORESIGHT_ARCSEC} arcsec or rotation more than {FALSE_ROTATION_ARCSEC} arcsec from the truth): {}.",
        s.false_solutions
    );
    if let Some(e) = s.camera_error_rms_arcsec {
        let _ = writeln!(
            o,
            "- RMS error of the other camera attitudes: {e:.3} arcsec."
        );
    }
    let identifies = !matches!(scenario.camera_attitude, CameraAttitudeSource::Known { .. })
        || s.status.keys().any(|k| k != "known");
    if identifies {
        let _ = writeln!(
            o,
            "- Frames with 3 or more catalogue stars in view: {} ({}).\n",
            three_plus(s),
            pct(three_plus(s), s.frames)
        );
        let _ = writeln!(
            o,
            "| stars in view | frames | solved | false | solved share |\n|---:|---:|---:|---:|---:|"
        );
        for r in &s.stars_in_view {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} |",
                r.stars,
                r.frames,
                r.solved,
                r.false_solutions,
                pct(r.solved, r.frames)
            );
        }
    }

    let _ = writeln!(o, "\n## Estimates against the injected truth\n");
    if scenario.estimators.is_empty() {
        let _ = writeln!(o, "No estimator was run: per-frame extraction only.");
    } else {
        estimates_table(&mut o, s);
        if let Some(note) = crate::campaign::time_model_note(scenario) {
            let mut note = note.to_owned();
            if let Some(first) = note.get_mut(0..1) {
                first.make_ascii_uppercase();
            }
            let _ = writeln!(o, "\n{note}.");
        }
    }
    if let Some(k) = &s.sweep_max_abs_k {
        let _ = writeln!(o, "\n### Offset sweep\n");
        let _ = writeln!(
            o,
            "Largest per-frame |K| over the sweep:\n\n| extraction | max abs K1 | max abs K2 |\n|---|---|---|\n| paper (arccos T(1,1), arcsin T(3,2)) | {:.2e} | {:.2e} |\n| exact (atan2) | {:.2e} | {:.2e} |",
            k.paper.0, k.paper.1, k.exact.0, k.exact.1
        );
    }

    if let Some(sec) = s.paper_section.as_deref() {
        let _ = writeln!(o, "\n## The paper's figures beside ours\n");
        match paper_section(sec) {
            Some(p) => {
                let _ = writeln!(
                    o,
                    "Section {} ({}): {}.\n",
                    p.section,
                    if p.figure.is_empty() {
                        "no figure"
                    } else {
                        p.figure
                    },
                    p.scenario
                );
                o.push_str(COMPARISON_HEADER);
                for f in p.figures {
                    let _ = writeln!(o, "{}", comparison_row(f, s));
                }
                if !p.note.is_empty() {
                    let _ = writeln!(o, "\n{}", squash(p.note));
                }
                if let Some(n) = inputs_note(p, s) {
                    let _ = writeln!(o, "\n{n}");
                }
            }
            None => {
                let _ = writeln!(o, "The paper's table has no section {sec}.");
            }
        }
    }

    let _ = writeln!(o, "\n## Plots\n");
    for p in plots {
        let files = [(p.svg, "svg"), (p.png, "png")]
            .iter()
            .filter(|(w, _)| *w)
            .map(|(_, ext)| format!("[{ext}]({}.{ext})", p.stem))
            .collect::<Vec<_>>();
        let files = if files.is_empty() {
            "not written".to_owned()
        } else {
            files.join(", ")
        };
        let _ = writeln!(o, "- **{}** ({files}): {}", p.title, squash(p.how_to_read));
    }
    if plots.iter().all(|p| p.stem != "identification") {
        let _ = writeln!(
            o,
            "- No identification plot: the camera attitude was assumed known on every frame."
        );
    }
    for w in warnings {
        let _ = writeln!(o, "- {w}");
    }
    o
}

/// The estimates table of `report.md`.
fn estimates_table(o: &mut String, s: &Summary) {
    if s.paper.is_some() || s.two_angle.is_some() {
        paper_angles_table(o, s);
    }
    let results = EstimatorResult::from_summary(s);
    if results.is_empty() {
        let _ = writeln!(o, "\nNo estimator ran to completion.");
    } else {
        let _ = writeln!(
            o,
            "\n### Every estimator that ran\n\nArcseconds; 1-sigma: for the paper's estimator the \
             standard error of the mean, for the others the formal sigma of the fit; z = \
             (estimate - injected) / 1-sigma.\n"
        );
        for r in &results {
            let _ = write!(
                o,
                "**{}**: {} frames used, {} down-weighted",
                r.estimator.title(),
                r.frames_used,
                r.down_weighted
            );
            if let (crate::result::Estimator::Full, Some(f)) = (r.estimator, &s.full) {
                let _ = write!(
                    o,
                    "; rank {} of {}; RMS residual (x, y, roll) {:.3}, {:.3}, {:.3} arcsec",
                    f.rank,
                    f.estimate_arcsec.len(),
                    f.rms_residual_arcsec[0],
                    f.rms_residual_arcsec[1],
                    f.rms_residual_arcsec[2]
                );
            }
            if let Some(z) = r.max_abs_z() {
                let _ = write!(o, "; largest |z| {z:.2}");
            }
            let _ = writeln!(o, ".\n");
            parameters_table(o, r);
            o.push('\n');
        }
    }
    for e in &s.estimator_errors {
        let _ = writeln!(o, "\n- Estimator failed: {e}");
    }
    if s.rows_not_observations > 0 {
        let _ = writeln!(
            o,
            "\n- {} rows of `frames.csv` are not calibration observations (their numbers are \
             not an attitude or an angle) and the estimators ran without them; first: {}.",
            s.rows_not_observations,
            s.first_row_not_observation.as_deref().unwrap_or("-")
        );
    }
}

/// The paper's angles, degrees, of the paper's and the two-angle estimators, with K.
fn paper_angles_table(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "Uncertainties are 1-sigma: for the paper's estimator the standard error of the mean, for the two-angle estimator its formal sigma.\n"
    );
    let _ = writeln!(
        o,
        "| | d_alpha (deg) | d_beta (deg) | roll (arcsec) | K1 (signed) | K2 (signed) | frames used |\n|---|---|---|---|---|---|---|"
    );
    if let Some((a, b)) = s.injected_deg {
        let _ = writeln!(o, "| injected | {a:.6} | {b:.6} | - | | | |");
    }
    if let Some(p) = &s.paper {
        let _ = writeln!(
            o,
            "| paper's estimator | {:.6} ± {:.1e} | {:.6} ± {:.1e} | - | {} | {} | {} kept ({} dropped by the 3 deg filter, {} by the second) |",
            p.d_alpha_deg,
            p.standard_error1_deg,
            p.d_beta_deg,
            p.standard_error2_deg,
            p.k1_signed.map_or("-".into(), fmt_k),
            p.k2_signed.map_or("-".into(), fmt_k),
            p.kept,
            p.dropped_first,
            p.dropped_second
        );
    }
    if let Some(t) = &s.two_angle {
        let _ = writeln!(
            o,
            "| two-angle estimator | {:.6} ± {:.1e} | {:.6} ± {:.1e} | {:.2} ± {:.2} | {} | {} | {} ({} down-weighted) |",
            t.d_alpha_deg,
            t.sigma_arcsec[0] / 3600.0,
            t.d_beta_deg,
            t.sigma_arcsec[1] / 3600.0,
            t.roll_arcsec,
            t.sigma_arcsec[2],
            t.k1_signed.map_or("-".into(), fmt_k),
            t.k2_signed.map_or("-".into(), fmt_k),
            t.frames_used,
            t.down_weighted
        );
    }
    if let Some(p) = &s.paper {
        let _ = writeln!(
            o,
            "\nSpread of the kept per-frame values (the paper's sigma1, sigma2): {:.6} deg, {:.6} deg.",
            p.sigma1_deg, p.sigma2_deg
        );
    }
}
