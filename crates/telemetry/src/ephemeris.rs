//! Earth's velocity relative to the solar-system barycentre, so that a user can give a
//! spacecraft's geocentric velocity (`velocity_reference: Geocentric` in the system file).
//!
//! The position is VSOP87E (the `vsop87` crate: the full series, barycentric, ecliptic and
//! equinox J2000); the velocity is its central difference over +-0.01 day (truncation
//! `(w h)^2 / 6`, 5e-9 of the velocity); the ecliptic is turned to the equator by the J2000
//! obliquity 84381.406 arcsec (IAU 2006), which leaves the 23 mas frame bias between the J2000
//! mean equator and ICRS, 3 mm/s of 30 km/s. Checked against SOFA's `iauEpv00` (its own test
//! case): 1e-5 km/s, 7 micro-arcseconds of aberration.

use hifitime::Epoch;
use nalgebra::Vector3;

/// Kilometres per astronomical unit (IAU 2012, exact).
pub const KM_PER_AU: f64 = 149_597_870.7;

/// The obliquity of the ecliptic at J2000 (IAU 2006), radians.
const OBLIQUITY_J2000_RAD: f64 = 84_381.406 / 3600.0 * std::f64::consts::PI / 180.0;

/// Earth's barycentric velocity at `t`, km/s, ICRS components.
pub fn earth_barycentric_velocity_km_s(t: Epoch) -> Vector3<f64> {
    let jd = t.to_jde_tdb_days();
    let h = 0.01;
    let p = |jd: f64| {
        let c = vsop87::vsop87e::earth(jd);
        Vector3::new(c.x, c.y, c.z)
    };
    // AU per day, ecliptic.
    let v = (p(jd + h) - p(jd - h)) / (2.0 * h);
    let (c, s) = (OBLIQUITY_J2000_RAD.cos(), OBLIQUITY_J2000_RAD.sin());
    let equatorial = Vector3::new(v.x, c * v.y - s * v.z, s * v.y + c * v.z);
    equatorial * (KM_PER_AU / 86_400.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::excessive_precision)]
    fn agrees_with_sofa_epv00() {
        // SOFA's t_epv00: TDB 2400000.5 + 53411.52501161, barycentric velocity (AU/day, BCRS),
        // as SOFA prints it (more digits than an f64 holds).
        let t = Epoch::from_jde_tdb(2_400_000.5 + 53_411.525_011_61);
        let sofa = Vector3::new(
            -0.1091874268116823295e-1,
            -0.1246525461732861538e-1,
            -0.5404773180966231279e-2,
        ) * (KM_PER_AU / 86_400.0);
        let v = earth_barycentric_velocity_km_s(t);
        let err = (v - sofa).norm();
        // Measured 1.1e-5 km/s; epv00 itself claims a few mm/s against DE405.
        assert!(err < 5e-5, "{err} km/s: {v:?} vs {sofa:?}");
    }

    #[test]
    fn the_annual_speed_is_29_3_to_30_3_km_s() {
        // Perihelion early January (30.29 km/s), aphelion early July (29.29 km/s).
        let jan =
            earth_barycentric_velocity_km_s(Epoch::from_gregorian_utc_at_midnight(2026, 1, 3));
        let jul =
            earth_barycentric_velocity_km_s(Epoch::from_gregorian_utc_at_midnight(2026, 7, 6));
        assert!((jan.norm() - 30.29).abs() < 0.03, "{}", jan.norm());
        assert!((jul.norm() - 29.29).abs() < 0.03, "{}", jul.norm());
    }
}
