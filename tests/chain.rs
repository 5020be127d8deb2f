//! The gimbal chain end to end: a simulated truth, the paper's prediction, and the misalignment.

use boresight_frames::gimbal::{GimbalAngles, Mounts};
use boresight_frames::misalignment::{ChainErrors, PaperMisalignment};
use boresight_frames::{Camera, Icrs, NominalCamera, Rotation, StarTracker};

#[test]
fn paper_t_is_recovered_from_a4_a3_inverse_at_any_pose() {
    let deg = std::f64::consts::PI / 180.0;
    let paper = PaperMisalignment {
        d_alpha: 0.75 * deg,
        d_beta: 1.0 * deg,
    };
    let truth = ChainErrors::from_paper(&paper);
    let mounts = Mounts::identity();
    let a0 = Rotation::<Icrs, StarTracker>::from_axis_angle([0.2, 0.5, -0.3], 2.0).unwrap();
    for (outer, inner) in [(0.0, 0.0), (30.0, -20.0), (-80.0, 55.0)] {
        let angles = GimbalAngles::new(outer * deg, inner * deg).unwrap();
        let a3 = mounts.predicted_camera(&a0, &angles);
        let a4: Rotation<Icrs, Camera> = truth.camera_attitude(&mounts, &a0, &angles);
        let t: Rotation<NominalCamera, Camera> = a4 * a3.inverse();
        let got = PaperMisalignment::extract_exact(&t);
        // A constant T in the camera frame is recovered exactly at every pose: 1e-12 rad.
        assert!((got.d_alpha - paper.d_alpha).abs() < 1e-12);
        assert!((got.d_beta - paper.d_beta).abs() < 1e-12);
    }
}
