//! The attitude of a hypothesis from matched pairs: [`crate::attitude::quest`] (the q-method
//! when QUEST does not converge), with Shuster's covariance. Used on the hot path for the three
//! pairs of a triangle hypothesis and for the refined solution from every matched star.

use nalgebra::{Matrix3, UnitQuaternion};

use crate::attitude::{AttitudeError, Observation, q_method, quest};

/// The ICRS -> camera rotation of the observations and its covariance (small rotation vector
/// in the camera frame, rad^2); `None` when the geometry is degenerate.
pub(crate) fn solve(observations: &[Observation]) -> Option<(UnitQuaternion<f64>, Matrix3<f64>)> {
    let solution = match quest(observations) {
        Ok(solution) => solution,
        Err(AttitudeError::NoConvergence { .. }) => q_method(observations).ok()?,
        Err(_) => return None,
    };
    Some((*solution.attitude.quaternion(), solution.covariance))
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_frames::{Camera, Icrs, UnitVector};
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn exact_pairs_recover_the_rotation_and_parallel_ones_are_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut unit = || {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize()
        };
        for _ in 0..100 {
            let truth = UnitQuaternion::from_scaled_axis(unit() * 3.0);
            let observations: Vec<Observation> = (0..3)
                .map(|_| {
                    let r = unit();
                    Observation::new(
                        UnitVector::<Icrs>::from_unit_unchecked(r),
                        UnitVector::<Camera>::from_unit_unchecked(truth * r),
                        1e-5,
                    )
                })
                .collect();
            let (q, _) = solve(&observations).unwrap();
            // Noise-free pairs: exact to rounding (1e-10 rad, QUEST's stated f64 accuracy
            // for well-spread vectors is far better).
            assert!(q.angle_to(&truth) < 1e-10);
        }
        let r = UnitVector::<Icrs>::from_unit_unchecked(Vector3::z());
        let b = UnitVector::<Camera>::from_unit_unchecked(Vector3::z());
        assert!(solve(&[Observation::new(r, b, 1e-5), Observation::new(r, b, 1e-5)]).is_none());
    }
}
