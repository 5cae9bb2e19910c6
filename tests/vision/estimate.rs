//! The per-frame exemplar estimate on rendered frames of held-apart poses, and the exemplar
//! file format.

use ecpf_core::{BodyModel, BodyState, Camera, Intrinsics, JOINT_COUNT, Pt3, Real, dof};
use ecpf_vision::{
    DEFAULT_SEGMENT_COLORS, ExemplarMatcher, ExemplarSet, FeatureParams, MatchParams,
    PoseEstimator, PosePrior, Rasterizer, RenderBuffers, ShapeContextParams, VisionError,
    render_exemplar,
};
use image::{Rgb, RgbImage};

/// A gait-like pose: phase in cycles, heading in rad, standing at `(x, y)`.
fn gait_pose(phase: Real, heading: Real, x: Real, y: Real) -> BodyState {
    let w = std::f64::consts::TAU * phase;
    let mut s = BodyState::zeros();
    s[dof::ROOT_X] = x;
    s[dof::ROOT_Y] = y;
    s[dof::ROOT_Z] = 0.9;
    s[dof::ROOT_YAW] = heading;
    s[dof::L_HIP_FLEX] = 0.1 + 0.4 * w.sin();
    s[dof::R_HIP_FLEX] = 0.1 - 0.4 * w.sin();
    s[dof::L_KNEE_FLEX] = 0.35 + 0.35 * (w - 1.3).sin().max(-0.6);
    s[dof::R_KNEE_FLEX] = 0.35 - 0.35 * (w - 1.3).sin().min(0.6);
    s[dof::L_SHOULDER_FLEX] = -0.35 * w.sin();
    s[dof::R_SHOULDER_FLEX] = 0.35 * w.sin();
    s[dof::L_SHOULDER_ABD] = 0.12;
    s[dof::R_SHOULDER_ABD] = 0.12;
    s[dof::L_ELBOW_FLEX] = 0.4 + 0.2 * w.sin();
    s[dof::R_ELBOW_FLEX] = 0.4 - 0.2 * w.sin();
    // Stand on the floor: the lower ankle at the ankle's height above z = 0.
    let joints = BodyModel::default().forward_kinematics(&s).joints_in_world;
    let lowest = joints[ecpf_core::Joint::LAnkle.index()]
        .z
        .min(joints[ecpf_core::Joint::RAnkle.index()].z);
    s[dof::ROOT_Z] += BodyModel::default().shape().ankle_height_m() - lowest;
    s
}

/// The built-in rig's intrinsics (644×484).
fn intrinsics() -> Intrinsics {
    Intrinsics {
        fx: 760.0,
        fy: 760.0,
        cx: 322.0,
        cy: 242.0,
    }
}

fn camera() -> Camera {
    let k = intrinsics();
    Camera::look_at(
        "cam1",
        644,
        484,
        k,
        Pt3::new(0.0, -5.5, 1.6),
        Pt3::new(0.0, 0.0, 0.9),
    )
    .unwrap()
}

fn training_set(raster: &Rasterizer, model: &BodyModel, features: &FeatureParams) -> ExemplarSet {
    let mut exemplars = Vec::new();
    for h in 0..12 {
        for p in 0..12 {
            let heading = h as Real * std::f64::consts::TAU / 12.0;
            let phase = p as Real / 12.0;
            let state = gait_pose(phase, heading, 0.0, 0.0);
            if let Some(e) =
                render_exemplar(raster, model, &state, features, format!("h{h} p{p}")).unwrap()
            {
                exemplars.push(e);
            }
        }
    }
    ExemplarSet::new(features.shape_context, exemplars).unwrap()
}

/// Held apart from [`training_set`]: phases and headings between the training grid's, and
/// displaced positions: `(phase in cycles, heading in degrees, x, y in m)`.
const HELD_APART_POSES: [(Real, Real, Real, Real); 6] = [
    (0.04, 15.0, 0.4, 0.3),
    (0.21, 75.0, -0.5, -0.2),
    (0.37, 135.0, 0.2, 0.6),
    (0.54, 195.0, -0.3, 0.1),
    (0.71, 255.0, 0.6, -0.4),
    (0.87, 315.0, 0.0, 0.0),
];

#[test]
fn the_per_frame_estimate_lands_near_the_truth_on_held_apart_poses() {
    let model = BodyModel::default();
    let cam = camera();
    let raster = Rasterizer::new(cam.clone());
    let features = FeatureParams::default();
    let set = training_set(&raster, &model, &features);
    let exact = MatchParams {
        prefilter: 0,
        ..MatchParams::default()
    };
    let mut exact_estimator = PoseEstimator::new(
        ExemplarMatcher::new(set.clone(), exact).unwrap(),
        model.clone(),
        features,
    );
    let matcher = ExemplarMatcher::new(set, MatchParams::default()).unwrap();
    let mut estimator = PoseEstimator::new(matcher, model.clone(), features);
    let background = RgbImage::from_fn(644, 484, |x, y| {
        let v = if ((x / 40) + (y / 40)) % 2 == 0 {
            150
        } else {
            100
        };
        Rgb([v, v, v + 10])
    });
    let mut buffers = RenderBuffers::new(644, 484);
    let mut rgb = RgbImage::new(644, 484);
    let mut errors = Vec::new();
    let mut tracked_errors = Vec::new();
    let mut costs = Vec::new();
    let mut turned_round_by_nearness = 0;
    for (i, &(phase, heading_deg, x, y)) in HELD_APART_POSES.iter().enumerate() {
        let truth = gait_pose(phase, heading_deg.to_radians(), x, y);
        raster
            .render_body_into(&model, &truth, &mut buffers)
            .unwrap();
        raster
            .shade_into(&buffers, &background, &DEFAULT_SEGMENT_COLORS, &mut rgb)
            .unwrap();
        let gray = image::DynamicImage::ImageRgb8(rgb.clone()).to_luma8();
        let mut fallback = BodyState::zeros();
        fallback[dof::ROOT_Z] = 0.9;
        let est = estimator
            .estimate(&gray, Some(&buffers.mask), &cam, &fallback, None)
            .unwrap()
            .expect("an estimate");
        let e = model.joint_error_mm(&est.state, &truth);
        // Without a prior the estimate is the best match as it is, and the only candidate.
        assert_eq!(estimator.candidates(), std::slice::from_ref(&est));
        assert!(!est.mirrored);
        // The shapeme prefilter (32 of 144) keeps the exemplar that ranking every exemplar
        // exactly picks.
        let exact_est = exact_estimator
            .estimate(&gray, Some(&buffers.mask), &cam, &fallback, None)
            .unwrap()
            .expect("an estimate");
        assert_eq!(exact_est.matched.exemplar, est.matched.exemplar, "pose {i}");
        eprintln!(
            "pose {i}: exemplar {} (cost {:.3}), scale {:.4} vs true {:.4}, error {e:.0} mm",
            estimator.matcher().set().exemplars()[est.matched.exemplar].source,
            est.matched.cost,
            est.scale,
            1.0 / cam
                .to_camera(&model.forward_kinematics(&truth).joints_in_world[0])
                .z
        );
        errors.push(e);
        costs.push(est.matched.cost);
        // With the truth as the prior (as when tracking), the front/back choice between the
        // match and its mirror interpretation keeps the heading.
        let tracked = estimator
            .estimate(
                &gray,
                Some(&buffers.mask),
                &cam,
                &fallback,
                Some(&truth.into()),
            )
            .unwrap()
            .expect("an estimate");
        // The candidates behind it: one reading per match within the cost tolerance, in
        // increasing order of cost, the estimate among them.
        let candidates = estimator.candidates();
        assert!(candidates.contains(&tracked), "pose {i}");
        assert!(
            candidates
                .windows(2)
                .all(|w| w[0].matched.cost <= w[1].matched.cost)
        );
        let tolerance =
            candidates[0].matched.cost * (1.0 + ecpf_vision::DEFAULT_PRIOR_COST_TOLERANCE);
        assert!(
            candidates
                .iter()
                .all(|c| c.matched.cost <= tolerance + 1e-12)
        );
        let heading_error_deg =
            ecpf_core::wrap_angle(tracked.state[dof::ROOT_YAW] - truth[dof::ROOT_YAW]).to_degrees();
        let e_tracked = model.joint_error_mm(&tracked.state, &truth);
        eprintln!(
            "  with the prior: mirrored {}, heading off by {heading_error_deg:.0}°, error {e_tracked:.0} mm",
            tracked.mirrored
        );
        assert!(
            heading_error_deg.abs() < 30.0,
            "pose {i}: heading off by {heading_error_deg:.0}°"
        );
        tracked_errors.push(e_tracked);
        // A prior turned round (the track on the wrong branch): nearness keeps the wrong
        // reading where front and back differ, and the direction of travel overrules it.
        let mut turned = truth;
        turned[dof::ROOT_YAW] += std::f64::consts::PI;
        let travel = ecpf_core::facing_on_ground(&truth);
        let mut heading_off = |travel_on_ground| {
            let prior = PosePrior {
                state: turned,
                travel_on_ground,
            };
            let e = estimator
                .estimate(&gray, Some(&buffers.mask), &cam, &fallback, Some(&prior))
                .unwrap()
                .expect("an estimate");
            ecpf_core::wrap_angle(e.state[dof::ROOT_YAW] - truth[dof::ROOT_YAW])
                .to_degrees()
                .abs()
        };
        let (by_nearness, by_travel) = (heading_off(None), heading_off(Some(travel)));
        eprintln!(
            "  turned-round prior: heading off by {by_nearness:.0}°, {by_travel:.0}° with the travel"
        );
        assert!(
            by_travel < 90.0,
            "pose {i}: facing against the travel ({by_travel:.0}°)"
        );
        turned_round_by_nearness += usize::from(by_nearness > 90.0);
    }
    // The travel matters: without it the turned-round prior wins on some poses.
    assert!(turned_round_by_nearness > 0);
    let tracked_mean = tracked_errors.iter().sum::<Real>() / tracked_errors.len() as Real;
    eprintln!("with the prior: mean {tracked_mean:.0} mm");
    assert!(
        tracked_mean < 150.0,
        "mean per-frame error with the prior {tracked_mean:.0} mm"
    );
    let mean = errors.iter().sum::<Real>() / errors.len() as Real;
    eprintln!(
        "per-frame estimate: mean {mean:.0} mm over {} held-apart poses",
        errors.len()
    );
    // Measured: 104 mm (110 before the floor cue cut a raised foot's ray at its own height, 108
    // before the upright mirror readings), and 67 mm (78 before) with the truth as the prior,
    // which keeps every heading within 15°. What remains is mostly the exemplar grid
    // (30° of heading, 1/12 of a cycle) and, without a prior, a stride read with the legs
    // swapped (pose 1). A wrong exemplar (mirrored heading, swapped legs) or scale costs
    // 200 mm and more, so 150 mm separates working from failing.
    assert!(mean < 150.0, "mean per-frame error {mean:.0} mm");
}

#[test]
fn exemplar_files_round_trip_and_corruption_is_refused() {
    let model = BodyModel::default();
    let raster = Rasterizer::new(camera());
    let features = FeatureParams::default();
    let exemplars: Vec<_> = (0..3)
        .filter_map(|p| {
            render_exemplar(
                &raster,
                &model,
                &gait_pose(p as Real / 3.0, 0.5, 0.0, 0.0),
                &features,
                format!("p{p}"),
            )
            .unwrap()
        })
        .collect();
    let set = ExemplarSet::new(ShapeContextParams::default(), exemplars).unwrap();
    let bytes = set.to_bytes();
    let back = ExemplarSet::from_bytes(&bytes).unwrap();
    assert_eq!(back.exemplars(), set.exemplars());
    assert_eq!(back.contexts(), set.contexts());
    // Wrong magic, another version, truncation, a flipped byte: each a clear error.
    let mut wrong_magic = bytes.clone();
    wrong_magic[0] = b'X';
    assert!(
        ExemplarSet::from_bytes(&wrong_magic)
            .unwrap_err()
            .to_string()
            .contains("magic")
    );
    let mut version = bytes.clone();
    version[8] = 9;
    assert!(
        ExemplarSet::from_bytes(&version)
            .unwrap_err()
            .to_string()
            .contains("version")
    );
    for cut in [0, 10, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            ExemplarSet::from_bytes(&bytes[..cut]).is_err(),
            "cut at {cut}"
        );
    }
    let mut flipped = bytes.clone();
    let mid = bytes.len() / 2;
    flipped[mid] ^= 0x40;
    let err = ExemplarSet::from_bytes(&flipped).unwrap_err();
    assert!(matches!(err, VisionError::Corrupt { .. }), "{err}");
}

#[test]
fn with_the_exact_exemplar_the_estimate_is_close() {
    // An oracle exemplar (the frame's own pose and view) isolates transfer, lifting and IK from
    // the choice of exemplar.
    let model = BodyModel::default();
    let cam = camera();
    let truth = gait_pose(0.3, 0.8, 0.2, -0.1);
    let mut estimator = single_exemplar_estimator(&cam, &model, &truth);
    let (gray, mask) = render_frame(&cam, &model, &truth);
    let est = estimator
        .estimate(&gray, Some(&mask), &cam, &BodyState::zeros(), None)
        .unwrap()
        .unwrap();
    let truth_joints = model.forward_kinematics(&truth).joints_in_world;
    let lifted_mm = 1000.0
        * est
            .joints_in_world
            .iter()
            .zip(&truth_joints)
            .map(|(a, b)| (a - b).norm())
            .sum::<Real>()
        / JOINT_COUNT as Real;
    let transferred_px = est
        .matched
        .joints_px
        .iter()
        .zip(&truth_joints)
        .map(|(p, j)| (p - cam.project(j).unwrap()).norm())
        .sum::<Real>()
        / JOINT_COUNT as Real;
    let e = model.joint_error_mm(&est.state, &truth);
    eprintln!(
        "oracle exemplar: transferred joints {transferred_px:.2} px off, lifted {lifted_mm:.0} mm, state {e:.0} mm (cost {:.3})",
        est.matched.cost
    );
    assert!(transferred_px < 3.0 && e < 80.0);
}

#[test]
fn an_exemplar_seen_from_another_camera_transfers_the_heading() {
    // The same relative view from a camera a quarter turn round: the estimate's yaw must turn
    // with the camera.
    let model = BodyModel::default();
    let k = intrinsics();
    let cam_a = Camera::look_at(
        "a",
        644,
        484,
        k,
        Pt3::new(0.0, -5.5, 1.6),
        Pt3::new(0.0, 0.0, 0.9),
    )
    .unwrap();
    let cam_b = Camera::look_at(
        "b",
        644,
        484,
        k,
        Pt3::new(5.5, 0.0, 1.6),
        Pt3::new(0.0, 0.0, 0.9),
    )
    .unwrap();
    let pose_a = gait_pose(0.3, 0.8, 0.0, 0.0);
    let pose_b = gait_pose(0.3, 0.8 + std::f64::consts::FRAC_PI_2, 0.0, 0.0);
    let mut estimator = single_exemplar_estimator(&cam_a, &model, &pose_a);
    let (gray, mask) = render_frame(&cam_b, &model, &pose_b);
    let est = estimator
        .estimate(&gray, Some(&mask), &cam_b, &BodyState::zeros(), None)
        .unwrap()
        .unwrap();
    let yaw_error =
        ecpf_core::wrap_angle(est.state[dof::ROOT_YAW] - pose_b[dof::ROOT_YAW]).to_degrees();
    let e = model.joint_error_mm(&est.state, &pose_b);
    eprintln!("rotated camera: yaw error {yaw_error:.1} deg, joint error {e:.0} mm");
    assert!(yaw_error.abs() < 5.0 && e < 80.0);
}

/// An estimator whose exemplar set is `pose` seen by `camera` alone.
fn single_exemplar_estimator(
    camera: &Camera,
    model: &BodyModel,
    pose: &BodyState,
) -> PoseEstimator {
    let features = FeatureParams::default();
    let e = render_exemplar(
        &Rasterizer::new(camera.clone()),
        model,
        pose,
        &features,
        "only".into(),
    )
    .unwrap()
    .unwrap();
    let set = ExemplarSet::new(features.shape_context, vec![e]).unwrap();
    PoseEstimator::new(
        ExemplarMatcher::new(set, MatchParams::default()).unwrap(),
        model.clone(),
        features,
    )
}

/// Renders `state` seen by `camera` as the estimator takes frames: gray and the mask.
fn render_frame(
    camera: &Camera,
    model: &BodyModel,
    state: &BodyState,
) -> (image::GrayImage, image::GrayImage) {
    let raster = Rasterizer::new(camera.clone());
    let (w, h) = (camera.width_px(), camera.height_px());
    let mut buffers = RenderBuffers::new(w, h);
    raster.render_body_into(model, state, &mut buffers).unwrap();
    let mut rgb = RgbImage::new(w, h);
    raster
        .shade_into(
            &buffers,
            &RgbImage::from_pixel(w, h, Rgb([128, 128, 128])),
            &DEFAULT_SEGMENT_COLORS,
            &mut rgb,
        )
        .unwrap();
    (image::DynamicImage::ImageRgb8(rgb).to_luma8(), buffers.mask)
}

#[test]
fn a_match_seen_from_higher_up_and_its_mirror_stand_as_upright_as_the_truth() {
    // The exemplar is seen from 15° above its pelvis (the default set's higher elevation), the
    // frame from 5°: an upright leg's ankle lies 0.8 m · (sin 15° − sin 5°) ≈ 14 cm deeper
    // below the pelvis in the one camera than in the other, so depth offsets taken from the
    // exemplar's camera tilt the legs (measured before: ankles 138 mm off, posture 53 mm). The
    // frame shows the exemplar's pose itself, then its mirror image (the pose reflected through
    // the vertical plane facing the camera with its sides renamed: for these gait poses, half a
    // cycle on and turned round), which the estimator reads as the mirror of the match.
    let model = BodyModel::default();
    let k = intrinsics();
    let at_elevation = |name: &str, deg: Real| {
        let height = 0.9 + 5.5 * deg.to_radians().tan();
        Camera::look_at(
            name,
            644,
            484,
            k,
            Pt3::new(0.0, -5.5, height),
            Pt3::new(0.0, 0.0, 0.9),
        )
        .unwrap()
    };
    let (high, low) = (at_elevation("high", 15.0), at_elevation("low", 5.0));
    // Facing the camera (yaw π faces −y), and its mirror image facing away.
    let pose = gait_pose(0.3, std::f64::consts::PI, 0.0, 0.0);
    let mirror = gait_pose(0.8, 0.0, 0.0, 0.0);
    let mut estimator = single_exemplar_estimator(&high, &model, &pose);
    let r = low.camera_from_world().rotation;
    // Depth of each ankle below the pelvis in the low camera, m.
    let ankle_depths = |s: &BodyState| {
        let j = model.forward_kinematics(s).joints_in_world;
        [ecpf_core::Joint::LAnkle, ecpf_core::Joint::RAnkle].map(|a| (r * (j[a.index()] - j[0])).z)
    };
    for (truth, mirrored) in [(pose, false), (mirror, true)] {
        let (gray, mask) = render_frame(&low, &model, &truth);
        let prior = PosePrior::from(truth);
        let est = estimator
            .estimate(&gray, Some(&mask), &low, &truth, Some(&prior))
            .unwrap()
            .unwrap();
        // The posture: the pelvis's distance comes from the floor cue, whose error (a few
        // centimetres per pixel of transferred ankle) is not at stake here.
        let e = ecpf_core::root_aligned_joint_error_mm(
            &model.forward_kinematics(&est.state).joints_in_world,
            &model.forward_kinematics(&truth).joints_in_world,
        );
        let (got, want) = (ankle_depths(&est.state), ankle_depths(&truth));
        let depth_error_mm = 1000.0 * ((got[0] - want[0]).abs() + (got[1] - want[1]).abs()) / 2.0;
        eprintln!(
            "mirrored {}: posture error {e:.0} mm, ankle depth error {depth_error_mm:.0} mm \
             ({got:.3?} against {want:.3?} m)",
            est.mirrored
        );
        assert_eq!(est.mirrored, mirrored);
        // Measured: posture 25 and 31 mm, ankles 33 and 54 mm off in depth (25 / 30 and 32 / 53
        // before the floor cue cut a raised foot's ray at its own height).
        assert!(e < 60.0, "posture error {e:.0} mm");
        assert!(
            depth_error_mm < 70.0,
            "ankle depth error {depth_error_mm:.0} mm"
        );
    }
}

/// `camera` turned upside down about its optical axis: the same view with every pixel at
/// `(w − 1 − x, h − 1 − y)`.
fn upside_down(camera: &Camera) -> Camera {
    let flip = ecpf_core::Rot3::from_axis_angle(&ecpf_core::Vec3::z_axis(), std::f64::consts::PI);
    let pose = camera.camera_from_world();
    let rotation = (flip * pose.rotation).to_rotation_matrix().into_inner();
    let translation = flip * pose.translation.vector;
    let k = camera.intrinsics();
    let (w, h) = (camera.width_px(), camera.height_px());
    Camera::new(
        "upside down",
        w,
        h,
        Intrinsics {
            cx: (w - 1) as Real - k.cx,
            cy: (h - 1) as Real - k.cy,
            ..*k
        },
        ecpf_core::Distortion::default(),
        std::array::from_fn(|r| std::array::from_fn(|c| rotation[(r, c)])),
        translation.into(),
    )
    .unwrap()
}

#[test]
fn a_camera_mounted_upside_down_gives_the_upright_camera_s_estimate() {
    // The exemplars are rendered by upright cameras; a frame from a camera turned 180° about
    // its axis (a ceiling mount, a rig on its side) shows the person head down. The estimator
    // turns the frame's shape upright by the calibration before matching and turns the joints
    // back, so the estimate is as good as the upright camera's.
    let model = BodyModel::default();
    let cam = camera();
    let flipped = upside_down(&cam);
    let centre = ecpf_core::Pt2::new(322.0, 242.0);
    assert!(ecpf_vision::upright_turn_rad(&cam, &centre).abs() < 0.05);
    let turn = ecpf_vision::upright_turn_rad(&flipped, &centre);
    assert!((turn.abs() - std::f64::consts::PI).abs() < 0.05, "{turn}");
    let raster = Rasterizer::new(cam.clone());
    let features = FeatureParams::default();
    let set = training_set(&raster, &model, &features);
    let mut estimator = PoseEstimator::new(
        ExemplarMatcher::new(set, MatchParams::default()).unwrap(),
        model.clone(),
        features,
    );
    let mut fallback = BodyState::zeros();
    fallback[dof::ROOT_Z] = 0.9;
    let (mut upright_sum, mut flipped_sum) = (0.0, 0.0);
    for (i, &(phase, heading_deg, x, y)) in HELD_APART_POSES.iter().enumerate() {
        let truth = gait_pose(phase, heading_deg.to_radians(), x, y);
        let mut error_mm = |camera: &Camera, seed: u64| {
            let (mut gray, mask) = render_frame(camera, &model, &truth);
            // Sensor noise (±3 gray levels): noise-free renders of the exemplars' own
            // pipeline would favour the upright frame's edge pixels.
            let mut state = seed;
            for p in gray.iter_mut() {
                state = ecpf_core::rng::splitmix64(state);
                *p = (i32::from(*p) + (state % 7) as i32 - 3).clamp(0, 255) as u8;
            }
            let est = estimator
                .estimate(&gray, Some(&mask), camera, &fallback, Some(&truth.into()))
                .unwrap()
                .expect("an estimate");
            model.joint_error_mm(&est.state, &truth)
        };
        let (a, b) = (
            error_mm(&cam, 2 * i as u64),
            error_mm(&flipped, 2 * i as u64 + 1),
        );
        eprintln!("pose {i}: upright {a:.0} mm, upside down {b:.0} mm");
        upright_sum += a;
        flipped_sum += b;
    }
    let n = HELD_APART_POSES.len() as Real;
    let (upright, flipped) = (upright_sum / n, flipped_sum / n);
    eprintln!("mean: upright {upright:.0} mm, upside down {flipped:.0} mm");
    // Measured: upright 80 mm (90 before the floor cue cut a raised foot's ray at its own
    // height), upside down 102 mm (the per-pose errors move by tens of mm
    // with the noise, either way); matched head down as it is, the shape gave 780-1 540 mm.
    // 150 mm separates working from failing, as for the held-apart poses above.
    assert!(
        flipped < 150.0,
        "upside down {flipped:.0} mm against upright {upright:.0} mm"
    );
}
