//! Where frames come from: a sequence folder on disk or a built-in synthetic take. Both stream
//! frames lazily through [`FrameSource`], so a 10,000-frame take is never held in memory.

use ecpf_core::{BodyShape, BodyState, Camera, JOINT_COUNT, Pt3};
use image::{DynamicImage, GrayImage};

use crate::error::Result;

/// What every source knows about its take before any frame is read.
#[derive(Debug, Clone)]
pub struct SequenceInfo {
    /// The take's name (the format's `name`).
    pub name: String,
    /// Capture rate of the stored frames, Hz.
    pub fps: f64,
    /// Number of the first frame (the format's `frame_start`).
    pub frame_start: i64,
    /// Number of frames; frames are `frame_start .. frame_start + frame_count`.
    pub frame_count: usize,
    /// The cameras; camera 0 is the monocular camera.
    pub cameras: Vec<Camera>,
    /// The subject's measurements (Table 2's when the take gives none).
    pub body: BodyShape,
    /// Whether the take gives the subject's measurements (the format's `body`). EC-PF reads
    /// the stature of a subject it is not given from the frames
    /// ([`ecpf_vision::Tracker::with_stature_from_frames`]).
    pub body_given: bool,
    /// The state at the first frame, when the take provides one (`initial_pose`).
    pub initial_pose: Option<BodyState>,
    /// Number of empty-scene background frames per camera (0 when there are none).
    pub background_count: usize,
    /// Whether precomputed foreground masks come with the frames.
    pub has_masks: bool,
    /// Whether ground truth exists (it is read only by evaluation, `--init gt` and the
    /// `--oracle` diagnosis).
    pub has_ground_truth: bool,
}

impl SequenceInfo {
    /// The frame numbers of the take, in order.
    pub fn frame_numbers(&self) -> impl Iterator<Item = i64> + '_ {
        (0..self.frame_count as i64).map(move |k| self.frame_start + k)
    }
}

/// One camera's picture of one frame.
#[derive(Debug, Clone)]
pub struct View {
    /// The image as stored: 8-bit gray (`ImageLuma8`) or RGB (`ImageRgb8`).
    pub image: DynamicImage,
    /// The precomputed foreground mask (0 = background, > 0 = person), when the take has one.
    pub mask: Option<GrayImage>,
}

/// One frame: a view per camera read ([`FrameSource::frame`]: every camera, in camera order;
/// [`FrameSource::frame_of_cameras`]: those asked for, in that order).
#[derive(Debug, Clone)]
pub struct Frame {
    /// The source's frame number (kept through every frame manipulation).
    pub number: i64,
    /// One view per camera read.
    pub views: Vec<View>,
}

/// 3D positions of the 15 joints in the world, metres, in the format's joint order.
pub type Joints = [Pt3; JOINT_COUNT];

/// A take that can be read frame by frame. `Send`, because [`crate::run::run_tracker`] reads
/// the next frames on a thread of their own while the tracker works.
pub trait FrameSource: Send {
    /// What the take is.
    fn info(&self) -> &SequenceInfo;

    /// Reads (or renders) frame `number`, one of [`SequenceInfo::frame_numbers`].
    fn frame(&mut self, number: i64) -> Result<Frame>;

    /// Reads (or renders) frame `number` of the cameras `cameras` only (indices into
    /// [`SequenceInfo::cameras`]): the frame's `views` hold one view per entry of `cameras`, in
    /// that order. A tracker on one camera of a four-camera take needs a quarter of the
    /// decoding. The default reads every camera with [`FrameSource::frame`] and keeps those
    /// asked for; the folder and built-in sources decode or render only those.
    fn frame_of_cameras(&mut self, number: i64, cameras: &[usize]) -> Result<Frame> {
        let frame = self.frame(number)?;
        let views = pick_views(frame.views.into_iter().map(Some).collect(), cameras)?;
        Ok(Frame { number, views })
    }

    /// Reads (or renders) empty-scene background frame `index` (0-based, below
    /// `background_count`) of camera `camera`.
    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage>;

    /// Ground-truth joints of frame `number`, `None` where the take has none (missing or
    /// invalid motion capture). For evaluation, `--init gt` and the `--oracle` diagnosis only: a
    /// tracker never calls it.
    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>>;
}

/// The views of `cameras`, in that order, out of `all` (indexed by camera; `None` where a
/// camera was not read): the first use of a camera moves its view, a repeat clones it.
pub(crate) fn pick_views(mut all: Vec<Option<View>>, cameras: &[usize]) -> Result<Vec<View>> {
    let mut views: Vec<View> = Vec::with_capacity(cameras.len());
    for (slot, &c) in cameras.iter().enumerate() {
        let view = match all.get_mut(c).and_then(Option::take) {
            Some(v) => v,
            None => match cameras[..slot].iter().position(|&e| e == c) {
                Some(earlier) => views[earlier].clone(),
                None => {
                    return Err(crate::Error::Argument {
                        name: "camera",
                        value: c.to_string(),
                        expected: format!("a camera index below {}", all.len()),
                    });
                }
            },
        };
        views.push(view);
    }
    Ok(views)
}
