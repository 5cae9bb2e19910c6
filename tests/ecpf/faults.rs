//! Faults mid-run (issue 8): the person leaves the frame, the silhouette is empty, a frame is
//! black or pure noise, every weight underflows. The tracker must never emit NaN, must say which
//! frames it had no observation for, and must take the person up again when they return.

use std::ops::RangeInclusive;

use ecpf::frames::FrameSelection;
use ecpf::run::{FrameRecord, FrameSink, RunOptions, RunSummary, run_tracker};
use ecpf::synth;
use ecpf::{Frame, FrameSource, Joints, SequenceInfo};
use ecpf_core::BodyModel;
use ecpf_vision::{ExemplarMatcher, FilterKind, MatchParams, Tracker, TrackerConfig};
use image::{DynamicImage, GrayImage, RgbImage};
use rand::{Rng, SeedableRng};

/// What happens to the frames of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// The person is gone: the empty scene, and an empty mask.
    Absent,
    /// The frame is black; the mask is empty.
    Black,
    /// The frame is uniform noise; the mask is noise too.
    Noise,
    /// The frame is intact but the silhouette is empty.
    EmptyMask,
}

/// A take with a fault on some frames.
struct Faulty<S> {
    inner: S,
    range: RangeInclusive<i64>,
    fault: Fault,
}

impl<S: FrameSource> FrameSource for Faulty<S> {
    fn info(&self) -> &SequenceInfo {
        self.inner.info()
    }

    fn frame(&mut self, number: i64) -> ecpf::Result<Frame> {
        let mut frame = self.inner.frame(number)?;
        if !self.range.contains(&number) {
            return Ok(frame);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(number as u64);
        for (c, view) in frame.views.iter_mut().enumerate() {
            let (w, h) = (view.image.width(), view.image.height());
            match self.fault {
                Fault::Absent => {
                    view.image = self.inner.background(c, 0)?;
                    view.mask = view.mask.as_ref().map(|_| GrayImage::new(w, h));
                }
                Fault::Black => {
                    view.image = DynamicImage::ImageRgb8(RgbImage::new(w, h));
                    view.mask = view.mask.as_ref().map(|_| GrayImage::new(w, h));
                }
                Fault::Noise => {
                    view.image = DynamicImage::ImageRgb8(RgbImage::from_fn(w, h, |_, _| {
                        image::Rgb([rng.random(), rng.random(), rng.random()])
                    }));
                    view.mask = view
                        .mask
                        .as_ref()
                        .map(|_| GrayImage::from_fn(w, h, |_, _| image::Luma([rng.random()])));
                }
                Fault::EmptyMask => {
                    view.mask = view.mask.as_ref().map(|_| GrayImage::new(w, h));
                }
            }
        }
        Ok(frame)
    }

    fn background(&mut self, camera: usize, index: usize) -> ecpf::Result<DynamicImage> {
        self.inner.background(camera, index)
    }

    fn ground_truth(&mut self, number: i64) -> ecpf::Result<Option<Joints>> {
        self.inner.ground_truth(number)
    }
}

/// Checks every frame's output is finite and keeps the per-frame flags.
#[derive(Default)]
struct Checked {
    frames: Vec<(i64, bool, bool)>,
}

impl FrameSink for Checked {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        let r = record.result;
        if let Some(state) = &r.estimate {
            assert!(
                state.iter().all(|v| v.is_finite()),
                "frame {}: {state}",
                record.number
            );
        }
        if let Some(joints) = &r.joints_in_world {
            assert!(joints.iter().all(|p| p.iter().all(|v| v.is_finite())));
        }
        if let Some(std) = &r.joint_std_mm {
            assert!(std.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
        assert!(r.confidence.is_finite());
        if let Some(e) = record.error.and_then(|e| e.error_mm) {
            assert!(e.is_finite());
        }
        self.frames.push((record.number, r.observed, r.initialized));
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> ecpf::Result<()> {
        assert!(summary.error.mean_mm.is_none_or(f64::is_finite));
        Ok(())
    }
}

const FAULT_FRAMES: RangeInclusive<i64> = 25..=34;

fn run(fault: Option<Fault>, filter: FilterKind, config: TrackerConfig) -> (RunSummary, Checked) {
    let take = synth::builtin("walk", 2).unwrap();
    let info = take.info().clone();
    let mut source = Faulty {
        inner: take,
        range: if fault.is_some() {
            FAULT_FRAMES
        } else {
            RangeInclusive::new(1, 0)
        },
        fault: fault.unwrap_or(Fault::Absent),
    };
    let frames = FrameSelection {
        frames: Some((1, 70)),
        ..FrameSelection::default()
    }
    .apply(info.frame_start, info.frame_count)
    .unwrap();
    track(&mut source, &frames, TrackerConfig { filter, ..config })
}

/// Tracks `frames` of `source` on camera 0 with `config` and the small training exemplars,
/// checking every frame's output.
fn track(
    source: &mut dyn FrameSource,
    frames: &[i64],
    config: TrackerConfig,
) -> (RunSummary, Checked) {
    track_with(source, frames, config, &RunOptions::default())
}

fn track_with(
    source: &mut dyn FrameSource,
    frames: &[i64],
    config: TrackerConfig,
    options: &RunOptions<'_>,
) -> (RunSummary, Checked) {
    let info = source.info().clone();
    let matcher =
        ExemplarMatcher::new(crate::track::small_exemplars(), MatchParams::default()).unwrap();
    let mut tracker = Tracker::new(
        config,
        BodyModel::new(info.body).unwrap(),
        vec![info.cameras[0].clone()],
        Some(matcher),
    )
    .unwrap();
    let mut sink = Checked::default();
    let summary = run_tracker(source, frames, &[0], &mut tracker, &mut sink, options).unwrap();
    (summary, sink)
}

/// The mean error over `frames`, mm.
fn mean_over(summary: &RunSummary, frames: RangeInclusive<i64>) -> f64 {
    let v: Vec<f64> = summary
        .per_frame
        .iter()
        .filter(|f| frames.contains(&f.frame))
        .filter_map(|f| f.error_mm)
        .collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

#[test]
fn faults_give_no_nan_are_reported_and_the_track_is_taken_up_again() {
    let (clean, _) = run(None, FilterKind::Ecpf, TrackerConfig::default());
    let clean_after = mean_over(&clean, 50..=70);
    assert!(
        clean.unobserved.iter().all(|n| !FAULT_FRAMES.contains(n)),
        "the clean take has observations on {:?}",
        clean.unobserved
    );
    for fault in [Fault::Absent, Fault::Black, Fault::EmptyMask, Fault::Noise] {
        let (summary, sink) = run(Some(fault), FilterKind::Ecpf, TrackerConfig::default());
        assert_eq!(summary.frames, 70);
        let reported: Vec<i64> = summary
            .unobserved
            .iter()
            .copied()
            .filter(|n| FAULT_FRAMES.contains(n))
            .collect();
        let after = mean_over(&summary, 50..=70);
        eprintln!(
            "{fault:?}: unobserved in the fault {reported:?}, re-initialised on {:?}, error after {after:.0} mm (clean {clean_after:.0} mm)",
            summary.initialized
        );
        // Every frame without a person (or without a silhouette) is reported as unobserved;
        // noise carries no person either, but what it looks like to the likelihood is not
        // defined, so only the absence of NaN is required there.
        if fault != Fault::Noise {
            assert_eq!(
                reported,
                FAULT_FRAMES.collect::<Vec<_>>(),
                "{fault:?}: frames without an observation must be reported"
            );
        }
        // After the person returns, the track is taken up again: observed frames, and over
        // the last 20 frames an error within 1.5x of the clean run's plus 50 mm where the track
        // was kept, or within the clean run's plus 150 mm where it started over from one
        // frame's exemplar reading (noise: 154 mm against 78 clean before the floor cue lifted
        // the raised foot, 164 against 51 after; the clean run gained, the restart did not).
        let observed_after = sink
            .frames
            .iter()
            .filter(|(n, observed, _)| (50..=70).contains(n) && *observed)
            .count();
        assert!(observed_after >= 18, "{fault:?}: {observed_after} observed");
        let restarted = summary
            .initialized
            .iter()
            .any(|n| n >= FAULT_FRAMES.start());
        let bound = if restarted {
            clean_after + 150.0
        } else {
            1.5 * clean_after + 50.0
        };
        assert!(
            after <= bound,
            "{fault:?}: {after:.0} mm after the fault against {clean_after:.0} mm clean"
        );
    }
}

#[test]
fn every_weight_underflowing_gives_no_nan() {
    // A likelihood scale so steep that exp(log-weight) is 0 for every particle: the weights
    // are normalised in log space, so the filter goes on.
    let mut config = TrackerConfig::default();
    config.likelihood.scale = 1e9;
    config.particles.particles = 80;
    for filter in [FilterKind::Pf, FilterKind::Apf, FilterKind::Ecpf] {
        let (summary, sink) = run(None, filter, config.clone());
        assert_eq!(sink.frames.len(), 70);
        assert_eq!(summary.estimated, 70, "{filter:?}");
    }
}

#[test]
fn a_lost_track_is_replaced_only_by_a_reading_that_fits_better() {
    // At a threshold of 0 nearly every frame counts as lost (the SSDs' log-likelihood is never
    // positive), as on footage whose silhouettes fit nothing well. Re-initialising each of
    // them to the exemplar estimate would throw the track away frame after frame; the tracker
    // replaces it only where the exemplar reading fits the frame better, and so keeps close to
    // the clean run's accuracy.
    let (clean, _) = run(None, FilterKind::Ecpf, TrackerConfig::default());
    let config = TrackerConfig {
        lost_log_likelihood: 0.0,
        ..TrackerConfig::default()
    };
    let (summary, _) = run(None, FilterKind::Ecpf, config);
    let (all, clean_mean) = (mean_over(&summary, 1..=70), mean_over(&clean, 1..=70));
    eprintln!(
        "threshold 0: {} frames unobserved, re-initialised on {:?}, {all:.0} mm (clean {clean_mean:.0} mm)",
        summary.unobserved.len(),
        summary.initialized
    );
    assert!(summary.unobserved.len() >= 60, "{:?}", summary.unobserved);
    assert!(
        summary.initialized.len() <= 35,
        "re-initialised on {:?}",
        summary.initialized
    );
    assert!(
        all <= 1.25 * clean_mean + 20.0,
        "{all:.0} mm against {clean_mean:.0} mm clean"
    );
}

#[test]
fn on_real_footage_the_track_is_kept_through_poor_silhouettes() {
    // sports2d-walk: 117 real frames, no masks (the background model's, learned on the take),
    // where the SSDs run below the lost threshold on about half the frames. The tracker
    // replaces its track only by exemplar readings that fit better, so it is re-initialised on
    // a few frames, not on every frame that counts as lost.
    let mut source =
        ecpf::sequence::Sequence::open(&crate::repo_data("real/sports2d-walk")).unwrap();
    let info = source.info().clone();
    let frames = FrameSelection::default()
        .apply(info.frame_start, info.frame_count)
        .unwrap();
    // Scored in 2D against MediaPipe's limb joints (data/real/sports2d-walk/reference).
    let keypoints = ecpf::keypoints::read_keypoints_csv(&crate::repo_data(
        "real/sports2d-walk/reference/mediapipe_2d.csv",
    ))
    .unwrap();
    let options = RunOptions {
        keypoints: Some(ecpf::run::KeypointReference {
            keypoints: &keypoints,
            min_visibility: 0.5,
        }),
        ..RunOptions::default()
    };
    let (summary, _) = track_with(&mut source, &frames, TrackerConfig::default(), &options);
    let scored = summary.keypoints.expect("scored against the keypoints");
    eprintln!(
        "{} frames, {} unobserved, (re-)initialised on {:?}, jumps on {:?}, 2D {scored:?}",
        summary.frames,
        summary.unobserved.len(),
        summary.initialized,
        summary.jumps,
    );
    assert_eq!(summary.frames, 117);
    // Every frame has an estimate, and MediaPipe saw the limbs in every frame.
    assert_eq!(scored.frames_scored, 117);
    assert!(scored.joints_scored > 117 * 8, "{scored:?}");
    // A track that follows the walker lands within a limb's width of the detector; one that
    // lost him lands a body height away (about 250 px here). Measured: see the printout.
    assert!(scored.median_px.unwrap() < 60.0, "{scored:?}");
    assert!(
        summary
            .jumps
            .iter()
            .all(|f| !summary.initialized.contains(f))
    );
    // Measured with this small exemplar set: 16 (re-)initialisations, 29 frames lost with the
    // drift's speed limits (13 and 34 before them: the slower cloud is taken up again by a
    // better reading where it used to follow a worse one; 14 and 40 with the matching's
    // outlier cost at 0.25 instead of 0.15; 14 and 46 with the joints' noise at 0.05 rad
    // instead of 0.02; 16 and 44 before the floor cue cut a raised foot's ray at its own
    // height); re-initialising on every lost frame (the rule before) gave 44.
    assert!(
        summary.initialized.len() * 5 <= summary.unobserved.len() * 3,
        "(re-)initialised on {} frames, {} lost",
        summary.initialized.len(),
        summary.unobserved.len()
    );
}
