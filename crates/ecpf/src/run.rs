//! Running a tracker over a take: frames stream from a [`FrameSource`], silhouettes come from
//! the take's masks or a background model, the tracker's per-frame results go to a
//! [`FrameSink`], and the run is scored against the ground truth (for evaluation only: the
//! tracker never sees it, except through an explicit `--init gt` or the `--oracle`
//! diagnosis).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use ecpf_core::{BodyModel, BodyState, Camera, ParticleSet, STATE_DIM, smooth_trajectory};
use ecpf_vision::{
    FrameResult, ReferenceParts, SilhouetteParams, Silhouettes, Tracker, ViewInput, luma_into,
    mask_from_precomputed_into,
};
use image::{DynamicImage, GrayImage};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::keypoints::{KeypointScorer, KeypointSummary, Keypoints};
use crate::metrics::{ErrorSummary, FrameError};
use crate::source::{Frame, FrameSource, Joints};

/// How the track starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitMode {
    /// From the take's `initial_pose` when it has one, else from the exemplar estimate of the
    /// first frames.
    Auto,
    /// From the ground truth of the first frame, by IK (controlled experiments only).
    GroundTruth,
}

/// How [`run_tracker`] runs, beyond the frames and the tracker.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions<'a> {
    /// How the track starts.
    pub init: InitMode,
    /// When set, the estimated trajectory is also smoothed offline once the run is over, with
    /// a zero-phase Gaussian kernel of this standard deviation in seconds
    /// ([`ecpf_core::smooth_trajectory`]), and scored like the filter's
    /// ([`RunSummary::smoothed`]). The filter itself, and what the sinks get frame by frame,
    /// are unchanged.
    pub smoothing_sigma_s: Option<f64>,
    /// When it becomes true (Ctrl-C), the run ends after the current frame.
    pub stop: Option<&'a AtomicBool>,
    /// How silhouettes are made for a take without masks.
    pub silhouettes: SilhouetteParams,
    /// Diagnosis only (`ecpf run --oracle`): these parts of EC-PF's exemplar estimate are
    /// replaced every frame by the ground truth's (its state by IK), to measure what they cost
    /// the filter ([`ecpf_vision::ReferenceParts`]). Every frame must have ground truth.
    pub oracle: Option<ReferenceParts>,
    /// When set, camera 0's projections of the estimates are scored against these 2D keypoints
    /// ([`crate::keypoints`]; `ecpf run --keypoints`), into [`RunSummary::keypoints`].
    pub keypoints: Option<KeypointReference<'a>>,
}

/// Reference keypoints to score a run against, and the least visibility a keypoint must have
/// to be scored.
#[derive(Debug, Clone, Copy)]
pub struct KeypointReference<'a> {
    /// The keypoints.
    pub keypoints: &'a Keypoints,
    /// Keypoints less visible than this are left out.
    pub min_visibility: f64,
}

impl Default for RunOptions<'_> {
    fn default() -> Self {
        Self {
            init: InitMode::Auto,
            smoothing_sigma_s: None,
            stop: None,
            silhouettes: SilhouetteParams::default(),
            oracle: None,
            keypoints: None,
        }
    }
}

/// Everything known about one tracked frame, as a [`FrameSink`] receives it. It holds data,
/// never the tracker; what takes time to make and not every sink needs (a camera's frame as
/// JPEG) is made on first request, once, whichever sinks ask.
#[derive(Clone, Copy)]
pub struct FrameRecord<'a> {
    /// The source's frame number.
    pub number: i64,
    /// Time of the frame since the take's first frame, s (from the take's frame rate).
    pub time_s: f64,
    /// The tracker's result.
    pub result: &'a FrameResult,
    /// The errors against the ground truth, when the take has ground truth for the frame and
    /// the tracker gave an estimate.
    pub error: Option<&'a FrameError>,
    /// The ground truth, for display and evaluation only.
    pub truth: Option<&'a Joints>,
    /// The frame as read: one view per tracked camera, in the order of `cameras` (the other
    /// cameras of the take are not read).
    pub frame: &'a Frame,
    /// The take's cameras the tracker uses, as indices into [`crate::SequenceInfo::cameras`].
    pub cameras: &'a [usize],
    /// The tracker's cameras, in the order of `cameras` (camera 0 of the tracker first).
    pub rig: &'a [Camera],
    /// The body model the estimate is a state of.
    pub model: &'a BodyModel,
    /// The silhouette of each tracked camera's frame as the tracker got it (255 person), in
    /// the order of `cameras`; `None` for a take with neither masks nor a background model.
    pub silhouettes: Option<&'a [GrayImage]>,
    /// The joints of the frame's exemplar estimate (EC-PF's `x̂_matched,t`), world, m.
    pub exemplar_joints: Option<&'a Joints>,
    /// The particles after the frame's update (their states and weights).
    pub particles: Option<&'a ParticleSet<STATE_DIM>>,
    /// Each tracked camera's frame as JPEG, encoded on first request.
    jpegs: &'a [OnceLock<std::result::Result<Vec<u8>, String>>],
}

/// JPEG quality of the frames [`FrameRecord::jpeg`] gives (the MCAP and Rerun logs carry
/// them).
pub const LOG_JPEG_QUALITY: u8 = 85;

/// `image` as JPEG of quality [`LOG_JPEG_QUALITY`] into `out`: 8-bit gray and RGB as they are
/// (what every source gives), anything else converted to RGB.
pub fn encode_jpeg(image: &DynamicImage, out: &mut Vec<u8>) -> image::ImageResult<()> {
    out.clear();
    let mut encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(out, LOG_JPEG_QUALITY);
    match image {
        DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_) => encoder.encode_image(image),
        other => encoder.encode_image(&other.to_rgb8()),
    }
}

impl<'a> FrameRecord<'a> {
    /// The frame of tracked camera `slot` (an index into `cameras`) as JPEG, encoded once per
    /// frame whatever the number of sinks that ask.
    pub fn jpeg(&self, slot: usize) -> Result<&'a [u8]> {
        let cell = self.jpegs.get(slot).ok_or_else(|| Error::Argument {
            name: "camera slot",
            value: slot.to_string(),
            expected: format!("one of the {} tracked cameras", self.cameras.len()),
        })?;
        let camera = self.cameras[slot];
        let encoded = cell.get_or_init(|| {
            let mut out = Vec::new();
            encode_jpeg(&self.frame.views[slot].image, &mut out)
                .map(|()| out)
                .map_err(|e| e.to_string())
        });
        encoded.as_deref().map_err(|message| Error::Image {
            path: std::path::PathBuf::from(format!("frame {} of camera {camera}", self.number)),
            message: format!("cannot encode it as JPEG: {message}"),
        })
    }
}

/// Receives the tracker's output frame by frame (CSV, MCAP, Rerun, the terminal, ...).
pub trait FrameSink {
    /// One tracked frame.
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()>;

    /// The run is over (complete or interrupted): write what is left and close the outputs.
    /// Called once, also after an interruption, so the files hold every frame done; not
    /// called when the run fails, and a sink dropped unfinished leaves no output.
    fn finish(&mut self, _summary: &RunSummary) -> Result<()> {
        Ok(())
    }
}

/// A sink that keeps nothing.
#[derive(Debug, Default)]
pub struct NullSink;

impl FrameSink for NullSink {
    fn frame(&mut self, _: &FrameRecord<'_>) -> Result<()> {
        Ok(())
    }
}

/// Several sinks fed in order.
#[derive(Default)]
pub struct SinkSet {
    sinks: Vec<Box<dyn FrameSink>>,
}

impl SinkSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sink.
    pub fn push(&mut self, sink: Box<dyn FrameSink>) {
        self.sinks.push(sink);
    }

    /// Number of sinks.
    pub fn len(&self) -> usize {
        self.sinks.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }
}

impl FrameSink for SinkSet {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        self.sinks.iter_mut().try_for_each(|s| s.frame(record))
    }

    /// Finishes every sink, even when one fails; the first error is returned.
    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        let mut first = Ok(());
        for sink in &mut self.sinks {
            let r = sink.finish(summary);
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// Wall-clock time per stage over the run, s. Reading and preprocessing run on a thread of
/// their own, a frame ahead of the tracker, so their time overlaps `track_s`: a run takes
/// about the larger of the two, not their sum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Reading and decoding (or rendering) frames.
    pub decode_s: f64,
    /// Silhouettes (background model or masks) and gray conversion.
    pub preprocess_s: f64,
    /// The tracker (observations, exemplar estimate, particles).
    pub track_s: f64,
    /// Of `track_s`: the tracker's stages.
    pub tracker: ecpf_vision::StepTimes,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Frames given to the tracker.
    pub frames: usize,
    /// Frames with an estimate.
    pub estimated: usize,
    /// Frames without an observation the filter could use.
    pub unobserved: Vec<i64>,
    /// Frames where the particles were (re-)initialised.
    pub initialized: Vec<i64>,
    /// Frames not (re-)initialised where some joint of the estimate moved more than
    /// [`crate::metrics::JUMP_LIMIT_M`] per frame interval from the last estimate's
    /// ([`crate::metrics::track_jumped`]): the track's discontinuities.
    pub jumps: Vec<i64>,
    /// The 2D distances to the reference keypoints, when [`RunOptions::keypoints`] gave some.
    pub keypoints: Option<KeypointSummary>,
    /// The 3D error statistics.
    pub error: ErrorSummary,
    /// The per-frame errors, aligned with the frames.
    pub per_frame: Vec<FrameError>,
    /// Time per stage.
    pub times: StageTimes,
    /// Likelihood evaluations per frame, on average.
    pub evaluations_per_frame: f64,
    /// The particle weights' effective sample size after each frame's update
    /// ([`ecpf_vision::FrameResult::effective_sample_size`]), averaged over the frames a filter
    /// ran on; `None` when it ran on none.
    pub mean_effective_sample_size: Option<f64>,
    /// Whether the run was stopped early (Ctrl-C); the figures cover the frames done.
    pub interrupted: bool,
    /// The offline-smoothed trajectory and its errors, when [`RunOptions::smoothing_sigma_s`]
    /// asked for it.
    pub smoothed: Option<SmoothedRun>,
    /// The stature of the tracker's body at the end of the run, m: the take's `body`, or the
    /// stature EC-PF read from the frames of a take without one
    /// ([`ecpf_vision::Tracker::with_stature_from_frames`]); `None` before the first frame.
    pub stature_m: Option<f64>,
}

impl RunSummary {
    /// The summary of a run stopped before its first frame (Ctrl-C while it was starting):
    /// no frame, interrupted.
    pub fn interrupted_before_start() -> Self {
        let mut state = RunState::new(0, None);
        state.interrupted = true;
        state.summary()
    }
}

/// The estimated trajectory after offline, zero-phase smoothing
/// ([`ecpf_core::smooth_trajectory`]). Each stretch between re-initialisations is smoothed on
/// its own, on the frames' timestamps, so dropped frames weigh by their distance in time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SmoothedRun {
    /// The kernel's standard deviation, s.
    pub sigma_s: f64,
    /// The smoothed frames: every frame with an estimate, in order.
    #[serde(skip)]
    pub frames: Vec<SmoothedFrame>,
    /// The error statistics of the smoothed joints.
    pub error: ErrorSummary,
    /// The per-frame errors, aligned with [`SmoothedRun::frames`].
    pub per_frame: Vec<FrameError>,
}

/// One frame of a [`SmoothedRun`].
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothedFrame {
    /// The source's frame number.
    pub number: i64,
    /// Time since the take's first frame, s.
    pub time_s: f64,
    /// The smoothed state.
    pub state: BodyState,
    /// Its joints, world frame, m.
    pub joints_in_world: Joints,
}

/// One estimated frame, kept for the offline smoothing.
struct TrajectoryPoint {
    number: i64,
    time_s: f64,
    state: BodyState,
    /// The particles were (re-)initialised here: the trajectory may jump.
    initialized: bool,
    truth: Option<Joints>,
}

/// The silhouettes of the cameras `cameras` of a take without masks ([`Silhouettes`]): each
/// learned from the take's empty-scene frames when it has them, else from
/// [`SilhouetteParams::self_learning_frames`] frames spread over `frames`.
fn learn_silhouettes(
    source: &mut dyn FrameSource,
    cameras: &[usize],
    frames: &[i64],
    params: &SilhouetteParams,
) -> Result<Vec<Silhouettes>> {
    let info = source.info().clone();
    let mut out = Vec::with_capacity(cameras.len());
    for &c in cameras {
        let cam = &info.cameras[c];
        let mut images: Vec<DynamicImage> = Vec::new();
        if info.background_count > 0 {
            for k in 0..info.background_count {
                images.push(source.background(c, k)?);
            }
        } else {
            let count = params.self_learning_frames.max(1);
            let step = (frames.len() / count).max(1);
            for &n in frames.iter().step_by(step).take(count) {
                let mut frame = source.frame_of_cameras(n, &[c])?;
                images.push(frame.views.swap_remove(0).image);
            }
        }
        out.push(Silhouettes::learn(
            cam.width_px(),
            cam.height_px(),
            &images,
            params,
        )?);
    }
    Ok(out)
}

/// Runs `tracker` over `frames` of `source` (using the cameras `cameras`, camera 0 of the
/// tracker first), sending each result to `sink`. `options.init` picks the start; ground truth is read
/// only for scoring, for [`InitMode::GroundTruth`] and for [`RunOptions::oracle`].
///
/// When `options.stop` becomes true (Ctrl-C), the run ends after the current frame. Whether it
/// ends that way or completes, the offline smoothing (if asked for) runs on the frames done and
/// the sink's [`FrameSink::finish`] is called with them, so its files are complete and
/// readable. When a frame fails (a corrupt file), `finish` is not called and the error is
/// returned: sinks drop their temporary files, so nothing is written.
pub fn run_tracker(
    source: &mut dyn FrameSource,
    frames: &[i64],
    cameras: &[usize],
    tracker: &mut Tracker,
    sink: &mut dyn FrameSink,
    options: &RunOptions<'_>,
) -> Result<RunSummary> {
    let mut state = RunState::new(frames.len(), options.keypoints);
    track_frames(source, frames, cameras, tracker, sink, options, &mut state)?;
    let mut summary = state.summary();
    summary.stature_m = Some(tracker.model().shape().stature_m());
    if let Some(sigma_s) = options.smoothing_sigma_s {
        let eval_cameras = scored_cameras(source.info(), cameras);
        summary.smoothed = Some(smooth_run(
            tracker,
            &state.trajectory,
            &eval_cameras,
            sigma_s,
        )?);
    }
    sink.finish(&summary)?;
    Ok(summary)
}

/// The take's cameras the run uses, camera 0 of the tracker first: the errors are scored in
/// them.
fn scored_cameras(info: &crate::SequenceInfo, cameras: &[usize]) -> Vec<Camera> {
    cameras.iter().map(|&c| info.cameras[c].clone()).collect()
}

/// Smooths the estimated `trajectory` and scores it.
fn smooth_run(
    tracker: &Tracker,
    trajectory: &[TrajectoryPoint],
    eval_cameras: &[Camera],
    sigma_s: f64,
) -> Result<SmoothedRun> {
    let model = tracker.model();
    let times_s: Vec<f64> = trajectory.iter().map(|p| p.time_s).collect();
    let states: Vec<BodyState> = trajectory.iter().map(|p| p.state).collect();
    let starts: Vec<bool> = trajectory.iter().map(|p| p.initialized).collect();
    let smoothed = smooth_trajectory(model.state_space(), &times_s, &states, &starts, sigma_s)
        .map_err(|e| Error::Argument {
            name: "smoothing",
            value: sigma_s.to_string(),
            expected: e.to_string(),
        })?;
    let mut frames = Vec::with_capacity(trajectory.len());
    let mut per_frame = Vec::with_capacity(trajectory.len());
    for (point, state) in trajectory.iter().zip(smoothed) {
        let joints_in_world = model.forward_kinematics(&state).joints_in_world;
        per_frame.push(FrameError::new(
            point.number,
            &joints_in_world,
            point.truth.as_ref(),
            eval_cameras,
        ));
        frames.push(SmoothedFrame {
            number: point.number,
            time_s: point.time_s,
            state,
            joints_in_world,
        });
    }
    Ok(SmoothedRun {
        sigma_s,
        frames,
        error: ErrorSummary::from_frames(&per_frame),
        per_frame,
    })
}

/// What a run accumulates frame by frame.
struct RunState {
    times: StageTimes,
    per_frame: Vec<FrameError>,
    unobserved: Vec<i64>,
    initialized: Vec<i64>,
    jumps: Vec<i64>,
    /// The last estimate's frame number and joints, for the jumps.
    last_joints: Option<(i64, Joints)>,
    keypoints: Option<KeypointScorer>,
    estimated: usize,
    evaluations: usize,
    /// The effective sample sizes summed, and the frames they were taken on.
    effective_sample_size: (f64, usize),
    done: usize,
    interrupted: bool,
    trajectory: Vec<TrajectoryPoint>,
}

impl RunState {
    fn new(frames: usize, keypoints: Option<KeypointReference<'_>>) -> Self {
        Self {
            keypoints: keypoints
                .map(|k| KeypointScorer::new(k.keypoints.clone(), k.min_visibility)),
            times: StageTimes::default(),
            per_frame: Vec::with_capacity(frames),
            unobserved: Vec::new(),
            initialized: Vec::new(),
            jumps: Vec::new(),
            last_joints: None,
            estimated: 0,
            evaluations: 0,
            effective_sample_size: (0.0, 0),
            done: 0,
            interrupted: false,
            trajectory: Vec::new(),
        }
    }

    fn summary(&self) -> RunSummary {
        RunSummary {
            frames: self.done,
            estimated: self.estimated,
            unobserved: self.unobserved.clone(),
            initialized: self.initialized.clone(),
            jumps: self.jumps.clone(),
            keypoints: self.keypoints.as_ref().map(KeypointScorer::summary),
            error: ErrorSummary::from_frames(&self.per_frame),
            per_frame: self.per_frame.clone(),
            times: self.times,
            evaluations_per_frame: self.evaluations as f64 / self.done.max(1) as f64,
            mean_effective_sample_size: match self.effective_sample_size {
                (_, 0) => None,
                (sum, n) => Some(sum / n as f64),
            },
            interrupted: self.interrupted,
            smoothed: None,
            stature_m: None,
        }
    }
}

fn track_frames(
    source: &mut dyn FrameSource,
    frames: &[i64],
    cameras: &[usize],
    tracker: &mut Tracker,
    sink: &mut dyn FrameSink,
    options: &RunOptions<'_>,
    state: &mut RunState,
) -> Result<()> {
    let info = source.info().clone();
    let first = *frames.first().ok_or_else(|| Error::Argument {
        name: "frames",
        value: "none".to_string(),
        expected: "at least one frame to track".to_string(),
    })?;
    let eval_cameras = scored_cameras(&info, cameras);
    match options.init {
        InitMode::GroundTruth => {
            let joints = source.ground_truth(first)?.ok_or_else(|| Error::Argument {
                name: "init",
                value: "from the ground truth".to_string(),
                expected: format!("a take with ground truth for its first frame ({first})"),
            })?;
            let state = tracker_model_ik(tracker, &joints, "init", "from the ground truth")?;
            tracker.initialize(&state)?;
        }
        InitMode::Auto => {
            if let (Some(pose), true) = (info.initial_pose, first == info.frame_start) {
                tracker.initialize(&pose)?;
            }
        }
    }
    let mut silhouettes = if info.has_masks {
        None
    } else {
        Some(learn_silhouettes(
            source,
            cameras,
            frames,
            &options.silhouettes,
        )?)
    };
    let want_truth = info.has_ground_truth || options.oracle.is_some();
    let stop = options.stop;
    let stopped = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let run = RunContext {
        info: &info,
        cameras,
        eval_cameras: &eval_cameras,
        options,
    };
    std::thread::scope(|scope| -> Result<()> {
        // The reader thread decodes (or renders) the next frames and makes their silhouettes
        // while the tracker works on this one; it stops at an error (which it hands over), at
        // Ctrl-C, and when the tracker stops listening.
        let (ready, prepared) = std::sync::mpsc::sync_channel(READ_AHEAD_FRAMES);
        // Tracked frames' image buffers go back to the reader, which fills them again.
        let (done, spares) = std::sync::mpsc::channel::<FrameBuffers>();
        scope.spawn(move || {
            for &number in frames {
                if stopped() {
                    break;
                }
                let buffers = spares.try_recv().unwrap_or_default();
                let next = prepare_frame(
                    source,
                    number,
                    cameras,
                    &mut silhouettes,
                    want_truth,
                    buffers,
                );
                let failed = next.is_err();
                if ready.send(next).is_err() || failed {
                    break;
                }
            }
        });
        let mut received = 0;
        for next in &prepared {
            if stopped() {
                state.interrupted = true;
                break;
            }
            let next = next?;
            track_frame(&next, &run, tracker, sink, state)?;
            // The reader may have finished; then the buffers are simply dropped.
            let _ = done.send(next.buffers);
            received += 1;
        }
        // The reader ends early without an error only at Ctrl-C.
        if received < frames.len() {
            state.interrupted = true;
        }
        Ok(())
    })
}

/// Frames the reader thread of [`track_frames`] may have waiting for the tracker (each a
/// few MB: the images and silhouettes of the tracked cameras).
const READ_AHEAD_FRAMES: usize = 1;

/// The images the tracker gets from one frame, reused from frame to frame.
#[derive(Default)]
struct FrameBuffers {
    /// Each tracked camera's gray image.
    grays: Vec<GrayImage>,
    /// Each tracked camera's silhouette (empty when the frame has none).
    masks: Vec<GrayImage>,
}

/// One frame as the reader thread hands it to the tracker.
struct PreparedFrame {
    number: i64,
    frame: Frame,
    buffers: FrameBuffers,
    /// Whether `buffers.masks` holds a silhouette per camera: `false` when the take has no
    /// masks and no background model was learned.
    have_masks: bool,
    /// Ground truth, read when the run scores or uses an oracle.
    truth: Option<Joints>,
    decode_s: f64,
    preprocess_s: f64,
}

/// Reads frame `number` of `cameras` and makes the tracker's inputs from it, into `buffers`
/// (those of a frame already tracked, or empty ones).
fn prepare_frame(
    source: &mut dyn FrameSource,
    number: i64,
    cameras: &[usize],
    silhouettes: &mut Option<Vec<Silhouettes>>,
    want_truth: bool,
    mut buffers: FrameBuffers,
) -> Result<PreparedFrame> {
    let t0 = Instant::now();
    let frame: Frame = source.frame_of_cameras(number, cameras)?;
    let t1 = Instant::now();
    let FrameBuffers { grays, masks } = &mut buffers;
    grays.resize(frame.views.len(), GrayImage::new(1, 1));
    masks.resize(frame.views.len(), GrayImage::new(1, 1));
    let mut have_masks = true;
    for (slot, view) in frame.views.iter().enumerate() {
        luma_into(&view.image, &mut grays[slot]);
        match (&view.mask, silhouettes.as_mut()) {
            (Some(m), _) => {
                if masks[slot].dimensions() != m.dimensions() {
                    masks[slot] = GrayImage::new(m.width(), m.height());
                }
                mask_from_precomputed_into(m, &mut masks[slot])?
            }
            (None, Some(s)) => s[slot].mask_into(&view.image, &mut masks[slot])?,
            (None, None) => have_masks = false,
        }
    }
    let t2 = Instant::now();
    let truth = if want_truth {
        source.ground_truth(number)?
    } else {
        None
    };
    Ok(PreparedFrame {
        number,
        frame,
        buffers,
        have_masks,
        truth,
        decode_s: (t1 - t0).as_secs_f64(),
        preprocess_s: (t2 - t1).as_secs_f64(),
    })
}

/// What every frame of a run shares.
struct RunContext<'a> {
    info: &'a crate::SequenceInfo,
    /// The tracked cameras (indices into the take's).
    cameras: &'a [usize],
    /// The tracked cameras, in which errors are scored.
    eval_cameras: &'a [Camera],
    options: &'a RunOptions<'a>,
}

/// Tracks one prepared frame, scores it and hands it to `sink`.
fn track_frame(
    prepared: &PreparedFrame,
    run: &RunContext<'_>,
    tracker: &mut Tracker,
    sink: &mut dyn FrameSink,
    state: &mut RunState,
) -> Result<()> {
    let RunContext {
        info,
        cameras,
        eval_cameras,
        options,
    } = run;
    let &PreparedFrame {
        number,
        ref frame,
        ref buffers,
        have_masks,
        truth,
        decode_s,
        preprocess_s,
    } = prepared;
    let masks = have_masks.then_some(buffers.masks.as_slice());
    let inputs: Vec<ViewInput<'_>> = buffers
        .grays
        .iter()
        .enumerate()
        .map(|(slot, g)| ViewInput {
            gray: g,
            mask: masks.map(|m| &m[slot]),
        })
        .collect();
    let time_s = (number - info.frame_start) as f64 / info.fps;
    if let Some(parts) = options.oracle {
        let joints = truth.ok_or_else(|| Error::Argument {
            name: "oracle",
            value: oracle_name(&parts),
            expected: format!("a take with ground truth for every frame (not frame {number})"),
        })?;
        let reference = tracker_model_ik(tracker, &joints, "oracle", &oracle_name(&parts))?;
        tracker.set_exemplar_reference(&reference, parts);
    }
    let t0 = Instant::now();
    let result = tracker.step_at(&inputs, time_s)?;
    let times = &mut state.times;
    times.decode_s += decode_s;
    times.preprocess_s += preprocess_s;
    times.track_s += t0.elapsed().as_secs_f64();
    times.tracker.observe_s += result.times.observe_s;
    times.tracker.exemplar_s += result.times.exemplar_s;
    times.tracker.particles_s += result.times.particles_s;
    state.evaluations += result.likelihood_evaluations;
    if let Some(n_eff) = result.effective_sample_size {
        state.effective_sample_size.0 += n_eff;
        state.effective_sample_size.1 += 1;
    }
    if !result.observed {
        state.unobserved.push(number);
    }
    if result.initialized {
        state.initialized.push(number);
    }
    let truth = truth.filter(|_| info.has_ground_truth);
    let error = match &result.joints_in_world {
        Some(est) => {
            state.estimated += 1;
            if let Some((last_number, last)) = &state.last_joints
                && !result.initialized
                && crate::metrics::track_jumped(last, est, number - last_number)
            {
                state.jumps.push(number);
            }
            state.last_joints = Some((number, *est));
            if let (Some(scorer), Some(camera)) = (&mut state.keypoints, tracker.cameras().first())
            {
                scorer.score(number, est, camera);
            }
            FrameError::new(number, est, truth.as_ref(), eval_cameras)
        }
        None => FrameError::without_figures(number),
    };
    // Kept only for the offline smoothing.
    if let (Some(estimate), Some(_)) = (result.estimate, options.smoothing_sigma_s) {
        state.trajectory.push(TrajectoryPoint {
            number,
            time_s,
            state: estimate,
            initialized: result.initialized,
            truth,
        });
    }
    let exemplar_joints = result
        .exemplar
        .as_ref()
        .map(|e| tracker.model().forward_kinematics(&e.state).joints_in_world);
    let jpegs: Vec<OnceLock<std::result::Result<Vec<u8>, String>>> =
        cameras.iter().map(|_| OnceLock::new()).collect();
    sink.frame(&FrameRecord {
        number,
        time_s,
        result: &result,
        error: Some(&error).filter(|e| e.error_mm.is_some()),
        truth: truth.as_ref(),
        frame,
        cameras,
        rig: tracker.cameras(),
        model: tracker.model(),
        silhouettes: masks,
        exemplar_joints: exemplar_joints.as_ref(),
        particles: tracker.particles(),
        jpegs: &jpegs,
    })?;
    state.per_frame.push(error);
    state.done += 1;
    Ok(())
}

/// The tracker's body state for ground-truth `joints`, by IK; the error names `option` and its
/// `value`, the [`RunOptions`] field that asked for it.
fn tracker_model_ik(
    tracker: &Tracker,
    joints: &Joints,
    option: &'static str,
    value: &str,
) -> Result<BodyState> {
    tracker
        .model()
        .inverse_kinematics(joints, &BodyState::zeros())
        .ok_or_else(|| Error::Argument {
            name: option,
            value: value.to_string(),
            expected: "ground-truth joints that are not degenerate".to_string(),
        })
}

/// The parts of an oracle as `ecpf run --oracle` names them: `all`, or a comma-separated list
/// of `depth`, `position`, `orientation`, `joints` and `candidate`.
pub fn oracle_name(parts: &ReferenceParts) -> String {
    if *parts == ReferenceParts::ALL {
        return "all".to_string();
    }
    let named = [
        (parts.depth && !parts.position, "depth"),
        (parts.position, "position"),
        (parts.orientation, "orientation"),
        (parts.joints, "joints"),
        (parts.candidate, "candidate"),
    ];
    named
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, name)| *name)
        .collect::<Vec<_>>()
        .join(",")
}

/// Parses `ecpf run --oracle`'s value (see [`oracle_name`]); `None` for an unknown or empty
/// list.
pub fn parse_oracle(value: &str) -> Option<ReferenceParts> {
    let mut parts = ReferenceParts::default();
    for name in value.split(',').map(str::trim) {
        match name {
            "all" => {
                parts = ReferenceParts {
                    candidate: parts.candidate,
                    ..ReferenceParts::ALL
                }
            }
            "depth" => parts.depth = true,
            "position" => {
                parts.position = true;
                parts.depth = true;
            }
            "orientation" => parts.orientation = true,
            "joints" => parts.joints = true,
            "candidate" => parts.candidate = true,
            _ => return None,
        }
    }
    Some(parts)
}
