//! The plate's fit once a trial focal length identified: alternating least squares of the
//! attitude and the focal length on the matched stars, the final matching of every catalogue
//! star the fitted camera puts on the image, and the fitted plate's report. Every direction
//! and pixel goes through the image's [`CameraModel`](boresight_detector::CameraModel) at the
//! focal length of the moment ([`PlateSky::camera`]).

use std::collections::HashSet;

use boresight_frames::{ARCSEC_PER_RAD, Camera, Icrs, Rotation};
use boresight_starid::attitude::{Observation, q_method, quest};

use boresight_detector::CameraModel;

use crate::lens::LensFit;
use crate::{Centroid, PlateError, PlateFit, PlateMatch, PlateSky};

/// Alternating least squares of the attitude (QUEST on the unprojected centroids) and the
/// focal length (linear in `f` given the attitude), from `(attitude, f)`.
pub(crate) fn fit(
    sky: &PlateSky,
    centroids: &[Centroid],
    pairs: &[(usize, usize)],
    mut attitude: Rotation<Icrs, Camera>,
    mut f: f64,
) -> Option<(Rotation<Icrs, Camera>, f64)> {
    let sigma_px = sky.params().sigma_px;
    let mut observations = Vec::with_capacity(pairs.len());
    for _ in 0..20 {
        let camera = sky.camera(f).ok()?;
        let [cx, cy] = camera.principal_point();
        observations.clear();
        for &(c, s) in pairs {
            let (centroid, star) = (centroids.get(c)?, sky.star(s)?);
            observations.push(Observation::new(
                star.direction,
                camera.unproject([centroid.x, centroid.y]),
                sigma_px / f,
            ));
        }
        let solution = quest(&observations)
            .or_else(|_| q_method(&observations))
            .ok()?;
        attitude = solution.attitude;
        // f minimising sum |(x, y) - c - f (X, Y)|^2 with (X, Y) the predicted tangent
        // coordinates (the pinhole is linear in f).
        let (mut num, mut den) = (0.0, 0.0);
        for &(c, s) in pairs {
            let (centroid, star) = (centroids.get(c)?, sky.star(s)?);
            let v = attitude.apply(&star.direction);
            let v = v.as_vector();
            if v.z <= 0.0 {
                return None;
            }
            let (tx, ty) = (v.x / v.z, v.y / v.z);
            num += (centroid.x - cx) * tx + (centroid.y - cy) * ty;
            den += tx * tx + ty * ty;
        }
        // All stars at the centre: the scale is not observable; keep the trial's.
        if den.is_nan() || den <= 0.0 {
            return Some((attitude, f));
        }
        let f_new = num / den;
        if !(f_new.is_finite() && f_new > 0.0) {
            return None;
        }
        let converged = ((f_new - f) / f).abs() < 1e-10;
        f = f_new;
        if converged {
            break;
        }
    }
    Some((attitude, f))
}

/// Every index star that `(attitude, camera)` puts on the image, matched to the nearest usable
/// centroid within the match radius, closest pairs first, each centroid and star once.
/// `cone` is scratch space.
pub(crate) fn rematch(
    sky: &PlateSky,
    centroids: &[Centroid],
    usable: &[usize],
    attitude: &Rotation<Icrs, Camera>,
    camera: &CameraModel,
    cone: &mut Vec<usize>,
) -> Vec<(usize, usize)> {
    let p = sky.params();
    let (w, h) = (f64::from(p.width_px), f64::from(p.height_px));
    let axis = attitude.inverse().apply(&camera.boresight());
    sky.index()
        .cone_into(&axis, camera.corner_radius_rad() * 1.02, cone);
    let r2 = p.match_radius_px * p.match_radius_px;
    let margin = p.match_radius_px;
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for &s in cone.iter() {
        let Some(star) = sky.star(s) else { continue };
        let Some([x, y]) = camera.project(&attitude.apply(&star.direction)) else {
            continue;
        };
        if !(-margin..=w + margin).contains(&x) || !(-margin..=h + margin).contains(&y) {
            continue;
        }
        for &c in usable {
            let Some(centroid) = centroids.get(c) else {
                continue;
            };
            let d2 = (centroid.x - x).powi(2) + (centroid.y - y).powi(2);
            if d2 <= r2 {
                candidates.push((d2, c, s));
            }
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used_c = HashSet::new();
    let mut used_s = HashSet::new();
    let mut pairs = Vec::new();
    for (_, c, s) in candidates {
        if used_c.contains(&c) || used_s.contains(&s) {
            continue;
        }
        used_c.insert(c);
        used_s.insert(s);
        pairs.push((c, s));
    }
    pairs.sort_unstable();
    pairs
}

/// The matched pairs as (catalogue direction, centroid pixel).
pub(crate) fn pair_stars(
    sky: &PlateSky,
    centroids: &[Centroid],
    pairs: &[(usize, usize)],
) -> Vec<(boresight_frames::UnitVector<Icrs>, [f64; 2])> {
    pairs
        .iter()
        .filter_map(|&(c, s)| {
            let (centroid, star) = (centroids.get(c)?, sky.star(s)?);
            Some((star.direction, [centroid.x, centroid.y]))
        })
        .collect()
}

/// The fitted plate under `camera` (the kept lens model): the matched stars with their
/// residuals, the image centre, the fitted focal length and field.
#[allow(clippy::too_many_arguments)]
pub(crate) fn report(
    sky: &PlateSky,
    centroids: &[Centroid],
    pairs: &[(usize, usize)],
    attitude: Rotation<Icrs, Camera>,
    camera: CameraModel,
    lens: LensFit,
    trial_f: f64,
    identified: usize,
) -> Result<PlateFit, PlateError> {
    let mut matched = Vec::with_capacity(pairs.len());
    let mut sum = 0.0;
    for &(c, s) in pairs {
        let (Some(centroid), Some(star)) = (centroids.get(c), sky.star(s)) else {
            continue;
        };
        let measured = camera.unproject([centroid.x, centroid.y]);
        let predicted = attitude.apply(&star.direction);
        let residual = measured.angle_to(&predicted) * ARCSEC_PER_RAD;
        sum += residual * residual;
        let (ra, dec) = star.direction.to_lon_lat();
        matched.push(PlateMatch {
            ra_deg: ra.to_degrees().rem_euclid(360.0),
            dec_deg: dec.to_degrees(),
            hip: star.hip,
            v_mag: star.v_mag,
            centroid: c,
            x: centroid.x,
            y: centroid.y,
            residual_arcsec: residual,
        });
    }
    // The image centre's direction (the boresight's when the principal point is there).
    let (w, h) = (f64::from(camera.width_px()), f64::from(camera.height_px()));
    let centre = attitude
        .inverse()
        .apply(&camera.unproject([w / 2.0, h / 2.0]));
    let (ra, dec) = centre.to_lon_lat();
    Ok(PlateFit {
        attitude,
        centre_ra_deg: ra.to_degrees().rem_euclid(360.0),
        centre_dec_deg: dec.to_degrees(),
        focal_px: camera.focal_px(),
        fov_deg: camera.horizontal_fov_rad().to_degrees(),
        trial_focal_px: trial_f,
        identified,
        residual_rms_arcsec: if matched.is_empty() {
            0.0
        } else {
            (sum / matched.len() as f64).sqrt()
        },
        matched,
        camera,
        lens,
    })
}
