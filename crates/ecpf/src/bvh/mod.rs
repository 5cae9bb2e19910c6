//! BVH motion capture: a parser for general skeletons, the conversion to the sequence format's
//! world (metres, z up, the ground at z = 0), the mapping of a skeleton's joints onto our 15 and
//! the body states and measurements that reproduce the take with our [`BodyModel`](ecpf_core::BodyModel).
//!
//! # Pipeline
//!
//! 1. [`Bvh::parse`] / [`Bvh::load`] read the file: `HIERARCHY` (`ROOT`, `JOINT`, `End Site`,
//!    `OFFSET`, `CHANNELS`) and `MOTION` (`Frames:`, `Frame Time:`, one line per frame).
//! 2. [`Bvh::global_positions`] runs the skeleton's forward kinematics for one frame, in the
//!    file's own units and axes.
//! 3. A [`JointMap`] says which points of the skeleton are our 15 joints ([`JointMap::cmu`] for
//!    the CMU skeletons, [`JointMap::generic`] for common names, [`JointMap::parse`] for an
//!    explicit `ours=theirs,…` list).
//! 4. [`BvhImport`] fixes or detects the units and the up axis; [`bvh_import`] /
//!    [`bvh_joints`] give our joints per frame in the format's world, [`bvh_states`] the body
//!    states by inverse kinematics and [`body_shape_from_bvh`] the subject's measurements.
//!
//! # Forward kinematics
//!
//! Each joint's local transform is `translate(offset + position channels) · rotation`, where the
//! rotation is the product of the per-channel axis rotations *in channel order* (so
//! `CHANNELS 3 Zrotation Xrotation Yrotation` is `Rz·Rx·Ry`), angles in degrees, right-handed.
//! A joint's world transform is its parent's world transform times its local one; an End Site
//! is its joint's world transform applied to the End Site's offset.
//!
//! # Files
//!
//! - `file`: the parsed file ([`Bvh`]) and its forward kinematics;
//! - `parse`: the parser, hierarchy then motion, with errors that name the line;
//! - `import`: units, the up axis and the ground, our joints per frame, the body's measurements
//!   and states;
//! - `map`: which points of a skeleton are our 15 joints.

mod file;
mod import;
mod map;
mod parse;

pub use file::{Bvh, BvhJoint, Channel};
pub use import::{
    Axis, BvhImport, BvhTake, ResolvedImport, body_shape_from_bvh, body_shape_from_joints,
    bvh_import, bvh_joints, bvh_states, frame_step_for,
};
pub use map::{JointMap, ResolvedMap};

/// Metres per CMU unit: CMU's ASF/AMC lengths are inches × 0.45, so one unit is
/// `0.0254 / 0.45` m ≈ 0.056444 m. The BVH conversions of the CMU database keep these units
/// (the thigh of subject 131 is 7.29 units = 0.411 m, the hip-to-ankle leg 14.2 units = 0.80 m).
pub const CMU_M_PER_UNIT: f64 = 0.0254 / 0.45;

/// The unit candidates of the scale detection: (metres per unit, name).
pub const SCALE_CANDIDATES: [(f64, &str); 5] = [
    (1.0, "m"),
    (0.01, "cm"),
    (0.0254, "inch"),
    (0.001, "mm"),
    (CMU_M_PER_UNIT, "CMU unit (inch / 0.45)"),
];

/// The head-to-ankle distance the scale detection aims at, m: an adult of about 1.7 m stature
/// less the ankle height.
pub const NOMINAL_HEAD_TO_ANKLE_M: f64 = 1.6;

/// The head-to-ankle distances the scale detection accepts, m; outside them it asks for the
/// scale instead of guessing.
pub const PLAUSIBLE_HEAD_TO_ANKLE_M: (f64, f64) = (0.8, 2.4);

/// When the lowest point of the skeleton over the whole take is within this distance of the
/// BVH's ground plane (m), the mocap's origin is taken as already on the ground and kept.
pub const GROUND_TOLERANCE_M: f64 = 0.05;

/// Relative tolerance of [`frame_step_for`] on the ratio of the two frame rates.
pub const FPS_RATIO_TOLERANCE: f64 = 2e-3;
