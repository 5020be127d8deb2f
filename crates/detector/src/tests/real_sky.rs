//! The four real night-sky images of `../shared/real-sky/` against the independent
//! reference solution in its `reference.json`.

use super::real_sky_dir::real_sky_dir;
use crate::{ExtractParams, Extractor, GreyImage};

#[test]
fn finds_nine_tenths_of_the_reference_stars_within_one_pixel() {
    let Some(dir) = real_sky_dir() else { return };
    let text = std::fs::read_to_string(dir.join("reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let images = reference["images"].as_object().unwrap();
    assert_eq!(images.len(), 4);
    let mut extractor = Extractor::new(ExtractParams::default());
    let (mut all_found, mut all_total) = (0, 0);
    for (name, entry) in images {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        let image = GreyImage::decode(&bytes, name).unwrap();
        assert_eq!((image.width(), image.height()), (1024, 768));
        let detections = extractor.extract(&image).to_vec();
        let matched = entry["matched"].as_array().unwrap();
        let mut found = 0;
        let mut offsets = Vec::new();
        for m in matched {
            let (x, y) = (m["x"].as_f64().unwrap(), m["y"].as_f64().unwrap());
            let nearest = detections
                .iter()
                .map(|d| (d.x - x).hypot(d.y - y))
                .fold(f64::INFINITY, f64::min);
            if nearest < 1.0 {
                found += 1;
                offsets.push(nearest);
            } else {
                println!(
                    "  missed HIP {} at ({x}, {y}): nearest detection {nearest:.2} px",
                    m["hip"]
                );
            }
        }
        offsets.sort_by(f64::total_cmp);
        let median = offsets.get(offsets.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{name}: {found} of {} reference stars within 1 px (median offset {median:.3} px); {} detections; {:?}",
            matched.len(),
            detections.len(),
            extractor.stats()
        );
        // The target, per image.
        assert!(
            found * 10 >= matched.len() * 9,
            "{name}: {found} of {}",
            matched.len()
        );
        all_found += found;
        all_total += matched.len();
    }
    println!("all four: {all_found} of {all_total}");
}
