//! Rigorous epoch propagation: straight-line space motion, as in the Hipparcos Catalogue
//! (ESA 1997, vol. 1, sec. 1.2.8) and SOFA's `iauPmsafe` (without light-time).
//!
//! The star moves uniformly in a straight line. With `u` the unit direction, `mu` the
//! tangential proper-motion vector (rad/yr) and `mu_r` the radial proper motion (1/yr), the
//! position at time `t` (in units of the distance at the epoch) is
//! `x(t) = u (1 + mu_r t) + mu t`, the new direction is `x / |x|`, and the new motion is the
//! constant velocity `mu + mu_r u` seen from the new distance `|x|`, split again into its
//! tangential and radial parts. The parallax scales as `1 / |x|`. Nothing is linearised, so
//! moving a star forward and back returns it to within rounding.

use nalgebra::Vector3;

use crate::Motion;

/// The astronomical unit in km times one Julian year in s, over one year: 4.740470446 km yr/s
/// turns mas/yr times kpc into km/s (ESA 1997, vol. 1, table 1.2.2).
pub(crate) const AU_KM_YR_S: f64 = 4.740_470_446;

/// Radians per milliarcsecond.
pub(crate) const RAD_PER_MAS: f64 = std::f64::consts::PI / (180.0 * 3600.0 * 1000.0);

/// The local triad at direction `u`: `p` towards increasing RA, `q` towards increasing Dec.
/// Well defined at the poles too (RA from atan2 gives some valid meridian).
pub(crate) fn triad(u: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let ra = u.y.atan2(u.x);
    let (s, c) = ra.sin_cos();
    let p = Vector3::new(-s, c, 0.0);
    let q = u.cross(&p);
    (p, q)
}

/// Moves direction `u` with `motion` by `dt_years` Julian years.
pub(crate) fn propagate(
    u: &Vector3<f64>,
    motion: &Motion,
    dt_years: f64,
) -> (Vector3<f64>, Motion) {
    let (p, q) = triad(u);
    let mu =
        p * (motion.pm_ra_cosdec_mas_yr * RAD_PER_MAS) + q * (motion.pm_dec_mas_yr * RAD_PER_MAS);
    let velocity = mu + u * (motion.radial_pm_mas_yr * RAD_PER_MAS);
    let x = u + velocity * dt_years;
    let f = x.norm();
    let u1 = x / f;
    let v1 = velocity / f;
    let radial = u1.dot(&v1);
    let tangential = v1 - u1 * radial;
    let (p1, q1) = triad(&u1);
    let motion1 = Motion {
        pm_ra_cosdec_mas_yr: p1.dot(&tangential) / RAD_PER_MAS,
        pm_dec_mas_yr: q1.dot(&tangential) / RAD_PER_MAS,
        parallax_mas: motion.parallax_mas / f,
        radial_pm_mas_yr: radial / RAD_PER_MAS,
    };
    (u1, motion1)
}

/// The linear (flat) formula, for the tests: RA and Dec change at constant rates
/// `mu_alpha* / cos(dec)` and `mu_delta`. Returns (ra, dec) in radians.
#[cfg(test)]
pub(crate) fn linear_ra_dec(ra: f64, dec: f64, motion: &Motion, dt_years: f64) -> (f64, f64) {
    (
        ra + motion.pm_ra_cosdec_mas_yr * RAD_PER_MAS / dec.cos() * dt_years,
        dec + motion.pm_dec_mas_yr * RAD_PER_MAS * dt_years,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testdata::{D3_J2000, HIP2_LINES};
    use crate::{Catalog, parse_hip2};
    use boresight_frames::{ARCSEC_PER_RAD, Icrs, UnitVector};

    fn hip2() -> Catalog {
        parse_hip2(HIP2_LINES, "testdata hip2.dat").expect("test lines parse")
    }

    #[test]
    fn high_proper_motion_stars_reach_d3_celestial_j2000() {
        let j2000 = hip2().propagate_to(2000.0);
        for &(hip, ra, dec) in D3_J2000 {
            let star = j2000.star(hip).expect("star in test data");
            let d3 = UnitVector::<Icrs>::from_lon_lat(ra.to_radians(), dec.to_radians());
            let err = star.direction.angle_to(&d3) * ARCSEC_PER_RAD;
            // d3-celestial rounds to 1e-4 deg (0.36" in Dec, less in RA*cos Dec: at most
            // 0.25" off) and used the 1997 astrometry, which differs from hip2's by a few
            // mas/yr; 0.5" is the bound. Barnard's star moves ~90" in these 8.75 yr,
            // so a missing or wrong propagation fails by far.
            assert!(err < 0.5, "HIP {hip}: {err:.3} arcsec from d3-celestial");
        }
        let barnard_1991 = hip2().star(87937).expect("Barnard's star").direction;
        let barnard_2000 = j2000.star(87937).expect("Barnard's star").direction;
        let moved = barnard_1991.angle_to(&barnard_2000) * ARCSEC_PER_RAD;
        // 10.36"/yr for 8.75 yr = 90.7"; the check against d3 above is only meaningful if
        // the star really moved that far.
        assert!((moved - 90.7).abs() < 0.5, "Barnard moved {moved}");
    }

    #[test]
    fn rigorous_matches_linear_for_a_slow_star() {
        // HIP 1: about 5 mas/yr. Over 10 yr the second-order terms are of order
        // (mu t)^2 tan(dec) ~ 1e-10 arcsec, far below the 1e-3 arcsec bound.
        let cat = hip2();
        let star = cat.star(1).expect("HIP 1");
        let motion = star.motion.expect("motion");
        let (ra, dec) = star.direction.to_lon_lat();
        let (u, _) = propagate(star.direction.as_vector(), &motion, 10.0);
        let (ra1, dec1) = linear_ra_dec(ra, dec, &motion, 10.0);
        let linear = UnitVector::<Icrs>::from_lon_lat(ra1, dec1);
        let err = UnitVector::<Icrs>::from_unit_unchecked(u).angle_to(&linear) * ARCSEC_PER_RAD;
        assert!(err < 1e-3, "rigorous vs linear: {err} arcsec");
        // And the motion really was applied: 10 yr of ~4.7 mas/yr is ~0.047".
        let moved = star.direction.angle_to(&linear) * ARCSEC_PER_RAD;
        assert!((moved - 0.0471).abs() < 0.002, "moved {moved}");
    }

    #[test]
    fn round_trip_is_exact() {
        let cat = hip2().propagate_to(2000.0);
        let back = cat.propagate_to(2030.0).propagate_to(2000.0);
        for (a, b) in cat.stars().iter().zip(back.stars()) {
            let err = a.direction.angle_to(&b.direction) * ARCSEC_PER_RAD;
            // Straight-line motion is reversible; what remains is rounding, ~1e-16 rad per
            // step (2e-11 arcsec). 1e-6 arcsec is the bound.
            assert!(err < 1e-6, "HIP {}: round trip {err} arcsec", a.hip);
            let (ma, mb) = (a.motion.expect("m"), b.motion.expect("m"));
            // Proper motions come back to rounding too (1e-9 mas/yr of ~1e4).
            assert!((ma.pm_ra_cosdec_mas_yr - mb.pm_ra_cosdec_mas_yr).abs() < 1e-6);
            assert!((ma.pm_dec_mas_yr - mb.pm_dec_mas_yr).abs() < 1e-6);
            assert!((ma.parallax_mas - mb.parallax_mas).abs() < 1e-9);
        }
        // The 30-year excursion was real: Barnard's star moves ~311".
        let far = cat.propagate_to(2030.0);
        let b0 = cat.star(87937).expect("Barnard").direction;
        let b1 = far.star(87937).expect("Barnard").direction;
        assert!(b0.angle_to(&b1) * ARCSEC_PER_RAD > 300.0);
    }

    #[test]
    fn hifitime_epoch_matches_decimal_year() {
        let cat = hip2();
        // J2000.0 is 2000-01-01T12:00:00 TT.
        let epoch =
            hifitime::Epoch::from_gregorian(2000, 1, 1, 12, 0, 0, 0, hifitime::TimeScale::TT);
        assert!((crate::julian_year_tt(epoch) - 2000.0).abs() < 1e-12);
        let a = cat.propagate_to_epoch(epoch);
        let b = cat.propagate_to(2000.0);
        for (x, y) in a.stars().iter().zip(b.stars()) {
            // Same epoch to ~1e-12 yr: Barnard's star moves 1e-11".
            assert!(x.direction.angle_to(&y.direction) * ARCSEC_PER_RAD < 1e-9);
        }
    }
}
