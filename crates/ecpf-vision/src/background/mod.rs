//! Silhouettes from frames: a per-pixel background model learned from empty-scene frames (or
//! from the take itself), the raw foreground it classifies, and the clean-up that turns that
//! into a silhouette.
//!
//! - [`model`]: the Gaussian-mixture background model of Stauffer & Grimson, per pixel, with
//!   the arithmetic of one pixel in `kernel`;
//! - [`cleanup`]: opening, closing, small and far components dropped, holes filled;
//! - [`silhouettes`]: both together for one camera, as a tracker needs them frame by frame.

pub mod cleanup;
mod kernel;
pub mod model;
pub mod silhouettes;
