//! The four real night-sky images of `../shared/real-sky/` against the independent plate
//! solutions in its `reference.json`, and synthetic centroid lists.

use std::collections::HashMap;

use super::*;
use boresight_catalog::Catalog;
use boresight_detector::GreyImage;
use boresight_frames::{ARCSEC_PER_RAD, Icrs, UnitVector};

/// The epoch of the real images (2019-07-29), Julian year.
const EPOCH: f64 = 2019.574;

/// The one real-sky policy (missing images fail where they are expected, else are reported
/// skipped), detector's file.
#[path = "../../detector/src/tests/real_sky_dir.rs"]
mod real_sky_dir;
use real_sky_dir::real_sky_dir;

fn catalog() -> Catalog {
    Catalog::bundled().unwrap().propagate_to(EPOCH)
}

/// Angle between two sky directions given as RA/Dec degrees, arcsec.
fn separation_arcsec(ra1: f64, dec1: f64, ra2: f64, dec2: f64) -> f64 {
    let a = UnitVector::<Icrs>::from_lon_lat(ra1.to_radians(), dec1.to_radians());
    let b = UnitVector::<Icrs>::from_lon_lat(ra2.to_radians(), dec2.to_radians());
    a.angle_to(&b) * ARCSEC_PER_RAD
}

/// Solves every real image with `fov` and checks the targets.
fn check_real_sky(fov: FovSearch, label: &str) {
    let Some(dir) = real_sky_dir() else { return };
    let text = std::fs::read_to_string(dir.join("reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let images = reference["images"].as_object().unwrap();
    assert_eq!(images.len(), 4);
    let catalog = catalog();
    let sky = PlateSky::new(&catalog, PlateParams::new(1024, 768, fov)).unwrap();
    let mut solver = PlateSolver::new(&sky).unwrap();
    for (name, entry) in images {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        let image = GreyImage::decode(&bytes, name).unwrap();
        let solution = solver.solve_image(&image, name).unwrap();
        assert_eq!(solution.status, PlateStatus::Solved, "{label} {name}");
        let fit = solution.fit.unwrap();
        let centre = separation_arcsec(
            fit.centre_ra_deg,
            fit.centre_dec_deg,
            entry["centre_ra_deg"].as_f64().unwrap(),
            entry["centre_dec_deg"].as_f64().unwrap(),
        );
        let ours: HashMap<u32, (f64, f64)> =
            fit.matched.iter().map(|m| (m.hip, (m.x, m.y))).collect();
        let theirs = entry["matched"].as_array().unwrap();
        let same = theirs
            .iter()
            .filter(|m| {
                let hip = m["hip"].as_u64().unwrap() as u32;
                // Same HIP on the same star: our centroid within 1 px of theirs (the two
                // extractors agree to 0.1 px, docs/detector.md).
                ours.get(&hip).is_some_and(|&(x, y)| {
                    (x - m["x"].as_f64().unwrap()).hypot(y - m["y"].as_f64().unwrap()) < 1.0
                })
            })
            .count();
        let fov_ref = entry["fov_horizontal_deg"].as_f64().unwrap();
        println!(
            "{label} {name}: centre {centre:.1} arcsec off, {same}/{} reference HIPs, {} matched ({} by the identification), FOV {:.4} deg (reference {fov_ref}), RMS {:.2} arcsec, trials {}, extract {:.2} ms, identify {:.3} ms, fit {:.3} ms",
            theirs.len(),
            fit.matched.len(),
            fit.identified,
            fit.fov_deg,
            fit.residual_rms_arcsec,
            solution.trials_tried,
            solution.times.extract_s * 1e3,
            solution.times.identify_s * 1e3,
            solution.times.fit_s * 1e3,
        );
        let l = &fit.lens;
        println!(
            "{label} {name}: lens {} ({}), pinhole RMS {:.3} arcsec -> {:.3} arcsec; f {:.2} +- {:.2} px (pinhole {:.2} +- {:.2}), k1 {:.3e} +- {:.1e}, cx {:.1} +- {:.1}, cy {:.1} +- {:.1} px",
            l.model.as_str(),
            l.note,
            l.pinhole_rms_arcsec,
            l.rms_arcsec,
            l.focal_px.value,
            l.focal_px.sigma,
            l.pinhole_focal_px.value,
            l.pinhole_focal_px.sigma,
            l.k1.value,
            l.k1.sigma,
            l.cx_px.value,
            l.cx_px.sigma,
            l.cy_px.value,
            l.cy_px.sigma,
        );
        // The targets: centre within 30 arcsec, 90 % of the reference's stars.
        assert!(centre < 30.0, "{label} {name}: centre {centre} arcsec");
        assert!(
            same * 10 >= theirs.len() * 9,
            "{label} {name}: {same} of {}",
            theirs.len()
        );
        // The fitted field agrees with the reference's to 0.1 % (0.011 degree: the two fits
        // differ in distortion model, not in scale).
        assert!(
            (fit.fov_deg - fov_ref).abs() < 1e-3 * fov_ref,
            "{label} {name}: FOV {} vs {fov_ref}",
            fit.fov_deg
        );
        // The lens fit beats the pinhole on the same stars (issue 18, real images).
        assert!(l.rms_arcsec < l.pinhole_rms_arcsec, "{label} {name}");
        // The WCS header, evaluated by the published TAN/SIP formulas (tests_lens.rs), puts
        // every matched star's pixel on its catalogue star to within its residual under the
        // fitted camera plus 0.01 arcsec.
        let wcs = crate::tests_lens::ParsedWcs::parse(
            &WcsHeader::new(&fit.attitude, &fit.camera).to_bytes(),
        );
        for m in &fit.matched {
            let star = catalog.star(m.hip).unwrap();
            let (ra, dec) = wcs.pixel_to_sky(m.x + 0.5, m.y + 0.5);
            let sep = star.direction.angle_to(&UnitVector::from_lon_lat(ra, dec)) * ARCSEC_PER_RAD;
            assert!(
                (sep - m.residual_arcsec).abs() < 0.01,
                "{label} {name} HIP {}: WCS {sep} arcsec, fit {} arcsec",
                m.hip,
                m.residual_arcsec
            );
        }
    }
}

#[test]
fn real_sky_solves_with_the_field_known() {
    check_real_sky(FovSearch::around(11.42, 0.0), "known");
}

#[test]
fn real_sky_solves_with_the_field_known_to_ten_percent() {
    // The nominal is 9 % off the truth, the search spans +-10 % around it.
    check_real_sky(FovSearch::around(10.45, 0.1), "-9 %");
    check_real_sky(FovSearch::around(12.5, 0.1), "+9 %");
}

/// `image` as a FITS file written here by hand: BITPIX 16 with the unsigned convention
/// (BZERO = 32768), rows in storage order.
fn to_fits(image: &GreyImage) -> Vec<u8> {
    let cards = [
        ("SIMPLE", "T".to_owned()),
        ("BITPIX", "16".to_owned()),
        ("NAXIS", "2".to_owned()),
        ("NAXIS1", image.width().to_string()),
        ("NAXIS2", image.height().to_string()),
        ("BZERO", "32768".to_owned()),
        ("BSCALE", "1".to_owned()),
    ];
    let mut out = Vec::new();
    for (k, v) in cards {
        out.extend_from_slice(format!("{:<80}", format!("{k:<8}= {v:>20}")).as_bytes());
    }
    out.extend_from_slice(format!("{:<80}", "END").as_bytes());
    out.resize(2880 * out.len().div_ceil(2880), b' ');
    for &p in image.pixels() {
        out.extend_from_slice(&((i32::from(p) - 32_768) as i16).to_be_bytes());
    }
    out.resize(2880 * out.len().div_ceil(2880), 0);
    out
}

#[test]
fn real_sky_fits_solves_as_the_tiff() {
    let Some(dir) = real_sky_dir() else { return };
    let name = "2019-07-29T204726_Alt40_Azi45_Try1.tiff";
    let tiff = GreyImage::decode(&std::fs::read(dir.join(name)).unwrap(), name).unwrap();
    let fits = GreyImage::decode(&to_fits(&tiff), "converted.fits").unwrap();
    assert_eq!(fits, tiff);
    let sky = PlateSky::new(
        &catalog(),
        PlateParams::new(1024, 768, FovSearch::around(11.42, 0.0)),
    )
    .unwrap();
    let mut solver = PlateSolver::new(&sky).unwrap();
    let a = solver.solve_image(&tiff, name).unwrap().fit.unwrap();
    let b = solver
        .solve_image(&fits, "converted.fits")
        .unwrap()
        .fit
        .unwrap();
    assert_eq!(a.attitude, b.attitude);
    assert_eq!((a.camera, a.matched.len()), (b.camera, b.matched.len()));
}
