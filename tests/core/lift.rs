//! Taylor lifting: exact 3D from exact 2D joints with the correct depth signs.

use ecpf_core::lift::{
    BONE_COUNT, BONES, DepthOrder, DepthPrior, ScaleChoice, ScaleSource, depth_orders, lift_joints,
    lift_joints_with_prior,
};
use ecpf_core::{BodyModel, BodyState, Camera, Intrinsics, JOINT_COUNT, Pt3, Vec2, dof};
use proptest::prelude::*;

use crate::strategies::body_state;

/// The body's joints in the frame of a camera 5 m in front of it (x right, y down, z forward).
fn joints_in_camera(model: &BodyModel, state: &BodyState) -> [Pt3; JOINT_COUNT] {
    let k = Intrinsics {
        fx: 800.0,
        fy: 800.0,
        cx: 320.0,
        cy: 240.0,
    };
    let cam = Camera::look_at(
        "c",
        640,
        480,
        k,
        Pt3::new(0.0, -5.0, 1.0),
        Pt3::new(0.0, 0.0, 1.0),
    )
    .unwrap();
    let mut s = *state;
    s[dof::ROOT_X] = 0.0;
    s[dof::ROOT_Y] = 0.0;
    s[dof::ROOT_Z] = 1.0;
    model
        .forward_kinematics(&s)
        .joints_in_world
        .map(|p| cam.to_camera(&p))
}

/// A body's joints in the camera frame and their exact scaled-orthographic image: the joints,
/// the scale `1/Z` of the pelvis, the normalised image points and the true depth labels.
fn exact_view(
    model: &BodyModel,
    state: &BodyState,
) -> (
    [Pt3; JOINT_COUNT],
    f64,
    [Vec2; JOINT_COUNT],
    [DepthOrder; BONE_COUNT],
) {
    let truth = joints_in_camera(model, state);
    let s = 1.0 / truth[0].z;
    let uv = truth.map(|p| Vec2::new(s * p.x, s * p.y));
    let depth = depth_orders(&truth);
    (truth, s, uv, depth)
}

proptest! {
    #[test]
    fn scaled_orthographic_lifting_is_exact(state in body_state()) {
        let model = BodyModel::default();
        let (truth, s_true, uv, depth) = exact_view(&model, &state);
        let lifted = lift_joints(&uv, &depth, model.shape(), ScaleChoice::Fixed(s_true)).unwrap();
        for (i, p) in truth.iter().enumerate() {
            let dz = p.z - truth[0].z;
            prop_assert!((lifted.relative_depth_m[i] - dz).abs() < 1e-9, "joint {}: {} vs {}", i, lifted.relative_depth_m[i], dz);
        }
    }

    #[test]
    fn an_exact_depth_prior_keeps_the_lift_exact(state in body_state()) {
        let model = BodyModel::default();
        let (truth, s_true, uv, depth) = exact_view(&model, &state);
        let relative = truth.map(|p| p.z - truth[0].z);
        let prior = DepthPrior { relative_depth_m: &relative, bone_sigma_m: 0.05, joint_sigma: 0.01 };
        let lifted = lift_joints_with_prior(&uv, &depth, model.shape(), ScaleChoice::Fixed(s_true), Some(&prior)).unwrap();
        for (i, dz) in relative.iter().enumerate() {
            prop_assert!((lifted.relative_depth_m[i] - dz).abs() < 1e-9, "joint {}: {} vs {}", i, lifted.relative_depth_m[i], dz);
        }
    }

    #[test]
    fn the_scale_from_perpendicular_bones_is_exact(state in body_state()) {
        let model = BodyModel::default();
        let (truth, s_true, uv, depth) = exact_view(&model, &state);
        let lifted = lift_joints(&uv, &depth, model.shape(), ScaleChoice::Perpendicular).unwrap();
        // Degenerate views (the torso or both shoulder and hip lines parallel to the line of
        // sight) fall back to the minimum scale; otherwise the scale is recovered exactly.
        if lifted.scale_source == ScaleSource::Perpendicular {
            prop_assert!((lifted.scale / s_true - 1.0).abs() < 1e-6, "{} vs {}", lifted.scale, s_true);
            for (i, p) in truth.iter().enumerate() {
                let dz = p.z - truth[0].z;
                prop_assert!((lifted.relative_depth_m[i] - dz).abs() < 1e-5);
            }
        } else {
            prop_assert!(lifted.scale <= s_true * (1.0 + 1e-9));
        }
    }
}

#[test]
fn perspective_lifting_of_a_walking_pose_is_close() {
    let model = BodyModel::default();
    let mut state = BodyState::zeros();
    state[dof::ROOT_YAW] = 0.7;
    state[dof::L_HIP_FLEX] = 0.4;
    state[dof::R_HIP_FLEX] = -0.3;
    state[dof::R_KNEE_FLEX] = 0.7;
    state[dof::L_SHOULDER_FLEX] = -0.4;
    state[dof::R_SHOULDER_FLEX] = 0.4;
    state[dof::R_ELBOW_FLEX] = 0.6;
    let truth = joints_in_camera(&model, &state);
    // Perspective projection, normalised coordinates.
    let uv = truth.map(|p| Vec2::new(p.x / p.z, p.y / p.z));
    let lifted = lift_joints(
        &uv,
        &depth_orders(&truth),
        model.shape(),
        ScaleChoice::Perpendicular,
    )
    .unwrap();
    let mean_mm = 1000.0
        * truth
            .iter()
            .zip(&lifted.joints_in_camera)
            .map(|(a, b)| (a - b).norm())
            .sum::<f64>()
        / JOINT_COUNT as f64;
    eprintln!(
        "perspective lifting at 5 m: mean joint error {mean_mm:.1} mm, scale from {:?}",
        lifted.scale_source
    );
    assert!(mean_mm < 60.0, "{mean_mm}");
}

#[test]
fn wrong_depth_signs_give_a_different_pose_and_bad_input_is_refused() {
    let model = BodyModel::default();
    let mut state = BodyState::zeros();
    state[dof::L_HIP_FLEX] = 0.6;
    let (_, s, uv, mut depth) = exact_view(&model, &state);
    let good = lift_joints(&uv, &depth, model.shape(), ScaleChoice::Fixed(s)).unwrap();
    // Flip the left thigh's label: the knee moves to the other side of the hip in depth.
    depth[9] = match depth[9] {
        DepthOrder::ChildFarther => DepthOrder::ChildNearer,
        DepthOrder::ChildNearer => DepthOrder::ChildFarther,
    };
    let flipped = lift_joints(&uv, &depth, model.shape(), ScaleChoice::Fixed(s)).unwrap();
    let knee = ecpf_core::Joint::LKnee.index();
    assert!((good.relative_depth_m[knee] - flipped.relative_depth_m[knee]).abs() > 0.3);
    let mut nan = uv;
    nan[4].x = f64::NAN;
    assert!(lift_joints(&nan, &depth, model.shape(), ScaleChoice::Perpendicular).is_none());
    let collapsed = [Vec2::zeros(); JOINT_COUNT];
    assert!(
        lift_joints(
            &collapsed,
            &depth,
            model.shape(),
            ScaleChoice::Perpendicular
        )
        .is_none()
    );
}

#[test]
fn the_depth_prior_decides_for_bones_in_the_image_plane_and_taylor_for_foreshortened_ones() {
    // An upright body seen from the side: the torso lies in the image plane, the left
    // forearm points at the camera.
    let model = BodyModel::default();
    let mut state = BodyState::zeros();
    state[dof::L_SHOULDER_FLEX] = 1.5;
    let (truth, s_true, mut uv, depth) = exact_view(&model, &state);
    // The thorax transferred 8 px (at 800 px focal length) too low: Taylor reads a torso
    // shortened by 5 cm as one leaning 21 cm in depth.
    uv[ecpf_core::Joint::Thorax.index()].y += 8.0 / 800.0;
    let relative = truth.map(|p| p.z - truth[0].z);
    let prior = DepthPrior {
        relative_depth_m: &relative,
        bone_sigma_m: 0.05,
        joint_sigma: 6.0 / 800.0,
    };
    let taylor = lift_joints(&uv, &depth, model.shape(), ScaleChoice::Fixed(s_true)).unwrap();
    let fuse = |prior: &DepthPrior<'_>| {
        let scale = ScaleChoice::Fixed(s_true);
        lift_joints_with_prior(&uv, &depth, model.shape(), scale, Some(prior)).unwrap()
    };
    let fused = fuse(&prior);
    let bone_dz = |l: &ecpf_core::lift::Lifted, bone: usize| {
        let (a, b) = BONES[bone];
        l.relative_depth_m[b.index()] - l.relative_depth_m[a.index()]
    };
    let truth_dz = |bone: usize| {
        let (a, b) = BONES[bone];
        relative[b.index()] - relative[a.index()]
    };
    // Bone 0 is the torso: Taylor is far off, the fused offset near the prior's.
    assert!((bone_dz(&taylor, 0) - truth_dz(0)).abs() > 0.15);
    assert!((bone_dz(&fused, 0) - truth_dz(0)).abs() < 0.05);
    // A prior wrong by 10 cm on the foreshortened forearm (bone 4) hardly moves Taylor's
    // exact offset there.
    let mut wrong = relative;
    wrong[ecpf_core::Joint::LWrist.index()] += 0.1;
    let prior = DepthPrior {
        relative_depth_m: &wrong,
        ..prior
    };
    let fused = fuse(&prior);
    assert!(truth_dz(4).abs() > 0.2);
    assert!((bone_dz(&fused, 4) - truth_dz(4)).abs() < 0.02);
}
