//! The lens refinement after the pinhole fit: Levenberg–Marquardt on the matched stars' pixel
//! residuals over the attitude, the focal length and, when the data determine them, the radial
//! distortion `k1` and the principal point, projected through the detector's
//! [`CameraModel`] (Brown radial model, `boresight_detector::camera`).
//!
//! Models tried, richest first, the first whose extra parameters are determined is kept:
//!
//! 1. `k1_principal_point`: attitude, `f`, `k1`, `(cx, cy)`; at least [`MIN_STARS_CENTRE`]
//!    stars, and the principal point's sigma in each axis at most [`CENTRE_SIGMA_PX`] (in a
//!    narrow field the principal point and the attitude are nearly degenerate: the 11 degree
//!    real images give 2 to 8 px, so there it is held at the centre);
//! 2. `k1`: attitude, `f`, `k1`, the principal point held at the image centre; at least
//!    [`MIN_STARS_K1`] stars;
//! 3. `pinhole`: attitude and `f` only.
//!
//! `k1` counts as determined when its sigma moves the farthest image corner by at most
//! [`K1_CORNER_SIGMA_PX`] pixels (`sigma_k1 f r_c^3`, `r_c` the corner's normalised radius).
//! Sigmas are the covariance `s^2 (J^T J)^-1` with `s^2 = RSS / (2N - p)` (the residuals' own
//! scatter, pixels).

use boresight_detector::{CameraModel, CameraParams};
use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation, UnitVector};
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

/// Fewest matched stars for fitting `k1`.
pub const MIN_STARS_K1: usize = 8;
/// Fewest matched stars for fitting `k1` and the principal point.
pub const MIN_STARS_CENTRE: usize = 15;
/// Largest sigma of `k1`, as the displacement of the farthest corner, pixels, for `k1` to count
/// as determined.
pub const K1_CORNER_SIGMA_PX: f64 = 0.5;
/// Largest sigma of the principal point in each axis, pixels. The attitude's axis (camera
/// +z) goes through the principal point, so its sigma moves the attitude one for one (a pixel
/// is 40 arcsec on the real images): a principal point known worse than this is held at the
/// image centre, where it costs the fit a little RMS instead of the attitude its pointing.
pub const CENTRE_SIGMA_PX: f64 = 1.0;

/// A fitted number and its one-sigma uncertainty (0 when held fixed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Fitted {
    /// The value.
    pub value: f64,
    /// One sigma.
    pub sigma: f64,
}

/// Which camera parameters were fitted besides the attitude and the focal length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LensModel {
    /// None: ideal pinhole, principal point at the image centre.
    Pinhole,
    /// Radial `k1`, principal point at the image centre.
    Radial,
    /// Radial `k1` and the principal point.
    RadialCentre,
}

impl LensModel {
    /// The name written in files: `pinhole`, `k1`, `k1_principal_point`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pinhole => "pinhole",
            Self::Radial => "k1",
            Self::RadialCentre => "k1_principal_point",
        }
    }

    fn extra(self) -> usize {
        match self {
            Self::Pinhole => 0,
            Self::Radial => 1,
            Self::RadialCentre => 3,
        }
    }
}

/// The camera fit on the matched stars: the pinhole's figures and the kept model's.
#[derive(Debug, Clone, PartialEq)]
pub struct LensFit {
    /// The model kept.
    pub model: LensModel,
    /// Why it was kept (the sigmas that decided).
    pub note: String,
    /// Focal length of the kept model, pixels.
    pub focal_px: Fitted,
    /// Principal point x, pixels (project convention: from the left edge).
    pub cx_px: Fitted,
    /// Principal point y, pixels (from the top edge).
    pub cy_px: Fitted,
    /// Radial distortion `k1` (normalised coordinates).
    pub k1: Fitted,
    /// Matched-star residual RMS of the kept model, arcsec.
    pub rms_arcsec: f64,
    /// Focal length of the pinhole fit, pixels.
    pub pinhole_focal_px: Fitted,
    /// Matched-star residual RMS of the pinhole fit on the same stars, arcsec.
    pub pinhole_rms_arcsec: f64,
}

/// One model fitted.
#[derive(Debug, Clone)]
pub(crate) struct Refined {
    pub(crate) attitude: Rotation<Icrs, Camera>,
    pub(crate) camera: CameraModel,
    /// Sigmas of `f`, then the extra parameters in order `k1, cx, cy`.
    sigmas: Vec<f64>,
    pub(crate) rms_arcsec: f64,
}

/// The parameters `[w (3), f, k1?, cx?, cy?]` applied to the starting attitude and camera.
fn apply(
    model: LensModel,
    p: &DVector<f64>,
    attitude: &Rotation<Icrs, Camera>,
    base: &CameraParams,
) -> Option<(Rotation<Icrs, Camera>, CameraModel)> {
    let w = Vector3::new(p[0], p[1], p[2]);
    let q = UnitQuaternion::from_scaled_axis(w) * attitude.quaternion();
    let mut params = CameraParams {
        focal_px: p[3],
        ..*base
    };
    if model.extra() >= 1 {
        params.k1 = p[4];
    }
    if model.extra() >= 3 {
        params.cx = p[5];
        params.cy = p[6];
    }
    let camera = CameraModel::new(params).ok()?;
    Some((Rotation::from_quaternion_unchecked(q), camera))
}

/// Pixel residuals (predicted minus measured, x then y per star).
fn residuals(
    attitude: &Rotation<Icrs, Camera>,
    camera: &CameraModel,
    stars: &[(UnitVector<Icrs>, [f64; 2])],
) -> Option<DVector<f64>> {
    let mut r = DVector::zeros(2 * stars.len());
    for (i, (d, [x, y])) in stars.iter().enumerate() {
        let [px, py] = camera.project(&attitude.apply(d))?;
        r[2 * i] = px - x;
        r[2 * i + 1] = py - y;
    }
    Some(r)
}

/// The matched stars' RMS, arcsec: the angle between each centroid's direction and its star's.
pub(crate) fn rms_arcsec(
    attitude: &Rotation<Icrs, Camera>,
    camera: &CameraModel,
    stars: &[(UnitVector<Icrs>, [f64; 2])],
) -> f64 {
    if stars.is_empty() {
        return 0.0;
    }
    let sum: f64 = stars
        .iter()
        .map(|(d, p)| {
            let a = camera.unproject(*p).angle_to(&attitude.apply(d)) * ARCSEC_PER_RAD;
            a * a
        })
        .sum();
    (sum / stars.len() as f64).sqrt()
}

/// Levenberg–Marquardt of `model` from `(attitude, camera)` (numeric central-difference
/// Jacobian); `None` when it cannot start or the normal matrix is singular.
pub(crate) fn refine(
    model: LensModel,
    attitude: &Rotation<Icrs, Camera>,
    camera: &CameraModel,
    stars: &[(UnitVector<Icrs>, [f64; 2])],
) -> Option<Refined> {
    let m = 4 + model.extra();
    let n = 2 * stars.len();
    if n <= m {
        return None;
    }
    let base = *camera.params();
    let mut p = DVector::zeros(m);
    p[3] = base.focal_px;
    if model.extra() >= 1 {
        p[4] = base.k1;
    }
    if model.extra() >= 3 {
        p[5] = base.cx;
        p[6] = base.cy;
    }
    let steps: Vec<f64> = (0..m)
        .map(|j| match j {
            0..=2 => 1e-7,
            3 => 1e-6 * base.focal_px,
            4 => 1e-6,
            _ => 1e-3,
        })
        .collect();
    let eval = |p: &DVector<f64>| -> Option<DVector<f64>> {
        let (a, c) = apply(model, p, attitude, &base)?;
        residuals(&a, &c, stars)
    };
    let jacobian = |p: &DVector<f64>| -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(n, m);
        for k in 0..m {
            let (mut hi, mut lo) = (p.clone(), p.clone());
            hi[k] += steps[k];
            lo[k] -= steps[k];
            let col = (eval(&hi)? - eval(&lo)?) / (2.0 * steps[k]);
            j.set_column(k, &col);
        }
        Some(j)
    };
    let mut r = eval(&p)?;
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..100 {
        let j = jacobian(&p)?;
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for k in 0..m {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial = &p + &step;
            if let Some(rt) = eval(&trial) {
                let ct = rt.norm_squared();
                if ct < cost {
                    let done = (cost - ct) <= 1e-14 * cost.max(1e-30);
                    (p, r, cost) = (trial, rt, ct);
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = !done;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let j = jacobian(&p)?;
    let cov = (j.transpose() * &j).try_inverse()?;
    let s2 = cost / (n - m) as f64;
    let sigmas: Vec<f64> = (3..m).map(|k| (s2 * cov[(k, k)]).max(0.0).sqrt()).collect();
    if !sigmas.iter().all(|s| s.is_finite()) {
        return None;
    }
    let (attitude, camera) = apply(model, &p, attitude, &base)?;
    let rms = rms_arcsec(&attitude, &camera, stars);
    Some(Refined {
        attitude,
        camera,
        sigmas,
        rms_arcsec: rms,
    })
}

/// The farthest image corner's normalised radius from the principal point.
fn corner_radius(camera: &CameraModel) -> f64 {
    let (w, h) = (f64::from(camera.width_px()), f64::from(camera.height_px()));
    let [cx, cy] = camera.principal_point();
    [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .iter()
        .map(|&(x, y)| (x - cx).hypot(y - cy) / camera.focal_px())
        .fold(0.0, f64::max)
}

/// The pinhole fit, then the richest determined model (module docs), from the pinhole
/// `(attitude, camera)`. Returns the kept fit and its report.
pub(crate) fn choose(
    attitude: &Rotation<Icrs, Camera>,
    pinhole: &CameraModel,
    stars: &[(UnitVector<Icrs>, [f64; 2])],
) -> (Rotation<Icrs, Camera>, CameraModel, LensFit) {
    let fitted = |v: f64, s: f64| Fitted { value: v, sigma: s };
    let [cx0, cy0] = pinhole.principal_point();
    let base = refine(LensModel::Pinhole, attitude, pinhole, stars);
    let (p_att, p_cam, p_sigma, p_rms) = match &base {
        Some(b) => (b.attitude, b.camera, b.sigmas[0], b.rms_arcsec),
        None => (
            *attitude,
            *pinhole,
            0.0,
            rms_arcsec(attitude, pinhole, stars),
        ),
    };
    let mut report = LensFit {
        model: LensModel::Pinhole,
        note: String::new(),
        focal_px: fitted(p_cam.focal_px(), p_sigma),
        cx_px: fitted(cx0, 0.0),
        cy_px: fitted(cy0, 0.0),
        k1: Fitted::default(),
        rms_arcsec: p_rms,
        pinhole_focal_px: fitted(p_cam.focal_px(), p_sigma),
        pinhole_rms_arcsec: p_rms,
    };
    let n = stars.len();
    let mut notes = Vec::new();
    for model in [LensModel::RadialCentre, LensModel::Radial] {
        let min = if model == LensModel::RadialCentre {
            MIN_STARS_CENTRE
        } else {
            MIN_STARS_K1
        };
        if n < min {
            notes.push(format!("{}: {n} stars, fewer than {min}", model.as_str()));
            continue;
        }
        let Some(fit) = refine(model, &p_att, &p_cam, stars) else {
            notes.push(format!("{}: the fit did not converge", model.as_str()));
            continue;
        };
        let k1_sigma_px =
            fit.sigmas[1] * fit.camera.focal_px() * corner_radius(&fit.camera).powi(3);
        if k1_sigma_px > K1_CORNER_SIGMA_PX {
            notes.push(format!(
                "{}: k1 undetermined (corner sigma {k1_sigma_px:.2} px > {K1_CORNER_SIGMA_PX} px)",
                model.as_str()
            ));
            continue;
        }
        if model == LensModel::RadialCentre {
            let limit = CENTRE_SIGMA_PX;
            let worst = fit.sigmas[2].max(fit.sigmas[3]);
            if worst > limit {
                notes.push(format!(
                    "{}: principal point undetermined (sigma {worst:.1} px > {limit:.1} px)",
                    model.as_str()
                ));
                continue;
            }
        }
        let p = fit.camera.params();
        let s = &fit.sigmas;
        notes.push(format!(
            "{}: kept (k1 corner sigma {k1_sigma_px:.3} px)",
            model.as_str()
        ));
        report.model = model;
        report.focal_px = fitted(p.focal_px, s[0]);
        report.k1 = fitted(p.k1, s[1]);
        if model == LensModel::RadialCentre {
            report.cx_px = fitted(p.cx, s[2]);
            report.cy_px = fitted(p.cy, s[3]);
        }
        report.rms_arcsec = fit.rms_arcsec;
        report.note = notes.join("; ");
        return (fit.attitude, fit.camera, report);
    }
    notes.push("pinhole kept".to_owned());
    report.note = notes.join("; ");
    (p_att, p_cam, report)
}
