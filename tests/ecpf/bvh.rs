//! BVH parsing, import (units, axes, ground), joint mapping, inverse kinematics and the
//! CMU 131 takes.

use std::path::{Path, PathBuf};

use ecpf::Error;
use ecpf::bvh::{
    Axis, Bvh, BvhImport, CMU_M_PER_UNIT, Channel, JointMap, body_shape_from_bvh, bvh_import,
    bvh_joints, bvh_states, frame_step_for,
};
use ecpf_core::{BodyModel, Joint, Pt3};
use proptest::prelude::*;

fn load(rel: &str) -> Bvh {
    Bvh::load(&crate::data_path(rel)).unwrap()
}

fn assert_close(a: &Pt3, b: &Pt3, what: &str) {
    assert!((a - b).norm() < 1e-9, "{what}: {a} != {b}");
}

/// The hand-computed positions of `chain.bvh`: frame 0 is the rest pose; in frame 1 the root
/// sits at offset (0.5, 0, 0) + position (1, 2, 3) and is turned `Rz(90)·Rx(90)` (channel order
/// Z, X, Y), joint `a` by `Ry(90)` and joint `b` by `Rx(90)`. `Rz(90)·Rx(90)` takes y to z
/// and x to y; the reverse order would put `a` at (0.5, 2, 3) instead.
fn expected_chain(frame: usize) -> [Pt3; 4] {
    match frame {
        0 => [
            Pt3::new(0.5, 0.0, 0.0),
            Pt3::new(0.5, 1.0, 0.0),
            Pt3::new(0.5, 1.0, 2.0),
            Pt3::new(0.5, 2.0, 2.0),
        ],
        _ => [
            Pt3::new(1.5, 2.0, 3.0),
            // a = root + Rz·Rx·(0, 1, 0) = root + (0, 0, 1)
            Pt3::new(1.5, 2.0, 4.0),
            // b = a + Rz·Rx·Ry·(0, 0, 2) = a + Rz·Rx·(2, 0, 0) = a + (0, 2, 0)
            Pt3::new(1.5, 4.0, 4.0),
            // end = b + Rz·Rx·Ry·Rx·(0, 1, 0) = b + Rz·Rx·Ry·(0, 0, 1) = b + (0, 1, 0)
            Pt3::new(1.5, 5.0, 4.0),
        ],
    }
}

fn check_chain(bvh: &Bvh) {
    assert_eq!(bvh.joints().len(), 3);
    assert_eq!(bvh.joints()[0].name, "root");
    assert_eq!(bvh.joints()[1].parent, Some(0));
    assert_eq!(bvh.joints()[2].parent, Some(1));
    assert_eq!(
        bvh.joints()[0].channels,
        vec![
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Zrotation,
            Channel::Xrotation,
            Channel::Yrotation
        ]
    );
    assert_eq!(bvh.channel_count(), 12);
    assert_eq!(bvh.frame_count(), 2);
    assert_eq!(bvh.frame_time_s(), 0.5);
    assert_eq!(bvh.point_count(), 4);
    assert_eq!(bvh.end_site_point(2), Some(3));
    assert_eq!(bvh.end_site_point(1), None);
    let mut out = Vec::new();
    for frame in 0..2 {
        assert!(bvh.global_positions(frame, &mut out));
        assert_eq!(out.len(), 4);
        for (k, (a, b)) in out.iter().zip(expected_chain(frame)).enumerate() {
            assert_close(a, &b, &format!("frame {frame} point {k}"));
        }
    }
    bvh.rest_positions(&mut out);
    for (a, b) in out.iter().zip(expected_chain(0)) {
        assert_close(a, &b, "rest");
    }
    assert!(!bvh.global_positions(2, &mut out));
    assert!(out.is_empty());
}

#[test]
fn chain_positions_match_hand_computation() {
    check_chain(&load("bvh/chain.bvh"));
}

#[test]
fn crlf_tabs_and_odd_spacing_parse_the_same() {
    let plain = load("bvh/chain.bvh");
    let odd = load("bvh/chain_crlf_tabs.bvh");
    check_chain(&odd);
    assert_eq!(plain.joints(), odd.joints());
    assert_eq!(plain.frames(), odd.frames());
}

fn expect_error(rel: &str, line: usize, needles: &[&str]) {
    let path = crate::data_path(rel);
    let err = Bvh::load(&path).expect_err(rel);
    let text = err.to_string();
    match &err {
        Error::Invalid {
            path: p, location, ..
        } => {
            assert_eq!(p, &path, "{text}");
            assert_eq!(location, &format!("line {line}"), "{text}");
        }
        other => panic!("{rel}: expected an Invalid error, got {other:?}"),
    }
    assert!(text.contains(&path.display().to_string()), "{text}");
    for needle in needles {
        assert!(text.contains(needle), "{rel}: `{needle}` not in: {text}");
    }
    eprintln!("{rel}: {text}");
}

#[test]
fn bad_input_corpus_names_file_and_line() {
    expect_error("bvh/bad/empty.bvh", 1, &["empty file", "HIERARCHY"]);
    expect_error(
        "bvh/bad/truncated_hierarchy.bvh",
        12,
        &["ends inside joint `b`"],
    );
    expect_error(
        "bvh/bad/truncated_motion.bvh",
        25,
        &["after 2 frames", "declares 3", "fewer frames than declared"],
    );
    expect_error(
        "bvh/bad/frame_too_many.bvh",
        25,
        &["frame 2 has 13 values, expected 12"],
    );
    expect_error(
        "bvh/bad/frame_too_few.bvh",
        24,
        &["frame 1 has 11 values, expected 12"],
    );
    expect_error(
        "bvh/bad/channels_4.bvh",
        9,
        &["CHANNELS 4", "expected 3 or 6"],
    );
    expect_error(
        "bvh/bad/unknown_channel.bvh",
        13,
        &["unknown channel `Wrotation`", "Xrotation"],
    );
    expect_error(
        "bvh/bad/non_numeric.bvh",
        25,
        &["frame 2, value 11", "b Xrotation", "`9O` is not a number"],
    );
    expect_error(
        "bvh/bad/nan_value.bvh",
        24,
        &["frame 1, value 2", "root Yposition", "not a finite number"],
    );
    expect_error(
        "bvh/bad/huge_frames.bvh",
        25,
        &["after 2 frames", "declares 99999999999"],
    );
    expect_error(
        "bvh/bad/missing_brace.bvh",
        20,
        &["`MOTION` inside joint `root`", "missing `}`"],
    );
    expect_error(
        "bvh/bad/unknown_keyword.bvh",
        8,
        &["unknown keyword `OFSET`"],
    );
    expect_error(
        "bvh/bad/bad_offset.bvh",
        12,
        &["OFFSET", "expected a number, found `two`"],
    );
}

#[test]
fn more_bad_inline_input() {
    let path = Path::new("inline.bvh");
    let chain = std::fs::read_to_string(crate::data_path("bvh/chain.bvh")).unwrap();
    let cases: Vec<(String, &str)> = vec![
        (
            chain.replace("ROOT root\n{", "ROOT root\nOFFSET"),
            "expected `{`",
        ),
        (
            format!("{chain}1 2 3 4 5 6 7 8 9 10 11 12\n"),
            "more frame lines",
        ),
        (chain.replace("Frames: 2", "Frames: two"), "Frames: N"),
        (
            chain.replace("Frame Time: 0.5", "Frame Time: 0"),
            "positive",
        ),
        (
            chain.replace("Frame Time: 0.5", "Frame Time: inf"),
            "finite",
        ),
        (chain.replace("Frame Time: 0.5\n", ""), "Frame Time"),
        (
            chain.replace(
                "Zrotation Xrotation Yrotation",
                "Zrotation Xrotation Zrotation",
            ),
            "repeated",
        ),
        (chain.replace("}\nMOTION", "}\n}\nMOTION"), "unmatched `}`"),
        ("HIERARCHY\n".to_string(), "before any `ROOT`"),
        (
            "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n".to_string(),
            "no `CHANNELS`",
        ),
        ("MOTION\n".to_string(), "expected `HIERARCHY`"),
        (
            chain.lines().take(21).collect::<Vec<_>>().join("\n"),
            "expected `Frames: N`",
        ),
        (
            chain.replace("\t\t\t\tOFFSET 0 1 0\n", ""),
            "expected `OFFSET` in the `End Site`",
        ),
    ];
    for (text, needle) in cases {
        let err = Bvh::parse(&text, path).expect_err(needle).to_string();
        assert!(err.starts_with("inline.bvh: line "), "{err}");
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
    // Zero frames is a valid (empty) take.
    let empty = chain
        .replace("Frames: 2", "Frames: 0")
        .lines()
        .take(23)
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(Bvh::parse(&empty, path).unwrap().frame_count(), 0);
}

#[test]
fn generic_map_units_axes_and_ground_on_a_zup_cm_skeleton() {
    let bvh = load("bvh/human_zup_cm.bvh");
    let take = bvh_import(&bvh, &BvhImport::default(), &JointMap::generic()).unwrap();
    assert_eq!(take.import.up_axis, Axis::Z);
    assert_eq!(take.import.scale_m_per_unit, 0.01);
    // The toes' End Sites are 10 cm above z = 0 in the file: the take is shifted down by 0.1 m.
    assert!((take.import.ground_shift_m - 0.10).abs() < 1e-9);
    assert!((take.import.rest_head_to_ankle_m - 1.67).abs() < 1e-9);
    assert_eq!(take.map.source(Joint::LShoulder), "mixamorig:LeftArm");
    assert_eq!(take.map.source(Joint::Head), "mixamorig:Head.end");
    assert_eq!(
        take.map.source(Joint::Pelvis),
        "mid(mixamorig:LeftUpLeg, mixamorig:RightUpLeg)"
    );
    let j0 = &take.joints[0];
    let at = |j: Joint| j0[j.index()];
    assert_close(&at(Joint::Pelvis), &Pt3::new(0.0, 0.0, 0.90), "pelvis");
    assert_close(&at(Joint::Thorax), &Pt3::new(0.0, 0.0, 1.43), "thorax");
    assert_close(&at(Joint::Head), &Pt3::new(0.0, 0.0, 1.75), "head");
    assert_close(
        &at(Joint::LShoulder),
        &Pt3::new(0.18, 0.0, 1.43),
        "l_shoulder",
    );
    assert_close(&at(Joint::LWrist), &Pt3::new(0.18, 0.0, 0.90), "l_wrist");
    assert_close(&at(Joint::RAnkle), &Pt3::new(-0.09, 0.0, 0.08), "r_ankle");
    // Frame 1: 10 cm along x and a quarter turn about z (up).
    let j1 = &take.joints[1];
    assert_close(
        &j1[Joint::LShoulder.index()],
        &Pt3::new(0.1, 0.18, 1.43),
        "turned",
    );

    // An explicit map overrides single joints; the rest comes from the generic names.
    let map =
        JointMap::parse("l_shoulder=mixamorig:LeftShoulder, head = mixamorig:Head.end").unwrap();
    let take = bvh_import(&bvh, &BvhImport::default(), &map).unwrap();
    assert_close(
        &take.joints[0][Joint::LShoulder.index()],
        &Pt3::new(0.03, 0.0, 1.43),
        "explicit l_shoulder",
    );
    let map = JointMap::parse("pelvis=mixamorig:Hips+mixamorig:Spine").unwrap();
    let take = bvh_import(&bvh, &BvhImport::default(), &map).unwrap();
    assert_close(
        &take.joints[0][Joint::Pelvis.index()],
        &Pt3::new(0.0, 0.0, 1.0),
        "explicit midpoint",
    );

    // Given units and axes are used as they are.
    let import = BvhImport {
        scale_m_per_unit: Some(0.02),
        up_axis: Some(Axis::Z),
    };
    let take = bvh_import(&bvh, &import, &JointMap::generic()).unwrap();
    assert!((take.joints[0][Joint::Head.index()].z - 3.5).abs() < 1e-9);

    // The CMU map does not know Mixamo's namespace: the error lists what is missing.
    let err = bvh_joints(&bvh, &BvhImport::default(), &JointMap::cmu())
        .unwrap_err()
        .to_string();
    assert!(err.contains("human_zup_cm.bvh"), "{err}");
    assert!(
        err.contains("l_knee (looked for LeftLeg or LeftKnee or lShin)"),
        "{err}"
    );
    let err = bvh_joints(
        &bvh,
        &BvhImport::default(),
        &JointMap::parse("r_knee=RKnee").unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("r_knee (looked for RKnee)"), "{err}");
}

#[test]
fn joint_map_text_errors() {
    for (text, needle) in [
        ("l_knee", "ours=theirs"),
        ("nose=Head", "one of our joints"),
        ("l_knee=A,l_knee=B", "mapped twice"),
        ("l_knee=", "skeleton joint name"),
        ("pelvis=A+", "skeleton joint name"),
    ] {
        let err = JointMap::parse(text).unwrap_err().to_string();
        assert!(err.contains(needle), "{text}: {err}");
    }
    assert!(JointMap::parse("").is_ok());
    assert_eq!("y".parse::<Axis>().unwrap(), Axis::Y);
    assert_eq!("-Z".parse::<Axis>().unwrap(), Axis::NegZ);
    assert!("w".parse::<Axis>().is_err());
}

#[test]
fn axis_rotations_are_proper_and_take_up_to_z() {
    for axis in [
        Axis::X,
        Axis::Y,
        Axis::Z,
        Axis::NegX,
        Axis::NegY,
        Axis::NegZ,
    ] {
        let r = axis.to_z_up();
        let m = r.matrix();
        assert!((m.determinant() - 1.0).abs() < 1e-12, "{axis}");
        assert!((m * m.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
        assert!(
            (r * axis.vector() - nalgebra::Vector3::z()).norm() < 1e-12,
            "{axis}"
        );
    }
    // Y up: (x, y, z) -> (x, -z, y).
    let p = Axis::Y.to_z_up() * nalgebra::Vector3::new(1.0, 2.0, 3.0);
    assert_eq!(p, nalgebra::Vector3::new(1.0, -3.0, 2.0));
}

#[test]
fn frame_steps() {
    assert_eq!(frame_step_for(120.0, 60.0).unwrap(), 2);
    assert_eq!(frame_step_for(1.0 / 0.0083333, 60.0).unwrap(), 2);
    assert_eq!(frame_step_for(120.0, 120.0).unwrap(), 1);
    assert_eq!(frame_step_for(120.0, 30.0).unwrap(), 4);
    for bad in [50.0, 240.0, 0.0, -60.0, f64::NAN, f64::INFINITY] {
        let err = frame_step_for(120.0, bad).unwrap_err().to_string();
        assert!(err.contains("divided by a whole number"), "{err}");
    }
    assert!(frame_step_for(0.0, 60.0).is_err());
}

// ---------------------------------------------------------------------------------------------
// CMU subject 131
// ---------------------------------------------------------------------------------------------

fn cmu(take: &str) -> (PathBuf, Bvh) {
    let path = crate::repo_data("mocap/cmu").join(take);
    let bvh = Bvh::load(&path).unwrap();
    (path, bvh)
}

#[test]
fn cmu_131_takes_parse_with_cmu_units_and_y_up() {
    for (take, frames) in [
        ("131_01.bvh", 994),
        ("131_02.bvh", 1247),
        ("131_03.bvh", 1102),
    ] {
        let (_, bvh) = cmu(take);
        assert_eq!(bvh.frame_count(), frames, "{take}");
        assert_eq!(bvh.frame_time_s(), 0.0083333, "{take}");
        assert_eq!(frame_step_for(bvh.fps(), 60.0).unwrap(), 2);
        assert_eq!(bvh.joints().len(), 31, "{take}");
        assert_eq!(bvh.channel_count(), 6 + 30 * 3, "{take}");
        for map in [JointMap::cmu(), JointMap::generic()] {
            let t = bvh_import(&bvh, &BvhImport::default(), &map).unwrap();
            assert_eq!(t.import.up_axis, Axis::Y, "{take}");
            assert_eq!(t.import.scale_m_per_unit, CMU_M_PER_UNIT, "{take}");
            assert_eq!(t.map.source(Joint::LShoulder), "LeftShoulder", "{take}");
            assert_eq!(t.map.source(Joint::LWrist), "LeftWrist", "{take}");
            assert_eq!(t.map.source(Joint::LHip), "LeftHip", "{take}");
            assert_eq!(t.map.source(Joint::Head), "Head.end", "{take}");
        }
        let import = BvhImport::default();
        let shape = body_shape_from_bvh(&bvh, &import, &JointMap::cmu()).unwrap();
        let model = BodyModel::new(shape).unwrap();
        let states = bvh_states(&bvh, &import, &JointMap::cmu(), &model).unwrap();
        assert_eq!(states.len(), frames, "{take}");
    }
}

#[test]
fn cmu_131_03_height_ground_turn_and_ik_round_trip() {
    let (_, bvh) = cmu("131_03.bvh");
    let import = BvhImport::default();
    let map = JointMap::cmu();
    let take = bvh_import(&bvh, &import, &map).unwrap();
    let joints = &take.joints;
    assert_eq!(joints.len(), 1102);
    eprintln!(
        "131_03: scale {} m/unit, up {}, ground shift {:.4} m, rest head-to-ankle {:.3} m",
        take.import.scale_m_per_unit,
        take.import.up_axis,
        take.import.ground_shift_m,
        take.import.rest_head_to_ankle_m
    );

    // Standing height (head z - mean ankle z), first frame and the take's maximum.
    let height = |j: &[Pt3; 15]| {
        j[Joint::Head.index()].z - 0.5 * (j[Joint::LAnkle.index()].z + j[Joint::RAnkle.index()].z)
    };
    let h0 = height(&joints[0]);
    let h_max = joints.iter().map(height).fold(f64::MIN, f64::max);
    eprintln!("131_03: head z - mean ankle z: frame 0 {h0:.3} m, max {h_max:.3} m");
    assert!((1.3..2.0).contains(&h0), "{h0}");
    assert!((1.35..2.0).contains(&h_max), "{h_max}");

    // Ground: the lowest point of the whole skeleton (toe End Sites) over the take is within
    // 5 cm of z = 0, and the ankles never go below the ground nor stay above 15 cm.
    let mut lowest = f64::MAX;
    let mut points = Vec::new();
    for frame in 0..bvh.frame_count() {
        bvh.global_positions(frame, &mut points);
        for p in &points {
            lowest = lowest.min(take.import.to_world(p).z);
        }
    }
    let min_ankle = joints
        .iter()
        .flat_map(|j| [j[Joint::LAnkle.index()].z, j[Joint::RAnkle.index()].z])
        .fold(f64::MAX, f64::min);
    eprintln!("131_03: lowest skeleton point {lowest:.3} m, lowest ankle {min_ankle:.3} m");
    assert!(lowest.abs() <= 0.05, "{lowest}");
    assert!((0.0..0.15).contains(&min_ankle), "{min_ankle}");

    // Segment lengths in human ranges.
    let shape = body_shape_from_bvh(&bvh, &import, &map).unwrap();
    eprintln!("131_03: body {shape:?}");
    let l = &shape.lengths_m;
    for (name, v, lo, hi) in [
        ("torso", l.torso, 0.35, 0.65),
        ("head", l.head, 0.15, 0.4),
        ("upper_arm", l.upper_arm, 0.2, 0.4),
        ("lower_arm", l.lower_arm, 0.15, 0.35),
        ("thigh", l.thigh, 0.33, 0.55),
        ("calf", l.calf, 0.3, 0.5),
        ("shoulder_width", shape.shoulder_width_m, 0.25, 0.5),
        ("hip_width", shape.hip_width_m, 0.12, 0.35),
    ] {
        assert!((lo..=hi).contains(&v), "{name} = {v} m, expected {lo}–{hi}");
    }

    // Heading of the hip line (left to right hip), unwrapped over the take.
    let yaw: Vec<f64> = {
        let mut out: Vec<f64> = Vec::with_capacity(joints.len());
        for j in joints {
            let d = j[Joint::RHip.index()] - j[Joint::LHip.index()];
            let a = d.y.atan2(d.x);
            let a = match out.last() {
                Some(&prev) => prev + ecpf_core::wrap_angle(a - prev),
                None => a,
            };
            out.push(a);
        }
        out
    };
    let turn = (yaw[yaw.len() - 1] - yaw[0]).to_degrees();
    let half = 5;
    let dt = bvh.frame_time_s();
    let peak_rate = (half..yaw.len() - half)
        .map(|i| {
            ((yaw[i + half] - yaw[i - half]) / (2.0 * half as f64 * dt))
                .to_degrees()
                .abs()
        })
        .fold(0.0, f64::max);
    eprintln!("131_03: heading change {turn:.1} deg, peak yaw rate {peak_rate:.0} deg/s");
    // The take's heading ends about a full clockwise turn (seen from above) from where it
    // started: the spin between frames ~780 and ~930 is about 300 degrees, at a peak near
    // 470 deg/s (an independent evaluation of the root's rotation channels gives -351 degrees
    // and 479 deg/s at +-1 frame).
    assert!((-400.0..-300.0).contains(&turn), "turn {turn}");
    assert!((350.0..800.0).contains(&peak_rate), "peak {peak_rate}");

    // Inverse kinematics and back through the body model with the measured shape.
    let model = BodyModel::new(shape).unwrap();
    let states = bvh_states(&bvh, &import, &map, &model).unwrap();
    assert_eq!(states.len(), joints.len());
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    let mut per_joint = [0.0; 15];
    for (s, j) in states.iter().zip(joints) {
        assert!(model.is_valid(s));
        let fk = model.forward_kinematics(s).joints_in_world;
        for (k, (a, b)) in fk.iter().zip(j).enumerate() {
            let e = (a - b).norm();
            sum += e;
            per_joint[k] += e;
            max = max.max(e);
        }
    }
    let n = (joints.len() * 15) as f64;
    let mean_mm = 1000.0 * sum / n;
    let per_joint_mm: Vec<String> = Joint::ALL
        .iter()
        .map(|j| {
            format!(
                "{} {:.0}",
                j.name(),
                1000.0 * per_joint[j.index()] / joints.len() as f64
            )
        })
        .collect();
    eprintln!(
        "131_03: IK round trip mean {mean_mm:.1} mm, max {:.1} mm; per joint (mm): {}",
        1000.0 * max,
        per_joint_mm.join(", ")
    );
    assert!(mean_mm < 30.0, "{mean_mm}");
}

// ---------------------------------------------------------------------------------------------
// Random chains
// ---------------------------------------------------------------------------------------------

fn channel_names(order: &[usize]) -> Vec<&'static str> {
    let all = [
        "Xposition",
        "Yposition",
        "Zposition",
        "Xrotation",
        "Yrotation",
        "Zrotation",
    ];
    order.iter().map(|&k| all[k]).collect()
}

prop_compose! {
    fn chain_spec()(depth in 1usize..6)(
        offsets in prop::collection::vec(prop::array::uniform3(-50.0f64..50.0), depth),
        root_order in Just((0..6).collect::<Vec<usize>>()).prop_shuffle(),
        orders in prop::collection::vec(Just(vec![3usize, 4, 5]).prop_shuffle(), depth),
        frames in prop::collection::vec(
            prop::collection::vec(-720.0f64..720.0, 6 + 3 * depth), 1..4),
        end in prop::array::uniform3(-10.0f64..10.0),
    ) -> (Vec<[f64; 3]>, Vec<usize>, Vec<Vec<usize>>, Vec<Vec<f64>>, [f64; 3]) {
        (offsets, root_order, orders, frames, end)
    }
}

proptest! {
    #[test]
    fn random_chains_parse_and_keep_bone_lengths(
        (offsets, root_order, orders, frames, end) in chain_spec()
    ) {
        let depth = offsets.len();
        let mut text = String::from("HIERARCHY\nROOT j0\n{\n\tOFFSET 0 0 0\n");
        text += &format!("\tCHANNELS 6 {}\n", channel_names(&root_order).join(" "));
        for (k, (o, order)) in offsets.iter().zip(&orders).enumerate() {
            text += &format!("JOINT j{}\n{{\nOFFSET {} {} {}\n", k + 1, o[0], o[1], o[2]);
            text += &format!("CHANNELS 3 {}\n", channel_names(order).join(" "));
        }
        text += &format!("End Site\n{{\nOFFSET {} {} {}\n}}\n", end[0], end[1], end[2]);
        for _ in 0..=depth {
            text += "}\n";
        }
        text += &format!("MOTION\nFrames: {}\nFrame Time: 0.01\n", frames.len());
        for f in &frames {
            let values: Vec<String> = f.iter().map(|v| format!("{v}")).collect();
            text += &values.join(" ");
            text += "\n";
        }
        let bvh = Bvh::parse(&text, Path::new("random.bvh")).unwrap();
        prop_assert_eq!(bvh.joints().len(), depth + 1);
        prop_assert_eq!(bvh.frame_count(), frames.len());
        prop_assert_eq!(bvh.point_count(), depth + 2);
        let mut out = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            prop_assert!(bvh.global_positions(i, &mut out));
            prop_assert!(out.iter().all(|p| p.coords.iter().all(|v| v.is_finite())));
            // The root sits at its position channels.
            for (slot, &k) in root_order.iter().enumerate() {
                if k < 3 {
                    prop_assert!((out[0][k] - f[slot]).abs() < 1e-9);
                }
            }
            // Rotations keep every bone's length.
            for (k, o) in offsets.iter().enumerate() {
                let len = (out[k + 1] - out[k]).norm();
                let want = nalgebra::Vector3::from(*o).norm();
                prop_assert!((len - want).abs() < 1e-9 * (1.0 + want));
            }
            let len = (out[depth + 1] - out[depth]).norm();
            prop_assert!((len - nalgebra::Vector3::from(end).norm()).abs() < 1e-9);
        }
    }
}
