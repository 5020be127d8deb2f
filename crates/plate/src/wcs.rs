//! A FITS WCS header for a fitted plate, the way astrometry.net's `.wcs` files are: a
//! header-only primary HDU (`SIMPLE`, `BITPIX = 8`, `NAXIS = 0`) with a gnomonic projection
//! (`RA---TAN`/`DEC--TAN`, or `-SIP` with the distortion polynomials when the camera has radial
//! distortion), in 80-character cards and 2880-byte blocks.
//!
//! - Pixels: the project's `(x, y)` (x right, y down from the top-left corner, pixel centres at
//!   `i + 0.5`) is the FITS pixel coordinate `(x + 0.5, y + 0.5)` (1-based, centres at integers,
//!   rows in storage order: `boresight_detector`'s FITS reader keeps FITS row `j` as the
//!   project's row `j - 1`). So `CRPIX = (cx + 0.5, cy + 0.5)`, the principal point.
//! - `CRVAL` is the principal point's sky direction (the camera's +z), ICRS; `RADESYS = 'ICRS'`
//!   with `EQUINOX = 2000.0` for readers that want one; `LONPOLE = 180`.
//! - `CD` maps pixel offsets to the intermediate world coordinates (degrees, `xi` towards east,
//!   `eta` towards north at `CRVAL`) of the ideal pinhole: `CD = (180/pi) / f [E_c; N_c]` with
//!   `E_c`, `N_c` the east and north unit vectors at `CRVAL` in camera axes (x, y components).
//! - SIP (Shupe et al. 2005): `A`/`B` (order 5, pixel offsets `u, v` from `CRPIX` to
//!   undistorted ones `u + A(u, v)`, `v + B(u, v)`) fitted by least squares on a 41 x 31 grid
//!   over the image through [`CameraModel::unproject`]; `AP`/`BP` (order 3, or 5 with `k2`) are
//!   the Brown model itself, exact: `u = U (1 + k1 R^2 + k2 R^4)`, `R^2 = (U^2 + V^2) / f^2`.

use boresight_detector::CameraModel;
use boresight_frames::{Camera, Icrs, Rotation};
use nalgebra::{DMatrix, DVector, Vector3};

/// Order of the fitted forward SIP polynomials `A`, `B`.
pub const SIP_ORDER: usize = 5;

/// A FITS WCS header: its cards (80 characters each, `END` last) and the same keywords typed.
#[derive(Debug, Clone, PartialEq)]
pub struct WcsHeader {
    cards: Vec<String>,
    keywords: Vec<(String, WcsValue)>,
    /// Largest error of the fitted `A`/`B` polynomials on their grid, pixels (0 without SIP).
    pub sip_max_error_px: f64,
}

/// A keyword's value, as its card holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum WcsValue {
    /// `T` or `F`.
    Logical(bool),
    /// An integer.
    Int(i64),
    /// A real, written with 17 significant digits (it reads back to the same `f64`).
    Real(f64),
    /// A quoted string.
    Text(String),
}

impl WcsValue {
    /// The value as its card writes it (`card` right-justifies it to column 30; a string is
    /// quoted and padded to 20 characters, so it starts at column 11).
    fn field(&self) -> String {
        match self {
            Self::Logical(b) => (if *b { "T" } else { "F" }).to_owned(),
            Self::Int(i) => i.to_string(),
            Self::Real(v) => format!("{v:.16E}"),
            Self::Text(s) => format!("{:<20}", format!("'{s:<8}'")),
        }
    }
}

/// The cards being written, with their keywords.
#[derive(Default)]
struct Cards {
    cards: Vec<String>,
    keywords: Vec<(String, WcsValue)>,
}

impl Cards {
    fn push(&mut self, key: &str, value: WcsValue, comment: &str) {
        self.cards.push(card(key, value.field(), comment));
        self.keywords.push((key.to_owned(), value));
    }
}

fn card(key: &str, value: String, comment: &str) -> String {
    let mut c = format!("{key:<8}= {value:>20}");
    if !comment.is_empty() && c.len() + 3 + comment.len() <= 80 {
        c.push_str(" / ");
        c.push_str(comment);
    }
    format!("{c:<80}")
}

/// A COMMENT card; the text is cut at 72 characters.
fn comment(text: &str) -> String {
    let text: String = text.chars().take(72).collect();
    format!("{:<80}", format!("COMMENT {text}"))
}

/// The exponent pairs `(p, q)` with `lo <= p + q <= hi`, by total order then `p` descending.
fn terms(lo: usize, hi: usize) -> Vec<(usize, usize)> {
    (lo..=hi)
        .flat_map(|n| (0..=n).rev().map(move |p| (p, n - p)))
        .collect()
}

impl WcsHeader {
    /// The header of `attitude` (ICRS -> camera) and `camera`; SIP terms when the camera has
    /// radial distortion.
    pub fn new(attitude: &Rotation<Icrs, Camera>, camera: &CameraModel) -> Self {
        let p = camera.params();
        let f = p.focal_px;
        let m = attitude.matrix();
        let b = attitude.inverse().apply(&camera.boresight());
        let (ra, dec) = b.to_lon_lat();
        let east = Vector3::new(-ra.sin(), ra.cos(), 0.0);
        let north = Vector3::new(-dec.sin() * ra.cos(), -dec.sin() * ra.sin(), dec.cos());
        let (e, n) = (m * east, m * north);
        let k = 180.0 / std::f64::consts::PI / f;
        let cd = [[k * e.x, k * e.y], [k * n.x, k * n.y]];
        let sip = p.k1 != 0.0 || p.k2 != 0.0;
        let suffix = if sip { "-SIP" } else { "" };
        let text = |v: &str| WcsValue::Text(v.to_owned());
        let mut c = Cards::default();
        c.push("SIMPLE", WcsValue::Logical(true), "standard FITS");
        c.push("BITPIX", WcsValue::Int(8), "");
        c.push(
            "NAXIS",
            WcsValue::Int(0),
            "header only: the WCS of the image",
        );
        c.push("EXTEND", WcsValue::Logical(true), "");
        c.push("WCSAXES", WcsValue::Int(2), "");
        c.push("CTYPE1", text(&format!("RA---TAN{suffix}")), "gnomonic");
        c.push("CTYPE2", text(&format!("DEC--TAN{suffix}")), "gnomonic");
        c.push("CUNIT1", text("deg"), "");
        c.push("CUNIT2", text("deg"), "");
        c.push("EQUINOX", WcsValue::Real(2000.0), "");
        c.push("RADESYS", text("ICRS"), "");
        c.push("LONPOLE", WcsValue::Real(180.0), "");
        c.push(
            "CRVAL1",
            WcsValue::Real(ra.to_degrees().rem_euclid(360.0)),
            "RA of the principal point, deg",
        );
        c.push(
            "CRVAL2",
            WcsValue::Real(dec.to_degrees()),
            "Dec of the principal point, deg",
        );
        c.push(
            "CRPIX1",
            WcsValue::Real(p.cx + 0.5),
            "principal point x, FITS pixels",
        );
        c.push(
            "CRPIX2",
            WcsValue::Real(p.cy + 0.5),
            "principal point y, FITS pixels",
        );
        c.push("CD1_1", WcsValue::Real(cd[0][0]), "");
        c.push("CD1_2", WcsValue::Real(cd[0][1]), "");
        c.push("CD2_1", WcsValue::Real(cd[1][0]), "");
        c.push("CD2_2", WcsValue::Real(cd[1][1]), "");
        c.push(
            "IMAGEW",
            WcsValue::Int(i64::from(p.width_px)),
            "image width, pixels",
        );
        c.push(
            "IMAGEH",
            WcsValue::Int(i64::from(p.height_px)),
            "image height, pixels",
        );
        let mut sip_max_error_px = 0.0;
        if sip {
            let (a, bcoef, err) = fit_forward(camera);
            sip_max_error_px = err;
            let forward = terms(2, SIP_ORDER);
            for (name, coef) in [("A", &a), ("B", &bcoef)] {
                c.push(
                    &format!("{name}_ORDER"),
                    WcsValue::Int(SIP_ORDER as i64),
                    "",
                );
                for (&(i, j), &v) in forward.iter().zip(coef.iter()) {
                    c.push(&format!("{name}_{i}_{j}"), WcsValue::Real(v), "");
                }
            }
            let order = if p.k2 != 0.0 { 5 } else { 3 };
            let (c1, c2) = (p.k1 / (f * f), p.k2 / f.powi(4));
            // u - U = U (c1 (U^2 + V^2) + c2 (U^2 + V^2)^2), v - V likewise with V.
            let ap = |i: usize, j: usize| match (i, j) {
                (3, 0) | (1, 2) => c1,
                (5, 0) | (1, 4) => c2,
                (3, 2) => 2.0 * c2,
                _ => 0.0,
            };
            for (name, swap) in [("AP", false), ("BP", true)] {
                c.push(&format!("{name}_ORDER"), WcsValue::Int(order), "");
                for (i, j) in terms(1, order as usize) {
                    let v = if swap { ap(j, i) } else { ap(i, j) };
                    c.push(&format!("{name}_{i}_{j}"), WcsValue::Real(v), "");
                }
            }
        }
        let Cards {
            mut cards,
            keywords,
        } = c;
        cards.push(comment(
            "boresight solve-image: the pixel (x, y) of the solution JSON (x right,",
        ));
        cards.push(comment(
            "y down from the top-left corner, pixel centres at i + 0.5) is FITS",
        ));
        cards.push(comment(
            "pixel (x + 0.5, y + 0.5); FITS row j is the image file's row j - 1.",
        ));
        if sip {
            cards.push(comment(&format!(
                "Brown radial k1 = {:.6e}, k2 = {:.6e}",
                p.k1, p.k2
            )));
            cards.push(comment(&format!(
                "A/B fitted on a grid to {sip_max_error_px:.1e} px; AP/BP exact."
            )));
        }
        cards.push(format!("{:<80}", "END"));

        Self {
            cards,
            keywords,
            sip_max_error_px,
        }
    }

    /// The keywords with their values, in card order (no `COMMENT` or `END`).
    pub fn keywords(&self) -> &[(String, WcsValue)] {
        &self.keywords
    }

    /// The cards, 80 characters each, `END` last.
    pub fn cards(&self) -> &[String] {
        &self.cards
    }

    /// The file: the cards padded with spaces to a multiple of 2880 bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out: Vec<u8> = self.cards.iter().flat_map(|c| c.bytes()).collect();
        out.resize(out.len().div_ceil(2880) * 2880, b' ');
        out
    }
}

/// The forward SIP polynomials `A`, `B` (terms `2..=SIP_ORDER`, [`terms`] order) fitted on a
/// grid over the image, and their largest error, pixels.
fn fit_forward(camera: &CameraModel) -> (Vec<f64>, Vec<f64>, f64) {
    let p = camera.params();
    let (w, h, f) = (f64::from(p.width_px), f64::from(p.height_px), p.focal_px);
    let (nx, ny) = (41, 31);
    let list = terms(2, SIP_ORDER);
    // Scaled offsets keep the normal matrix well conditioned.
    let s = w.max(h);
    let mut design = DMatrix::zeros(nx * ny, list.len());
    let (mut du, mut dv) = (DVector::zeros(nx * ny), DVector::zeros(nx * ny));
    let mut points = Vec::with_capacity(nx * ny);
    for iy in 0..ny {
        for ix in 0..nx {
            let x = w * ix as f64 / (nx - 1) as f64;
            let y = h * iy as f64 / (ny - 1) as f64;
            let d = camera.unproject([x, y]);
            let d = d.as_vector();
            let (u, v) = (x - p.cx, y - p.cy);
            let (uu, vv) = (f * d.x / d.z, f * d.y / d.z);
            let row = points.len();
            for (k, &(i, j)) in list.iter().enumerate() {
                design[(row, k)] = (u / s).powi(i as i32) * (v / s).powi(j as i32);
            }
            du[row] = (uu - u) / s;
            dv[row] = (vv - v) / s;
            points.push((u, v, uu, vv));
        }
    }
    let svd = design.clone().svd(true, true);
    let solve = |rhs: &DVector<f64>| -> Vec<f64> {
        let c = svd
            .solve(rhs, 1e-15)
            .unwrap_or_else(|_| DVector::zeros(list.len()));
        list.iter()
            .zip(c.iter())
            .map(|(&(i, j), &c)| c * s.powi(1 - (i + j) as i32))
            .collect()
    };
    let (a, b) = (solve(&du), solve(&dv));
    let eval = |c: &[f64], u: f64, v: f64| -> f64 {
        list.iter()
            .zip(c)
            .map(|(&(i, j), &c)| c * u.powi(i as i32) * v.powi(j as i32))
            .sum()
    };
    let err = points
        .iter()
        .map(|&(u, v, uu, vv)| (u + eval(&a, u, v) - uu).hypot(v + eval(&b, u, v) - vv))
        .fold(0.0, f64::max);
    (a, b, err)
}
