//! Metrics on hand-computed cases.

use ecpf::metrics::{
    ErrorSummary, FrameError, joint_error_mm, pelvis_depth_error_mm, quantile_sorted,
    reprojection_error_px, root_aligned_error_mm,
};
use ecpf_core::{Camera, Intrinsics, Iso3, JOINT_COUNT, Pt3};

fn joints_at(p: Pt3) -> [Pt3; JOINT_COUNT] {
    [p; JOINT_COUNT]
}

/// A 100×100 px camera at the origin looking down +z, focal length 100 px.
fn camera_at_origin() -> Camera {
    let k = Intrinsics {
        fx: 100.0,
        fy: 100.0,
        cx: 50.0,
        cy: 50.0,
    };
    Camera::ideal("c", 100, 100, k, Iso3::identity()).unwrap()
}

#[test]
fn joint_error_is_the_mean_distance_in_mm() {
    let truth = joints_at(Pt3::new(0.0, 0.0, 1.0));
    let mut est = truth;
    // One joint 3-4-5 off by 0.05 m, another 0.1 m off: mean = (50 + 100) / 15 mm.
    est[0] += ecpf_core::Vec3::new(0.03, 0.04, 0.0);
    est[7] += ecpf_core::Vec3::new(0.0, 0.0, -0.1);
    let e = joint_error_mm(&est, &truth);
    assert!((e - 150.0 / 15.0).abs() < 1e-9, "{e}");
}

#[test]
fn reprojection_error_in_pixels() {
    let cam = camera_at_origin();
    let truth = joints_at(Pt3::new(0.0, 0.0, 2.0));
    // Shifted 0.1 m sideways at 2 m depth: 100 · 0.1 / 2 = 5 px for every joint.
    let est = joints_at(Pt3::new(0.1, 0.0, 2.0));
    let e = reprojection_error_px(&cam, &est, &truth).unwrap();
    assert!((e - 5.0).abs() < 1e-9, "{e}");
    let behind = joints_at(Pt3::new(0.0, 0.0, -1.0));
    assert_eq!(reprojection_error_px(&cam, &behind, &truth), None);
}

#[test]
fn summary_statistics_skip_frames_without_ground_truth() {
    let errs = [10.0, 20.0, 30.0, 40.0, 150.0];
    let mut frames: Vec<FrameError> = errs
        .iter()
        .enumerate()
        .map(|(i, &e)| FrameError {
            error_mm: Some(e),
            root_aligned_error_mm: Some(e / 2.0),
            pelvis_depth_error_mm: Some(if i % 2 == 0 { -e } else { e }),
            ..FrameError::without_figures(i as i64 + 1)
        })
        .collect();
    frames.push(FrameError::without_figures(6));
    let s = ErrorSummary::from_frames(&frames);
    assert_eq!((s.frames, s.evaluated, s.skipped), (6, 5, 1));
    assert_eq!(s.mean_mm, Some(50.0));
    assert_eq!(s.median_mm, Some(30.0));
    // p90 by linear interpolation: position 0.9 · 4 = 3.6 → 40 + 0.6 · 110 = 106.
    assert!((s.p90_mm.unwrap() - 106.0).abs() < 1e-9);
    assert_eq!(s.max_mm, Some(150.0));
    assert_eq!(s.share_under_100mm, Some(0.8));
    // The parts are averaged over the same frames; the depth error by its magnitude.
    assert_eq!(s.root_aligned_mean_mm, Some(25.0));
    assert_eq!(s.pelvis_depth_mean_abs_mm, Some(50.0));
    let empty = ErrorSummary::from_frames(&[]);
    assert_eq!(empty.mean_mm, None);
    assert_eq!(quantile_sorted(&[], 0.5), None);
    assert_eq!(quantile_sorted(&[7.0], 0.9), Some(7.0));
}

#[test]
fn the_error_splits_into_posture_and_distance_along_the_line_of_sight() {
    // The body 4 m away, off the optical axis.
    let cam = camera_at_origin();
    let mut truth = joints_at(Pt3::new(1.0, 0.0, 4.0));
    truth[3] += ecpf_core::Vec3::new(0.0, 0.3, 0.0);
    let ray = (truth[0] - Pt3::origin()).try_normalize(1e-9).unwrap();
    // The whole body 0.2 m too far along the ray: no posture error, +200 mm of depth.
    let far = truth.map(|p| p + ray * 0.2);
    assert!(root_aligned_error_mm(&far, &truth) < 1e-9);
    let depth = pelvis_depth_error_mm(&cam, &far, &truth).unwrap();
    assert!((depth - 200.0).abs() < 1e-9, "{depth}");
    // Moved across the ray: no depth error either.
    let across = ray
        .cross(&ecpf_core::Vec3::y())
        .try_normalize(1e-9)
        .unwrap();
    let beside = truth.map(|p| p + across * 0.2);
    assert!(pelvis_depth_error_mm(&cam, &beside, &truth).unwrap().abs() < 1e-9);
    // One joint 0.15 m off with the pelvis right: the posture error is all of it.
    let mut bent = truth;
    bent[3] += ecpf_core::Vec3::new(0.15, 0.0, 0.0);
    let aligned = root_aligned_error_mm(&bent, &truth);
    assert!((aligned - 150.0 / 15.0).abs() < 1e-9, "{aligned}");
    assert!((aligned - joint_error_mm(&bent, &truth)).abs() < 1e-9);
    // A pelvis at the camera centre has no line of sight.
    let at_camera = joints_at(Pt3::origin());
    assert_eq!(pelvis_depth_error_mm(&cam, &at_camera, &at_camera), None);
}
