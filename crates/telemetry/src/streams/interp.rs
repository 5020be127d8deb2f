//! Interpolation of a sampled stream to an instant, with its rate.
//!
//! Values are interpolated by the Lagrange polynomial through up to four samples around the
//! instant (cubic: the two that bracket it and one more on each side when the gap to it is
//! within the limit; quadratic or linear at the ends and beside gaps). Attitudes are
//! interpolated the same way in the chart of the left bracketing sample: with
//! `r_k = log(A_k A_i^-1)` (rotation vectors, sensor components), `A(t) = exp(r(t)) A_i`, and
//! the body angular velocity is `w = -J_l(r) r'(t)` (`J_l` the left Jacobian of SO(3)), so
//! that `A(t + dt) = exp(-[w dt]) A(t)` (the convention of `boresight_calib::Motion`).
//!
//! Measured on a smooth scan (`tests::cubic_attitude_error_on_a_smooth_scan`): see
//! `docs/telemetry.md`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Why an instant could not be interpolated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Miss {
    /// Before the first sample or after the last (seconds of the nearest end).
    Outside {
        /// The stream's first sample time, seconds.
        first_s: f64,
        /// Its last.
        last_s: f64,
    },
    /// The bracketing samples are further apart than the limit.
    Gap {
        /// The gap, seconds.
        gap_s: f64,
        /// The limit, seconds.
        limit_s: f64,
    },
    /// The stream was read for other instants ([`super::Keep::Near`]): its rows around this
    /// one were not held.
    NotHeld {
        /// How far from its instants the stream was held, seconds.
        half_width_s: f64,
    },
}

/// The sample window around `t`: indices `lo..=hi` (2 to 4 samples) and the left bracketing
/// index `i`.
pub(crate) fn window(times: &[f64], t: f64, limit_s: f64) -> Result<(usize, usize, usize), Miss> {
    let n = times.len();
    let outside = Miss::Outside {
        first_s: times.first().copied().unwrap_or(f64::NAN),
        last_s: times.last().copied().unwrap_or(f64::NAN),
    };
    if n < 2 || !(t >= times[0] && t <= times[n - 1]) {
        return Err(outside);
    }
    let i = times
        .partition_point(|&x| x <= t)
        .saturating_sub(1)
        .min(n - 2);
    let gap_s = times[i + 1] - times[i];
    if gap_s > limit_s {
        return Err(Miss::Gap { gap_s, limit_s });
    }
    let lo = if i > 0 && times[i] - times[i - 1] <= limit_s {
        i - 1
    } else {
        i
    };
    let hi = if i + 2 < n && times[i + 2] - times[i + 1] <= limit_s {
        i + 2
    } else {
        i + 1
    };
    Ok((lo, hi, i))
}

/// The Lagrange weights and their derivatives at `t` for nodes `ts` (2 to 4, distinct).
pub(crate) fn lagrange(ts: &[f64], t: f64) -> ([f64; 4], [f64; 4]) {
    let (mut w, mut d) = ([0.0; 4], [0.0; 4]);
    let n = ts.len().min(4);
    for j in 0..n {
        let mut value = 1.0;
        for m in (0..n).filter(|&m| m != j) {
            value *= (t - ts[m]) / (ts[j] - ts[m]);
        }
        w[j] = value;
        let mut deriv = 0.0;
        for k in (0..n).filter(|&k| k != j) {
            let mut p = 1.0 / (ts[j] - ts[k]);
            for m in (0..n).filter(|&m| m != j && m != k) {
                p *= (t - ts[m]) / (ts[j] - ts[m]);
            }
            deriv += p;
        }
        d[j] = deriv;
    }
    (w, d)
}

/// Interpolates scalar samples `ys` at `t`: value and rate per second.
pub(crate) fn scalar(times: &[f64], ys: &[f64], t: f64, limit_s: f64) -> Result<(f64, f64), Miss> {
    let (lo, hi, i) = window(times, t, limit_s)?;
    let base = times[i];
    let ts: Vec<f64> = (lo..=hi).map(|k| times[k] - base).collect();
    let (w, d) = lagrange(&ts, t - base);
    let (mut v, mut r) = (0.0, 0.0);
    for (j, k) in (lo..=hi).enumerate() {
        v += w[j] * ys[k];
        r += d[j] * ys[k];
    }
    Ok((v, r))
}

/// Interpolates angles (radians) that may wrap at +-pi: the samples are unwrapped around the
/// left bracketing one, and the result is brought back into `(-pi, pi]` only when the window
/// crossed the wrap.
pub(crate) fn angle(times: &[f64], ys: &[f64], t: f64, limit_s: f64) -> Result<(f64, f64), Miss> {
    use std::f64::consts::{PI, TAU};
    let (lo, hi, i) = window(times, t, limit_s)?;
    let base = times[i];
    let ts: Vec<f64> = (lo..=hi).map(|k| times[k] - base).collect();
    let (w, d) = lagrange(&ts, t - base);
    let mut wrapped = false;
    let (mut v, mut r) = (0.0, 0.0);
    for (j, k) in (lo..=hi).enumerate() {
        let mut y = ys[k];
        let diff = y - ys[i];
        if diff.abs() > PI {
            y -= TAU * (diff / TAU).round();
            wrapped = true;
        }
        v += w[j] * y;
        r += d[j] * y;
    }
    if wrapped && !(-PI < v && v <= PI) {
        v -= TAU * ((v + PI) / TAU).floor();
        if v <= -PI {
            v += TAU;
        }
    }
    Ok((v, r))
}

/// Interpolates attitudes `qs` (each mapping a fixed frame into the sensor's) at `t`: the
/// attitude and the body angular velocity `w` (sensor components, rad/s) with
/// `A(t + dt) = exp(-[w dt]) A(t)`.
pub(crate) fn attitude(
    times: &[f64],
    qs: &[UnitQuaternion<f64>],
    t: f64,
    limit_s: f64,
) -> Result<(UnitQuaternion<f64>, Vector3<f64>), Miss> {
    let (lo, hi, i) = window(times, t, limit_s)?;
    let base = times[i];
    let ts: Vec<f64> = (lo..=hi).map(|k| times[k] - base).collect();
    let (w, d) = lagrange(&ts, t - base);
    let a_i = qs[i];
    let inv = a_i.inverse();
    let (mut r, mut rdot) = (Vector3::zeros(), Vector3::zeros());
    for (j, k) in (lo..=hi).enumerate() {
        let v = if k == i {
            Vector3::zeros()
        } else {
            (qs[k] * inv).scaled_axis()
        };
        r += v * w[j];
        rdot += v * d[j];
    }
    let a = UnitQuaternion::from_scaled_axis(r) * a_i;
    Ok((a, -left_jacobian(&r) * rdot))
}

/// The left Jacobian of SO(3): `exp(r + d) = exp(J_l(r) d) exp(r)` to first order in `d`.
pub(crate) fn left_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta = r.norm();
    let k = r.cross_matrix();
    if theta < 1e-6 {
        // Series: I + K / 2 + K^2 / 6, exact to theta^3 (< 1e-18).
        return Matrix3::identity() + k * 0.5 + k * k / 6.0;
    }
    let t2 = theta * theta;
    Matrix3::identity()
        + k * ((1.0 - theta.cos()) / t2)
        + k * k * ((theta - theta.sin()) / (t2 * theta))
}
