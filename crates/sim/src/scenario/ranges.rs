//! The valid range of every scenario value that its type does not bound, checked when a
//! scenario is read ([`Scenario::parse`]) and before a campaign starts: a value outside its range
//! is a [`ScenarioError`] naming the field, the range and the value, at the line where the field
//! is written. The ranges keep every frame's work and memory bounded (a
//! `false_stars_per_frame` of 1e9 would draw a billion false stars per frame) and refuse values
//! that cannot be meant (a NaN misalignment, an epoch of 1e9, a field of view of 1e-300 deg).
//!
//! | field | range |
//! |---|---|
//! | `frame_interval_s` | 0 to 10^6 s |
//! | `epoch_year` | 1000 to 3000 (decimal Julian years) |
//! | `tracker_noise`, `camera_attitude: Known(noise_arcsec)`, gimbal noise `*_arcsec` | 0 to 648,000 arcsec |
//! | gimbal noise `*_deg` | 0 to 10 degrees |
//! | `camera.fov_deg` | 0.1 to 120 degrees (120 excluded: the identification's widest field) |
//! | `camera.width_px`, `camera.height_px` | 1 to 16,384 (the image decoder's largest side) |
//! | `camera.mag_limit` | -2 to 20 |
//! | `camera.centroid_sigma_px` | 0 to 100 px |
//! | `camera.mag_sigma` | 0 to 10 mag |
//! | `camera.drop_fraction` | 0 to 1 |
//! | `camera.false_stars_per_frame` | 0 to 10,000 |
//! | `truth: Chain(..)` values | finite, within +-648,000 arcsec (180 degrees) |
//! | `camera_attitude: PriorCone(radius_deg)` | above 0, at most 180 degrees |
//! | `attitude: Spin(rate_deg_s)` | each within +-10 deg/s |
//! | `gimbal: Scan(max_rate_deg_s)` | at most 60 deg/s |
//! | `time.tracker.rate_hz`, `time.encoders.rate_hz`, `time.velocity.rate_hz` | above 0, at most 10,000 Hz |
//! | `time.tracker.latency_s`, `time.camera.latency_s` | within +-10 s |
//! | `time.tracker.fov_deg` | 1 to 120 degrees (120 excluded) |
//! | `time.orbit.altitude_km` | 100 to 10^6 km |
//! | `time.breathing` amplitudes | within +-3,600 arcsec |
//!
//! With a time section, also (each an error naming the field): `frame_interval_s` above 0 and
//! `time.camera.exposure_s` below it; `time.margin_s` at least 4 samples of every stream (the
//! interpolation needs samples on both sides of the first and last exposure); at most 10^9
//! samples in a stream; the attitude `Fixed` or `Spin` and the gimbal `Fixed` or `Scan`
//! (continuous motion, not jumps); `time.breathing` harmonics 1 or 2, and only with an orbit.

use super::{
    AttitudeSchedule, AxisSigmas, CameraAttitudeSource, GimbalNoise, GimbalSchedule, Scenario,
    ScenarioError, TruthSpec,
};

/// Half a turn in arcseconds: the largest small-angle value a scenario may give.
const HALF_TURN_ARCSEC: f64 = 648_000.0;

/// One value with its field path (outermost first) and its range.
struct Check {
    path: &'static [&'static str],
    value: f64,
    min: f64,
    max: f64,
    /// Whether `max` itself is excluded.
    max_open: bool,
    /// Whether `min` itself is excluded.
    min_open: bool,
}

impl Check {
    fn closed(path: &'static [&'static str], value: f64, min: f64, max: f64) -> Self {
        Self {
            path,
            value,
            min,
            max,
            max_open: false,
            min_open: false,
        }
    }

    fn holds(&self) -> bool {
        let above = if self.min_open {
            self.value > self.min
        } else {
            self.value >= self.min
        };
        let below = if self.max_open {
            self.value < self.max
        } else {
            self.value <= self.max
        };
        self.value.is_finite() && above && below
    }

    fn expected(&self) -> String {
        format!(
            "a finite number in {}{}, {}{}",
            if self.min_open { "(" } else { "[" },
            self.min,
            self.max,
            if self.max_open { ")" } else { "]" }
        )
    }
}

fn sigmas(path: &'static [&'static str], s: &AxisSigmas, out: &mut Vec<Check>) {
    for v in [s.x, s.y, s.z] {
        out.push(Check::closed(path, v, 0.0, HALF_TURN_ARCSEC));
    }
}

/// Every bounded value of `s`.
fn checks(s: &Scenario) -> Vec<Check> {
    let mut out = vec![
        Check::closed(&["frame_interval_s"], s.frame_interval_s.get(), 0.0, 1e6),
        Check::closed(&["epoch_year"], s.epoch_year, 1000.0, 3000.0),
    ];
    sigmas(&["tracker_noise"], &s.tracker_noise, &mut out);
    match s.gimbal_noise {
        GimbalNoise::None => {}
        GimbalNoise::Uniform {
            outer_deg,
            inner_deg,
        }
        | GimbalNoise::Symmetric {
            outer_deg,
            inner_deg,
        } => {
            out.push(Check::closed(
                &["gimbal_noise", "outer_deg"],
                outer_deg.get(),
                0.0,
                10.0,
            ));
            out.push(Check::closed(
                &["gimbal_noise", "inner_deg"],
                inner_deg.get(),
                0.0,
                10.0,
            ));
        }
        GimbalNoise::Gaussian {
            outer_arcsec,
            inner_arcsec,
        } => {
            let (o, i) = (outer_arcsec.get(), inner_arcsec.get());
            out.push(Check::closed(
                &["gimbal_noise", "outer_arcsec"],
                o,
                0.0,
                HALF_TURN_ARCSEC,
            ));
            out.push(Check::closed(
                &["gimbal_noise", "inner_arcsec"],
                i,
                0.0,
                HALF_TURN_ARCSEC,
            ));
        }
    }
    let c = &s.camera;
    out.push(Check {
        max_open: true,
        ..Check::closed(&["camera", "fov_deg"], c.fov_deg.get(), 0.1, 120.0)
    });
    let side = f64::from(boresight_detector::MAX_IMAGE_SIDE_PX);
    out.push(Check::closed(
        &["camera", "width_px"],
        c.width_px.get() as f64,
        1.0,
        side,
    ));
    out.push(Check::closed(
        &["camera", "height_px"],
        c.height_px.get() as f64,
        1.0,
        side,
    ));
    out.push(Check::closed(
        &["camera", "mag_limit"],
        c.mag_limit,
        -2.0,
        20.0,
    ));
    let sigma = c.centroid_sigma_px.get();
    out.push(Check::closed(
        &["camera", "centroid_sigma_px"],
        sigma,
        0.0,
        100.0,
    ));
    out.push(Check::closed(
        &["camera", "mag_sigma"],
        c.mag_sigma.get(),
        0.0,
        10.0,
    ));
    out.push(Check::closed(
        &["camera", "drop_fraction"],
        c.drop_fraction.get(),
        0.0,
        1.0,
    ));
    let false_stars = c.false_stars_per_frame.get();
    out.push(Check::closed(
        &["camera", "false_stars_per_frame"],
        false_stars,
        0.0,
        1e4,
    ));
    if let TruthSpec::Chain {
        base_arcsec: b,
        nonorthogonality_arcsec: n,
        mounting_arcsec: m,
        encoder_offsets_arcsec: e,
    } = s.truth
    {
        let h = HALF_TURN_ARCSEC;
        for v in [b.0, b.1, b.2] {
            out.push(Check::closed(&["truth", "base_arcsec"], v, -h, h));
        }
        out.push(Check::closed(
            &["truth", "nonorthogonality_arcsec"],
            n,
            -h,
            h,
        ));
        for v in [m.0, m.1, m.2] {
            out.push(Check::closed(&["truth", "mounting_arcsec"], v, -h, h));
        }
        for v in [e.0, e.1] {
            out.push(Check::closed(
                &["truth", "encoder_offsets_arcsec"],
                v,
                -h,
                h,
            ));
        }
    }
    match &s.camera_attitude {
        CameraAttitudeSource::Known { noise_arcsec } => {
            sigmas(&["camera_attitude", "noise_arcsec"], noise_arcsec, &mut out);
        }
        CameraAttitudeSource::PriorCone { radius_deg } => out.push(Check {
            min_open: true,
            ..Check::closed(
                &["camera_attitude", "radius_deg"],
                radius_deg.get(),
                0.0,
                180.0,
            )
        }),
        CameraAttitudeSource::LostInSpace => {}
    }
    if let AttitudeSchedule::Spin { rate_deg_s: r, .. } = s.attitude {
        for v in [r.0, r.1, r.2] {
            out.push(Check::closed(&["attitude", "rate_deg_s"], v, -10.0, 10.0));
        }
    }
    if let GimbalSchedule::Scan { max_rate_deg_s, .. } = s.gimbal {
        out.push(Check::closed(
            &["gimbal", "max_rate_deg_s"],
            max_rate_deg_s.get(),
            0.0,
            60.0,
        ));
    }
    if let Some(t) = &s.time {
        let rate = |path, v: f64| Check {
            min_open: true,
            ..Check::closed(path, v, 0.0, 1e4)
        };
        out.push(rate(
            &["time", "tracker", "rate_hz"],
            t.tracker.rate_hz.get(),
        ));
        out.push(rate(
            &["time", "encoders", "rate_hz"],
            t.encoders.rate_hz.get(),
        ));
        if let Some(v) = &t.velocity {
            out.push(rate(&["time", "velocity", "rate_hz"], v.rate_hz.get()));
        }
        out.push(Check::closed(
            &["time", "tracker", "latency_s"],
            t.tracker.latency_s,
            -10.0,
            10.0,
        ));
        out.push(Check::closed(
            &["time", "camera", "latency_s"],
            t.camera.latency_s,
            -10.0,
            10.0,
        ));
        out.push(Check {
            max_open: true,
            ..Check::closed(
                &["time", "tracker", "fov_deg"],
                t.tracker.fov_deg.get(),
                1.0,
                120.0,
            )
        });
        if let Some(o) = &t.orbit {
            out.push(Check::closed(
                &["time", "orbit", "altitude_km"],
                o.altitude_km.get(),
                100.0,
                1e6,
            ));
        }
        for b in &t.breathing {
            let (c, d) = (b.cos_arcsec, b.sin_arcsec);
            for v in [c.0, c.1, c.2, d.0, d.1, d.2] {
                out.push(Check::closed(&["time", "breathing"], v, -3600.0, 3600.0));
            }
        }
    }
    out
}

/// The first rule of a time section (the module's list) that `s` breaks: the field's path and
/// what is wrong.
fn time_problem(s: &Scenario) -> Option<(&'static [&'static str], String)> {
    let t = s.time.as_ref()?;
    let interval = s.frame_interval_s.get();
    if interval <= 0.0 {
        return Some((
            &["frame_interval_s"],
            "expected a time between exposures above 0 with a time section, found 0".into(),
        ));
    }
    let exposure = t.camera.exposure_s.get();
    if exposure >= interval {
        return Some((
            &["time", "camera", "exposure_s"],
            format!(
                "expected an exposure shorter than frame_interval_s {interval} s, found {exposure}"
            ),
        ));
    }
    const TRACKER: &[&str] = &["time", "tracker"];
    const ENCODERS: &[&str] = &["time", "encoders"];
    const VELOCITY: &[&str] = &["time", "velocity"];
    let mut streams = vec![
        (TRACKER, t.tracker.rate_hz.get()),
        (ENCODERS, t.encoders.rate_hz.get()),
    ];
    if let Some(v) = &t.velocity {
        streams.push((VELOCITY, v.rate_hz.get()));
    }
    let margin = t.margin_s.get();
    let span = 2.0 * margin + interval * (s.frames.get() - 1) as f64;
    for (path, rate) in streams {
        let name = path[1];
        if margin * rate < 4.0 {
            return Some((
                &["time", "margin_s"],
                format!(
                    "expected at least 4 samples of the {name} stream ({} s at {rate} Hz), found {margin} s",
                    4.0 / rate
                ),
            ));
        }
        if span * rate > 1e9 {
            return Some((
                path,
                format!(
                    "expected at most 10^9 samples, found {:.3e} ({span} s at {rate} Hz)",
                    span * rate
                ),
            ));
        }
    }
    if !matches!(
        s.attitude,
        AttitudeSchedule::Fixed { .. } | AttitudeSchedule::Spin { .. }
    ) {
        return Some((
            &["attitude"],
            "expected Fixed or Spin with a time section (continuous motion, not one attitude              per frame)"
                .into(),
        ));
    }
    if !matches!(
        s.gimbal,
        GimbalSchedule::Fixed { .. } | GimbalSchedule::Scan { .. }
    ) {
        return Some((
            &["gimbal"],
            "expected Fixed or Scan with a time section (continuous scans, not jumps)".into(),
        ));
    }
    if let Some(b) = t.breathing.iter().find(|b| !(1..=2).contains(&b.harmonic)) {
        return Some((
            &["time", "breathing", "harmonic"],
            format!("expected harmonic 1 or 2, found {}", b.harmonic),
        ));
    }
    if !t.breathing.is_empty() && t.orbit.is_none() {
        return Some((
            &["time", "breathing"],
            "breathing follows the orbit phase: give time.orbit".into(),
        ));
    }
    None
}

/// The 1-based line and column of the field `path` in `text` (`crate::locate`); `(1, 1)`
/// when not written (a default).
fn locate(text: &str, path: &[&str]) -> (usize, usize) {
    crate::locate::locate_path(text, path).unwrap_or((1, 1))
}

impl Scenario {
    /// Checks every value against its range (the module's table); `text` (the file the
    /// scenario was read from, or empty) locates the field in errors.
    pub fn check_ranges(&self, text: &str, source_name: &str) -> Result<(), ScenarioError> {
        match checks(self).into_iter().find(|c| !c.holds()) {
            None => match time_problem(self) {
                None => Ok(()),
                Some((path, message)) => {
                    let (line, column) = locate(text, path);
                    Err(ScenarioError {
                        source_name: source_name.to_owned(),
                        line,
                        column,
                        message: format!("field `{}`: {message}", path.join(".")),
                    })
                }
            },
            Some(c) => {
                let (line, column) = locate(text, c.path);
                Err(ScenarioError {
                    source_name: source_name.to_owned(),
                    line,
                    column,
                    message: format!(
                        "field `{}`: expected {}, found {}",
                        c.path.join("."),
                        c.expected(),
                        c.value
                    ),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"(
    name: "t",
    frames: 10,
    seed: 1,
    attitude: Random,
    gimbal: Fixed(outer_deg: 0.0, inner_deg: 0.0),
    camera: (fov_deg: 5.0, width_px: 1024, height_px: 1024, mag_limit: 6.5, centroid_sigma_px: 0.1, false_stars_per_frame: 0.0),
    truth: Chain(base_arcsec: (1.0, 2.0, 3.0), nonorthogonality_arcsec: 4.0, mounting_arcsec: (5.0, 6.0, 7.0), encoder_offsets_arcsec: (8.0, 9.0)),
    camera_attitude: LostInSpace,
    epoch_year: 2025.0,
)"#;

    #[track_caller]
    fn refused(from: &str, to: &str, field: &str, line: usize) {
        let text = MINIMAL.replacen(from, to, 1);
        assert_ne!(text, MINIMAL, "{from}");
        let e = Scenario::parse(&text, "s.ron").unwrap_err();
        assert!(e.message.contains(&format!("field `{field}`")), "{e}");
        assert!(e.message.contains("expected"), "{e}");
        assert_eq!(e.line, line, "{e}");
    }

    #[test]
    fn the_issue_values_are_refused_naming_field_and_range() {
        Scenario::parse(MINIMAL, "s.ron").unwrap_or_else(|e| panic!("{e}"));
        refused(
            "false_stars_per_frame: 0.0",
            "false_stars_per_frame: 1e9",
            "camera.false_stars_per_frame",
            7,
        );
        refused(
            "base_arcsec: (1.0",
            "base_arcsec: (NaN",
            "truth.base_arcsec",
            8,
        );
        refused(
            "encoder_offsets_arcsec: (8.0",
            "encoder_offsets_arcsec: (1e300",
            "truth.encoder_offsets_arcsec",
            8,
        );
        refused("epoch_year: 2025.0", "epoch_year: NaN", "epoch_year", 10);
        refused("epoch_year: 2025.0", "epoch_year: 1e9", "epoch_year", 10);
        refused("fov_deg: 5.0", "fov_deg: 1e-300", "camera.fov_deg", 7);
        refused("fov_deg: 5.0", "fov_deg: 150.0", "camera.fov_deg", 7);
        refused("width_px: 1024", "width_px: 100000", "camera.width_px", 7);
        refused("mag_limit: 6.5", "mag_limit: NaN", "camera.mag_limit", 7);
        refused(
            "centroid_sigma_px: 0.1",
            "centroid_sigma_px: 1e300",
            "camera.centroid_sigma_px",
            7,
        );
        refused(
            "camera_attitude: LostInSpace",
            "camera_attitude: PriorCone(radius_deg: 400.0)",
            "camera_attitude.radius_deg",
            9,
        );
        let e = Scenario::parse(
            &MINIMAL.replace("false_stars_per_frame: 0.0", "false_stars_per_frame: 1e9"),
            "s.ron",
        )
        .unwrap_err();
        assert!(e.message.contains("[0, 10000]"), "{e}");
    }

    #[test]
    fn every_preset_is_within_the_ranges() {
        for name in crate::preset_names() {
            let text = crate::preset(name).unwrap_or_else(|| panic!("{name}"));
            Scenario::parse(text, name).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}
