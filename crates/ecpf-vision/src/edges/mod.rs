//! Edge features: an OpenCV-compatible Canny detector and the paper's smoothed edge map `p_e`.
//!
//! # Canny ([`canny_into`])
//! Follows `cv::Canny` (modules/imgproc/src/canny.cpp, aperture 3) rule for rule:
//! - optional Gaussian pre-smoothing that reproduces `cv::GaussianBlur` on 8-bit images
//!   (OpenCV's bit-exact fixed-point path: 8-fraction-bit kernel taps obtained by error-diffusion
//!   rounding, exact integer accumulation, one final rounding; `BORDER_REFLECT_101`);
//! - 3x3 Sobel with `BORDER_REPLICATE` (what `cv::Canny` passes to `cv::Sobel`), `i16` gradients;
//! - `i32` magnitudes: `|gx|+|gy|` (L1) or `gx²+gy²` (L2, compared with squared thresholds,
//!   `floor(min(t, 32767)²)`, like OpenCV);
//! - non-maximum suppression with OpenCV's integer sector test (`TG22 = 13573 = tan(22.5°)·2¹⁵`):
//!   horizontal and vertical sectors keep a pixel that is `>` the previous and `>=` the next
//!   neighbour, diagonal sectors need `>` both;
//! - double threshold: `m > floor(low)` may join, `m > floor(high)` seeds; hysteresis over
//!   8-connected pixels with an explicit stack;
//! - output 255 (edge) / 0. Unlike OpenCV, the one-pixel image frame is always cleared (OpenCV
//!   can mark frame pixels, since its Sobel replicates the border); see [`canny_into`].
//!
//! On the golden frame (`tests/data/golden/canny`) the blur is bit-exact and the edges equal
//! `cv2.Canny` everywhere but one frame pixel (L1; L2 is identical). Speed comes from integer
//! row loops the compiler vectorises (16-bit lanes throughout the blur), suppression run only
//! on the pixels above `low` (as OpenCV's SIMD path does), and hysteresis seeded from a list
//! of strong pixels collected during suppression.
//!
//! # Edge map ([`edge_map_into`])
//! Liu et al. 2014 §4.3: "a gradient-based edge detection mask is used to detect edges. The
//! result is thresholded to eliminate spurious edges, smoothed with a Gaussian mask". Done the
//! way PARSEC bodytrack does it (`GradientMagThreshold` + `GaussianBlur`), normalised so that a
//! pixel on a straight one-pixel-wide mask line reads 1.
//!
//! Every routine works on caller-owned buffers ([`EdgeScratch`], `GrayImage`, [`EdgeMap`]); after
//! the first frame of a given size nothing allocates. With the `rayon` feature the row passes run
//! over bands of rows in parallel; results are bit-identical to the serial build.
//!
//! # Layout
//!
//! - `params.rs`: [`CannyParams`], [`EdgeMapParams`] and the argument checks;
//! - `scratch.rs`: [`EdgeScratch`], the buffers every routine works in;
//! - `bands.rs`: the row passes over bands of rows (parallel with `rayon`);
//! - `blur.rs`: the OpenCV-exact Gaussian blur ([`gaussian_blur_into`]) and the pre-smoothing;
//! - `sobel.rs`: the 3x3 Sobel rows shared by Canny and the edge map;
//! - `canny.rs`: [`canny_into`]: suppression, double threshold, hysteresis;
//! - `points.rs`: Canny pixels as [`EdgePoint`](crate::EdgePoint)s with tangents
//!   ([`edge_points_into`]);
//! - `edge_map.rs`: [`EdgeMap`] and [`edge_map_into`];
//! - `luma.rs`: gray frames from decoded images ([`luma_into`]).

mod bands;
mod blur;
mod canny;
mod edge_map;
mod luma;
mod params;
mod points;
mod scratch;
mod sobel;

pub use blur::gaussian_blur_into;
pub use canny::{canny, canny_into};
pub use edge_map::{EdgeMap, edge_map_into};
pub use luma::luma_into;
pub use params::{CannyParams, EdgeMapParams, MAX_KSIZE, MAX_SIGMA_PX};
pub use points::{edge_points_in_window_into, edge_points_into};
pub use scratch::EdgeScratch;

/// Pixels per block of stack-allocated accumulators in the horizontal filter passes.
const ACC_BLOCK: usize = 64;
