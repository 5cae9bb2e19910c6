//! Exemplars (§4.2 step 1): 2D views of known 3D poses with the knowledge EC-PF transfers to a
//! frame.
//!
//! - [`set`]: one exemplar, a set of them with their shape contexts, and the set's file format;
//! - [`render`]: one exemplar rendered from a pose and a camera with the frames' feature
//!   pipeline;
//! - [`build`]: a whole set chosen from training poses in a grid of views, without a matrix of
//!   pairwise distances;
//! - [`select`]: the choice of the views a build keeps, k-medoids within each heading.

pub mod build;
pub mod render;
pub mod select;
pub mod set;
