//! The public surface: results serialise and are `Send + Sync`.

use super::*;

#[test]
fn results_round_trip_through_ron_and_are_send_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<FullModelFit>();
    send_sync::<TwoAngleEstimate>();
    send_sync::<PaperEstimate>();
    send_sync::<Observation>();
    let s = Scenario::issue(chain_truth());
    let (frames, _) = simulate(&Scenario { frames: 50, ..s }, 12);
    let fit = fit_full_model(&s.mounts, &frames, &FullModelParams::default()).unwrap();
    let text = ron::ser::to_string_pretty(&fit, ron::ser::PrettyConfig::default()).unwrap();
    let back: FullModelFit = ron::from_str(&text).unwrap();
    // RON writes f64 with round-trip precision: the chain is identical.
    assert_eq!(back.model, fit.model);
    assert_eq!(back.sigmas, fit.sigmas);
    let obs_text = ron::to_string(&frames[0]).unwrap();
    let obs_back: Observation = ron::from_str(&obs_text).unwrap();
    // The numbers come back exactly; a quaternion is normalised again on reading, which may
    // move its last bit: the attitudes agree to 1e-15 rad, everything else exactly.
    let o = &frames[0];
    assert!(obs_back.tracker.angle_to(&o.tracker) < 1e-15);
    let (cb, co) = (obs_back.camera.unwrap(), o.camera.unwrap());
    assert!(cb.attitude.angle_to(&co.attitude) < 1e-15);
    assert_eq!(cb.cov, co.cov);
    assert_eq!(
        (
            obs_back.time_s,
            obs_back.frame_id,
            obs_back.tracker_cov,
            obs_back.angles
        ),
        (o.time_s, o.frame_id, o.tracker_cov, o.angles)
    );
}
