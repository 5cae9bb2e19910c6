//! EC-PF and the baselines on short built-in takes.

use ecpf::frames::FrameSelection;
use ecpf::gait::{Motion, MotionParams, trajectory};
use ecpf::metrics::joint_error_mm;
use ecpf::run::{FrameRecord, FrameSink, RunOptions, run_tracker};

/// Prints per-frame diagnostics (exemplar error, filter error, confidence) every 10 frames.
struct Diagnostics {
    truth: Vec<[ecpf_core::Pt3; 15]>,
    model: BodyModel,
}

impl FrameSink for Diagnostics {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        let (number, r, e) = (record.number, record.result, record.error);
        let t = &self.truth[(number - 1) as usize];
        let ex = r
            .exemplar
            .as_ref()
            .map(|x| joint_error_mm(&self.model.forward_kinematics(&x.state).joints_in_world, t));
        let aligned = r.exemplar.as_ref().map(|x| {
            let j = self.model.forward_kinematics(&x.state).joints_in_world;
            let off = t[0] - j[0];
            let moved = j.map(|p| p + off);
            (
                joint_error_mm(&moved, t).round(),
                (1000.0 * off.norm()).round(),
            )
        });
        if number % 10 == 0 || number < 4 {
            eprintln!(
                "  frame {number}: filter {:.0} mm, exemplar {:?} mm (aligned, pelvis off {:?}) (cost {:?}, conf {:.2}), ll {:.2}",
                e.and_then(|e| e.error_mm).unwrap_or(f64::NAN),
                ex.map(|v| v.round()),
                aligned,
                r.exemplar
                    .as_ref()
                    .map(|x| (x.matched.cost * 1000.0).round() / 1000.0),
                r.confidence,
                r.log_mean_likelihood
            );
        }
        Ok(())
    }
}
use ecpf::FrameSource;
use ecpf::synth::{self, EVALUATION_SEEDS};
use ecpf_core::{BodyModel, Camera, Intrinsics, Pt3, Real};
use ecpf_vision::{
    ExemplarMatcher, ExemplarSet, FeatureParams, FilterKind, MatchParams, Rasterizer, Tracker,
    TrackerConfig, render_exemplar,
};

/// A small exemplar set from a training walk (seed 101, not an evaluation seed), 12 headings.
pub fn small_exemplars() -> ExemplarSet {
    assert!(!EVALUATION_SEEDS.contains(&101));
    let model = BodyModel::new(synth::subject_shape(101)).unwrap();
    let params = MotionParams::new(Motion::Walk).with_seed(101);
    let states = trajectory(&params, &model).unwrap();
    let features = FeatureParams::default();
    let k = Intrinsics {
        fx: 760.0,
        fy: 760.0,
        cx: 322.0,
        cy: 242.0,
    };
    let mut exemplars = Vec::new();
    // One gait cycle is about 1.1 s = 66 frames at 60 Hz: take 16 phases.
    for h in 0..16 {
        let heading = h as Real * std::f64::consts::TAU / 16.0;
        let eye = Pt3::new(-5.5 * heading.sin(), -5.5 * heading.cos(), 1.9);
        for p in 0..12 {
            let mut s = states[p * 5];
            let (x, y) = (s[0], s[1]);
            s[0] = 0.0;
            s[1] = 0.0;
            let _ = (x, y);
            let cam = Camera::look_at("train", 644, 484, k, eye, Pt3::new(0.0, 0.0, 0.95)).unwrap();
            let raster = Rasterizer::new(cam);
            if let Some(e) = render_exemplar(
                &raster,
                &model,
                &s,
                &features,
                format!("walk101 f{} h{h}", p * 5),
            )
            .unwrap()
            {
                exemplars.push(e);
            }
        }
    }
    ExemplarSet::new(features.shape_context, exemplars).unwrap()
}

#[test]
fn ecpf_learns_its_joint_prior_from_the_exemplar_poses_and_the_baselines_do_not() {
    let set = small_exemplars();
    let info = synth::builtin("walk", 1).unwrap().info().clone();
    let poses: Vec<_> = set.exemplars().iter().map(|e| e.pose).collect();
    let tracker = |filter, weight| {
        let mut config = TrackerConfig {
            filter,
            ..TrackerConfig::default()
        };
        config.likelihood.joint_prior.weight = weight;
        let matcher = ExemplarMatcher::new(set.clone(), MatchParams::default()).unwrap();
        let model = BodyModel::new(info.body).unwrap();
        Tracker::new(config, model, vec![info.cameras[0].clone()], Some(matcher)).unwrap()
    };
    let default_weight = TrackerConfig::default().likelihood.joint_prior.weight;
    assert!(default_weight > 0.0);
    let ecpf = tracker(FilterKind::Ecpf, default_weight);
    let learned = ecpf
        .likelihood()
        .joint_prior()
        .expect("EC-PF learns the prior");
    let floor = TrackerConfig::default().likelihood.joint_prior.floor_rad;
    assert_eq!(
        learned,
        &ecpf_core::JointAnglePrior::fit(&poses, floor).unwrap()
    );
    // The exemplar poses are what the prior finds typical: d² about its dimension on average.
    let mean_d2 = poses
        .iter()
        .map(|p| learned.mahalanobis_squared(p))
        .sum::<Real>()
        / poses.len() as Real;
    assert!(mean_d2 < ecpf_core::JOINT_ANGLE_DIM as Real, "{mean_d2}");
    for filter in [FilterKind::Pf, FilterKind::Apf] {
        assert!(
            tracker(filter, default_weight)
                .likelihood()
                .joint_prior()
                .is_none()
        );
    }
    assert!(
        tracker(FilterKind::Ecpf, 0.0)
            .likelihood()
            .joint_prior()
            .is_none()
    );
}

/// The built-in `walk` (take seed 1), its description and its source frames 1 to `last`.
fn walk_frames(last: i64) -> (synth::SyntheticTake, ecpf::SequenceInfo, Vec<i64>) {
    let take = synth::builtin("walk", 1).unwrap();
    let info = take.info().clone();
    let frames = FrameSelection {
        frames: Some((1, last)),
        ..FrameSelection::default()
    }
    .apply(info.frame_start, info.frame_count)
    .unwrap();
    (take, info, frames)
}

#[test]
fn ecpf_beats_the_classic_pf_on_a_short_walk() {
    let set = small_exemplars();
    let (mut take, info, frames) = walk_frames(90);
    let mut means = Vec::new();
    for filter in [FilterKind::Ecpf, FilterKind::Pf] {
        let config = TrackerConfig {
            filter,
            ..TrackerConfig::default()
        };
        let model = BodyModel::new(info.body).unwrap();
        let matcher = ExemplarMatcher::new(set.clone(), MatchParams::default()).unwrap();
        let mut tracker =
            Tracker::new(config, model, vec![info.cameras[0].clone()], Some(matcher)).unwrap();
        let truth: Vec<_> = frames
            .iter()
            .map(|&n| take.ground_truth(n).unwrap().unwrap())
            .collect();
        let mut sink = Diagnostics {
            truth,
            model: BodyModel::new(info.body).unwrap(),
        };
        let summary = run_tracker(
            &mut take,
            &frames,
            &[0],
            &mut tracker,
            &mut sink,
            &RunOptions::default(),
        )
        .unwrap();
        eprintln!(
            "{}: mean {:.0} mm, median {:.0}, max {:.0}, track {:.2} s for {} frames",
            filter.name(),
            summary.error.mean_mm.unwrap_or(f64::NAN),
            summary.error.median_mm.unwrap_or(f64::NAN),
            summary.error.max_mm.unwrap_or(f64::NAN),
            summary.times.track_s,
            summary.frames
        );
        assert_eq!(
            summary.estimated,
            summary.frames,
            "{}: frames without an estimate",
            filter.name()
        );
        means.push(summary.error.mean_mm.unwrap());
    }
    // Work in progress on issue 5: the bound on EC-PF's own error comes with the tuned filter.
    assert!(
        means[0] < means[1],
        "EC-PF {:.0} mm is not better than PF {:.0} mm",
        means[0],
        means[1]
    );
}

#[test]
fn steps_at_times_one_interval_apart_track_as_plain_steps_and_longer_ones_differ() {
    // Frames 1, 5, 9 of walk: timed one trust interval apart they must track exactly as
    // `step` does; timed four intervals apart the exemplar's move is trusted more, so the
    // estimates must differ (the compounding itself is unit-tested in the tracker).
    let set = small_exemplars();
    let mut take = synth::builtin("walk", 1).unwrap();
    let info = take.info().clone();
    let frames: Vec<(image::GrayImage, image::GrayImage)> = [1, 5, 9]
        .iter()
        .map(|&n| {
            let f = take.frame(n).unwrap();
            (
                f.views[0].image.to_luma8(),
                f.views[0].mask.clone().unwrap(),
            )
        })
        .collect();
    let config = TrackerConfig {
        trust_interval_s: 0.25,
        ..TrackerConfig::default()
    };
    let run = |times: Option<Real>| {
        let matcher = ExemplarMatcher::new(set.clone(), MatchParams::default()).unwrap();
        let model = BodyModel::new(info.body).unwrap();
        let mut tracker = Tracker::new(
            config.clone(),
            model,
            vec![info.cameras[0].clone()],
            Some(matcher),
        )
        .unwrap();
        tracker.initialize(&info.initial_pose.unwrap()).unwrap();
        frames
            .iter()
            .enumerate()
            .map(|(k, (gray, mask))| {
                let views = [ecpf_vision::ViewInput {
                    gray,
                    mask: Some(mask),
                }];
                let r = match times {
                    Some(step_s) => tracker.step_at(&views, k as Real * step_s),
                    None => tracker.step(&views),
                };
                r.unwrap().estimate.unwrap()
            })
            .collect::<Vec<_>>()
    };
    let plain = run(None);
    assert_eq!(run(Some(0.25)), plain);
    let longer = run(Some(1.0));
    // The first frame counts one interval either way.
    assert_eq!(longer[0], plain[0]);
    assert_ne!(
        longer[1..],
        plain[1..],
        "the time since the last frame must matter"
    );
    let bad = TrackerConfig {
        trust_interval_s: 0.0,
        ..TrackerConfig::default()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("trust_interval_s")
    );
}

/// Frame 1 of the built-in walk (seed 1): the take, its body, camera 0's gray image and mask,
/// and the true state.
fn walk_frame_one() -> (
    ecpf::synth::SyntheticTake,
    BodyModel,
    image::GrayImage,
    image::GrayImage,
    ecpf_core::BodyState,
) {
    let mut take = synth::builtin("walk", 1).unwrap();
    let model = BodyModel::new(take.info().body).unwrap();
    let frame = take.frame(1).unwrap();
    let gray = frame.views[0].image.to_luma8();
    let mask = frame.views[0].mask.clone().unwrap();
    let truth = take.states()[0];
    (take, model, gray, mask, truth)
}

/// An exemplar rendered from the frame's true pose must match the noisy, cluttered synthetic
/// frame better than every training exemplar: the features of frames and exemplars agree.
#[test]
fn the_true_pose_is_the_best_exemplar_of_a_synthetic_frame() {
    let (take, model, gray, mask, truth_state) = walk_frame_one();
    let features = FeatureParams::default();
    let raster = Rasterizer::new(take.info().cameras[0].clone());
    let oracle = render_exemplar(&raster, &model, &truth_state, &features, "oracle".into())
        .unwrap()
        .unwrap();
    let mut set_items = small_exemplars().exemplars().to_vec();
    set_items.push(oracle);
    let set = ExemplarSet::new(features.shape_context, set_items).unwrap();
    let last = set.len() - 1;
    let mut matcher = ExemplarMatcher::new(
        set,
        MatchParams {
            shortlist: 300,
            ..MatchParams::default()
        },
    )
    .unwrap();
    let mut scratch = ecpf_vision::FeatureScratch::default();
    let mut shape = ecpf_vision::ShapeFeatures::default();
    ecpf_vision::shape_features_into(&gray, Some(&mask), &features, &mut scratch, &mut shape)
        .unwrap();
    let mut all = Vec::new();
    matcher.matches_into(&shape, &mut all).unwrap();
    let rank = all.iter().position(|m| m.exemplar == last);
    assert_eq!(rank, Some(0), "the oracle exemplar is not the best match");
    eprintln!(
        "best {:?} cost {:.3}; oracle rank {rank:?} cost {:?}",
        matcher.set().exemplars()[all[0].exemplar].source,
        all[0].cost,
        rank.map(|r| all[r].cost)
    );
    for m in all.iter().take(8) {
        let e = &matcher.set().exemplars()[m.exemplar];
        eprintln!(
            "  {} {:.3} heading {:.0}",
            e.source,
            m.cost,
            e.view.heading_rad.to_degrees()
        );
    }
}

#[test]
fn a_training_style_exemplar_of_the_true_pose_gives_the_true_heading() {
    use ecpf_vision::PoseEstimator;
    let (take, model, gray, mask, truth) = walk_frame_one();
    let features = FeatureParams::default();
    let cam = &take.info().cameras[0];
    // Rendered the way training exemplars are: the body at the origin, the camera at the same
    // offset from the pelvis, looking at (0, 0, 0.95).
    let pelvis = model.forward_kinematics(&truth).joints_in_world[0];
    let offset = cam.center_in_world() - pelvis;
    let mut at_origin = truth;
    at_origin[0] = 0.0;
    at_origin[1] = 0.0;
    let k = *cam.intrinsics();
    let eye = Pt3::new(offset.x, offset.y, cam.center_in_world().z);
    let train_cam = Camera::look_at("train", 644, 484, k, eye, Pt3::new(0.0, 0.0, 0.95)).unwrap();
    let e = render_exemplar(
        &Rasterizer::new(train_cam),
        &model,
        &at_origin,
        &features,
        "t".into(),
    )
    .unwrap()
    .unwrap();
    let set = ExemplarSet::new(features.shape_context, vec![e]).unwrap();
    let mut est = PoseEstimator::new(
        ExemplarMatcher::new(set, MatchParams::default()).unwrap(),
        model.clone(),
        features,
    );
    let r = est
        .estimate(&gray, Some(&mask), cam, &truth, None)
        .unwrap()
        .unwrap();
    let yaw_err = ecpf_core::wrap_angle(r.state[3] - truth[3]).to_degrees();
    eprintln!(
        "training-style oracle: yaw error {yaw_err:.1} deg, error {:.0} mm, cost {:.3}",
        model.joint_error_mm(&r.state, &truth),
        r.matched.cost
    );
    assert!(yaw_err.abs() < 10.0);
}

/// Issue 5, item 6: EC-PF through the paper's drop (frames 154–178 of 1..200 deleted) against
/// the classic PF under the same drop, both from the take's initial pose, with the small
/// training exemplar set above (seed 101, never an evaluation seed).
///
/// Measured here (walk seed 1, 500 particles): EC-PF 107 mm mean and PF 858 mm over frames
/// 1..200 with the drop (EC-PF 128 mm with the matching's outlier cost at 0.25 instead of
/// 0.15; 126 mm with the joints' noise at 0.05 rad instead of 0.02;
/// 127 mm and PF 927 mm before the floor cue cut a raised foot's ray at its own height; EC-PF 131 mm before the trust followed the time between frames;
/// 185 mm before the mirror readings and the exemplar's depths
/// were carried into the frame upright and the floor cue took the exemplar's stance foot;
/// 187 mm before the joint-angle prior, learned here from the
/// small set's 192 poses of one walk; 196 mm before the likelihood-weighted mean of the candidates,
/// 235 mm before the heading prior and `joint_trust`, 277 mm
/// before the direction of travel, the exemplar's lean and the depth prior; 289 mm before the
/// floor cues, the mirror reading and the likelihood's choice among exemplar candidates; the
/// PF's figure moves with every change to the shared likelihood: 663 mm before the stance and
/// arm priors, 844 mm before the floor-contact prior). The bound on EC-PF, 160 mm, the
/// measured figure plus about 20 %, is a guard against regressions, far above issue 5's
/// 80 mm, which EC-PF with the default exemplar set meets on the whole take (57 mm, README,
/// Status) but not with this test's small set of one walk. The PF must stay at least 2× worse,
/// the target ratio (measured 8.0×). Smoothed offline (σ 0.1 s, across the gap by
/// time), EC-PF's trajectory must be at least 5 % better than the filter's own (measured
/// 91 mm, 15 % better; the PF's 857 mm).
#[test]
fn ecpf_holds_through_a_drop_and_the_pf_does_not() {
    let set = small_exemplars();
    let mut take = synth::builtin("walk", 1).unwrap();
    let info = take.info().clone();
    let frames = FrameSelection {
        frames: Some((1, 200)),
        drop: vec![(154, 178)],
        every: None,
    }
    .apply(info.frame_start, info.frame_count)
    .unwrap();
    assert_eq!(frames.len(), 175);
    let mut means = Vec::new();
    let mut smoothed_means = Vec::new();
    for filter in [FilterKind::Ecpf, FilterKind::Pf] {
        let config = TrackerConfig {
            filter,
            ..TrackerConfig::default()
        };
        // The PF gets no exemplars: a baseline is never re-initialised from them.
        let matcher = (filter == FilterKind::Ecpf)
            .then(|| ExemplarMatcher::new(set.clone(), MatchParams::default()).unwrap());
        let mut tracker = Tracker::new(
            config,
            BodyModel::new(info.body).unwrap(),
            vec![info.cameras[0].clone()],
            matcher,
        )
        .unwrap();
        let summary = run_tracker(
            &mut take,
            &frames,
            &[0],
            &mut tracker,
            &mut ecpf::run::NullSink,
            &RunOptions {
                smoothing_sigma_s: Some(0.1),
                ..RunOptions::default()
            },
        )
        .unwrap();
        let mean = summary.error.mean_mm.unwrap();
        let smoothed = summary.smoothed.and_then(|s| s.error.mean_mm).unwrap();
        eprintln!(
            "{} through the drop: mean {mean:.0} mm, smoothed offline {smoothed:.0} mm",
            filter.name()
        );
        means.push(mean);
        smoothed_means.push(smoothed);
    }
    assert!(
        means[0] < 160.0,
        "EC-PF {:.0} mm through the drop",
        means[0]
    );
    assert!(
        means[1] > 2.0 * means[0],
        "PF {:.0} mm is not measurably worse than EC-PF {:.0} mm",
        means[1],
        means[0]
    );
    assert!(
        smoothed_means[0] < 0.95 * means[0],
        "smoothing EC-PF's trajectory gave {:.0} mm against the filter's {:.0} mm",
        smoothed_means[0],
        means[0]
    );
}

/// Per-frame errors of the exemplar estimate the filter got: the mean joint error and the
/// pelvis's distance error along camera 0's line of sight, mm.
#[derive(Default)]
struct ExemplarErrors {
    joint_mm: Vec<f64>,
    pelvis_depth_mm: Vec<f64>,
    camera: Option<Camera>,
}

impl FrameSink for ExemplarErrors {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        if let (Some(e), Some(truth), Some(camera)) =
            (&record.result.exemplar, record.truth, &self.camera)
        {
            self.joint_mm
                .push(joint_error_mm(&e.joints_in_world, truth));
            let depth = ecpf::metrics::pelvis_depth_error_mm(camera, &e.joints_in_world, truth);
            self.pelvis_depth_mm.extend(depth.map(f64::abs));
        }
        Ok(())
    }
}

/// The `--oracle` diagnosis: with every part of the exemplar estimate taken from the truth,
/// the filter gets the truth (up to IK) and tracks far better than on its own estimates; with
/// the distance alone, the estimate's pelvis distance is the truth's and it keeps its own
/// posture; choosing the candidate nearest the truth gives a nearer estimate than the
/// likelihood's. What the filter makes of the true distance alone is not asserted: it is a
/// measurement, not a property of the oracle (here the filter's pelvis distance is 50 mm with
/// the true distance against 49 without it, since the floor cue cut a raised foot's ray at its
/// own height).
#[test]
fn an_oracle_hands_the_filter_the_true_parts_of_its_exemplar_estimate() {
    use ecpf_vision::ReferenceParts;
    let set = small_exemplars();
    let (mut take, info, frames) = walk_frames(60);
    let depth_only = ReferenceParts {
        depth: true,
        ..ReferenceParts::default()
    };
    let nearest_candidate = ReferenceParts {
        candidate: true,
        ..ReferenceParts::default()
    };
    let mut runs = Vec::new();
    for oracle in [
        None,
        Some(depth_only),
        Some(ReferenceParts::ALL),
        Some(nearest_candidate),
    ] {
        let matcher = ExemplarMatcher::new(set.clone(), MatchParams::default()).unwrap();
        let mut tracker = Tracker::new(
            TrackerConfig::default(),
            BodyModel::new(info.body).unwrap(),
            vec![info.cameras[0].clone()],
            Some(matcher),
        )
        .unwrap();
        let mut sink = ExemplarErrors {
            camera: Some(info.cameras[0].clone()),
            ..ExemplarErrors::default()
        };
        let summary = run_tracker(
            &mut take,
            &frames,
            &[0],
            &mut tracker,
            &mut sink,
            &RunOptions {
                oracle,
                ..RunOptions::default()
            },
        )
        .unwrap();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        assert_eq!(
            sink.joint_mm.len(),
            frames.len(),
            "frames without an exemplar"
        );
        let run = (
            summary.error.mean_mm.unwrap(),
            summary.error.pelvis_depth_mean_abs_mm.unwrap(),
            mean(&sink.joint_mm),
            max(&sink.joint_mm),
            mean(&sink.pelvis_depth_mm),
        );
        eprintln!(
            "oracle {oracle:?}: filter {:.0} mm (pelvis distance {:.0}), exemplar mean {:.0} max {:.1} mm (pelvis distance {:.0})",
            run.0, run.1, run.2, run.3, run.4
        );
        runs.push(run);
    }
    let [plain, depth, all, nearest] = [runs[0], runs[1], runs[2], runs[3]];
    // Everything from the truth: the estimate is the truth's IK, to a millimetre.
    assert!(all.3 < 1.0, "the true estimate is {:.1} mm off", all.3);
    assert!(
        plain.2 > 20.0,
        "the exemplar estimate alone is {:.0} mm off",
        plain.2
    );
    assert!(
        all.0 < 0.6 * plain.0,
        "the filter on the true estimate: {:.0} mm against {:.0}",
        all.0,
        plain.0
    );
    // The distance alone: the estimate's pelvis distance is the truth's, its posture its own.
    // (Moved along its own viewing ray, measured along the truth's.)
    assert!(
        depth.4 < 5.0,
        "the pelvis distance is {:.1} mm off",
        depth.4
    );
    assert!(depth.2 > 20.0, "the posture came along: {:.0} mm", depth.2);
    // The candidate nearest the truth is nearer than the likelihood's choice, but is not it.
    assert!(
        nearest.2 < plain.2 && nearest.2 > 20.0,
        "the nearest candidate: {:.0} mm against {:.0}",
        nearest.2,
        plain.2
    );
}

#[test]
fn oracle_part_names_parse_and_print_back() {
    use ecpf::run::{oracle_name, parse_oracle};
    for name in [
        "all",
        "depth",
        "position",
        "orientation",
        "joints",
        "candidate",
        "depth,orientation",
        "position,joints,candidate",
    ] {
        let parts = parse_oracle(name).unwrap();
        assert_eq!(oracle_name(&parts), name);
    }
    // Order, spaces and repeats do not matter; position includes the depth.
    assert_eq!(
        parse_oracle(" joints , depth,joints"),
        parse_oracle("depth,joints")
    );
    assert_eq!(parse_oracle("depth,position"), parse_oracle("position"));
    assert_eq!(parse_oracle("candidate,all"), parse_oracle("all,candidate"));
    assert!(parse_oracle("all,candidate").unwrap().candidate);
    for bad in ["", "feet", "depth,", "depth;joints"] {
        assert_eq!(parse_oracle(bad), None, "{bad:?}");
    }
}

/// Keeps where each frame's JPEG lay, to tell whether two sinks got one encoding.
#[derive(Default)]
struct JpegSeen(Vec<(usize, usize)>);

impl FrameSink for JpegSeen {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        let jpeg = record.jpeg(0)?;
        assert!(jpeg.starts_with(&[0xff, 0xd8]), "a JPEG");
        // The sink reads only data: the cameras, the model, the silhouettes.
        assert_eq!(record.rig.len(), record.cameras.len());
        assert!(record.silhouettes.is_some_and(|s| s.len() == 1));
        self.0.push((jpeg.as_ptr() as usize, jpeg.len()));
        Ok(())
    }
}

#[test]
fn every_sink_gets_the_frame_encoded_once() {
    let (mut take, info, _) = walk_frames(3);
    let config = TrackerConfig {
        filter: FilterKind::Pf,
        particles: ecpf_core::FilterConfig {
            particles: 20,
            ..Default::default()
        },
        ..TrackerConfig::default()
    };
    let model = BodyModel::new(info.body).unwrap();
    let mut tracker = Tracker::new(config, model, vec![info.cameras[0].clone()], None).unwrap();
    struct Both(JpegSeen, JpegSeen);
    impl FrameSink for Both {
        fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
            self.0.frame(record)?;
            self.1.frame(record)
        }
    }
    let mut both = Both(JpegSeen::default(), JpegSeen::default());
    let options = RunOptions {
        init: ecpf::run::InitMode::GroundTruth,
        ..RunOptions::default()
    };
    run_tracker(
        &mut take,
        &[1, 2, 3],
        &[0],
        &mut tracker,
        &mut both,
        &options,
    )
    .unwrap();
    assert_eq!(both.0.0.len(), 3);
    assert_eq!(
        both.0.0, both.1.0,
        "the second sink got the first one's encoding"
    );
}

#[test]
fn ecpf_reads_the_stature_of_a_subject_it_is_not_given() {
    // The tracker is told nothing of the subject's measurements but given a body 15 % taller
    // than the take's: reading the stature from the frames must bring it most of the way back.
    let set = small_exemplars();
    let (mut take, info, frames) = walk_frames(60);
    let true_m = info.body.stature_m();
    let wrong = info.body.scaled(1.15);
    let matcher = ExemplarMatcher::new(set, MatchParams::default()).unwrap();
    let mut tracker = Tracker::new(
        TrackerConfig::default(),
        BodyModel::new(wrong).unwrap(),
        vec![info.cameras[0].clone()],
        Some(matcher),
    )
    .unwrap()
    .with_stature_from_frames(true);
    let options = RunOptions {
        init: ecpf::run::InitMode::GroundTruth,
        ..RunOptions::default()
    };
    let summary = run_tracker(
        &mut take,
        &frames,
        &[0],
        &mut tracker,
        &mut ecpf::run::NullSink,
        &options,
    )
    .unwrap();
    let read_m = tracker.model().shape().stature_m();
    assert_eq!(summary.stature_m, Some(read_m));
    eprintln!(
        "stature: true {true_m:.3} m, given {:.3} m, read {read_m:.3} m",
        wrong.stature_m()
    );
    // Our renders have no feet, so the reading sits about the feet's 4 % under the truth
    // (1.575 m for 1.676 m when this was written).
    assert!(
        (read_m - true_m).abs() < 0.5 * (wrong.stature_m() - true_m).abs()
            && (read_m / true_m - 1.0).abs() < 0.08,
        "read {read_m:.3} m for a subject of {true_m:.3} m"
    );
    // Without the reading the body stays as given.
    let matcher = ExemplarMatcher::new(small_exemplars(), MatchParams::default()).unwrap();
    let mut fixed = Tracker::new(
        TrackerConfig::default(),
        BodyModel::new(wrong).unwrap(),
        vec![info.cameras[0].clone()],
        Some(matcher),
    )
    .unwrap();
    run_tracker(
        &mut take,
        &frames[..25],
        &[0],
        &mut fixed,
        &mut ecpf::run::NullSink,
        &options,
    )
    .unwrap();
    assert_eq!(fixed.model().shape().stature_m(), wrong.stature_m());
}
