//! Writing a tracked motion as BVH (Biovision hierarchy), for Blender, MotionBuilder and every
//! BVH reader.
//!
//! The hierarchy is the body model's own chain (§4.1, the state layout of
//! [`ecpf_core::body`]), so the file holds the tracked state exactly, with no retargeting:
//!
//! - `pelvis` (root): position and `Zrotation Xrotation Yrotation` = yaw, pitch, roll;
//! - `thorax`: rigid with the pelvis (zero rotations), then `neck` at the thorax driving the
//!   head (an end site);
//! - `l_shoulder`/`r_shoulder` at the thorax, `l_elbow`/`r_elbow`, wrists as end sites;
//! - `l_hip`/`r_hip` at the pelvis, `l_knee`/`r_knee`, ankles as end sites.
//!
//! Every joint below the root has `Xrotation Yrotation Zrotation`, matching the state's
//! `Rx·Ry·Rz` composition (hinges leave Y and Z at 0). Units are centimetres; the file is Y up
//! and faces −Z, the convention of Blender's BVH importer (our world is Z up, facing +Y: the
//! root carries the fixed quarter turn about X).

use std::fmt::Write as _;

use ecpf_core::{BodyModel, BodyState, PI, Real, Rot3, Segment, dof};

/// Centimetres per metre (BVH files are conventionally in cm).
const CM_PER_M: Real = 100.0;

/// The BVH frame from our world: a quarter turn about x (Z up → Y up, +Y forward → −Z).
fn bvh_from_world() -> Rot3 {
    Rot3::from_axis_angle(&ecpf_core::Vec3::x_axis(), -0.5 * PI)
}

/// `(z, x, y)` angles, rad, with `r = Rz(z)·Rx(x)·Ry(y)`.
fn euler_zxy(r: &Rot3) -> (Real, Real, Real) {
    let m = r.matrix();
    let x = m[(2, 1)].clamp(-1.0, 1.0).asin();
    let y = (-m[(2, 0)]).atan2(m[(2, 2)]);
    let z = (-m[(0, 1)]).atan2(m[(1, 1)]);
    (z, x, y)
}

/// Every joint below the root rotates with these channels.
const JOINT_CHANNELS: &str = "CHANNELS 3 Xrotation Yrotation Zrotation";

fn offset_line(offset: [Real; 3]) -> String {
    format!("OFFSET {:.6} {:.6} {:.6}", offset[0], offset[1], offset[2])
}

fn write_line(s: &mut String, depth: usize, text: &str) {
    let _ = writeln!(s, "{}{text}", "\t".repeat(depth));
}

/// Writes `JOINT` lines for a chain of `(name, offset)` joints, each the child of the one
/// before, ending in an End Site at `end_offset`, and closes every brace it opens.
fn write_chain(s: &mut String, depth: usize, chain: &[(String, [Real; 3])], end_offset: [Real; 3]) {
    for (k, (name, offset)) in chain.iter().enumerate() {
        write_line(s, depth + k, &format!("JOINT {name}"));
        write_line(s, depth + k, "{");
        write_line(s, depth + k + 1, &offset_line(*offset));
        write_line(s, depth + k + 1, JOINT_CHANNELS);
    }
    let d = depth + chain.len();
    write_line(s, d, "End Site");
    write_line(s, d, "{");
    write_line(s, d + 1, &offset_line(end_offset));
    write_line(s, d, "}");
    for k in (0..chain.len()).rev() {
        write_line(s, depth + k, "}");
    }
}

/// The `HIERARCHY` section for `model`'s measurements. Offsets are in the parent's frame,
/// which is the body's own (x right, y forward, z up), in cm.
pub fn bvh_hierarchy(model: &BodyModel) -> String {
    let shape = model.shape();
    let l = &shape.lengths_m;
    let cm = |v: Real| v * CM_PER_M;
    let half_shoulder = cm(0.5 * shape.shoulder_width_m);
    let half_hip = cm(0.5 * shape.hip_width_m);
    let mut s = String::new();
    write_line(&mut s, 0, "HIERARCHY");
    write_line(&mut s, 0, "ROOT pelvis");
    write_line(&mut s, 0, "{");
    write_line(&mut s, 1, &offset_line([0.0; 3]));
    write_line(
        &mut s,
        1,
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    );
    // The thorax (rigid with the pelvis) carries the neck and both arms.
    write_line(&mut s, 1, "JOINT thorax");
    write_line(&mut s, 1, "{");
    write_line(&mut s, 2, &offset_line([0.0, 0.0, cm(l.torso)]));
    write_line(&mut s, 2, JOINT_CHANNELS);
    write_chain(
        &mut s,
        2,
        &[("neck".to_string(), [0.0; 3])],
        [0.0, 0.0, cm(l.head)],
    );
    for (side, x) in [("l", -half_shoulder), ("r", half_shoulder)] {
        let chain = [
            (format!("{side}_shoulder"), [x, 0.0, 0.0]),
            (format!("{side}_elbow"), [0.0, 0.0, -cm(l.upper_arm)]),
        ];
        write_chain(&mut s, 2, &chain, [0.0, 0.0, -cm(l.lower_arm)]);
    }
    write_line(&mut s, 1, "}");
    for (side, x) in [("l", -half_hip), ("r", half_hip)] {
        let chain = [
            (format!("{side}_hip"), [x, 0.0, 0.0]),
            (format!("{side}_knee"), [0.0, 0.0, -cm(l.thigh)]),
        ];
        write_chain(&mut s, 1, &chain, [0.0, 0.0, -cm(l.calf)]);
    }
    write_line(&mut s, 0, "}");
    s
}

/// Channel values of one state, in hierarchy order, as one `MOTION` line (cm and degrees).
pub fn bvh_motion_line(model: &BodyModel, state: &BodyState) -> String {
    let s = state;
    let deg = |v: Real| v.to_degrees();
    let world_from_pelvis = model.forward_kinematics(state).world_from_segment
        [Segment::Torso.index()]
    .rotation
    .to_rotation_matrix();
    let position = bvh_from_world()
        * ecpf_core::Vec3::new(s[dof::ROOT_X], s[dof::ROOT_Y], s[dof::ROOT_Z])
        * CM_PER_M;
    let (z, x, y) = euler_zxy(&(bvh_from_world() * world_from_pelvis));
    let mut values: Vec<Real> = vec![position.x, position.y, position.z, deg(z), deg(x), deg(y)];
    // thorax (rigid), neck: Rx(−flex)·Ry(lateral)·Rz(twist).
    values.extend([0.0, 0.0, 0.0]);
    values.extend([
        deg(-s[dof::NECK_FLEX]),
        deg(s[dof::NECK_LATERAL]),
        deg(s[dof::NECK_TWIST]),
    ]);
    // Arms then legs, left then right, in hierarchy order. Left: Rx(flex)·Ry(abd)·Rz(twist);
    // right mirrored: Rx(flex)·Ry(−abd)·Rz(−twist). Elbows bend Rx(flex), knees Rx(−flex).
    let limbs = [
        (
            dof::L_SHOULDER_FLEX,
            dof::L_SHOULDER_ABD,
            dof::L_SHOULDER_TWIST,
            dof::L_ELBOW_FLEX,
            1.0,
            1.0,
        ),
        (
            dof::R_SHOULDER_FLEX,
            dof::R_SHOULDER_ABD,
            dof::R_SHOULDER_TWIST,
            dof::R_ELBOW_FLEX,
            -1.0,
            1.0,
        ),
        (
            dof::L_HIP_FLEX,
            dof::L_HIP_ABD,
            dof::L_HIP_TWIST,
            dof::L_KNEE_FLEX,
            1.0,
            -1.0,
        ),
        (
            dof::R_HIP_FLEX,
            dof::R_HIP_ABD,
            dof::R_HIP_TWIST,
            dof::R_KNEE_FLEX,
            -1.0,
            -1.0,
        ),
    ];
    for (flex, abd, twist, hinge, side, hinge_sign) in limbs {
        values.extend([deg(s[flex]), deg(side * s[abd]), deg(side * s[twist])]);
        values.extend([deg(hinge_sign * s[hinge]), 0.0, 0.0]);
    }
    let mut line = String::with_capacity(values.len() * 11);
    for (k, v) in values.iter().enumerate() {
        if k > 0 {
            line.push(' ');
        }
        // Negative zero prints as "-0.000000" otherwise.
        let v = if *v == 0.0 { 0.0 } else { *v };
        let _ = write!(line, "{v:.6}");
    }
    line
}

/// The `MOTION` header for `frames` frames of `frame_time_s` each.
pub fn bvh_motion_header(frames: usize, frame_time_s: Real) -> String {
    format!("MOTION\nFrames: {frames}\nFrame Time: {frame_time_s:.8}\n")
}

/// A whole BVH file of `states` at `frame_time_s`.
pub fn bvh_text(model: &BodyModel, states: &[BodyState], frame_time_s: Real) -> String {
    let mut s = bvh_hierarchy(model);
    s.push_str(&bvh_motion_header(states.len(), frame_time_s));
    for state in states {
        s.push_str(&bvh_motion_line(model, state));
        s.push('\n');
    }
    s
}
