//! The catalogue CSV (`catalogs/hipparcos-v7.5.csv`'s format, `Catalog::parse_bundled_csv`):
//! each row's values against `catalogs/README.md` and `catalog/src/fields.rs`.

use boresight_catalog::Catalog;

use super::{Spec, Syntax, csv_slot, finite, run, u64_ok};

const CATALOG: &str = "# boresight-catalog csv 1; epoch J2000.00
hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,parallax_mas,v_mag,b_v,source
3,0.00502127,38.85927774,4.27,-3.43,2.26,6.61,-0.019,hip2
11,0.0373374,46.93999638,11.44,-2.18,4.18,7.34,0.081,hip2
14,359.5,-89.5,61.35,-10.78,-4.86,7.25,1.2,hip2
";

const NAMES: [&str; 8] = [
    "hip",
    "ra_deg",
    "dec_deg",
    "pm_ra_cosdec_mas_yr",
    "pm_dec_mas_yr",
    "parallax_mas",
    "v_mag",
    "b_v",
];

/// HIP numbers from 1 to 999,999 (the catalogue's documented range), distinct; right
/// ascension in [0, 360) degrees, declination in [-90, 90]; proper motions within
/// 100,000 mas/yr (ten times the fastest star's), parallaxes within +-10,000 mas (ten times the
/// nearest star's; negative parallaxes are Hipparcos measurements), V magnitudes within
/// [-30, 30] and B-V within [-5, 10], all finite.
#[test]
fn catalogue_rows_of_wrong_meaning_are_refused_by_column_or_read_exactly() {
    let mut slots = Vec::new();
    for line in 3..=5 {
        for (k, name) in NAMES.iter().enumerate() {
            let names: &'static [&'static str] = Box::leak(Box::new([*name]));
            let s = csv_slot(CATALOG, line, k..k + 1, names);
            slots.push(match k {
                0 => s.or_named("HIP").int().edges(&[
                    0.0,
                    1.0,
                    11.0,
                    999_999.0,
                    1_000_000.0,
                    4_294_967_296.0,
                ]),
                1 => s.edges(&[0.0, 360.0, 359.999_999_999, -1e-300, std::f64::consts::TAU]),
                2 => s.edges(&[
                    90.0,
                    90.000_000_1,
                    -90.0,
                    -90.000_000_1,
                    std::f64::consts::FRAC_PI_2,
                ]),
                3 | 4 => s.edges(&[100_000.0, 100_000.1, -100_000.0, 10_400.0]),
                5 => s.edges(&[10_000.0, 10_000.1, -10_000.0, -10_000.1, 768.0]),
                6 => s.edges(&[30.0, 30.000_001, -30.0, -30.000_1, -1.46]),
                _ => s.edges(&[10.0, 10.000_1, -5.0, -5.000_1]),
            });
        }
    }
    let rule = |v: &[Vec<f64>]| {
        super::first_bad(v, |i, x| {
            let x = x[0];
            let row = i / 8;
            match i % 8 {
                0 => {
                    u64_ok(x)
                        && (1.0..=999_999.0).contains(&x)
                        && (0..row).all(|r| v[r * 8][0] != x)
                }
                1 => (0.0..360.0).contains(&x),
                2 => (-90.0..=90.0).contains(&x),
                3 | 4 => finite(&[x]) && x.abs() <= 100_000.0,
                5 => finite(&[x]) && x.abs() <= 10_000.0,
                6 => (-30.0..=30.0).contains(&x),
                _ => (-5.0..=10.0).contains(&x),
            }
        })
    };
    let back = |c: &Catalog, i: usize| {
        // The rows are sorted by HIP on reading: a row is found by its number (the number
        // itself, and the direction, which is stored as a unit vector, are not compared).
        if i % 8 < 3 {
            return None;
        }
        let s = c.star([3, 11, 14][i / 8])?;
        let m = s.motion?;
        Some(match i % 8 {
            3 => vec![m.pm_ra_cosdec_mas_yr],
            4 => vec![m.pm_dec_mas_yr],
            5 => vec![m.parallax_mas],
            6 => vec![s.v_mag],
            _ => vec![s.b_v?],
        })
    };
    let read = |text: &str| Catalog::parse_bundled_csv(text, "cat.csv").map_err(|e| e.to_string());
    let spec = Spec {
        source: "cat.csv",
        syntax: Syntax::Csv,
        base: CATALOG.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("catalogue CSV", &spec, 1200, 7401);
}
