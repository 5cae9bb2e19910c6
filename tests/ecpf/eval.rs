//! The evaluation suite's takes: motion the exemplars never saw, rendered by the evaluation
//! renderer, without masks, with the mocap skeleton's joints as ground truth.

use ecpf::FrameSource;
use ecpf::eval::{EVAL_BACKGROUND_FRAMES, EvalTake, suite_conditions, suite_takes};
use ecpf::training::{TrainingOptions, training_poses};
use image::GenericImageView as _;

#[test]
fn every_take_renders_its_frames_without_masks_and_with_ground_truth() {
    for spec in suite_takes() {
        let mut take = EvalTake::new(&spec).unwrap();
        let info = take.info().clone();
        assert!(!info.has_masks && info.has_ground_truth, "{}", spec.name);
        assert_eq!(info.background_count, EVAL_BACKGROUND_FRAMES);
        assert!(
            info.frame_count >= 150,
            "{}: {} frames",
            spec.name,
            info.frame_count
        );
        let middle = info.frame_start + info.frame_count as i64 / 2;
        let frame = take.frame(middle).unwrap();
        let image = &frame.views[0].image;
        assert_eq!(
            image.dimensions(),
            (spec.shot.width_px, spec.shot.height_px)
        );
        assert!(frame.views[0].mask.is_none());
        // The person is where the ground truth says: the frame differs from the empty scene
        // round the projected pelvis and is the same far from the person.
        let background = take.background(0, 0).unwrap().to_rgb8();
        let rgb = image.to_rgb8();
        let truth = take.ground_truth(middle).unwrap().unwrap();
        let pelvis = info.cameras[0].project(&truth[0]).unwrap();
        let differs = |x: u32, y: u32| {
            let (a, b) = (rgb.get_pixel(x, y), background.get_pixel(x, y));
            (0..3)
                .map(|c| (a[c] as i32 - b[c] as i32).abs())
                .sum::<i32>()
                > 40
        };
        let (px, py) = (pelvis.x.round() as u32, pelvis.y.round() as u32);
        let near = (0..9)
            .flat_map(|dy| (0..9).map(move |dx| (px + dx - 4, py + dy - 4)))
            .filter(|&(x, y)| differs(x, y))
            .count();
        assert!(
            near > 20,
            "{}: the pelvis does not show ({near} of 81 px)",
            spec.name
        );
        assert!(!differs(2, 2), "{}: a corner changed", spec.name);
    }
    assert_eq!(suite_conditions().len(), 8);
}

#[test]
fn no_evaluation_frame_is_trained_on() {
    let (training, _) = training_poses(&TrainingOptions::default(), 0).unwrap();
    for spec in suite_takes() {
        let file = ecpf::mocap::file(spec.file).unwrap();
        for pose in &training.poses {
            let Some(rest) = pose
                .label
                .strip_prefix(&format!("cmu {} ", spec.file.trim_end_matches(".bvh")))
            else {
                continue;
            };
            let frame: usize = rest
                .trim_start_matches("mirrored ")
                .trim_start_matches("frame ")
                .parse()
                .unwrap();
            assert!(
                !file.evaluation.contains(&frame),
                "{} trains on {frame}",
                spec.name
            );
        }
    }
}
