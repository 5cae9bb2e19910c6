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

/// The `HIERARCHY` section for `model`'s measurements.
pub fn bvh_hierarchy(model: &BodyModel) -> String {
    let shape = model.shape();
    let l = &shape.lengths_m;
    let cm = |v: Real| v * CM_PER_M;
    let half_shoulder = cm(0.5 * shape.shoulder_width_m);
    let half_hip = cm(0.5 * shape.hip_width_m);
    let rot = "CHANNELS 3 Xrotation Yrotation Zrotation";
    let mut s = String::new();
    let mut line = |depth: usize, text: &str| {
        let _ = writeln!(s, "{}{text}", "\t".repeat(depth));
    };
    line(0, "HIERARCHY");
    line(0, "ROOT pelvis");
    line(0, "{");
    line(1, "OFFSET 0.000000 0.000000 0.000000");
    line(
        1,
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    );
    // Offsets are in the parent's frame, which is the body's own (x right, y forward, z up).
    let joint = |name: &str, offset: [Real; 3]| {
        (
            format!("JOINT {name}"),
            format!("OFFSET {:.6} {:.6} {:.6}", offset[0], offset[1], offset[2]),
        )
    };
    let end =
        |offset: [Real; 3]| format!("OFFSET {:.6} {:.6} {:.6}", offset[0], offset[1], offset[2]);
    // Thorax and neck, head end site.
    let (j, o) = joint("thorax", [0.0, 0.0, cm(l.torso)]);
    line(1, &j);
    line(1, "{");
    line(2, &o);
    line(2, rot);
    let (j, o) = joint("neck", [0.0, 0.0, 0.0]);
    line(2, &j);
    line(2, "{");
    line(3, &o);
    line(3, rot);
    line(3, "End Site");
    line(3, "{");
    line(4, &end([0.0, 0.0, cm(l.head)]));
    line(3, "}");
    line(2, "}");
    for (side, x) in [("l", -half_shoulder), ("r", half_shoulder)] {
        let (j, o) = joint(&format!("{side}_shoulder"), [x, 0.0, 0.0]);
        line(2, &j);
        line(2, "{");
        line(3, &o);
        line(3, rot);
        let (j, o) = joint(&format!("{side}_elbow"), [0.0, 0.0, -cm(l.upper_arm)]);
        line(3, &j);
        line(3, "{");
        line(4, &o);
        line(4, rot);
        line(4, "End Site");
        line(4, "{");
        line(5, &end([0.0, 0.0, -cm(l.lower_arm)]));
        line(4, "}");
        line(3, "}");
        line(2, "}");
    }
    line(1, "}");
    for (side, x) in [("l", -half_hip), ("r", half_hip)] {
        let (j, o) = joint(&format!("{side}_hip"), [x, 0.0, 0.0]);
        line(1, &j);
        line(1, "{");
        line(2, &o);
        line(2, rot);
        let (j, o) = joint(&format!("{side}_knee"), [0.0, 0.0, -cm(l.thigh)]);
        line(2, &j);
        line(2, "{");
        line(3, &o);
        line(3, rot);
        line(3, "End Site");
        line(3, "{");
        line(4, &end([0.0, 0.0, -cm(l.calf)]));
        line(3, "}");
        line(2, "}");
        line(1, "}");
    }
    line(0, "}");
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
    // Left: Rx(flex)·Ry(abd)·Rz(twist); right mirrored: Rx(flex)·Ry(−abd)·Rz(−twist).
    for (flex, abd, twist, elbow, side) in [
        (
            dof::L_SHOULDER_FLEX,
            dof::L_SHOULDER_ABD,
            dof::L_SHOULDER_TWIST,
            dof::L_ELBOW_FLEX,
            1.0,
        ),
        (
            dof::R_SHOULDER_FLEX,
            dof::R_SHOULDER_ABD,
            dof::R_SHOULDER_TWIST,
            dof::R_ELBOW_FLEX,
            -1.0,
        ),
    ] {
        values.extend([deg(s[flex]), deg(side * s[abd]), deg(side * s[twist])]);
        values.extend([deg(s[elbow]), 0.0, 0.0]);
    }
    // Hips as the shoulders; knees bend backwards: Rx(−flex).
    for (flex, abd, twist, knee, side) in [
        (
            dof::L_HIP_FLEX,
            dof::L_HIP_ABD,
            dof::L_HIP_TWIST,
            dof::L_KNEE_FLEX,
            1.0,
        ),
        (
            dof::R_HIP_FLEX,
            dof::R_HIP_ABD,
            dof::R_HIP_TWIST,
            dof::R_KNEE_FLEX,
            -1.0,
        ),
    ] {
        values.extend([deg(s[flex]), deg(side * s[abd]), deg(side * s[twist])]);
        values.extend([deg(-s[knee]), 0.0, 0.0]);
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
