//! The frame markers: one zero-sized type per physical frame.

use std::fmt::Debug;

/// A physical reference frame. Implemented only by the zero-sized markers of this crate.
pub trait Frame: Copy + Clone + Debug + Default + PartialEq + Eq + Send + Sync + 'static {
    /// A short name for messages and reports.
    const NAME: &'static str;
}

macro_rules! frames {
    ($($(#[$doc:meta])* $name:ident => $label:literal;)*) => {$(
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
        pub struct $name;
        impl Frame for $name {
            const NAME: &'static str = $label;
        }
    )*};
}

frames! {
    /// The International Celestial Reference System: the inertial frame of the star catalogue
    /// (the paper's frame `a`). Star directions are given here.
    Icrs => "ICRS";
    /// The star tracker's own frame (the paper's `b`): +z along the tracker boresight.
    /// `Rotation<Icrs, StarTracker>` is the tracker's attitude `A0`.
    StarTracker => "star tracker";
    /// The satellite body frame (the paper's `c`): +z normal to the platform.
    Body => "body";
    /// The gimbal base, fixed to the body through the known mounting `C2`.
    GimbalBase => "gimbal base";
    /// The outer gimbal frame, turned by the outer encoder angle `alpha` about the y axis.
    OuterFrame => "outer frame";
    /// The inner gimbal frame, turned by the inner encoder angle `beta` about the x axis.
    InnerFrame => "inner frame";
    /// The camera as the chain predicts it (the paper's `A3`): the inner frame of an ideal gimbal
    /// with a perfectly mounted camera. +z is the optical axis, +x image right, +y image down.
    NominalCamera => "nominal camera";
    /// The true camera (the paper's `A4`), as measured by the camera's own star identification.
    /// +z is the optical axis, +x towards image right, +y towards image down.
    Camera => "camera";
}
