//! `Star`, its `Motion` and its `Source`.

use boresight_frames::{Icrs, UnitVector};

/// One catalogue star at the catalogue's epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Star {
    /// Hipparcos catalogue number.
    pub hip: u32,
    /// Direction (ICRS, barycentric) at the catalogue's epoch.
    pub direction: UnitVector<Icrs>,
    /// Johnson V magnitude; for [`Source::Hip2Hp`] stars the Hipparcos magnitude Hp instead.
    pub v_mag: f64,
    /// Johnson B-V colour index, where the source gives one.
    pub b_v: Option<f64>,
    /// Proper motion and parallax; `None` when the source has no astrometric motion for this
    /// star (it then keeps its direction at every epoch).
    pub motion: Option<Motion>,
    /// Where the star's numbers come from.
    pub source: Source,
}

impl Star {
    /// Right ascension and declination in degrees, RA in `[0, 360)`.
    pub fn ra_dec_deg(&self) -> (f64, f64) {
        let (ra, dec) = self.direction.to_lon_lat();
        (ra.to_degrees(), dec.to_degrees())
    }
}

/// Space motion of a star at the catalogue's epoch, in the Hipparcos conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Proper motion in right ascension, `mu_alpha* = mu_alpha cos(dec)`, mas/yr.
    pub pm_ra_cosdec_mas_yr: f64,
    /// Proper motion in declination, `mu_delta`, mas/yr.
    pub pm_dec_mas_yr: f64,
    /// Trigonometric parallax, mas (may be zero or negative in Hipparcos: the motion is still
    /// applied, since without a radial velocity the direction does not depend on distance).
    pub parallax_mas: f64,
    /// Radial proper motion `mu_r = v_r * parallax / A` (A = 4.740470446 km yr/s), the rate of
    /// change of log distance, in mas/yr. Hipparcos has no radial velocities: zero at the
    /// source epoch; propagation makes it non-zero (the tangential motion turns radial), and
    /// keeping it is what makes propagation exactly reversible.
    pub radial_pm_mas_yr: f64,
}

impl Motion {
    /// A motion with no radial velocity.
    pub fn new(pm_ra_cosdec_mas_yr: f64, pm_dec_mas_yr: f64, parallax_mas: f64) -> Self {
        Self {
            pm_ra_cosdec_mas_yr,
            pm_dec_mas_yr,
            parallax_mas,
            radial_pm_mas_yr: 0.0,
        }
    }

    /// The radial velocity in km/s implied by `radial_pm_mas_yr`, where the parallax is
    /// positive.
    pub fn radial_velocity_km_s(&self) -> Option<f64> {
        (self.parallax_mas > 0.0)
            .then(|| self.radial_pm_mas_yr * crate::propagation::AU_KM_YR_S / self.parallax_mas)
    }
}

/// Where a star's numbers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Source {
    /// Position, proper motion and parallax from the Hipparcos new reduction (CDS I/311,
    /// `hip2.dat`, van Leeuwen 2007); V and B-V by HIP number from `d3-celestial`
    /// (the original Hipparcos V). Flag `hip2` in the bundled file.
    Hip2,
    /// One of the 262 entries of the original catalogue missing from `hip2.dat`: J2000
    /// position, V and B-V from `d3-celestial`, no proper motion (`motion` is `None`).
    /// Flag `d3` in the bundled file.
    D3Only,
    /// Read straight from `hip2.dat`: `v_mag` holds Hp, the Hipparcos magnitude, not V, and
    /// B-V is the I/311 colour index. Flag `hip2hp`.
    Hip2Hp,
    /// Read from the original Hipparcos main catalogue (CDS I/239, `hip_main.dat`, ESA 1997).
    /// Flag `hipmain`.
    HipMain,
}

impl Source {
    /// The flag used in the bundled CSV.
    pub fn flag(self) -> &'static str {
        match self {
            Source::Hip2 => "hip2",
            Source::D3Only => "d3",
            Source::Hip2Hp => "hip2hp",
            Source::HipMain => "hipmain",
        }
    }

    /// The source of a bundled-CSV flag.
    pub fn from_flag(flag: &str) -> Option<Self> {
        [
            Source::Hip2,
            Source::D3Only,
            Source::Hip2Hp,
            Source::HipMain,
        ]
        .into_iter()
        .find(|s| s.flag() == flag)
    }
}
