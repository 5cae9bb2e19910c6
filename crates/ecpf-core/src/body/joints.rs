//! The named parts of the body: the 15 [`Joint`]s in the sequence format's order and the ten
//! [`Segment`]s between them.

use serde::{Deserialize, Serialize};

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
}
