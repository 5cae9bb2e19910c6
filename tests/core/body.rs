//! Forward kinematics and the body model.

use ecpf_core::{BodyModel, BodyState, Joint, Pt3, Segment, dof};
use proptest::prelude::*;

use crate::strategies::body_state;

#[test]
fn zero_pose_gives_the_documented_rest_skeleton() {
    let model = BodyModel::default();
    let j = model.rest_joints();
    let expect = |joint: Joint, x: f64, y: f64, z: f64| {
        let p = j[joint.index()];
        assert!(
            (p - Pt3::new(x, y, z)).norm() < 1e-12,
            "{joint:?} at {p:?}, expected ({x}, {y}, {z})"
        );
    };
    // Table 2 lengths, shoulders 0.36 m and hips 0.18 m apart; x is the body's right.
    expect(Joint::Pelvis, 0.0, 0.0, 0.0);
    expect(Joint::Thorax, 0.0, 0.0, 0.46);
    expect(Joint::Head, 0.0, 0.0, 0.76);
    expect(Joint::LShoulder, -0.18, 0.0, 0.46);
    expect(Joint::LElbow, -0.18, 0.0, 0.21);
    expect(Joint::LWrist, -0.18, 0.0, -0.04);
    expect(Joint::RShoulder, 0.18, 0.0, 0.46);
    expect(Joint::RElbow, 0.18, 0.0, 0.21);
    expect(Joint::RWrist, 0.18, 0.0, -0.04);
    expect(Joint::LHip, -0.09, 0.0, 0.0);
    expect(Joint::LKnee, -0.09, 0.0, -0.43);
    expect(Joint::LAnkle, -0.09, 0.0, -0.83);
    expect(Joint::RHip, 0.09, 0.0, 0.0);
    expect(Joint::RKnee, 0.09, 0.0, -0.43);
    expect(Joint::RAnkle, 0.09, 0.0, -0.83);
}

#[test]
fn angle_signs_follow_the_documented_conventions() {
    let model = BodyModel::default();
    let pose = |i: usize, v: f64| {
        let mut s = BodyState::zeros();
        s[i] = v;
        model.forward_kinematics(&s)
    };
    // Hip flexion swings the knee forward (+y when facing +y).
    assert!(pose(dof::L_HIP_FLEX, 0.5).joint(Joint::LKnee).y > 0.1);
    // Knee flexion moves the ankle backward.
    let mut s = BodyState::zeros();
    s[dof::R_KNEE_FLEX] = 1.0;
    assert!(model.forward_kinematics(&s).joint(Joint::RAnkle).y < -0.1);
    // Abduction moves each arm away from the body.
    assert!(pose(dof::L_SHOULDER_ABD, 0.5).joint(Joint::LElbow).x < -0.2);
    assert!(pose(dof::R_SHOULDER_ABD, 0.5).joint(Joint::RElbow).x > 0.2);
    // Elbow flexion brings the wrist forward.
    assert!(pose(dof::L_ELBOW_FLEX, 1.0).joint(Joint::LWrist).y > 0.1);
    // Positive yaw turns left: the thorax-forward direction rotates towards -x.
    let turned = pose(dof::ROOT_YAW, std::f64::consts::FRAC_PI_2);
    assert!((turned.joint(Joint::RShoulder) - Pt3::new(0.0, 0.18, 0.46)).norm() < 1e-12);
    // Positive pitch leans back; neck flexion nods forward.
    assert!(pose(dof::ROOT_PITCH, 0.3).joint(Joint::Thorax).y < -0.1);
    assert!(pose(dof::NECK_FLEX, 0.5).joint(Joint::Head).y > 0.1);
}

#[test]
fn segment_frames_point_along_the_segment() {
    let model = BodyModel::default();
    let mut s = BodyState::zeros();
    s[dof::L_HIP_FLEX] = 0.7;
    s[dof::L_KNEE_FLEX] = 1.1;
    s[dof::ROOT_YAW] = 2.0;
    let sk = model.forward_kinematics(&s);
    for seg in Segment::ALL {
        let (a, b) = seg.joints();
        let origin = sk.world_from_segment[seg.index()] * Pt3::origin();
        let tip =
            sk.world_from_segment[seg.index()] * Pt3::new(0.0, 0.0, model.shape().length_m(seg));
        assert!((origin - sk.joint(a)).norm() < 1e-12, "{seg:?}");
        assert!((tip - sk.joint(b)).norm() < 1e-12, "{seg:?}");
    }
}

proptest! {
    #[test]
    fn forward_kinematics_keeps_every_segment_length(state in body_state()) {
        let model = BodyModel::default();
        let sk = model.forward_kinematics(&state);
        for seg in Segment::ALL {
            let (a, b) = seg.joints();
            let len = (sk.joint(a) - sk.joint(b)).norm();
            prop_assert!((len - model.shape().length_m(seg)).abs() < 1e-12, "{:?}: {}", seg, len);
        }
        let shoulders = (sk.joint(Joint::LShoulder) - sk.joint(Joint::RShoulder)).norm();
        let hips = (sk.joint(Joint::LHip) - sk.joint(Joint::RHip)).norm();
        prop_assert!((shoulders - model.shape().shoulder_width_m).abs() < 1e-12);
        prop_assert!((hips - model.shape().hip_width_m).abs() < 1e-12);
        prop_assert!(model.is_valid(&state));
    }

    #[test]
    fn the_facing_on_the_floor_is_the_pelvis_forward_axis(state in body_state()) {
        let sk = BodyModel::default().forward_kinematics(&state);
        // Forward is the pelvis frame's y axis; the torso segment's frame is the pelvis's.
        let forward = sk.world_from_segment[Segment::Torso.index()].rotation * ecpf_core::Vec3::y();
        let on_floor = ecpf_core::Vec2::new(forward.x, forward.y).try_normalize(1e-6);
        prop_assume!(on_floor.is_some());
        let facing = ecpf_core::facing_on_ground(&state);
        prop_assert!((facing - on_floor.unwrap()).norm() < 1e-9, "{} vs {:?}", facing, on_floor);
    }

    #[test]
    fn clamp_makes_any_finite_state_valid(state in body_state(), push in -10.0f64..10.0) {
        let model = BodyModel::default();
        let mut s = state.add_scalar(push);
        model.clamp(&mut s);
        prop_assert!(model.is_valid(&s));
    }
}

/// `state` kept away from the singular configurations the IK documents: straight limbs (twist
/// unobservable) and root pitch at ±90°.
fn away_from_ik_singularities(mut s: BodyState) -> BodyState {
    for bend in [
        dof::L_ELBOW_FLEX,
        dof::R_ELBOW_FLEX,
        dof::L_KNEE_FLEX,
        dof::R_KNEE_FLEX,
    ] {
        s[bend] = s[bend].max(0.2);
    }
    s[dof::ROOT_PITCH] = s[dof::ROOT_PITCH].clamp(-1.2, 1.2);
    s
}

proptest! {
    #[test]
    fn the_mirror_image_reflects_the_joints_and_swaps_the_sides(state in body_state()) {
        let model = BodyModel::default();
        let s = away_from_ik_singularities(state);
        let mirrored = model.mirrored(&s).unwrap();
        let joints = model.forward_kinematics(&s).joints_in_world;
        let got = model.forward_kinematics(&mirrored).joints_in_world;
        // The sagittal plane: vertical, through the pelvis, along the facing.
        let facing = ecpf_core::facing_on_ground(&s);
        let across = ecpf_core::Vec3::new(facing.y, -facing.x, 0.0);
        let pelvis = joints[Joint::Pelvis.index()];
        for j in Joint::ALL {
            let p = joints[j.mirrored().index()];
            let want = p - across * (2.0 * (p - pelvis).dot(&across));
            prop_assert!((got[j.index()] - want).norm() < 1e-6, "{:?}: {:?} vs {:?}", j, got[j.index()], want);
        }
        // It faces the same way and leans to the other side.
        let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        prop_assert!(wrap(mirrored[dof::ROOT_YAW] - s[dof::ROOT_YAW]).abs() < 1e-6);
        prop_assert!((mirrored[dof::ROOT_ROLL] + s[dof::ROOT_ROLL]).abs() < 1e-6);
        prop_assert!((mirrored[dof::ROOT_PITCH] - s[dof::ROOT_PITCH]).abs() < 1e-6);
    }

    #[test]
    fn inverse_kinematics_reproduces_forward_kinematics(state in body_state()) {
        let model = BodyModel::default();
        let s = away_from_ik_singularities(state);
        let joints = model.forward_kinematics(&s).joints_in_world;
        let mut fallback = BodyState::zeros();
        fallback[dof::NECK_TWIST] = s[dof::NECK_TWIST];
        let back = model.inverse_kinematics(&joints, &fallback).unwrap();
        let again = model.forward_kinematics(&back).joints_in_world;
        for (a, b) in joints.iter().zip(&again) {
            prop_assert!((a - b).norm() < 1e-6, "{:?} vs {:?}", a, b);
        }
    }
}

#[test]
fn inverse_kinematics_refuses_degenerate_joints() {
    let model = BodyModel::default();
    let mut joints = model.rest_joints();
    joints[Joint::Thorax.index()] = joints[Joint::Pelvis.index()];
    assert!(
        model
            .inverse_kinematics(&joints, &BodyState::zeros())
            .is_none()
    );
    let mut joints = model.rest_joints();
    joints[3].x = f64::NAN;
    assert!(
        model
            .inverse_kinematics(&joints, &BodyState::zeros())
            .is_none()
    );
}

#[test]
fn joint_errors_are_mean_distances_in_mm_and_root_alignment_removes_the_offset() {
    use ecpf_core::{Vec3, mean_joint_error_mm, root_aligned_joint_error_mm};
    let model = BodyModel::default();
    let mut state = BodyState::zeros();
    state[dof::ROOT_Z] = 0.9;
    state[dof::L_KNEE_FLEX] = 0.7;
    let a = model.forward_kinematics(&state).joints_in_world;
    // The whole body 0.3 m away: every joint 300 mm off, the posture not at all.
    let shift = Vec3::new(0.1, -0.2, 0.2);
    let moved = a.map(|p| p + shift);
    assert!((mean_joint_error_mm(&moved, &a) - 1000.0 * shift.norm()).abs() < 1e-9);
    assert!(root_aligned_joint_error_mm(&moved, &a).abs() < 1e-9);
    // One joint 15 cm off: 150 / 15 mm on average, with or without the alignment.
    let mut bent = a;
    bent[Joint::LAnkle.index()].y += 0.15;
    assert!((mean_joint_error_mm(&bent, &a) - 10.0).abs() < 1e-9);
    assert!((root_aligned_joint_error_mm(&bent, &a) - 10.0).abs() < 1e-9);
    // Both: the alignment leaves the posture's part alone.
    let both = bent.map(|p| p + shift);
    assert!((root_aligned_joint_error_mm(&both, &a) - 10.0).abs() < 1e-9);
    assert!(mean_joint_error_mm(&both, &a) > 290.0);
}
