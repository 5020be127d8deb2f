//! The lens refinement on simulated centroids of a known camera, and the WCS header against
//! the published TAN and SIP formulas evaluated here independently of the writer.

use std::collections::HashMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::*;
use boresight_catalog::Catalog;
use boresight_detector::{CameraModel, CameraParams};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};

/// The header's `KEY = value` cards, parsed here (not by the writer): the file is whole
/// 2880-byte blocks of 80-character ASCII cards ending with `END`, with `SIMPLE = T` first.
pub(crate) struct ParsedWcs(HashMap<String, String>);

impl ParsedWcs {
    pub(crate) fn parse(bytes: &[u8]) -> Self {
        assert!(
            !bytes.is_empty() && bytes.len().is_multiple_of(2880),
            "{} bytes",
            bytes.len()
        );
        assert!(
            bytes.iter().all(|b| (0x20..=0x7e).contains(b)),
            "non-ASCII byte"
        );
        let mut map = HashMap::new();
        let mut end = false;
        for (i, chunk) in bytes.chunks(80).enumerate() {
            let text = std::str::from_utf8(chunk).unwrap();
            if end {
                assert!(text.trim().is_empty(), "card {i} after END: {text}");
                continue;
            }
            let key = text[..8].trim_end();
            if i == 0 {
                assert_eq!(&text[..30], "SIMPLE  =                    T");
            }
            if key == "END" {
                end = true;
            } else if &text[8..10] == "= " {
                let value = text[10..].split(" /").next().unwrap().trim();
                map.insert(key.to_owned(), value.trim_matches('\'').trim().to_owned());
            }
        }
        assert!(end, "no END card");
        Self(map)
    }

    pub(crate) fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).map(String::as_str)
    }

    fn num(&self, key: &str) -> f64 {
        self.get(key)
            .map(|v| v.replace('D', "E").parse::<f64>().unwrap())
            .unwrap_or(0.0)
    }

    fn poly(&self, name: &str, u: f64, v: f64, lo: usize) -> f64 {
        let order = self.num(&format!("{name}_ORDER")) as usize;
        let mut sum = 0.0;
        for i in 0..=order {
            for j in 0..=order - i {
                if i + j >= lo {
                    sum +=
                        self.num(&format!("{name}_{i}_{j}")) * u.powi(i as i32) * v.powi(j as i32);
                }
            }
        }
        sum
    }

    /// FITS pixel `(px, py)` (1-based) to RA/Dec radians: SIP (Shupe et al. 2005), the CD
    /// matrix, then the inverse gnomonic projection (Calabretta & Greisen 2002, TAN with
    /// LONPOLE = 180 degrees).
    pub(crate) fn pixel_to_sky(&self, px: f64, py: f64) -> (f64, f64) {
        let (u, v) = (px - self.num("CRPIX1"), py - self.num("CRPIX2"));
        let (u2, v2) = (u + self.poly("A", u, v, 2), v + self.poly("B", u, v, 2));
        let x = (self.num("CD1_1") * u2 + self.num("CD1_2") * v2).to_radians();
        let y = (self.num("CD2_1") * u2 + self.num("CD2_2") * v2).to_radians();
        let (a0, d0) = (
            self.num("CRVAL1").to_radians(),
            self.num("CRVAL2").to_radians(),
        );
        let den = d0.cos() - y * d0.sin();
        let ra = a0 + x.atan2(den);
        let dec = (y * d0.cos() + d0.sin()).atan2(x.hypot(den));
        (ra, dec)
    }

    /// RA/Dec radians to the FITS pixel: the gnomonic projection, the inverse CD matrix, and
    /// the inverse SIP polynomials `AP`, `BP`.
    fn sky_to_pixel(&self, ra: f64, dec: f64) -> (f64, f64) {
        let (a0, d0) = (
            self.num("CRVAL1").to_radians(),
            self.num("CRVAL2").to_radians(),
        );
        let da = ra - a0;
        let cosc = d0.sin() * dec.sin() + d0.cos() * dec.cos() * da.cos();
        let x = (dec.cos() * da.sin() / cosc).to_degrees();
        let y = ((d0.cos() * dec.sin() - d0.sin() * dec.cos() * da.cos()) / cosc).to_degrees();
        let (c11, c12, c21, c22) = (
            self.num("CD1_1"),
            self.num("CD1_2"),
            self.num("CD2_1"),
            self.num("CD2_2"),
        );
        let det = c11 * c22 - c12 * c21;
        let uu = (c22 * x - c12 * y) / det;
        let vv = (-c21 * x + c11 * y) / det;
        let u = uu + self.poly("AP", uu, vv, 1);
        let v = vv + self.poly("BP", uu, vv, 1);
        (u + self.num("CRPIX1"), v + self.num("CRPIX2"))
    }
}

/// Angle between a direction and RA/Dec radians, arcsec.
fn angle_arcsec(d: &UnitVector<Icrs>, ra: f64, dec: f64) -> f64 {
    d.angle_to(&UnitVector::from_lon_lat(ra, dec)) * ARCSEC_PER_RAD
}

/// 1024 x 768 px, `fov` degrees across, principal point `(cx, cy)`, radial `k1`.
fn camera_fov(fov: f64, cx: f64, cy: f64, k1: f64) -> CameraModel {
    let pinhole = CameraModel::pinhole(1024, 768, fov).unwrap();
    CameraModel::new(CameraParams {
        cx,
        cy,
        k1,
        ..*pinhole.params()
    })
    .unwrap()
}

/// [`camera_fov`] at the real images' 11.42 degrees.
fn camera(cx: f64, cy: f64, k1: f64) -> CameraModel {
    camera_fov(11.42, cx, cy, k1)
}

#[test]
fn wcs_header_reproduces_the_camera() {
    // Grid pixels through the camera (unproject, attitude) against the header's own formulas,
    // both ways, at random attitudes and 1 degree from the pole (the image's parity and the
    // half-pixel offset of FITS pixels included).
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    for (k1, cx, cy) in [
        (0.0, 512.0, 384.0),
        (0.1, 527.0, 374.0),
        (-0.2, 500.0, 390.0),
    ] {
        let cam = camera(cx, cy, k1);
        for trial in 0..6 {
            let attitude = if trial == 0 {
                // The boresight at Dec +89 degrees.
                let b = UnitVector::<Icrs>::from_lon_lat(1.0, 89f64.to_radians());
                let z = nalgebra::Vector3::z();
                let axis = b.as_vector().cross(&z);
                Rotation::<Icrs, Camera>::from_axis_angle(
                    axis.into(),
                    b.angle_to(&UnitVector::from_unit_unchecked(z)),
                )
                .unwrap()
            } else {
                Rotation::<Icrs, Camera>::uniform(&mut rng)
            };
            let header = WcsHeader::new(&attitude, &cam);
            let bytes = header.to_bytes();
            let wcs = ParsedWcs::parse(&bytes);
            // The typed keywords (what the Python module returns) are the cards' values, as an
            // independent reader of the bytes sees them, reals to the bit.
            assert_eq!(header.keywords().len(), wcs.0.len());
            for (key, value) in header.keywords() {
                let card = wcs.get(key).unwrap_or_else(|| panic!("{key} has no card"));
                match value {
                    WcsValue::Real(v) => assert_eq!(card.parse::<f64>().unwrap(), *v, "{key}"),
                    WcsValue::Int(v) => assert_eq!(card.parse::<i64>().unwrap(), *v, "{key}"),
                    WcsValue::Text(v) => assert_eq!(card, v, "{key}"),
                    WcsValue::Logical(v) => assert_eq!(card, if *v { "T" } else { "F" }, "{key}"),
                }
            }
            let sip = k1 != 0.0;
            assert_eq!(
                wcs.get("CTYPE1"),
                Some(if sip { "RA---TAN-SIP" } else { "RA---TAN" })
            );
            assert_eq!(
                wcs.get("CTYPE2"),
                Some(if sip { "DEC--TAN-SIP" } else { "DEC--TAN" })
            );
            assert_eq!(wcs.get("NAXIS"), Some("0"));
            assert_eq!(wcs.get("RADESYS"), Some("ICRS"));
            let (mut worst, mut worst_px) = (0.0f64, 0.0f64);
            for iy in 0..=12 {
                for ix in 0..=16 {
                    let (x, y) = (1024.0 * f64::from(ix) / 16.0, 768.0 * f64::from(iy) / 12.0);
                    let d = attitude.inverse().apply(&cam.unproject([x, y]));
                    let (ra, dec) = wcs.pixel_to_sky(x + 0.5, y + 0.5);
                    worst = worst.max(angle_arcsec(&d, ra, dec));
                    let (lon, lat) = d.to_lon_lat();
                    let (px, py) = wcs.sky_to_pixel(lon, lat);
                    worst_px = worst_px.max((px - x - 0.5).hypot(py - y - 0.5));
                }
            }
            // 0.005 arcsec = 1e-4 px at 40 arcsec/px: the SIP fit's error and rounding.
            assert!(worst < 0.005, "k1 {k1} trial {trial}: {worst} arcsec");
            // AP/BP are the exact Brown model: 1e-6 px.
            assert!(worst_px < 1e-6, "k1 {k1} trial {trial}: {worst_px} px");
        }
    }
}

/// Simulated centroids of `cam` at `attitude`: every catalogue star to the matching limit on
/// the image, Gaussian noise `sigma_px` per axis, brightest first.
fn simulate(
    sky: &PlateSky,
    cam: &CameraModel,
    attitude: &Rotation<Icrs, Camera>,
    sigma_px: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Centroid> {
    let noise = Normal::new(0.0, sigma_px).unwrap();
    let axis = attitude.inverse().apply(&cam.boresight());
    let mut stars: Vec<(f64, Centroid)> = sky
        .index()
        .cone(&axis, cam.corner_radius_rad() * 1.05)
        .into_iter()
        .filter_map(|s| {
            let star = sky.star(s)?;
            let [x, y] = cam.project_in_image(&attitude.apply(&star.direction))?;
            let flux = 1e6 * 10f64.powf(-0.4 * star.v_mag);
            Some((
                star.v_mag,
                Centroid {
                    x: x + noise.sample(rng),
                    y: y + noise.sample(rng),
                    flux: Some(flux),
                },
            ))
        })
        .collect();
    stars.sort_by(|a, b| a.0.total_cmp(&b.0));
    stars.into_iter().map(|(_, c)| c).collect()
}

fn sky(fov: f64) -> PlateSky {
    let catalog = Catalog::bundled().unwrap().propagate_to(2019.574);
    PlateSky::new(
        &catalog,
        PlateParams::new(1024, 768, FovSearch::around(fov, 0.02)),
    )
    .unwrap()
}

/// Solves `frames` simulated frames of `cam` with at least 25 stars; returns the fits with
/// the true attitudes.
fn solve_simulated(
    sky: &PlateSky,
    cam: &CameraModel,
    frames: usize,
    seed: u64,
) -> Vec<(Rotation<Icrs, Camera>, PlateFit)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut solver = PlateSolver::new(sky).unwrap();
    let mut out = Vec::new();
    while out.len() < frames {
        let attitude = Rotation::<Icrs, Camera>::uniform(&mut rng);
        let centroids = simulate(sky, cam, &attitude, 0.1, &mut rng);
        if centroids.len() < 25 {
            continue;
        }
        let solution = solver.solve_centroids(&centroids).unwrap();
        assert_eq!(solution.status, PlateStatus::Solved);
        out.push((attitude, solution.fit.unwrap()));
    }
    out
}

/// The pointing against the truth, at 4 sigma of the 0.1 px centroid noise over the `N`
/// matched stars: the image centre's direction within `4 sqrt(2) 0.1 px / sqrt(N)` (pixel
/// scale at the centre) plus 0.5 arcsec; the whole attitude (whose +z is the fitted principal
/// axis) also within the roll's `4 * 0.1 px / (r_rms sqrt(N))` (`r_rms` the stars' RMS
/// distance from the centre) and 4 sigma of the principal point.
fn check_pointing(truth: &CameraModel, attitude: &Rotation<Icrs, Camera>, fit: &PlateFit) {
    let n = fit.matched.len() as f64;
    let scale = ARCSEC_PER_RAD / truth.focal_px();
    let centre = attitude.inverse().apply(&truth.unproject([512.0, 384.0]));
    let (ra, dec) = (
        fit.centre_ra_deg.to_radians(),
        fit.centre_dec_deg.to_radians(),
    );
    let err = angle_arcsec(&centre, ra, dec);
    let tol = 4.0 * 2f64.sqrt() * 0.1 * scale / n.sqrt() + 0.5;
    assert!(err < tol, "image centre {err} arcsec, tolerance {tol}");
    let r_rms = (fit
        .matched
        .iter()
        .map(|m| (m.x - 512.0).powi(2) + (m.y - 384.0).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let roll = 4.0 * 0.1 / (r_rms * n.sqrt()) * ARCSEC_PER_RAD;
    let l = &fit.lens;
    let pp = 4.0 * l.cx_px.sigma.hypot(l.cy_px.sigma) * scale;
    let err = fit.attitude.angle_to(attitude) * ARCSEC_PER_RAD;
    assert!(
        err < tol + roll + pp,
        "attitude {err} arcsec: centre {tol}, roll {roll}, principal point {pp} arcsec"
    );
}

fn print(fit: &PlateFit) {
    let l = &fit.lens;
    println!(
        "{} stars: {} k1 {:.4} +- {:.4}, cx {:.2} +- {:.2}, cy {:.2} +- {:.2}, f {:.2} +- {:.2}; RMS {:.2} -> {:.2} arcsec",
        fit.matched.len(),
        l.model.as_str(),
        l.k1.value,
        l.k1.sigma,
        l.cx_px.value,
        l.cx_px.sigma,
        l.cy_px.value,
        l.cy_px.sigma,
        l.focal_px.value,
        l.focal_px.sigma,
        l.pinhole_rms_arcsec,
        l.rms_arcsec
    );
}

/// Each fitted parameter within 4 sigma of the truth, and its sigma below `max_sigma`.
fn check_within(checks: &[(&str, Fitted, f64, f64)]) {
    for &(what, fitted, true_value, max_sigma) in checks {
        assert!(
            (fitted.value - true_value).abs() < 4.0 * fitted.sigma && fitted.sigma < max_sigma,
            "{what}: {} +- {} vs {true_value}",
            fitted.value,
            fitted.sigma
        );
    }
}

#[test]
fn lens_fit_recovers_k1_in_a_narrow_field() {
    // The real images' camera, roughly (docs/starid.md): 11.42 degrees, k1 = 0.1. There the
    // principal point is not determined (sigma 2 to 5 px) and is held at the centre.
    let sky = sky(11.42);
    let truth = camera(512.0, 384.0, 0.1);
    for (attitude, fit) in solve_simulated(&sky, &truth, 6, 7) {
        print(&fit);
        let l = &fit.lens;
        assert_eq!(l.model, LensModel::Radial, "{}", l.note);
        let p = truth.params();
        check_within(&[("k1", l.k1, p.k1, 0.03), ("f", l.focal_px, p.focal_px, 2.0)]);
        check_pointing(&truth, &attitude, &fit);
        // The distortion fit is better than the pinhole's.
        assert!(l.rms_arcsec < l.pinhole_rms_arcsec);
    }
}

#[test]
fn lens_fit_recovers_the_principal_point_in_a_wide_field() {
    // 25 degrees: the perspective separates the principal point from the attitude.
    let sky = sky(25.0);
    let truth = camera_fov(25.0, 518.0, 378.0, 0.05);
    for (attitude, fit) in solve_simulated(&sky, &truth, 4, 5) {
        print(&fit);
        let l = &fit.lens;
        assert_eq!(l.model, LensModel::RadialCentre, "{}", l.note);
        let p = truth.params();
        check_within(&[
            ("k1", l.k1, p.k1, 0.01),
            ("cx", l.cx_px, p.cx, CENTRE_SIGMA_PX),
            ("cy", l.cy_px, p.cy, CENTRE_SIGMA_PX),
            ("f", l.focal_px, p.focal_px, 2.0),
        ]);
        check_pointing(&truth, &attitude, &fit);
        assert!(l.rms_arcsec < l.pinhole_rms_arcsec);
    }
}

#[test]
fn lens_fit_invents_no_distortion_on_a_pinhole() {
    let sky = sky(11.42);
    let truth = camera(512.0, 384.0, 0.0);
    for (attitude, fit) in solve_simulated(&sky, &truth, 6, 11) {
        let l = &fit.lens;
        println!(
            "{} stars: {} k1 {:.4} +- {:.4}, cx {:.1} +- {:.1}, cy {:.1} +- {:.1}",
            fit.matched.len(),
            l.model.as_str(),
            l.k1.value,
            l.k1.sigma,
            l.cx_px.value,
            l.cx_px.sigma,
            l.cy_px.value,
            l.cy_px.sigma
        );
        // Either the pinhole is kept or what was fitted is consistent with none (4 sigma).
        assert!(l.k1.value.abs() <= 4.0 * l.k1.sigma, "k1 {:?}", l.k1);
        assert!(
            (l.cx_px.value - 512.0).abs() <= 4.0 * l.cx_px.sigma.max(1e-9) || l.cx_px.sigma == 0.0
        );
        assert!(
            (l.cy_px.value - 384.0).abs() <= 4.0 * l.cy_px.sigma.max(1e-9) || l.cy_px.sigma == 0.0
        );
        check_pointing(&truth, &attitude, &fit);
        // The matched-star RMS is the noise's, 0.1 px = 4 arcsec per axis, 5.7 arcsec total.
        assert!(l.rms_arcsec < 7.0, "{}", l.rms_arcsec);
    }
}
