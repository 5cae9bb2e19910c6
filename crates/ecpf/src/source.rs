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
    /// The subject's measurements.
    pub body: BodyShape,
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

/// One frame: a view per camera, in camera order.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The source's frame number (kept through every frame manipulation).
    pub number: i64,
    /// One view per camera.
    pub views: Vec<View>,
}

/// 3D positions of the 15 joints in the world, metres, in the format's joint order.
pub type Joints = [Pt3; JOINT_COUNT];

/// A take that can be read frame by frame.
pub trait FrameSource {
    /// What the take is.
    fn info(&self) -> &SequenceInfo;

    /// Reads (or renders) frame `number`, one of [`SequenceInfo::frame_numbers`].
    fn frame(&mut self, number: i64) -> Result<Frame>;

    /// Reads (or renders) empty-scene background frame `index` (0-based, below
    /// `background_count`) of camera `camera`.
    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage>;

    /// Ground-truth joints of frame `number`, `None` where the take has none (missing or
    /// invalid motion capture). For evaluation, `--init gt` and the `--oracle` diagnosis only: a
    /// tracker never calls it.
    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>>;
}
