//! Misalignment models: the paper's constant `T`, and the physical model of the whole chain.
//!
//! # The paper's model (eqs 9-11, 15)
//!
//! The true camera is `A4 = T A3` with a constant `T = R_in(d_beta) R_out(d_alpha)` fixed in
//! the camera frame ([`PaperMisalignment`]). The paper extracts the two angles from a measured
//! `T` as `arccos T(1,1)` and `arcsin T(3,2)` ([`PaperMisalignment::extract_paper`]): the
//! arccos loses the sign of `d_alpha` and is ill-conditioned near zero. The exact extraction
//! ([`PaperMisalignment::extract_exact`]) is `d_alpha = atan2(T(1,3), T(1,1))`,
//! `d_beta = atan2(T(3,2), T(2,2))`, exact for any `T` of the model's form and sign-preserving.
//! Neither is exact everywhere: off the model's form the two are biased in different places.
//! A roll `r` applied first gives `T(1,1) = cos(d_alpha) cos(r)` exactly, which arccos reads
//! as about `sqrt(d_alpha^2 + r^2)`; an outer encoder offset seen with the inner angle moving
//! keeps `arccos T(1,1)` exact and takes `atan2(T(1,3), T(1,1))` to about `d_alpha cos beta`
//! (below, "Which encoder offsets a constant `T` reproduces").
//!
//! # The physical model ([`ChainErrors`])
//!
//! The real chain is
//!
//! ```text
//! A4 = M C4(beta + e_in) N C3(alpha + e_out) B A2
//! ```
//!
//! - `B = exp(b)`: base misalignment, a small rotation of the gimbal base before the outer axis
//!   (3 parameters; it also absorbs any error of the known mounts `C1`, `C2`);
//! - `N = Rz(gamma)`: non-orthogonality of the inner axis to the outer axis, a rotation about
//!   the outer frame's z axis between the two encoder rotations (1 parameter);
//! - `M = exp(m)`: camera mounting after the inner axis (3 parameters);
//! - `e_out`, `e_in`: encoder zero offsets.
//!
//! The encoder offsets are not separate parameters: because rotations about one axis commute,
//! `C3(alpha + e_out) = C3(alpha) C3(e_out)` and `C4(beta + e_in) = C4(e_in) C4(beta)`, so
//! `e_out` is exactly a rotation about y folded into `B` (`B' = C3(e_out) B`) and `e_in` exactly
//! a rotation about x folded into `M` (`M' = M C4(e_in)`). [`TruthChain::fold`] does this.
//!
//! Likewise a rotation between `C3` and `C4` about x or y is an inner or outer offset; only its
//! z component (`gamma`) is new. So the identifiable parameters from camera attitude data are
//! the seven of [`ChainErrors`]: `b` (3), `gamma` (1), `m` (3), provided the poses vary in both
//! encoder angles. With a fixed gimbal only the product `M C4 N C3 B` is observable (3
//! combinations). With only the outer angle moving (inner fixed at `beta0`), two combinations
//! are unobservable: `b_y` (a `B` about y commutes with `C3(alpha)`, so it moves into `M` about
//! `C4(beta0) e_y`) and `gamma` (`N` sits between the fixed `C4(beta0)` and `C3`, so it moves
//! into `M` about `C4(beta0) e_z`), each against `m_y` and `m_z`; `m_x`, `b_x` and `b_z` stay
//! observable, since a rotation about x or z does not commute with `C3`. The calibration's
//! observability report names these cases (test
//! `with_only_the_outer_angle_moving_b_y_and_gamma_trade_against_m_y_and_m_z` in calib).
//!
//! The paper's `T` is the special case `B = I`, `gamma = 0`, `M = T` (the nominal camera is the
//! inner frame), so [`ChainErrors::from_paper`] embeds it. Which encoder offsets a
//! constant `T` reproduces: an inner offset `e_in` always (`C4(beta + e_in) = C4(e_in)
//! C4(beta)`, so `T = C4(e_in)` at every pose); an outer offset `e` whenever the inner angle is
//! zero, whatever the outer angle (`T = C4(beta) C3(e) C4(-beta)`). At inner angle `beta` that
//! `T` differs from the one at zero by the angle `2 acos(cos^2(e/2) + sin^2(e/2) cos beta)`, and
//! its first row is `(cos e, -sin e sin beta, sin e cos beta)`: `arccos T(1,1) = |e|` at every
//! pose, exact but for the sign, while `atan2(T(1,3), T(1,1))` follows `e cos beta` (test
//! `an_outer_encoder_offset_is_exact_under_arccos_and_follows_cos_b_under_atan2` in calib).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::gimbal::{GimbalAngles, Mounts, about_x, about_y, about_z};
use crate::{Camera, GimbalBase, Icrs, NominalCamera, Rotation, StarTracker};

/// The paper's two misalignment angles, radians: `T = R_in(d_beta) R_out(d_alpha)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperMisalignment {
    /// `d_alpha`: the rotation about y (the outer axis's shape), radians.
    pub d_alpha: f64,
    /// `d_beta`: the rotation about x (the inner axis's shape), radians.
    pub d_beta: f64,
}

impl PaperMisalignment {
    /// `T = R_in(d_beta) R_out(d_alpha)`, fixed in the camera frame: `A4 = T A3`.
    pub fn rotation(&self) -> Rotation<NominalCamera, Camera> {
        Rotation::tagged(about_x(self.d_beta) * about_y(self.d_alpha))
    }

    /// The paper's eq 15 matrix, written out element by element.
    pub fn matrix_eq15(&self) -> Matrix3<f64> {
        let (sa, ca) = self.d_alpha.sin_cos();
        let (sb, cb) = self.d_beta.sin_cos();
        Matrix3::new(ca, 0.0, sa, sa * sb, cb, -ca * sb, -sa * cb, sb, ca * cb)
    }

    /// The paper's extraction (eq 17): `d_alpha = arccos T(1,1)`, `d_beta = arcsin T(3,2)`.
    ///
    /// Kept for reproduction. Its flaws: `arccos` returns `|d_alpha|` (the sign is lost), it
    /// is ill-conditioned near zero (an error `e` in `T(1,1)` gives `sqrt(2 e)` in the angle),
    /// and `T(1,1)` also shrinks with any roll error, which it reads as `d_alpha`.
    pub fn extract_paper(t: &Rotation<NominalCamera, Camera>) -> Self {
        let m = t.matrix();
        Self {
            d_alpha: m[(0, 0)].clamp(-1.0, 1.0).acos(),
            d_beta: m[(2, 1)].clamp(-1.0, 1.0).asin(),
        }
    }

    /// The exact extraction: `d_alpha = atan2(T(1,3), T(1,1))`, `d_beta = atan2(T(3,2), T(2,2))`.
    /// Exact for a `T` of the model's form, sign-preserving, well conditioned at all angles.
    pub fn extract_exact(t: &Rotation<NominalCamera, Camera>) -> Self {
        let m = t.matrix();
        Self {
            d_alpha: m[(0, 2)].atan2(m[(0, 0)]),
            d_beta: m[(2, 1)].atan2(m[(1, 1)]),
        }
    }
}

/// Encoder zero offsets, radians: the encoders read `alpha` where the true angle is
/// `alpha + outer`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EncoderOffsets {
    /// Offset of the outer encoder, radians.
    pub outer: f64,
    /// Offset of the inner encoder, radians.
    pub inner: f64,
}

/// The identifiable errors of the chain: `A4 = M C4(beta) N C3(alpha) B A2` with `B = exp(base)`,
/// `N = Rz(nonorthogonality)`, `M = exp(mounting)`. See the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChainErrors {
    /// Rotation vector of `B` (gimbal-base components, radians).
    pub base: Vector3<f64>,
    /// `gamma`: the inner axis's tilt about the outer frame's z axis, radians.
    pub nonorthogonality: f64,
    /// Rotation vector of `M`, the camera mounting after the inner axis (radians).
    pub mounting: Vector3<f64>,
}

impl ChainErrors {
    /// The number of identifiable parameters.
    pub const PARAMETERS: usize = 7;

    /// Names of the parameters, in the order of [`ChainErrors::to_parameters`].
    pub const PARAMETER_NAMES: [&'static str; 7] = [
        "base_x",
        "base_y",
        "base_z",
        "nonorthogonality",
        "mounting_x",
        "mounting_y",
        "mounting_z",
    ];

    /// The paper's constant `T` as a chain: `B = I`, `gamma = 0`, `M = T`.
    pub fn from_paper(paper: &PaperMisalignment) -> Self {
        Self {
            base: Vector3::zeros(),
            nonorthogonality: 0.0,
            mounting: paper.rotation().rotation_vector(),
        }
    }

    /// `[b_x, b_y, b_z, gamma, m_x, m_y, m_z]`.
    pub fn to_parameters(&self) -> [f64; 7] {
        let (b, m) = (self.base, self.mounting);
        [b.x, b.y, b.z, self.nonorthogonality, m.x, m.y, m.z]
    }

    /// The inverse of [`ChainErrors::to_parameters`].
    pub fn from_parameters(p: &[f64; 7]) -> Self {
        Self {
            base: Vector3::new(p[0], p[1], p[2]),
            nonorthogonality: p[3],
            mounting: Vector3::new(p[4], p[5], p[6]),
        }
    }

    /// The true camera relative to the gimbal base: `M C4(beta) N C3(alpha) B`.
    pub fn base_to_camera(&self, angles: &GimbalAngles) -> Rotation<GimbalBase, Camera> {
        let b = UnitQuaternion::from_scaled_axis(self.base);
        let n = about_z(self.nonorthogonality);
        let m = UnitQuaternion::from_scaled_axis(self.mounting);
        Rotation::tagged(m * about_x(angles.inner()) * n * about_y(angles.outer()) * b)
    }

    /// The true camera attitude `A4` for a tracker attitude and encoder angles.
    pub fn camera_attitude(
        &self,
        mounts: &Mounts,
        icrs_to_tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
    ) -> Rotation<Icrs, Camera> {
        self.base_to_camera(angles) * mounts.gimbal_base_attitude(icrs_to_tracker)
    }
}

/// A simulation truth: the chain errors plus encoder offsets, before folding.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TruthChain {
    /// The chain errors.
    pub chain: ChainErrors,
    /// Encoder zero offsets.
    pub encoder: EncoderOffsets,
}

impl TruthChain {
    /// The true camera relative to the gimbal base:
    /// `M C4(beta + e_in) N C3(alpha + e_out) B`.
    pub fn base_to_camera(&self, angles: &GimbalAngles) -> Rotation<GimbalBase, Camera> {
        let shifted = GimbalAngles::new(
            angles.outer() + self.encoder.outer,
            angles.inner() + self.encoder.inner,
        )
        // Finite plus finite offsets; an infinite offset would be a caller error surfaced here.
        .unwrap_or(*angles);
        self.chain.base_to_camera(&shifted)
    }

    /// The true camera attitude `A4`.
    pub fn camera_attitude(
        &self,
        mounts: &Mounts,
        icrs_to_tracker: &Rotation<Icrs, StarTracker>,
        angles: &GimbalAngles,
    ) -> Rotation<Icrs, Camera> {
        self.base_to_camera(angles) * mounts.gimbal_base_attitude(icrs_to_tracker)
    }

    /// The identifiable chain that is exactly equivalent: `B' = C3(e_out) B`, `M' = M C4(e_in)`.
    pub fn fold(&self) -> ChainErrors {
        let b = about_y(self.encoder.outer) * UnitQuaternion::from_scaled_axis(self.chain.base);
        let m = UnitQuaternion::from_scaled_axis(self.chain.mounting) * about_x(self.encoder.inner);
        ChainErrors {
            base: b.scaled_axis(),
            nonorthogonality: self.chain.nonorthogonality,
            mounting: m.scaled_axis(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ARCSEC_PER_RAD;
    use proptest::prelude::*;

    const TEN_DEG: f64 = 10.0 * std::f64::consts::PI / 180.0;

    proptest! {
        #[test]
        fn eq15_matrix_equals_composed_rotation(a in -TEN_DEG..TEN_DEG, b in -TEN_DEG..TEN_DEG) {
            let t = PaperMisalignment { d_alpha: a, d_beta: b };
            // Products of sines and cosines: 1e-12 is generous (seen: ~2e-16).
            prop_assert!((t.rotation().matrix() - t.matrix_eq15()).abs().max() < 1e-12);
        }

        #[test]
        fn exact_extraction_round_trips_at_all_angles(
            a in -std::f64::consts::PI..std::f64::consts::PI,
            b in -std::f64::consts::PI..std::f64::consts::PI,
        ) {
            // Documented exact at all angles: eq 15 has T(1,3), T(1,1) = sin a, cos a and
            // T(3,2), T(2,2) = sin b, cos b, whatever the other angle. atan2 of elements rounded from the quaternion: 1e-14 rad, the difference
            // taken modulo 2 pi (a = -pi and pi are the same angle).
            let t = PaperMisalignment { d_alpha: a, d_beta: b };
            let back = PaperMisalignment::extract_exact(&t.rotation());
            let wrapped = |d: f64| (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            prop_assert!(wrapped(back.d_alpha - a).abs() < 1e-14, "d_alpha {} vs {a}", back.d_alpha);
            prop_assert!(wrapped(back.d_beta - b).abs() < 1e-14, "d_beta {} vs {b}", back.d_beta);
        }

        /// The physical chain against its matrices written out (eqs 4-5 and the module
        /// docs: `M C4(beta) N C3(alpha) B`), and the parameter vector's order.
        #[test]
        fn the_chain_is_its_matrices_and_its_parameters_round_trip(
            p in proptest::array::uniform7(-0.05..0.05f64),
            alpha in -3.0..3.0f64, beta in -1.5..1.5f64,
        ) {
            let chain = ChainErrors::from_parameters(&p);
            prop_assert_eq!(chain.to_parameters(), p);
            prop_assert_eq!(chain.base, Vector3::new(p[0], p[1], p[2]));
            prop_assert_eq!(chain.nonorthogonality, p[3]);
            prop_assert_eq!(chain.mounting, Vector3::new(p[4], p[5], p[6]));
            let exp = |v: Vector3<f64>| *nalgebra::Rotation3::new(v).matrix();
            let (sa, ca) = alpha.sin_cos();
            let (sb, cb) = beta.sin_cos();
            let (sg, cg) = p[3].sin_cos();
            let c3 = Matrix3::new(ca, 0.0, sa, 0.0, 1.0, 0.0, -sa, 0.0, ca);
            let c4 = Matrix3::new(1.0, 0.0, 0.0, 0.0, cb, -sb, 0.0, sb, cb);
            let n = Matrix3::new(cg, -sg, 0.0, sg, cg, 0.0, 0.0, 0.0, 1.0);
            let expected = exp(chain.mounting) * c4 * n * c3 * exp(chain.base);
            let got = chain.base_to_camera(&GimbalAngles::new(alpha, beta).unwrap()).matrix();
            // Products of five rotations: 1e-14 per element (seen ~1e-16).
            prop_assert!((got - expected).abs().max() < 1e-14);
        }

        #[test]
        fn folding_encoder_offsets_is_exact(
            e_out in -TEN_DEG..TEN_DEG, e_in in -TEN_DEG..TEN_DEG,
            g in -0.01..0.01f64,
            bx in -0.01..0.01f64, by in -0.01..0.01f64, bz in -0.01..0.01f64,
            mx in -0.01..0.01f64, my in -0.01..0.01f64, mz in -0.01..0.01f64,
            alpha in -3.0..3.0f64, beta in -1.5..1.5f64,
        ) {
            let truth = TruthChain {
                chain: ChainErrors {
                    base: Vector3::new(bx, by, bz),
                    nonorthogonality: g,
                    mounting: Vector3::new(mx, my, mz),
                },
                encoder: EncoderOffsets { outer: e_out, inner: e_in },
            };
            let angles = GimbalAngles::new(alpha, beta).unwrap();
            let folded = truth.fold().base_to_camera(&angles);
            // Exact identity; f64 products only: 1e-14 rad.
            prop_assert!(folded.angle_to(&truth.base_to_camera(&angles)) < 1e-14);
        }
    }

    #[test]
    fn paper_arccos_loses_the_sign_atan2_keeps_it() {
        let deg = std::f64::consts::PI / 180.0;
        let t = PaperMisalignment {
            d_alpha: -0.75 * deg,
            d_beta: -deg,
        };
        let paper = PaperMisalignment::extract_paper(&t.rotation());
        let exact = PaperMisalignment::extract_exact(&t.rotation());
        // arccos gives +0.75 deg for -0.75 deg (to the 1e-8 rad arccos conditioning at 0.75 deg).
        assert!((paper.d_alpha - 0.75 * deg).abs() < 1e-8);
        // arcsin of T(3,2) = sin(d_beta) is exact and keeps the sign of d_beta.
        assert!((paper.d_beta + 1.0 * deg).abs() < 1e-12);
        assert!((exact.d_alpha + 0.75 * deg).abs() < 1e-14);
        assert!((exact.d_beta + 1.0 * deg).abs() < 1e-14);
    }

    #[test]
    fn constant_t_does_not_reproduce_an_encoder_offset_once_the_gimbal_moves() {
        let deg = std::f64::consts::PI / 180.0;
        let e = 1.0 * deg;
        let truth = TruthChain {
            chain: ChainErrors::default(),
            encoder: EncoderOffsets {
                outer: e,
                inner: 0.5 * deg,
            },
        };
        // At gimbal zero the offsets are the paper's T exactly.
        let zero = GimbalAngles::zero();
        let t_fit = PaperMisalignment {
            d_alpha: e,
            d_beta: 0.5 * deg,
        };
        let paper_zero = ChainErrors::from_paper(&t_fit).base_to_camera(&zero);
        assert!(paper_zero.angle_to(&truth.base_to_camera(&zero)) < 1e-14);

        // At outer 40 deg, inner 30 deg they differ by 2 acos(cos^2(e/2) + sin^2(e/2) cos beta).
        let beta = 30.0 * deg;
        let pose = GimbalAngles::new(40.0 * deg, beta).unwrap();
        let paper_pose = ChainErrors::from_paper(&t_fit).base_to_camera(&pose);
        let difference = paper_pose.angle_to(&truth.base_to_camera(&pose));
        let (s, c) = (e / 2.0).sin_cos();
        let expected = 2.0 * (c * c + s * s * beta.cos()).acos();
        // acos near 1 costs precision: 1e-9 rad (2e-4 arcsec).
        assert!(
            (difference - expected).abs() < 1e-9,
            "{difference} vs {expected}"
        );
        // About 0.52 degree, i.e. 1863 arcsec: far from negligible.
        assert!(
            (difference * ARCSEC_PER_RAD - 1863.0).abs() < 2.0,
            "{}",
            difference * ARCSEC_PER_RAD
        );
    }
}
