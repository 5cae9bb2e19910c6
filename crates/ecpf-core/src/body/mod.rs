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

use nalgebra::{Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::math::{
    Iso3, PI, Pt3, Real, Rot3, StateVector, Vec2, Vec3, rot_x, rot_y, rot_z, wrap_angle,
};
use crate::space::StateSpace;

/// Number of degrees of freedom of the body state.
pub const STATE_DIM: usize = 25;

/// A full body state, laid out as the [module docs](self) describe.
pub type BodyState = StateVector<STATE_DIM>;

/// Index constants of the [`BodyState`] layout.
pub mod dof {
    /// Pelvis x in the world, m.
    pub const ROOT_X: usize = 0;
    /// Pelvis y in the world, m.
    pub const ROOT_Y: usize = 1;
    /// Pelvis z in the world, m.
    pub const ROOT_Z: usize = 2;
    /// Heading about world z, rad.
    pub const ROOT_YAW: usize = 3;
    /// Lean about the pelvis x axis, rad (positive leans back).
    pub const ROOT_PITCH: usize = 4;
    /// Roll about the pelvis y axis, rad (positive tilts right).
    pub const ROOT_ROLL: usize = 5;
    /// Neck flexion, rad (positive nods forward).
    pub const NECK_FLEX: usize = 6;
    /// Neck lateral bend, rad (positive tilts right).
    pub const NECK_LATERAL: usize = 7;
    /// Neck twist, rad (positive turns the face left).
    pub const NECK_TWIST: usize = 8;
    /// Left shoulder flexion, rad.
    pub const L_SHOULDER_FLEX: usize = 9;
    /// Left shoulder abduction, rad.
    pub const L_SHOULDER_ABD: usize = 10;
    /// Left shoulder twist, rad.
    pub const L_SHOULDER_TWIST: usize = 11;
    /// Left elbow flexion, rad.
    pub const L_ELBOW_FLEX: usize = 12;
    /// Right shoulder flexion, rad.
    pub const R_SHOULDER_FLEX: usize = 13;
    /// Right shoulder abduction, rad.
    pub const R_SHOULDER_ABD: usize = 14;
    /// Right shoulder twist, rad.
    pub const R_SHOULDER_TWIST: usize = 15;
    /// Right elbow flexion, rad.
    pub const R_ELBOW_FLEX: usize = 16;
    /// Left hip flexion, rad.
    pub const L_HIP_FLEX: usize = 17;
    /// Left hip abduction, rad.
    pub const L_HIP_ABD: usize = 18;
    /// Left hip twist, rad.
    pub const L_HIP_TWIST: usize = 19;
    /// Left knee flexion, rad.
    pub const L_KNEE_FLEX: usize = 20;
    /// Right hip flexion, rad.
    pub const R_HIP_FLEX: usize = 21;
    /// Right hip abduction, rad.
    pub const R_HIP_ABD: usize = 22;
    /// Right hip twist, rad.
    pub const R_HIP_TWIST: usize = 23;
    /// Right knee flexion, rad.
    pub const R_KNEE_FLEX: usize = 24;
}

/// The name of each state index, as used in `pose.csv` headers and config files.
pub const DOF_NAMES: [&str; STATE_DIM] = [
    "root_x",
    "root_y",
    "root_z",
    "root_yaw",
    "root_pitch",
    "root_roll",
    "neck_flex",
    "neck_lateral",
    "neck_twist",
    "l_shoulder_flex",
    "l_shoulder_abd",
    "l_shoulder_twist",
    "l_elbow_flex",
    "r_shoulder_flex",
    "r_shoulder_abd",
    "r_shoulder_twist",
    "r_elbow_flex",
    "l_hip_flex",
    "l_hip_abd",
    "l_hip_twist",
    "l_knee_flex",
    "r_hip_flex",
    "r_hip_abd",
    "r_hip_twist",
    "r_knee_flex",
];

/// Serde for a [`BodyState`] as a map from each [`DOF_NAMES`] entry to its value, for
/// configuration files (`#[serde(with = "ecpf_core::body::state_by_name")]`). Reading
/// requires all 25 names once each and refuses any other key, naming it.
pub mod state_by_name {
    use std::collections::BTreeMap;

    use serde::de::Error as _;
    use serde::ser::SerializeMap as _;
    use serde::{Deserializer, Serializer};

    use super::{BodyState, DOF_NAMES};
    use crate::math::Real;

    /// Writes the state as `name = value` pairs in state order.
    pub fn serialize<S: Serializer>(state: &BodyState, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(DOF_NAMES.len()))?;
        for (name, value) in DOF_NAMES.iter().zip(state.iter()) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }

    /// Reads a state written by [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<BodyState, D::Error> {
        let map: BTreeMap<String, Real> = serde::Deserialize::deserialize(deserializer)?;
        let mut state = BodyState::zeros();
        for (key, value) in &map {
            let Some(i) = DOF_NAMES.iter().position(|n| n == key) else {
                return Err(D::Error::custom(format!(
                    "unknown degree of freedom `{key}` (expected one of {})",
                    DOF_NAMES.join(", ")
                )));
            };
            state[i] = *value;
        }
        if let Some(missing) = DOF_NAMES.iter().find(|n| !map.contains_key(**n)) {
            return Err(D::Error::custom(format!(
                "missing degree of freedom `{missing}` (all 25 are required)"
            )));
        }
        Ok(state)
    }
}

/// The 15 joints, in the HumanEva order of the sequence format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum Joint {
    Pelvis,
    Thorax,
    Head,
    LShoulder,
    LElbow,
    LWrist,
    RShoulder,
    RElbow,
    RWrist,
    LHip,
    LKnee,
    LAnkle,
    RHip,
    RKnee,
    RAnkle,
}

/// Number of joints.
pub const JOINT_COUNT: usize = 15;

impl Joint {
    /// All joints in format order; `Joint::ALL[j as usize] == j`.
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::Pelvis,
        Joint::Thorax,
        Joint::Head,
        Joint::LShoulder,
        Joint::LElbow,
        Joint::LWrist,
        Joint::RShoulder,
        Joint::RElbow,
        Joint::RWrist,
        Joint::LHip,
        Joint::LKnee,
        Joint::LAnkle,
        Joint::RHip,
        Joint::RKnee,
        Joint::RAnkle,
    ];

    /// The name used in `ground_truth.csv` and `joints.csv`.
    pub const fn name(self) -> &'static str {
        match self {
            Joint::Pelvis => "pelvis",
            Joint::Thorax => "thorax",
            Joint::Head => "head",
            Joint::LShoulder => "l_shoulder",
            Joint::LElbow => "l_elbow",
            Joint::LWrist => "l_wrist",
            Joint::RShoulder => "r_shoulder",
            Joint::RElbow => "r_elbow",
            Joint::RWrist => "r_wrist",
            Joint::LHip => "l_hip",
            Joint::LKnee => "l_knee",
            Joint::LAnkle => "l_ankle",
            Joint::RHip => "r_hip",
            Joint::RKnee => "r_knee",
            Joint::RAnkle => "r_ankle",
        }
    }

    /// Parses a joint name as written in `ground_truth.csv`.
    pub fn from_name(name: &str) -> Option<Joint> {
        Joint::ALL.into_iter().find(|j| j.name() == name)
    }

    /// Index in format order.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The same joint on the other side of the body (the pelvis, thorax and head are their
    /// own mirrors).
    pub const fn mirrored(self) -> Joint {
        match self {
            Joint::LShoulder => Joint::RShoulder,
            Joint::LElbow => Joint::RElbow,
            Joint::LWrist => Joint::RWrist,
            Joint::RShoulder => Joint::LShoulder,
            Joint::RElbow => Joint::LElbow,
            Joint::RWrist => Joint::LWrist,
            Joint::LHip => Joint::RHip,
            Joint::LKnee => Joint::RKnee,
            Joint::LAnkle => Joint::RAnkle,
            Joint::RHip => Joint::LHip,
            Joint::RKnee => Joint::LKnee,
            Joint::RAnkle => Joint::LAnkle,
            other => other,
        }
    }
}

/// The ten rigid segments of Fig. 4, each drawn as a cylinder from a proximal to a distal joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum Segment {
    Torso,
    Head,
    LUpperArm,
    LLowerArm,
    RUpperArm,
    RLowerArm,
    LThigh,
    LCalf,
    RThigh,
    RCalf,
}

/// Number of segments.
pub const SEGMENT_COUNT: usize = 10;

impl Segment {
    /// All segments; `Segment::ALL[s as usize] == s`.
    pub const ALL: [Segment; SEGMENT_COUNT] = [
        Segment::Torso,
        Segment::Head,
        Segment::LUpperArm,
        Segment::LLowerArm,
        Segment::RUpperArm,
        Segment::RLowerArm,
        Segment::LThigh,
        Segment::LCalf,
        Segment::RThigh,
        Segment::RCalf,
    ];

    /// The segment's name.
    pub const fn name(self) -> &'static str {
        match self {
            Segment::Torso => "torso",
            Segment::Head => "head",
            Segment::LUpperArm => "l_upper_arm",
            Segment::LLowerArm => "l_lower_arm",
            Segment::RUpperArm => "r_upper_arm",
            Segment::RLowerArm => "r_lower_arm",
            Segment::LThigh => "l_thigh",
            Segment::LCalf => "l_calf",
            Segment::RThigh => "r_thigh",
            Segment::RCalf => "r_calf",
        }
    }

    /// The joints at the segment's two ends: `(proximal, distal)`.
    pub const fn joints(self) -> (Joint, Joint) {
        match self {
            Segment::Torso => (Joint::Pelvis, Joint::Thorax),
            Segment::Head => (Joint::Thorax, Joint::Head),
            Segment::LUpperArm => (Joint::LShoulder, Joint::LElbow),
            Segment::LLowerArm => (Joint::LElbow, Joint::LWrist),
            Segment::RUpperArm => (Joint::RShoulder, Joint::RElbow),
            Segment::RLowerArm => (Joint::RElbow, Joint::RWrist),
            Segment::LThigh => (Joint::LHip, Joint::LKnee),
            Segment::LCalf => (Joint::LKnee, Joint::LAnkle),
            Segment::RThigh => (Joint::RHip, Joint::RKnee),
            Segment::RCalf => (Joint::RKnee, Joint::RAnkle),
        }
    }

    /// Index in [`Segment::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Segment lengths in metres (Table 2). Left and right share one length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentLengths {
    /// Pelvis to thorax.
    pub torso: Real,
    /// Thorax to the top of the head (neck included).
    pub head: Real,
    /// Shoulder to elbow.
    pub upper_arm: Real,
    /// Elbow to wrist.
    pub lower_arm: Real,
    /// Hip to knee.
    pub thigh: Real,
    /// Knee to ankle.
    pub calf: Real,
}

impl Default for SegmentLengths {
    /// Table 2 of the paper.
    fn default() -> Self {
        Self {
            torso: 0.46,
            head: 0.30,
            upper_arm: 0.25,
            lower_arm: 0.25,
            thigh: 0.43,
            calf: 0.40,
        }
    }
}

/// Cylinder radii in metres. The defaults are average adult values (half the mid-segment
/// breadth of ANSUR-style anthropometry, rounded); the torso cylinder stands for the trunk's
/// half width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentRadii {
    /// Torso radius.
    pub torso: Real,
    /// Head (and neck) radius.
    pub head: Real,
    /// Upper-arm radius.
    pub upper_arm: Real,
    /// Lower-arm radius.
    pub lower_arm: Real,
    /// Thigh radius.
    pub thigh: Real,
    /// Calf radius.
    pub calf: Real,
}

impl Default for SegmentRadii {
    fn default() -> Self {
        Self {
            torso: 0.14,
            head: 0.09,
            upper_arm: 0.045,
            lower_arm: 0.035,
            thigh: 0.075,
            calf: 0.055,
        }
    }
}

/// The subject's measurements: the `body` object of the sequence format. Every field is
/// optional there; missing ones take the defaults (Table 2 and average widths).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodyShape {
    /// Segment lengths, m.
    pub lengths_m: SegmentLengths,
    /// Cylinder radii, m (an ecpf extension of the format's `body` object).
    pub radii_m: SegmentRadii,
    /// Distance between the two shoulder joints, m.
    pub shoulder_width_m: Real,
    /// Distance between the two hip joints, m.
    pub hip_width_m: Real,
}

impl Default for BodyShape {
    fn default() -> Self {
        Self {
            lengths_m: SegmentLengths::default(),
            radii_m: SegmentRadii::default(),
            shoulder_width_m: 0.36,
            hip_width_m: 0.18,
        }
    }
}

/// Height of the ankle joint above the floor as a fraction of stature (Winter, *Biomechanics
/// and Motor Control of Human Movement*, Wiley, 2009, Fig. 4.1: the lateral malleolus at
/// 0.039 × stature).
pub const ANKLE_HEIGHT_FRACTION: Real = 0.039;

impl BodyShape {
    /// Height of the ankle joint above the floor when standing, m: [`ANKLE_HEIGHT_FRACTION`]
    /// of the stature, which is the calf, thigh, torso and head lengths plus the ankle height.
    pub fn ankle_height_m(&self) -> Real {
        let l = &self.lengths_m;
        ANKLE_HEIGHT_FRACTION / (1.0 - ANKLE_HEIGHT_FRACTION)
            * (l.calf + l.thigh + l.torso + l.head)
    }

    /// Checks that every measurement is finite and in a human range (lengths 0.01–2 m,
    /// radii 0.001–1 m). The error names the field, e.g. `body.lengths_m.thigh`.
    pub fn validate(&self) -> Result<()> {
        let l = &self.lengths_m;
        let r = &self.radii_m;
        let fields = [
            ("body.lengths_m.torso", l.torso, 0.01, 2.0),
            ("body.lengths_m.head", l.head, 0.01, 2.0),
            ("body.lengths_m.upper_arm", l.upper_arm, 0.01, 2.0),
            ("body.lengths_m.lower_arm", l.lower_arm, 0.01, 2.0),
            ("body.lengths_m.thigh", l.thigh, 0.01, 2.0),
            ("body.lengths_m.calf", l.calf, 0.01, 2.0),
            ("body.radii_m.torso", r.torso, 0.001, 1.0),
            ("body.radii_m.head", r.head, 0.001, 1.0),
            ("body.radii_m.upper_arm", r.upper_arm, 0.001, 1.0),
            ("body.radii_m.lower_arm", r.lower_arm, 0.001, 1.0),
            ("body.radii_m.thigh", r.thigh, 0.001, 1.0),
            ("body.radii_m.calf", r.calf, 0.001, 1.0),
            ("body.shoulder_width_m", self.shoulder_width_m, 0.01, 2.0),
            ("body.hip_width_m", self.hip_width_m, 0.01, 2.0),
        ];
        for (field, value, lo, hi) in fields {
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    field: field.to_string(),
                    value,
                });
            }
            if !(lo..=hi).contains(&value) {
                return Err(CoreError::OutOfRange {
                    field: field.to_string(),
                    value,
                    expected: format!("{lo} m to {hi} m"),
                });
            }
        }
        Ok(())
    }

    /// Length of a segment, m.
    pub fn length_m(&self, segment: Segment) -> Real {
        let l = &self.lengths_m;
        match segment {
            Segment::Torso => l.torso,
            Segment::Head => l.head,
            Segment::LUpperArm | Segment::RUpperArm => l.upper_arm,
            Segment::LLowerArm | Segment::RLowerArm => l.lower_arm,
            Segment::LThigh | Segment::RThigh => l.thigh,
            Segment::LCalf | Segment::RCalf => l.calf,
        }
    }

    /// Cylinder radius of a segment, m.
    pub fn radius_m(&self, segment: Segment) -> Real {
        let r = &self.radii_m;
        match segment {
            Segment::Torso => r.torso,
            Segment::Head => r.head,
            Segment::LUpperArm | Segment::RUpperArm => r.upper_arm,
            Segment::LLowerArm | Segment::RLowerArm => r.lower_arm,
            Segment::LThigh | Segment::RThigh => r.thigh,
            Segment::LCalf | Segment::RCalf => r.calf,
        }
    }
}

/// Where every joint and segment of a body is for one state: the output of
/// [`BodyModel::forward_kinematics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skeleton {
    /// Joint positions in the world, m, indexed by [`Joint::index`].
    pub joints_in_world: [Pt3; JOINT_COUNT],
    /// Each segment's pose, indexed by [`Segment::index`]. The segment frame has its origin at
    /// the proximal joint and its z axis along the segment towards the distal joint; its x axis
    /// is the flexion axis of the joint that drives it (the body's right in the rest pose).
    pub world_from_segment: [Iso3; SEGMENT_COUNT],
}

impl Skeleton {
    /// Position of one joint in the world, m.
    pub fn joint(&self, joint: Joint) -> Pt3 {
        self.joints_in_world[joint.index()]
    }
}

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

/// `Rx(a)·Ry(b)·Rz(c)`.
#[inline]
fn rot_xyz(a: Real, b: Real, c: Real) -> Rot3 {
    rot_x(a) * rot_y(b) * rot_z(c)
}

/// Turns a rotation and an origin into an isometry.
#[inline]
fn iso(origin: &Pt3, rotation: &Rot3) -> Iso3 {
    Iso3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(rotation),
    )
}

/// The anatomical limits of every DOF and which DOFs are angles.
///
/// Limits, in degrees: root pitch and roll ±90; neck flex −45…60, lateral ±35, twist ±70;
/// shoulder flex −60…180, abduction −30…180, twist ±90; elbow 0…150; hip flex −30…125,
/// abduction −30…45, twist ±45; knee 0…150. Root translation is unbounded, root yaw wraps.
pub fn body_state_space() -> StateSpace<STATE_DIM> {
    let deg = PI / 180.0;
    let inf = Real::INFINITY;
    let mut lower = [0.0; STATE_DIM];
    let mut upper = [0.0; STATE_DIM];
    let mut angular = [true; STATE_DIM];
    let mut set = |i: usize, lo: Real, hi: Real| {
        lower[i] = lo;
        upper[i] = hi;
    };
    for i in 0..3 {
        set(i, -inf, inf);
    }
    set(dof::ROOT_YAW, -inf, inf);
    set(dof::ROOT_PITCH, -90.0 * deg, 90.0 * deg);
    set(dof::ROOT_ROLL, -90.0 * deg, 90.0 * deg);
    set(dof::NECK_FLEX, -45.0 * deg, 60.0 * deg);
    set(dof::NECK_LATERAL, -35.0 * deg, 35.0 * deg);
    set(dof::NECK_TWIST, -70.0 * deg, 70.0 * deg);
    for (flex, abd, twist, elbow) in [
        (
            dof::L_SHOULDER_FLEX,
            dof::L_SHOULDER_ABD,
            dof::L_SHOULDER_TWIST,
            dof::L_ELBOW_FLEX,
        ),
        (
            dof::R_SHOULDER_FLEX,
            dof::R_SHOULDER_ABD,
            dof::R_SHOULDER_TWIST,
            dof::R_ELBOW_FLEX,
        ),
    ] {
        set(flex, -60.0 * deg, 180.0 * deg);
        set(abd, -30.0 * deg, 180.0 * deg);
        set(twist, -90.0 * deg, 90.0 * deg);
        set(elbow, 0.0, 150.0 * deg);
    }
    for (flex, abd, twist, knee) in [
        (
            dof::L_HIP_FLEX,
            dof::L_HIP_ABD,
            dof::L_HIP_TWIST,
            dof::L_KNEE_FLEX,
        ),
        (
            dof::R_HIP_FLEX,
            dof::R_HIP_ABD,
            dof::R_HIP_TWIST,
            dof::R_KNEE_FLEX,
        ),
    ] {
        set(flex, -30.0 * deg, 125.0 * deg);
        set(abd, -30.0 * deg, 45.0 * deg);
        set(twist, -45.0 * deg, 45.0 * deg);
        set(knee, 0.0, 150.0 * deg);
    }
    for a in angular.iter_mut().take(3) {
        *a = false;
    }
    StateSpace::new(lower, upper, angular)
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

    /// Forward kinematics: joint positions and segment poses in the world for `state`.
    pub fn forward_kinematics(&self, state: &BodyState) -> Skeleton {
        let s = state;
        let shape = &self.shape;
        let l = &shape.lengths_m;
        // Limb frames hang along -z of their joint frame; the segment frame points +z along
        // the limb, so it is the joint frame turned half a turn about x.
        let flip = rot_x(PI);

        let world_from_pelvis_rot = world_from_pelvis(s);
        let pelvis = Pt3::new(s[dof::ROOT_X], s[dof::ROOT_Y], s[dof::ROOT_Z]);
        let up = Vec3::z();
        let thorax = pelvis + world_from_pelvis_rot * (up * l.torso);

        let neck_rot = world_from_pelvis_rot
            * rot_xyz(-s[dof::NECK_FLEX], s[dof::NECK_LATERAL], s[dof::NECK_TWIST]);
        let head = thorax + neck_rot * (up * l.head);

        let half_shoulder = 0.5 * shape.shoulder_width_m;
        let half_hip = 0.5 * shape.hip_width_m;
        let right = Vec3::x();
        let down = -Vec3::z();

        // side = +1 for the left, -1 for the right (mirrors abduction and twist).
        let limb = |base: &Pt3,
                    parent: &Rot3,
                    offset_x: Real,
                    flex: Real,
                    abd: Real,
                    twist: Real,
                    side: Real,
                    upper_len: Real,
                    lower_rot: Rot3,
                    lower_len: Real| {
            let root = base + parent * (right * offset_x);
            let upper_rot = parent * rot_xyz(flex, side * abd, side * twist);
            let mid = root + upper_rot * (down * upper_len);
            let lower_rot = upper_rot * lower_rot;
            let end = mid + lower_rot * (down * lower_len);
            (root, mid, end, upper_rot * flip, lower_rot * flip)
        };

        let (l_sh, l_el, l_wr, l_ua, l_la) = limb(
            &thorax,
            &world_from_pelvis_rot,
            -half_shoulder,
            s[dof::L_SHOULDER_FLEX],
            s[dof::L_SHOULDER_ABD],
            s[dof::L_SHOULDER_TWIST],
            1.0,
            l.upper_arm,
            rot_x(s[dof::L_ELBOW_FLEX]),
            l.lower_arm,
        );
        let (r_sh, r_el, r_wr, r_ua, r_la) = limb(
            &thorax,
            &world_from_pelvis_rot,
            half_shoulder,
            s[dof::R_SHOULDER_FLEX],
            s[dof::R_SHOULDER_ABD],
            s[dof::R_SHOULDER_TWIST],
            -1.0,
            l.upper_arm,
            rot_x(s[dof::R_ELBOW_FLEX]),
            l.lower_arm,
        );
        let (l_hip, l_kn, l_an, l_th, l_ca) = limb(
            &pelvis,
            &world_from_pelvis_rot,
            -half_hip,
            s[dof::L_HIP_FLEX],
            s[dof::L_HIP_ABD],
            s[dof::L_HIP_TWIST],
            1.0,
            l.thigh,
            rot_x(-s[dof::L_KNEE_FLEX]),
            l.calf,
        );
        let (r_hip, r_kn, r_an, r_th, r_ca) = limb(
            &pelvis,
            &world_from_pelvis_rot,
            half_hip,
            s[dof::R_HIP_FLEX],
            s[dof::R_HIP_ABD],
            s[dof::R_HIP_TWIST],
            -1.0,
            l.thigh,
            rot_x(-s[dof::R_KNEE_FLEX]),
            l.calf,
        );

        let joints_in_world = [
            pelvis, thorax, head, l_sh, l_el, l_wr, r_sh, r_el, r_wr, l_hip, l_kn, l_an, r_hip,
            r_kn, r_an,
        ];
        let world_from_segment = [
            iso(&pelvis, &world_from_pelvis_rot),
            iso(&thorax, &neck_rot),
            iso(&l_sh, &l_ua),
            iso(&l_el, &l_la),
            iso(&r_sh, &r_ua),
            iso(&r_el, &r_la),
            iso(&l_hip, &l_th),
            iso(&l_kn, &l_ca),
            iso(&r_hip, &r_th),
            iso(&r_kn, &r_ca),
        ];
        Skeleton {
            joints_in_world,
            world_from_segment,
        }
    }

    /// The joints only, written into a caller-owned array (the hot path of likelihoods).
    pub fn joints_into(&self, state: &BodyState, out: &mut [Pt3; JOINT_COUNT]) {
        *out = self.forward_kinematics(state).joints_in_world;
    }

    /// The rest skeleton's joints: the zero state, pelvis at the origin, facing +y.
    pub fn rest_joints(&self) -> [Pt3; JOINT_COUNT] {
        self.forward_kinematics(&BodyState::zeros()).joints_in_world
    }
}

/// The pelvis frame's orientation in the world, `Rz(yaw)·Rx(pitch)·Ry(roll)` of the root
/// rotation (see the state layout).
pub fn world_from_pelvis(state: &BodyState) -> Rot3 {
    rot_z(state[dof::ROOT_YAW]) * rot_x(state[dof::ROOT_PITCH]) * rot_y(state[dof::ROOT_ROLL])
}

/// The way the body faces, on the floor: the pelvis frame's forward (y) axis in the world
/// without its vertical part, as a unit vector. It depends on the root yaw alone, since the
/// root pitch is limited to ±90° (upright or bent, never upside down), so a body facing +y
/// at zero yaw gives `(−sin yaw, cos yaw)`.
pub fn facing_on_ground(state: &BodyState) -> Vec2 {
    let yaw = state[dof::ROOT_YAW];
    Vec2::new(-yaw.sin(), yaw.cos())
}

/// Mean Euclidean distance between corresponding joints, in millimetres (the HumanEva error
/// of one frame, for joints given in metres).
pub fn mean_joint_error_mm(a: &[Pt3; JOINT_COUNT], b: &[Pt3; JOINT_COUNT]) -> Real {
    1000.0 * a.iter().zip(b).map(|(p, q)| (p - q).norm()).sum::<Real>() / JOINT_COUNT as Real
}

/// [`mean_joint_error_mm`] after moving `a` so that its pelvis is `b`'s: the error of the
/// posture alone, wherever the body is (the "root-relative" error of monocular trackers).
pub fn root_aligned_joint_error_mm(a: &[Pt3; JOINT_COUNT], b: &[Pt3; JOINT_COUNT]) -> Real {
    let offset = b[0] - a[0];
    mean_joint_error_mm(&a.map(|p| p + offset), b)
}

impl BodyModel {
    /// [`mean_joint_error_mm`] between the joints of two states of this body.
    pub fn joint_error_mm(&self, a: &BodyState, b: &BodyState) -> Real {
        mean_joint_error_mm(
            &self.forward_kinematics(a).joints_in_world,
            &self.forward_kinematics(b).joints_in_world,
        )
    }
}

/// Elbow or knee flexion below which the limb counts as straight and its twist is unobservable,
/// rad.
pub const STRAIGHT_LIMB_RAD: Real = 0.05;

/// Unit vector of `to - from`, or `None` for coincident or non-finite points.
#[inline]
fn direction(from: &Pt3, to: &Pt3) -> Option<Vec3> {
    (to - from).try_normalize(1e-9)
}

/// Angles `(flex, abd)` of a limb that hangs along −z in its joint frame, so that
/// `Rx(flex)·Ry(abd)·(0, 0, −1) = dir`.
#[inline]
fn hanging_limb_angles(dir: &Vec3) -> (Real, Real) {
    let abd = (-dir.x).clamp(-1.0, 1.0).asin();
    let flex = dir.y.atan2(-dir.z);
    (flex, abd)
}

impl BodyModel {
    /// Inverse kinematics: the state whose joints point the same way as `joints_in_world`,
    /// analytic per limb. Segment *directions* are matched, so joints from a skeleton of other
    /// proportions give this body in that posture; for joints made by this model's
    /// [`BodyModel::forward_kinematics`] the result reproduces them exactly (up to the limits).
    ///
    /// - Root: position at the pelvis; orientation from the spine (pelvis → thorax, the z axis)
    ///   and the hip line (left → right hip, the x axis, orthogonalised against z).
    /// - Head: flexion and lateral bend from thorax → head; the twist is not observable from
    ///   joints and is taken from `fallback`.
    /// - Arms and legs: flexion and abduction from the upper segment's direction, elbow or knee
    ///   flexion from the angle between the two segments, and the twist from the plane of the
    ///   bend. A straight limb (bend below [`STRAIGHT_LIMB_RAD`]) keeps `fallback`'s twist.
    ///
    /// The result is clamped into the joint limits. Degenerate input (coincident or non-finite
    /// joints) returns `None`.
    pub fn inverse_kinematics(
        &self,
        joints_in_world: &[Pt3; JOINT_COUNT],
        fallback: &BodyState,
    ) -> Option<BodyState> {
        self.inverse_kinematics_with_root(joints_in_world, None, fallback)
    }

    /// The body's mirror image: `state`'s joints reflected through the body's own sagittal
    /// plane (vertical, through the pelvis, along its facing) with left and right renamed,
    /// solved back to a state ([`BodyModel::inverse_kinematics`], `state` as the fallback
    /// for the twists that joints leave open). Its pelvis stays where it is and it faces the
    /// same way; a lean or a turn to one side becomes one to the other. `None` when the IK
    /// does (degenerate joints).
    pub fn mirrored(&self, state: &BodyState) -> Option<BodyState> {
        let joints = self.forward_kinematics(state).joints_in_world;
        let pelvis = joints[Joint::Pelvis.index()];
        let facing = facing_on_ground(state);
        // The sagittal plane's normal: the body's left-right axis on the floor.
        let across = Vec3::new(facing.y, -facing.x, 0.0);
        let reflected = joints.map(|p| p - across * (2.0 * (p - pelvis).dot(&across)));
        let renamed = Joint::ALL.map(|j| reflected[j.mirrored().index()]);
        self.inverse_kinematics(&renamed, state)
    }

    /// [`BodyModel::inverse_kinematics`] with the root orientation given
    /// (`world_from_pelvis`) instead of measured from the spine and hip line, for when it is
    /// known better than those short segments tell (e.g. from a matched exemplar). The limbs
    /// and head are solved relative to it.
    pub fn inverse_kinematics_with_root(
        &self,
        joints_in_world: &[Pt3; JOINT_COUNT],
        world_from_pelvis: Option<&Rot3>,
        fallback: &BodyState,
    ) -> Option<BodyState> {
        let j = |joint: Joint| joints_in_world[joint.index()];
        if joints_in_world
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        {
            return None;
        }
        let mut s = *fallback;
        let pelvis = j(Joint::Pelvis);
        s[dof::ROOT_X] = pelvis.x;
        s[dof::ROOT_Y] = pelvis.y;
        s[dof::ROOT_Z] = pelvis.z;

        let root = match world_from_pelvis {
            Some(r) => *r,
            None => {
                let up = direction(&pelvis, &j(Joint::Thorax))?;
                let hips = j(Joint::RHip) - j(Joint::LHip);
                let right = (hips - up * hips.dot(&up)).try_normalize(1e-9)?;
                let forward = up.cross(&right);
                Rot3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[right, forward, up]))
            }
        };
        let r = root.matrix();
        // world_from_pelvis = Rz(yaw)·Rx(pitch)·Ry(roll): R21 = sin(pitch),
        // R20 = −cos(pitch)·sin(roll), R22 = cos(pitch)·cos(roll), R01 = −sin(yaw)·cos(pitch),
        // R11 = cos(yaw)·cos(pitch).
        s[dof::ROOT_PITCH] = r[(2, 1)].clamp(-1.0, 1.0).asin();
        s[dof::ROOT_ROLL] = (-r[(2, 0)]).atan2(r[(2, 2)]);
        s[dof::ROOT_YAW] = (-r[(0, 1)]).atan2(r[(1, 1)]);
        let root = self::world_from_pelvis(&s);
        let to_pelvis = root.inverse();

        // Head: Rx(−flex)·Ry(lateral)·(0, 0, 1) = (sin l, sin f cos l, cos f cos l).
        let head = to_pelvis * direction(&j(Joint::Thorax), &j(Joint::Head))?;
        s[dof::NECK_LATERAL] = head.x.clamp(-1.0, 1.0).asin();
        s[dof::NECK_FLEX] = head.y.atan2(head.z);

        struct Limb {
            root: Joint,
            mid: Joint,
            end: Joint,
            flex: usize,
            abd: usize,
            twist: usize,
            bend: usize,
            side: Real,
            // +1 when the lower segment bends forward (elbow), −1 when backward (knee).
            bend_sign: Real,
        }
        let limbs = [
            Limb {
                root: Joint::LShoulder,
                mid: Joint::LElbow,
                end: Joint::LWrist,
                flex: dof::L_SHOULDER_FLEX,
                abd: dof::L_SHOULDER_ABD,
                twist: dof::L_SHOULDER_TWIST,
                bend: dof::L_ELBOW_FLEX,
                side: 1.0,
                bend_sign: 1.0,
            },
            Limb {
                root: Joint::RShoulder,
                mid: Joint::RElbow,
                end: Joint::RWrist,
                flex: dof::R_SHOULDER_FLEX,
                abd: dof::R_SHOULDER_ABD,
                twist: dof::R_SHOULDER_TWIST,
                bend: dof::R_ELBOW_FLEX,
                side: -1.0,
                bend_sign: 1.0,
            },
            Limb {
                root: Joint::LHip,
                mid: Joint::LKnee,
                end: Joint::LAnkle,
                flex: dof::L_HIP_FLEX,
                abd: dof::L_HIP_ABD,
                twist: dof::L_HIP_TWIST,
                bend: dof::L_KNEE_FLEX,
                side: 1.0,
                bend_sign: -1.0,
            },
            Limb {
                root: Joint::RHip,
                mid: Joint::RKnee,
                end: Joint::RAnkle,
                flex: dof::R_HIP_FLEX,
                abd: dof::R_HIP_ABD,
                twist: dof::R_HIP_TWIST,
                bend: dof::R_KNEE_FLEX,
                side: -1.0,
                bend_sign: -1.0,
            },
        ];
        for limb in &limbs {
            let upper = to_pelvis * direction(&j(limb.root), &j(limb.mid))?;
            let lower_in_pelvis = to_pelvis * direction(&j(limb.mid), &j(limb.end))?;
            let (flex, abd) = hanging_limb_angles(&upper);
            // Rx(θ)·Ry(φ) and Rx(θ + π)·Ry(π − φ) point the limb the same way; the limits allow
            // both for the shoulders, so try both and keep the one that reproduces the joints
            // best within the limits (ties go to the one nearer `fallback`).
            let mut best: Option<(Real, Real, [Real; 4])> = None;
            for (flex, abd) in [(flex, abd), (wrap_angle(flex + PI), wrap_angle(PI - abd))] {
                // The lower segment in the upper segment's frame before twist:
                // Rz(ψ)·Rx(b·κ)·(0, 0, −1) = (−b sψ sκ, b cψ sκ, −cκ) with b = bend_sign.
                let lower = (rot_x(flex) * rot_y(abd)).inverse() * lower_in_pelvis;
                let bend = (-lower.z).clamp(-1.0, 1.0).acos();
                let twist = if bend > STRAIGHT_LIMB_RAD {
                    let b = limb.bend_sign;
                    limb.side * (-b * lower.x).atan2(b * lower.y)
                } else {
                    fallback[limb.twist]
                };
                let mut candidate = s;
                candidate[limb.flex] = flex;
                candidate[limb.abd] = limb.side * abd;
                candidate[limb.bend] = bend;
                candidate[limb.twist] = twist;
                self.space.clamp(&mut candidate);
                let fk = self.forward_kinematics(&candidate);
                let err = (fk.joint(limb.mid) - fk.joint(limb.root) - (j(limb.mid) - j(limb.root)))
                    .norm()
                    + (fk.joint(limb.end) - fk.joint(limb.mid) - (j(limb.end) - j(limb.mid)))
                        .norm();
                let values = [
                    candidate[limb.flex],
                    candidate[limb.abd],
                    candidate[limb.bend],
                    candidate[limb.twist],
                ];
                let near = [limb.flex, limb.abd, limb.bend, limb.twist]
                    .iter()
                    .zip(&values)
                    .map(|(&i, v)| wrap_angle(v - fallback[i]).abs())
                    .sum::<Real>();
                let better = match &best {
                    None => true,
                    Some((best_err, best_near, _)) => {
                        err < best_err - 1e-9
                            || ((err - best_err).abs() <= 1e-9 && near < *best_near)
                    }
                };
                if better {
                    best = Some((err, near, values));
                }
            }
            if let Some((_, _, [f, a, b, t])) = best {
                s[limb.flex] = f;
                s[limb.abd] = a;
                s[limb.bend] = b;
                s[limb.twist] = t;
            }
        }
        self.space.clamp(&mut s);
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_names_round_trip() {
        for j in Joint::ALL {
            assert_eq!(Joint::from_name(j.name()), Some(j));
            assert_eq!(Joint::ALL[j.index()], j);
        }
        assert_eq!(Joint::from_name("nose"), None);
    }

    #[test]
    fn invalid_shape_names_the_field() {
        let mut shape = BodyShape::default();
        shape.lengths_m.thigh = -0.4;
        let err = BodyModel::new(shape).unwrap_err();
        assert!(err.to_string().contains("body.lengths_m.thigh"), "{err}");
    }
}
