//! Built-in synthetic takes: determinism, visibility, masks, ground truth, backgrounds.

use std::time::Instant;

use ecpf::FrameSource;
use ecpf::gait::{self, Motion, MotionParams};
use ecpf::synth::{self, BUILTIN_TAKES, SyntheticTake};
use ecpf_core::{BodyModel, BodyShape, Pt2, dof};
use image::{GrayImage, Rgb, RgbImage};

fn rgb(view: &ecpf::View) -> &RgbImage {
    view.image.as_rgb8().expect("synthetic views are RGB")
}

#[test]
fn frames_are_rgb_644_by_484_with_masks_and_the_info_is_complete() {
    let mut take = synth::builtin("walk", 1).unwrap();
    let info = take.info().clone();
    assert_eq!(info.name, "walk");
    assert_eq!(info.fps, 60.0);
    assert_eq!(info.frame_start, 1);
    assert!(info.frame_count >= 400, "{}", info.frame_count);
    assert_eq!(info.cameras.len(), 4);
    assert_eq!(info.background_count, 30);
    assert!(info.has_masks && info.has_ground_truth);
    assert_eq!(info.initial_pose, Some(take.states()[0]));
    assert_eq!(info.body, *take.model().shape());
    for (k, c) in info.cameras.iter().enumerate() {
        assert_eq!(c.name(), format!("cam{}", k + 1));
        assert_eq!((c.width_px(), c.height_px()), (644, 484));
        assert!((c.intrinsics().fx - 760.0).abs() < 1e-9);
        let centre = c.center_in_world();
        let d = centre.x.hypot(centre.y);
        assert!(
            (4.0..=6.5).contains(&d) && (1.5..=2.0).contains(&centre.z),
            "{centre}"
        );
    }
    let frame = take.frame(1).unwrap();
    assert_eq!(frame.number, 1);
    assert_eq!(frame.views.len(), 4);
    for v in &frame.views {
        let img = rgb(v);
        assert_eq!(img.dimensions(), (644, 484));
        assert_eq!(v.mask.as_ref().unwrap().dimensions(), (644, 484));
    }
    for name in BUILTIN_TAKES {
        let take = synth::builtin(name, 2).unwrap();
        assert!(take.info().frame_count >= 300, "{name}");
        assert_eq!(take.info().name, name);
    }
    assert!(take.frame(0).is_err());
    assert!(take.frame(info.frame_count as i64 + 1).is_err());
}

#[test]
fn masks_can_be_switched_off() {
    let mut take = synth::builtin("walk", 1).unwrap().with_masks(false);
    assert!(!take.info().has_masks);
    let frame = take.frame(5).unwrap();
    assert!(frame.views.iter().all(|v| v.mask.is_none()));
}

#[test]
fn unknown_take_names_list_the_valid_ones() {
    let err = synth::builtin("moonwalk", 1).unwrap_err().to_string();
    for name in BUILTIN_TAKES {
        assert!(err.contains(name), "{err}");
    }
    assert!(err.contains("moonwalk"), "{err}");
}

#[test]
fn the_same_seed_gives_the_same_pixels_in_any_order() {
    let mut a = synth::builtin("walk", 3).unwrap();
    let mut b = synth::builtin("walk", 3).unwrap();
    let first = a.frame(10).unwrap();
    let again = a.frame(10).unwrap();
    let _ = b.frame(30).unwrap();
    let _ = b.frame(11).unwrap();
    let other_order = b.frame(10).unwrap();
    for c in 0..4 {
        assert_eq!(rgb(&first.views[c]), rgb(&again.views[c]));
        assert_eq!(rgb(&first.views[c]), rgb(&other_order.views[c]));
        assert_eq!(first.views[c].mask, other_order.views[c].mask);
    }
    assert_eq!(a.background(2, 7).unwrap(), b.background(2, 7).unwrap());
    // Noise is fresh per frame: the background differs between frames 10 and 11.
    let next = a.frame(11).unwrap();
    assert_ne!(rgb(&first.views[0]), rgb(&next.views[0]));

    let mut c = synth::builtin("walk", 4).unwrap();
    let different = c.frame(10).unwrap();
    for v in 0..4 {
        assert_ne!(rgb(&first.views[v]), rgb(&different.views[v]));
    }
    assert_ne!(a.states()[9], c.states()[9]);
    assert_ne!(a.info().body, c.info().body);
}

/// Whether the mask touches the outer `border` pixels of the image.
fn touches_border(mask: &GrayImage, border: u32) -> bool {
    let (w, h) = mask.dimensions();
    mask.enumerate_pixels().any(|(x, y, p)| {
        p[0] > 0 && (x < border || y < border || x >= w - border || y >= h - border)
    })
}

#[test]
fn all_four_cameras_see_the_person_and_cam1_keeps_them_in_frame() {
    for name in BUILTIN_TAKES {
        for seed in [1, 2] {
            let mut take = synth::builtin(name, seed).unwrap();
            let n = take.info().frame_count as i64;
            for number in (1..=n).step_by(20).chain([n]) {
                let frame = take.frame(number).unwrap();
                for (c, v) in frame.views.iter().enumerate() {
                    let mask = v.mask.as_ref().unwrap();
                    let area = mask.pixels().filter(|p| p[0] > 0).count();
                    assert!(
                        area > 1500,
                        "{name} seed {seed} frame {number} cam{}: {area} px",
                        c + 1
                    );
                    if c == 0 {
                        assert!(
                            !touches_border(mask, 3),
                            "{name} seed {seed} frame {number}: cam1's mask touches the border"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn ground_truth_joints_project_inside_the_mask() {
    for name in ["walk", "jog"] {
        let mut take = synth::builtin(name, 1).unwrap();
        let cameras = take.info().cameras.clone();
        for number in [1, 37, 111, 250] {
            let joints = take.ground_truth(number).unwrap().unwrap();
            let frame = take.frame(number).unwrap();
            for (cam, view) in cameras.iter().zip(&frame.views) {
                let mask = view.mask.as_ref().unwrap();
                for (j, p) in joints.iter().enumerate() {
                    let px = cam.project(p).unwrap();
                    let near = (-2..=2).any(|dy| {
                        (-2..=2).any(|dx| {
                            let (x, y) = (px.x.round() as i64 + dx, px.y.round() as i64 + dy);
                            x >= 0
                                && y >= 0
                                && x < 644
                                && y < 484
                                && mask.get_pixel(x as u32, y as u32)[0] > 0
                        })
                    });
                    assert!(
                        near,
                        "{name} frame {number} {}: joint {j} at {px} is off the mask",
                        cam.name()
                    );
                }
            }
        }
    }
}

#[test]
fn background_frames_show_no_person() {
    let mut take = synth::builtin("walk", 1).unwrap();
    for camera in 0..4 {
        let clean = take.background_image(camera).unwrap().clone();
        for index in [0, 29] {
            let bg = take.background(camera, index).unwrap();
            let bg = bg.as_rgb8().unwrap();
            let big = bg
                .as_raw()
                .iter()
                .zip(clean.as_raw())
                .filter(|(a, b)| (**a as i32 - **b as i32).abs() > 15)
                .count();
            assert_eq!(big, 0, "cam{} background {index}", camera + 1);
        }
        assert_ne!(
            take.background(camera, 0).unwrap(),
            take.background(camera, 1).unwrap()
        );
    }
    // A frame with the person differs strongly from the background where the mask is.
    let frame = take.frame(1).unwrap();
    let mask = frame.views[0].mask.as_ref().unwrap();
    let clean = take.background_image(0).unwrap();
    let img = rgb(&frame.views[0]);
    let changed = mask
        .enumerate_pixels()
        .filter(|(x, y, m)| {
            m[0] > 0 && {
                let (a, b) = (img.get_pixel(*x, *y), clean.get_pixel(*x, *y));
                (0..3).any(|c| (a[c] as i32 - b[c] as i32).abs() > 20)
            }
        })
        .count();
    let area = mask.pixels().filter(|p| p[0] > 0).count();
    assert!(changed * 2 > area, "{changed} of {area} mask pixels differ");
    assert!(take.background(4, 0).is_err());
    assert!(take.background(0, 30).is_err());
}

#[test]
fn takes_from_external_states_keep_the_subject_in_view_of_cam1() {
    let model = BodyModel::default();
    let mut params = MotionParams::new(Motion::Walk).with_seed(5);
    params.path_radius_m = 2.5;
    params.centre_xy_m = [30.0, -12.0];
    params.frames = 300;
    let states = gait::trajectory(&params, &model).unwrap();
    let mut take =
        synth::from_states("bvh-test", 30.0, states.clone(), BodyShape::default(), 9).unwrap();
    assert_eq!(take.info().fps, 30.0);
    assert_eq!(take.info().frame_count, 300);
    for number in (1..=300).step_by(15) {
        let frame = take.frame(number).unwrap();
        let mask = frame.views[0].mask.as_ref().unwrap();
        assert!(mask.pixels().any(|p| p[0] > 0), "frame {number}");
        assert!(!touches_border(mask, 2), "frame {number}");
    }
    assert!(synth::from_states("empty", 60.0, Vec::new(), BodyShape::default(), 1).is_err());
    let mut bad = states[0];
    bad[dof::ROOT_X] = f64::NAN;
    assert!(synth::from_states("nan", 60.0, vec![bad], BodyShape::default(), 1).is_err());
    assert!(synth::from_states("fps", 0.0, states, BodyShape::default(), 1).is_err());
}

fn draw_cross(img: &mut RgbImage, p: Pt2, color: Rgb<u8>) {
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    for d in -4..=4i64 {
        for (x, y) in [(cx + d, cy), (cx, cy + d)] {
            if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
                img.put_pixel(x as u32, y as u32, color);
            }
        }
    }
}

/// Saves a few frames with the ground-truth joints as crosses to /tmp/ecpf-synth for
/// inspection, and reports the rendering time.
#[test]
fn saves_frames_for_inspection_and_renders_quickly() {
    let out = std::env::temp_dir().join("ecpf-synth");
    std::fs::create_dir_all(&out).unwrap();
    let t0 = Instant::now();
    let mut take: SyntheticTake = synth::builtin("walk", 1).unwrap();
    let build = t0.elapsed();
    let cameras = take.info().cameras.clone();
    for number in [1, 20, 45] {
        let frame = take.frame(number).unwrap();
        let joints = take.ground_truth(number).unwrap().unwrap();
        for (c, view) in frame.views.iter().enumerate() {
            let mut img = rgb(view).clone();
            for p in &joints {
                if let Some(px) = cameras[c].project(p) {
                    draw_cross(&mut img, px, Rgb([255, 0, 255]));
                }
            }
            img.save(out.join(format!("walk_f{number:03}_cam{}.png", c + 1)))
                .unwrap();
            if number == 20 {
                // A 3× close-up of the person (the mask's bounding box plus a margin).
                let mask = view.mask.as_ref().unwrap();
                let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
                for (x, y, p) in mask.enumerate_pixels() {
                    if p[0] > 0 {
                        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                    }
                }
                let (x0, y0) = (x0.saturating_sub(20), y0.saturating_sub(20));
                let (w, h) = ((x1 + 20).min(643) - x0, (y1 + 20).min(483) - y0);
                let crop = image::imageops::crop_imm(rgb(view), x0, y0, w, h).to_image();
                image::imageops::resize(&crop, 3 * w, 3 * h, image::imageops::FilterType::Nearest)
                    .save(out.join(format!("walk_f020_cam{}_zoom.png", c + 1)))
                    .unwrap();
            }
        }
    }
    for name in ["jog", "turn", "stopgo"] {
        let mut take = synth::builtin(name, 1).unwrap();
        let number = 100;
        let frame = take.frame(number).unwrap();
        rgb(&frame.views[0])
            .save(out.join(format!("{name}_f{number:03}_cam1.png")))
            .unwrap();
    }
    take.background(0, 0)
        .unwrap()
        .save(out.join("walk_bg_cam1.png"))
        .unwrap();

    let frames = 40;
    let t1 = Instant::now();
    for number in 100..100 + frames {
        let _ = take.frame(number).unwrap();
    }
    let per_frame = t1.elapsed().as_secs_f64() / frames as f64;
    eprintln!(
        "synthetic walk: built in {:.0} ms; {:.1} ms per frame of 4 views ({:.1} ms per view)",
        build.as_secs_f64() * 1e3,
        per_frame * 1e3,
        per_frame * 1e3 / 4.0
    );
    assert!(per_frame < 0.5, "{per_frame} s per frame");
}

/// `ecpf synth --seq walk --out DIR` then reading DIR back gives identical frames and ground
/// truth (here for a few frames of the built-in walk, all four cameras, masks and background).
#[test]
fn builtin_walk_written_and_read_back_is_identical() {
    use ecpf::sequence::{Sequence, WriteOptions, write_sequence};
    let mut take = ecpf::synth::builtin("walk", 2).unwrap();
    let dir = std::env::temp_dir().join(format!("ecpf-walk-roundtrip-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let frames = [1, 2, 3, 4];
    write_sequence(&mut take, &frames, &dir, &WriteOptions::default()).unwrap();
    let mut back = Sequence::open(&dir).unwrap();
    assert_eq!(back.info().frame_count, frames.len());
    assert_eq!(back.info().cameras.len(), 4);
    for &n in &frames {
        let a = take.frame(n).unwrap();
        let b = back.frame(n).unwrap();
        for (va, vb) in a.views.iter().zip(&b.views) {
            assert_eq!(
                va.image.to_rgb8().as_raw(),
                vb.image.to_rgb8().as_raw(),
                "frame {n}"
            );
            assert_eq!(
                va.mask.as_ref().map(|m| m.as_raw().clone()),
                vb.mask.as_ref().map(|m| m.as_raw().clone())
            );
        }
        assert_eq!(
            take.ground_truth(n).unwrap(),
            back.ground_truth(n).unwrap(),
            "frame {n}"
        );
    }
    assert_eq!(
        take.background(0, 3).unwrap().to_rgb8().as_raw(),
        back.background(0, 3).unwrap().to_rgb8().as_raw()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
