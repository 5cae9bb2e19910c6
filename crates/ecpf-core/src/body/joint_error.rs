//! The mean joint errors between two skeletons ([`mean_joint_error_mm`], the HumanEva error of a
//! frame, and [`root_aligned_joint_error_mm`], the posture's alone).

use super::{BodyModel, BodyState, JOINT_COUNT};
use crate::math::{Pt3, Real};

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
