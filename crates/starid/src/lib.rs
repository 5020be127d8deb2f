//! Star identification: from measured star directions in the camera frame to catalogue stars
//! and the camera attitude.
//!
//! - [`attitude`]: QUEST (Shuster) with sequential rotations, its covariance, and the q-method.

#![deny(missing_docs)]

pub mod attitude;
