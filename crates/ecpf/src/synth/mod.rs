//! Built-in synthetic takes, rendered on the fly: a subject walking (or jogging, turning,
//! stopping) in a cluttered room, seen by four calibrated cameras, with exact masks and ground
//! truth.
//!
//! # The takes
//!
//! [`builtin`] makes the takes named in [`BUILTIN_TAKES`], modelled on the Brown circular walk of
//! the paper's §5.1: 60 Hz, 644×484 pixels, four cameras.
//!
//! | name | motion ([`crate::gait`]) | frames |
//! | --- | --- | --- |
//! | `walk` | walking round a 1.25 m circle at ≈ 1.3 m/s | 480 (8 s) |
//! | `jog` | jogging round a 1.4 m circle at ≈ 2.5 m/s, float phases | 360 (6 s) |
//! | `turn` | walking straight 1.6 s, a 135° turn within 0.5 s, repeated (a star path) | 360 (6 s) |
//! | `stopgo` | walking a circle, stopping within 0.5 s, standing 1 s, walking on 40 % faster or slower | 420 (7 s) |
//!
//! [`from_states`] makes a take of any motion (e.g. from a BVH file) and places the rig around
//! it so that the subject stays in view of `cam1` throughout.
//!
//! # The rig and the scene
//!
//! Four ideal pinhole cameras (fx = fy = 760 px, principal point at the image centre) stand on a
//! circle of 6 m round the walking area at 90° steps (`cam1` at −70° from the +x axis, so every
//! camera sees a room corner obliquely), 1.9 m high, all looking at the centre of the area at
//! 0.95 m height. The room is a 13 m × 13 m × 3 m box: a tiled floor (0.5 m tiles, grout lines,
//! two tones with per-tile variation, a pool of light in the middle), four walls of different
//! paint with skirting, dado rails, doors, a bookshelf, a window with a radiator, a whiteboard,
//! posters, a calibration checkerboard, a clock, a television and a cork board, a ceiling with
//! light panels, and furniture against the walls (a cabinet, a table, crates, a bin) — high
//! contrast edges everywhere, the clutter the edge likelihood has to cope with. Nothing stands
//! between a camera and the walking area, so the person is never occluded. The background of
//! each camera is ray-cast once (2×2 supersampling, slight vignetting) when the take is built.
//!
//! # Frames
//!
//! Each frame is rendered when asked for: the body's cylinders by [`Rasterizer`](ecpf_vision::Rasterizer), shaded in
//! seeded clothing colours over the camera's background, plus Gaussian sensor noise
//! (σ = [`DEFAULT_NOISE_SIGMA`] gray levels per channel) from a ChaCha8 stream seeded by (seed,
//! camera, frame), so a frame's pixels do not depend on the order frames are requested in.
//! Views are 8-bit RGB; the exact mask of the rasteriser comes with them unless switched off
//! ([`SyntheticTake::with_masks`]), to test background subtraction. Every camera also has
//! [`BACKGROUND_FRAMES`] empty-scene frames (the background with fresh noise). Ground truth is
//! the forward kinematics of the trajectory, for every frame.
//!
//! # Seeds: evaluation versus training
//!
//! The seed varies the subject's measurements (±3 % per segment length and width, ±5 % radii:
//! [`subject_shape`]), the clothing colours, the motion ([`crate::gait::generate`]: phase,
//! speed ±5 %, start point and direction, arm swing) and the noise. Evaluation takes use the
//! seeds in [`EVALUATION_SEEDS`]; exemplars for EC-PF must be trained on takes of *other* seeds
//! (or other motions or subjects), so that train and test subjects and paths differ.

use ecpf_core::Real;

/// The names [`builtin`] accepts.
pub const BUILTIN_TAKES: [&str; 4] = ["walk", "jog", "turn", "stopgo"];

/// Seeds of the evaluation takes. Exemplar training must use seeds outside this list.
pub const EVALUATION_SEEDS: [u64; 4] = [1, 2, 3, 4];

/// Number of empty-scene background frames per camera.
pub const BACKGROUND_FRAMES: usize = 30;

/// Image width, px (as the Brown sequence).
pub const IMAGE_WIDTH: u32 = 644;

/// Image height, px.
pub const IMAGE_HEIGHT: u32 = 484;

/// Focal length of the rig's cameras, px.
pub const FOCAL_PX: Real = 760.0;

/// Standard deviation of the sensor noise, gray levels per channel.
pub const DEFAULT_NOISE_SIGMA: Real = 2.5;

/// Distance of the built-in rig's cameras from the centre of the walking area, m.
const RIG_DISTANCE_M: Real = 6.0;
/// Height of the cameras, m.
const RIG_HEIGHT_ABOVE_TARGET_M: Real = 0.95;
/// Height of the point the cameras look at, m.
const RIG_TARGET_Z_M: Real = 0.95;
/// Azimuth of `cam1` round the centre, degrees; the others follow at 90° steps.
const RIG_FIRST_AZIMUTH_DEG: Real = -70.0;
/// Half the room's side for the built-in rig, m.
const ROOM_HALF_M: Real = 6.5;
/// Room height, m.
const ROOM_HEIGHT_M: Real = 3.0;

mod noise;
mod room;
mod take;

pub use take::{SyntheticTake, builtin, from_states, subject_shape};
