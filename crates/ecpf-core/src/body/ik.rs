//! Inverse kinematics: the state whose joints point the way given joints do
//! ([`BodyModel::inverse_kinematics`], analytic per limb), and the body's mirror image
//! ([`BodyModel::mirrored`]).

use super::{BodyModel, BodyState, JOINT_COUNT, Joint, dof, facing_on_ground, world_from_pelvis};
use crate::math::{PI, Pt3, Real, Rot3, Vec3, rot_x, rot_y, wrap_angle};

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
