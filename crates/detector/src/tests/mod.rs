//! Checks that span modules: the centroid-level simulator on the real catalogue, the image
//! pipeline's accuracy against theory, the S-curve, the calibration of one fidelity against
//! the other, and the real night-sky images.

mod accuracy;
mod real_sky;
mod real_sky_dir;
mod simulator;
