//! Forward kinematics: where every joint and segment is for a state ([`Skeleton`],
//! [`BodyModel::forward_kinematics`]), the pelvis frame's orientation ([`world_from_pelvis`]) and
//! the way the body faces on the floor ([`facing_on_ground`]).

use nalgebra::{Translation3, UnitQuaternion};

use super::{BodyModel, BodyState, JOINT_COUNT, Joint, SEGMENT_COUNT, dof};
use crate::math::{Iso3, PI, Pt3, Real, Rot3, Vec2, Vec3, rot_x, rot_y, rot_z};

/// Where every joint and segment of a body is for one state: the output of
/// [`BodyModel::forward_kinematics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skeleton {
    /// Joint positions in the world, m, indexed by [`Joint::index`].
    pub joints_in_world: [Pt3; JOINT_COUNT],
    /// Each segment's pose, indexed by [`Segment::index`]. The segment frame has its origin at
    /// the proximal joint and its z axis along the segment towards the distal joint; its x axis
    /// is the flexion axis of the joint that drives it (the body's right in the rest pose).
    ///
    /// [`Segment::index`]: super::Segment::index
    pub world_from_segment: [Iso3; SEGMENT_COUNT],
}

impl Skeleton {
    /// Position of one joint in the world, m.
    pub fn joint(&self, joint: Joint) -> Pt3 {
        self.joints_in_world[joint.index()]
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
impl BodyModel {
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
