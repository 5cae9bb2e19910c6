//! A Gaussian prior over the body's joint angles, learned from example poses.
//!
//! One view leaves each limb's depth loose: a leg swung towards the camera and one swung away
//! by the same foreshortening fit the image alike, and the joint angles that fit such a
//! reading are ones people rarely take (a thigh out to the side, a twisted hip). The joint
//! angles of natural motion are strongly coupled (the legs swing in opposition, each arm
//! against its leg, abduction and twist stay small, the trunk stays nearly upright), and a
//! Gaussian over the pelvis's lean and the 19 joint angles (every DOF but the root's place and
//! heading, so it holds anywhere the body goes) captures those couplings in its covariance. [`JointAnglePrior::fit`] learns it from poses; its
//! [`JointAnglePrior::mahalanobis_squared`] is what a likelihood adds as a penalty.

use nalgebra::{SMatrix, SVector};

use crate::body::{BodyState, DOF_NAMES, STATE_DIM, dof};
use crate::error::{CoreError, Result};
use crate::math::Real;

/// The first DOF the prior covers: the root's pitch. The root's place and heading (its yaw)
/// are left out, and its pitch and roll are the lean of the pelvis from upright whatever the
/// heading ([`crate::world_from_pelvis`] turns by the yaw last).
pub const FIRST_PRIOR_DOF: usize = dof::ROOT_PITCH;

/// Number of angles the prior covers: every DOF from [`FIRST_PRIOR_DOF`] on (the pelvis's
/// lean and the 19 joint angles).
pub const JOINT_ANGLE_DIM: usize = STATE_DIM - FIRST_PRIOR_DOF;

/// The angles of a state that the prior covers, from [`FIRST_PRIOR_DOF`] on.
fn joint_angles(state: &BodyState) -> SVector<Real, JOINT_ANGLE_DIM> {
    SVector::from_fn(|i, _| state[FIRST_PRIOR_DOF + i])
}

/// A Gaussian over the angles from [`FIRST_PRIOR_DOF`] on (see the module docs): its mean
/// and the inverse of its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct JointAnglePrior {
    mean: SVector<Real, JOINT_ANGLE_DIM>,
    information: SMatrix<Real, JOINT_ANGLE_DIM, JOINT_ANGLE_DIM>,
}

impl JointAnglePrior {
    /// The Gaussian of `poses`' angles: their mean and their covariance with `floor_rad²`
    /// added to its diagonal, so that an angle the poses hardly vary (or a coupling they always
    /// keep) is still allowed to vary by about `floor_rad`. The root's place and yaw are
    /// ignored.
    ///
    /// Errors: fewer than two poses, a non-finite angle (named by pose and DOF), or
    /// `floor_rad` not finite and > 0.
    pub fn fit(poses: &[BodyState], floor_rad: Real) -> Result<Self> {
        if !(floor_rad.is_finite() && floor_rad > 0.0) {
            return Err(CoreError::OutOfRange {
                field: "floor_rad".to_string(),
                value: floor_rad,
                expected: "a finite spread > 0 rad".to_string(),
            });
        }
        if poses.len() < 2 {
            return Err(CoreError::OutOfRange {
                field: "poses".to_string(),
                value: poses.len() as f64,
                expected: "at least 2 poses".to_string(),
            });
        }
        for (p, pose) in poses.iter().enumerate() {
            if let Some(i) = (FIRST_PRIOR_DOF..STATE_DIM).find(|&i| !pose[i].is_finite()) {
                return Err(CoreError::NonFinite {
                    field: format!("poses[{p}].{}", DOF_NAMES[i]),
                    value: pose[i],
                });
            }
        }
        let n = poses.len() as Real;
        let mean = poses
            .iter()
            .map(joint_angles)
            .fold(SVector::zeros(), |acc, a| acc + a)
            / n;
        let mut covariance = poses
            .iter()
            .map(|p| {
                let d = joint_angles(p) - mean;
                d * d.transpose()
            })
            .fold(SMatrix::zeros(), |acc, c| acc + c)
            / n;
        for i in 0..JOINT_ANGLE_DIM {
            covariance[(i, i)] += floor_rad * floor_rad;
        }
        // Symmetric and positive definite by construction (a sum of outer products plus a
        // positive diagonal), so Cholesky succeeds; the check guards against overflow.
        let information = covariance
            .cholesky()
            .ok_or_else(|| CoreError::OutOfRange {
                field: "poses".to_string(),
                value: n,
                expected: "poses whose joint-angle covariance is finite".to_string(),
            })?
            .inverse();
        Ok(Self { mean, information })
    }

    /// The mean angles, rad, in state order from [`FIRST_PRIOR_DOF`].
    pub fn mean(&self) -> &SVector<Real, JOINT_ANGLE_DIM> {
        &self.mean
    }

    /// The squared Mahalanobis distance of `state`'s joint angles from the mean: 0 at the
    /// mean, about [`JOINT_ANGLE_DIM`] on average over poses like the training ones.
    pub fn mahalanobis_squared(&self, state: &BodyState) -> Real {
        let d = joint_angles(state) - self.mean;
        (d.transpose() * self.information * d)[(0, 0)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(angles: impl Fn(usize) -> Real) -> BodyState {
        BodyState::from_fn(|i, _| {
            if i < dof::NECK_FLEX {
                i as Real
            } else {
                angles(i)
            }
        })
    }

    #[test]
    fn coupled_angles_are_penalised_when_the_coupling_breaks() {
        // The two hips swing in opposition in every pose.
        let (l, r) = (dof::L_HIP_FLEX, dof::R_HIP_FLEX);
        let poses: Vec<BodyState> = (0..40)
            .map(|k| {
                let phase = k as Real / 40.0 * std::f64::consts::TAU;
                pose(|i| match i {
                    _ if i == l => 0.4 * phase.sin(),
                    _ if i == r => -0.4 * phase.sin(),
                    _ => 0.0,
                })
            })
            .collect();
        let prior = JointAnglePrior::fit(&poses, 0.05).unwrap();
        let opposed = pose(|i| match i {
            _ if i == l => 0.3,
            _ if i == r => -0.3,
            _ => 0.0,
        });
        let together = pose(|i| match i {
            _ if i == l => 0.3,
            _ if i == r => 0.3,
            _ => 0.0,
        });
        assert!(prior.mahalanobis_squared(&pose(|_| 0.0)) < 1e-9);
        // Same distance from the mean in angle, but only one keeps the coupling.
        let kept = prior.mahalanobis_squared(&opposed);
        let broken = prior.mahalanobis_squared(&together);
        assert!(kept < 2.0, "{kept}");
        assert!(broken > 20.0 * kept, "{broken} against {kept}");
        // The root does not matter.
        let mut moved = opposed;
        moved[dof::ROOT_X] += 5.0;
        moved[dof::ROOT_YAW] += 2.0;
        assert_eq!(prior.mahalanobis_squared(&moved), kept);
    }

    #[test]
    fn bad_inputs_are_refused_by_name() {
        let poses = vec![pose(|_| 0.1), pose(|_| -0.1)];
        assert!(JointAnglePrior::fit(&poses, 0.0).is_err());
        assert!(JointAnglePrior::fit(&poses, Real::NAN).is_err());
        assert!(JointAnglePrior::fit(&poses[..1], 0.1).is_err());
        let mut bad = poses.clone();
        bad[1][dof::L_KNEE_FLEX] = Real::NAN;
        let err = JointAnglePrior::fit(&bad, 0.1).unwrap_err().to_string();
        assert!(err.contains("poses[1].l_knee_flex"), "{err}");
    }
}
