//! Campaigns: scenario files, seeded truth generation, and the per-frame pipeline.
//!
//! # Primer
//!
//! A [`scenario::Scenario`] (read from RON) says what to simulate: attitude and gimbal
//! schedules, noise, the camera, the injected misalignment, how the camera attitude is
//! obtained, the estimators, the number of frames and the seed. [`truth::frame_truth`] turns
//! (scenario, frame index) into the truth and sensor readings of that frame, drawing only from
//! [`truth::frame_rng`]`(seed, index)`, so a frame is the same whatever thread runs it.

#![deny(missing_docs)]

pub mod scenario;
pub mod truth;
