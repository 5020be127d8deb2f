//! The paper read as written (issue 16, items 4 and 5): where each extraction of `T` is exact
//! and where it is biased, what a camera roll error does to `arccos T(1,1)` (the paper's 3.3.1
//! `K1 = 0.002`), and what is observable with only the outer angle moving.

use boresight_frames::misalignment::PaperMisalignment;

use super::*;

/// A true outer encoder offset `da` with the inner angle `b` moving: `T = A4 A3^-1` has the
/// first row `(cos da, -sin da sin b, sin da cos b)`, so `arccos T(1,1) = |da|` exactly at
/// every pose, while `atan2(T(1,3), T(1,1)) = atan(tan da cos b)`, about `da cos b`: biased
/// toward zero. (An inner offset alone is `T = C4(db)` at every pose, exact under both; the
/// inner offset here only changes rows 2 and 3.)
#[test]
fn an_outer_encoder_offset_is_exact_under_arccos_and_follows_cos_b_under_atan2() {
    let (da, db) = (0.75 * DEG, 1.0 * DEG);
    let truth = TruthChain {
        chain: ChainErrors::default(),
        encoder: EncoderOffsets {
            outer: da,
            inner: db,
        },
    };
    let s = Scenario {
        outer: (-90.0 * DEG, 90.0 * DEG),
        inner: (-60.0 * DEG, 60.0 * DEG),
        ..noise_free(truth, 2000)
    };
    let (frames, _) = simulate(&s, 16);
    let (mut arccos, mut atan2) = (Vec::new(), Vec::new());
    for o in &frames {
        let a3 = s.mounts.predicted_camera(&o.tracker, &o.angles);
        let camera = o.camera.as_ref().map(|c| c.attitude).unwrap();
        let t = camera * a3.inverse();
        let m = t.matrix();
        let b = o.angles.inner();
        // The first row as derived (products of sines and cosines of exact angles: 1e-14;
        // the chain composes five rotations, seen ~1e-16).
        let row = [da.cos(), -da.sin() * b.sin(), da.sin() * b.cos()];
        for (j, r) in row.iter().enumerate() {
            assert!((m[(0, j)] - r).abs() < 1e-14, "T(1,{}) at b = {b}", j + 1);
        }
        let paper = PaperMisalignment::extract_paper(&t);
        let exact = PaperMisalignment::extract_exact(&t);
        // arccos of cos(da) = 0.99991: its condition number there is 1/sin(da) = 76, so 1e-12
        // rad bounds the rounding (seen ~1e-14).
        assert!((paper.d_alpha - da).abs() < 1e-12, "arccos at b = {b}");
        // atan2 is atan(tan da cos b) to rounding (1e-14 rad), which is within
        // da^3 cos b sin^2 b / 3 <= 3e-7 rad of da cos b.
        let expected = (da.tan() * b.cos()).atan();
        assert!((exact.d_alpha - expected).abs() < 1e-14, "atan2 at b = {b}");
        assert!(
            (exact.d_alpha - da * b.cos()).abs() < 3e-7,
            "atan2 ~ da cos b at b = {b}"
        );
        arccos.push(paper.d_alpha);
        atan2.push(exact.d_alpha);
    }
    let mean_sd = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (m / DEG, sd / DEG)
    };
    let (ma, sa) = mean_sd(&arccos);
    let (mt, st) = mean_sd(&atan2);
    println!("outer offset 0.75 deg, inner uniform in +-60 deg, 2000 poses:");
    println!("  arccos T(1,1): mean {ma:.6} deg, sd {sa:.2e}");
    println!("  atan2(T(1,3), T(1,1)): mean {mt:.4} deg, sd {st:.4}");
    // arccos: 0.75 at every pose. atan2: the mean of 0.75 cos b over b uniform in +-60 deg is
    // 0.75 sin(60)/(pi/3) = 0.620 deg; 2000 poses give it to about 0.002 (sd 0.11 / sqrt(2000)).
    assert!((ma - 0.75).abs() < 1e-10 && sa < 1e-10);
    assert!(
        (mt - 0.75 * (60.0 * DEG).sin() / (60.0 * DEG)).abs() < 0.01,
        "{mt}"
    );
    assert!(st > 0.05, "{st}");
}

/// A camera roll error `r` reads as `d_alpha` in `arccos T(1,1)`: with the roll measured on
/// the left (`exp(r e_z) A4`, the camera's error convention) `T(1,1) = cos r cos da -
/// sin r sin da sin db`, so each frame reads about `da + r^2 / (2 da) + r sin db` and the mean
/// is high by `E[r^2] / (2 da)`: `K1 = E[r^2] / (2 da^2)`. At the paper's 3.3.1 offsets
/// (1.5, 1.0 deg) its `K1 = 0.002` asks for an RMS roll of 1.5 deg x sqrt(0.004) = 0.0949 deg.
/// Roll applied first (`T = Rx Ry Rz(r)`, the two-angle form) gives `cos da cos r` exactly.
#[test]
fn a_camera_roll_error_of_0_095_deg_rms_gives_the_papers_3_3_1_k1() {
    // Roll applied first: T(1,1) = cos(da) cos(r) exactly (products of exact sines and
    // cosines: 1e-15).
    for (da, r) in [
        (1.5 * DEG, 0.095 * DEG),
        (0.75 * DEG, 0.2 * DEG),
        (0.1, 0.3),
    ] {
        let t = crate::t_from_angles(da, 1.0 * DEG, r);
        assert!((t.matrix()[(0, 0)] - da.cos() * r.cos()).abs() < 1e-15);
    }
    // The paper's K1 = 0.002 on the plain mean asks for 1.5 deg x sqrt(0.004) = 0.0949 deg;
    // with our second filter (the paper gives no rule), which trims the far tail of r^2, for
    // about 0.105 deg.
    let run = |roll_rms: f64| {
        let s = Scenario {
            outer: (0.0, 0.0),
            inner: (0.0, 0.0),
            camera_sigma: [0.0, 0.0, roll_rms],
            tracker_sigma: [0.0; 3],
            scan_sky: true,
            frames: 2000,
            ..Scenario::issue(constant_t_truth(1.5 * DEG, 1.0 * DEG, 0.0))
        };
        let (frames, _) = simulate(&s, 33);
        // A zero cross-axis sigma is not a positive definite covariance: give the solution a
        // nominal 1 arcsec there (the paper's estimator ignores covariances; the noise drawn
        // is the roll alone).
        let frames: Vec<Observation> = frames
            .into_iter()
            .map(|mut o| {
                if let Some(c) = o.camera.as_mut() {
                    c.cov = covariance_from_sigmas([ARCSEC, ARCSEC, roll_rms]);
                }
                o
            })
            .collect();
        let est = paper_estimate(&s.mounts, &frames, &PaperParams::default()).unwrap();
        let f = est.figures_of_merit(&PaperMisalignment {
            d_alpha: 1.5 * DEG,
            d_beta: 1.0 * DEG,
        });
        let n = est.per_frame.len() as f64;
        let plain = est.per_frame.iter().map(|p| p.d_alpha).sum::<f64>() / n / (1.5 * DEG) - 1.0;
        let (k1, k2) = (f.k1_signed.unwrap(), f.k2_signed.unwrap());
        println!(
            "roll {:.4} deg RMS at (1.5, 1.0) deg: plain mean of all {n} frames K1 = {plain:+.5}; \
             after the two filters ({} kept) K1 = {k1:+.5}, K2 = {k2:+.1e}",
            roll_rms / DEG,
            est.kept
        );
        (plain, k1, k2)
    };
    let (plain, filtered, k2) = run(1.5 * DEG * 0.004f64.sqrt());
    // K1 = E[r^2]/(2 da^2) = 0.002; the per-frame K1 spreads by about 0.003 (0.0028 from r^2,
    // 0.0011 from the zero-mean r sin(db) term), so 2000 frames give it to 7e-5: 3e-4 is 4 of
    // those.
    assert!((plain - 0.002).abs() < 3e-4, "{plain}");
    // The second filter drops a few per cent of frames, r^2's far tail: K1 comes out lower.
    assert!(filtered < plain && filtered > 0.0012, "{filtered}");
    // T(3,2) keeps d_beta under a left roll: K2 is rounding (1e-9).
    assert!(k2.abs() < 1e-9, "{k2}");
    let (_, filtered, _) = run(0.105 * DEG);
    assert!((filtered - 0.002).abs() < 3e-4, "{filtered}");
}

/// With only the outer angle moving (the inner fixed at `b0`), `G = M C4(b0) N C3(alpha) B`:
/// a `B` about y commutes with `C3(alpha)` and so moves into `M` (about `C4(b0) e_y`), and
/// `N` sits between two fixed rotations and moves into `M` too (about `C4(b0) e_z`). So the
/// two unobservable combinations are `b_y` and `gamma`, each against `m_y` and `m_z`; `m_x`,
/// `b_x` and `b_z` stay observable (a rotation about x or z does not commute with `C3`).
#[test]
fn with_only_the_outer_angle_moving_b_y_and_gamma_trade_against_m_y_and_m_z() {
    for (inner, seed) in [(0.0, 41), (0.3, 42)] {
        let s = Scenario {
            inner: (inner, inner),
            ..Scenario::issue(chain_truth())
        };
        let (frames, _) = simulate(&s, seed);
        let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
        let obs = &fit.observability;
        println!("inner fixed at {inner} rad: {obs:#?}");
        assert_eq!(obs.verdict, Verdict::Deficient);
        assert_eq!(obs.rank, 5, "inner {inner}");
        assert_eq!(obs.unobservable.len(), 2);
        // [b_x, b_y, b_z, gamma, m_x, m_y, m_z]
        for (u, lead) in obs.unobservable.iter().zip(["base_y", "nonorthogonality"]) {
            assert!(u.description.starts_with(lead), "{}", u.description);
            let c = &u.coefficients;
            // b_x, b_z and m_x enter only through the 0.5-0.8 degree mounting's tilt of the
            // axes (below 0.03 of the lead; 0 for M = I); m_y, m_z carry the trade.
            for i in [0, 2, 4] {
                assert!(c[i].abs() < 0.03, "{}", u.description);
            }
            assert!(c[5].hypot(c[6]) > 0.9, "{}", u.description);
        }
        // What is determined, with sigmas: base_x, base_z and mounting_x each nearly alone
        // (the same tilt, below 0.03), and the two traded sums.
        for lead in ["base_x", "base_z", "mounting_x"] {
            let o = obs
                .observable
                .iter()
                .find(|o| o.description.starts_with(lead))
                .unwrap_or_else(|| panic!("{lead} not named observable: {obs:#?}"));
            let i = ["base_x", "base_z", "mounting_x"]
                .iter()
                .position(|l| *l == lead)
                .map(|k| [0, 2, 4][k])
                .unwrap();
            let off = (0..7)
                .filter(|j| *j != i)
                .map(|j| o.coefficients[j].abs())
                .fold(0.0, f64::max);
            assert!(off < 0.03, "{}", o.description);
            // A sigma at the few-arcsecond level of this noise (1 arcsec camera, 500 frames).
            assert!(
                o.sigma > 0.0 && o.sigma < 20.0 * ARCSEC,
                "{}: {}",
                o.description,
                o.sigma
            );
        }
    }
}
