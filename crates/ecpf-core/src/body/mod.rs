//! The 25-DOF body of §4.1: ten cylinders on a kinematic chain, its state layout, forward
//! kinematics and joint limits.
//!
//! # World and body frames
//!
//! The world frame is the sequence format's: metres, z up, the ground at z = 0. The body's
//! *pelvis frame* has its origin at the `pelvis` joint (midway between the hips), x pointing to
//! the person's right, y forward (the way the person faces) and z up along the spine. In the rest
//! pose (the zero state) the person stands upright at the world origin facing +y, arms hanging
//! down, legs straight.
//!
//! # State layout
//!
//! The state is a [`BodyState`], 25 values; index constants live in [`dof`]. Units are metres for
//! indices 0–2 and radians for everything else. `Rx`, `Ry`, `Rz` are right-handed rotations about
//! the x, y, z axes of the *parent* frame, composed left to right (intrinsic order).
//!
//! | index | name | meaning |
//! | --- | --- | --- |
//! | 0, 1, 2 | `root_x`, `root_y`, `root_z` | pelvis position in the world, m |
//! | 3, 4, 5 | `root_yaw`, `root_pitch`, `root_roll` | `world_from_pelvis = Rz(yaw)·Rx(pitch)·Ry(roll)`; yaw 0 faces +y, positive yaw turns left (counter-clockwise seen from above); positive pitch leans back; positive roll tilts to the right |
//! | 6, 7, 8 | `neck_flex`, `neck_lateral`, `neck_twist` | `thorax_from_head = Rx(−flex)·Ry(lateral)·Rz(twist)`; positive flex nods forward, positive lateral tilts right, positive twist turns the face left |
//! | 9, 10, 11 | `l_shoulder_flex`, `l_shoulder_abd`, `l_shoulder_twist` | `thorax_from_l_upper_arm = Rx(flex)·Ry(abd)·Rz(twist)`; positive flex raises the arm forward, positive abduction raises it sideways away from the body |
//! | 12 | `l_elbow_flex` | `Rx(flex)` about the upper arm's x axis; 0 is straight, positive bends the forearm forward |
//! | 13, 14, 15 | `r_shoulder_flex`, `r_shoulder_abd`, `r_shoulder_twist` | `Rx(flex)·Ry(−abd)·Rz(−twist)`: mirrored, so positive abduction is away from the body and positive twist is outward on both sides |
//! | 16 | `r_elbow_flex` | as the left elbow |
//! | 17, 18, 19 | `l_hip_flex`, `l_hip_abd`, `l_hip_twist` | `pelvis_from_l_thigh = Rx(flex)·Ry(abd)·Rz(twist)`; positive flex swings the leg forward |
//! | 20 | `l_knee_flex` | `Rx(−flex)`; 0 is straight, positive bends the calf backward |
//! | 21, 22, 23 | `r_hip_flex`, `r_hip_abd`, `r_hip_twist` | mirrored as the right shoulder |
//! | 24 | `r_knee_flex` | as the left knee |
//!
//! Limbs hang along −z of their joint frame in the rest pose; the head and torso point along +z.
//! The torso is rigid with the pelvis (it has no DOF of its own), as in the paper's Fig. 4.
//! This layout is also the layout of the sequence format's `initial_pose`.

// Layout: this file holds the `BodyModel` type; the rest of the module is split by job:
// - `state.rs`: the state layout in code (`STATE_DIM`, `dof`, `DOF_NAMES`, `state_by_name`) and
//   the joint limits (`body_state_space`);
// - `joints.rs`: the named joints and segments;
// - `shape.rs`: the body's measurements (`BodyShape`);
// - `kinematics.rs`: forward kinematics (`Skeleton`), the root's orientation and facing;
// - `ik.rs`: inverse kinematics and the mirror image;
// - `joint_error.rs`: the mean joint errors between two skeletons.

mod ik;
mod joint_error;
mod joints;
mod kinematics;
mod shape;
mod state;

pub use ik::STRAIGHT_LIMB_RAD;
pub use joint_error::{mean_joint_error_mm, root_aligned_joint_error_mm};
pub use joints::{JOINT_COUNT, Joint, SEGMENT_COUNT, Segment};
pub use kinematics::{Skeleton, facing_on_ground, world_from_pelvis};
pub use shape::{ANKLE_HEIGHT_FRACTION, BodyShape, SegmentLengths, SegmentRadii};
pub use state::{BodyState, DOF_NAMES, STATE_DIM, body_state_space, dof, state_by_name};

use crate::error::Result;
use crate::space::StateSpace;

/// The body model: a [`BodyShape`] plus the anatomical joint limits. Forward kinematics is
/// allocation-free and cheap (a few hundred flops).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    shape: BodyShape,
    space: StateSpace<STATE_DIM>,
}

impl Default for BodyModel {
    fn default() -> Self {
        // The default shape is valid by construction.
        Self {
            shape: BodyShape::default(),
            space: body_state_space(),
        }
    }
}

impl BodyModel {
    /// A model of the given shape with the default limits. Fails on invalid measurements.
    pub fn new(shape: BodyShape) -> Result<Self> {
        shape.validate()?;
        Ok(Self {
            shape,
            space: body_state_space(),
        })
    }

    /// The body's measurements.
    pub fn shape(&self) -> &BodyShape {
        &self.shape
    }

    /// Limits and angle flags of the 25 DOFs.
    pub fn state_space(&self) -> &StateSpace<STATE_DIM> {
        &self.space
    }

    /// Pins `state` into the joint limits (angles that wrap are wrapped).
    pub fn clamp(&self, state: &mut BodyState) {
        self.space.clamp(state);
    }

    /// Whether `state` is finite and within the joint limits.
    pub fn is_valid(&self, state: &BodyState) -> bool {
        self.space.contains(state)
    }
}
