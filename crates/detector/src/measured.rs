//! Centroids to the identification's input: [`MeasuredStar`]s from pixel centroids through a
//! [`CameraModel`], and the one flux-to-magnitude rule.
//!
//! Every caller that hands centroids to `boresight-starid` goes through [`measured_stars`]: the
//! campaign pipeline (`boresight-sim`), the command line's `identify`, the identify-then-
//! calibrate step (`boresight-telemetry`) and the identification bench. The direction is the
//! camera's [`CameraModel::unproject`] (distortion included) and the angular sigma is the
//! pixel sigma over the focal length.

use boresight_starid::MeasuredStar;

use crate::CameraModel;

/// The instrumental magnitude of a background-subtracted flux (any unit): `-2.5 log10(flux)`,
/// `None` for a flux that is not finite and positive. Only differences of these magnitudes
/// mean anything (the brightness ranking the identification uses).
pub fn flux_magnitude(flux: f64) -> Option<f64> {
    if flux.is_finite() && flux > 0.0 {
        Some(-2.5 * flux.log10())
    } else {
        None
    }
}

/// Fills `out` with one [`MeasuredStar`] per centroid (pixels, with its magnitude if known),
/// in the order given (brightest first, as the identification expects): the direction
/// unprojected by `camera`, the sigma `sigma_px / focal length` radians.
pub fn measured_stars(
    camera: &CameraModel,
    centroids: impl IntoIterator<Item = ([f64; 2], Option<f64>)>,
    sigma_px: f64,
    out: &mut Vec<MeasuredStar>,
) {
    out.clear();
    let sigma_rad = sigma_px / camera.focal_px();
    out.extend(
        centroids
            .into_iter()
            .map(|(pixel, magnitude)| MeasuredStar {
                direction: camera.unproject(pixel),
                sigma_rad,
                magnitude,
            }),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_stars_unproject_through_the_camera() {
        // Oracle: the pinhole by hand, (x - cx, y - cy, f) normalised.
        let camera = CameraModel::pinhole(1024, 768, 5.0).unwrap();
        let f = camera.focal_px();
        let centroids = [([512.0, 384.0], Some(3.0)), ([100.5, 700.25], None)];
        let mut out = vec![];
        measured_stars(&camera, centroids, 0.2, &mut out);
        assert_eq!(out.len(), 2);
        for (m, (p, mag)) in out.iter().zip(centroids) {
            let v = nalgebra::Vector3::new(p[0] - 512.0, p[1] - 384.0, f).normalize();
            assert!((m.direction.as_vector() - v).norm() < 1e-15, "{m:?}");
            assert_eq!(m.sigma_rad, 0.2 / f);
            assert_eq!(m.magnitude, mag);
        }
        // The buffer is refilled, not appended to.
        measured_stars(&camera, [([0.0, 0.0], None)], 0.2, &mut out);
        assert_eq!(out.len(), 1);
    }

    #[test]
    fn flux_magnitudes_rank_by_brightness_and_refuse_bad_flux() {
        assert_eq!(flux_magnitude(1.0), Some(0.0));
        // A hundred times the flux is five magnitudes brighter.
        let (a, b) = (flux_magnitude(100.0).unwrap(), flux_magnitude(1.0).unwrap());
        assert!((b - a - 5.0).abs() < 1e-12);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(flux_magnitude(bad), None);
        }
    }
}
