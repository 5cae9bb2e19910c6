//! A synthetic take ([`SyntheticTake`]): a trajectory, the subject's body and clothing, the rig of
//! four cameras placed round it, and frames rendered on demand with ground truth.

use std::sync::OnceLock;

use ecpf_core::{BodyModel, BodyShape, BodyState, Camera, Intrinsics, Pt3, Real, SEGMENT_COUNT};
use ecpf_vision::{DEFAULT_SEGMENT_COLORS, Rasterizer, RenderBuffers};
use image::{DynamicImage, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::noise::{add_noise, noise_seed, noise_table};
use super::room::Scene;
use super::{
    BACKGROUND_FRAMES, BUILTIN_TAKES, DEFAULT_NOISE_SIGMA, FOCAL_PX, IMAGE_HEIGHT, IMAGE_WIDTH,
    RIG_DISTANCE_M, RIG_FIRST_AZIMUTH_DEG, RIG_HEIGHT_ABOVE_TARGET_M, RIG_TARGET_Z_M, ROOM_HALF_M,
};
use crate::error::{Error, Result};
use crate::gait::{self, Motion, MotionParams, mix_seed};
use crate::source::{Frame, FrameSource, Joints, SequenceInfo, View, pick_views};

/// Noise streams: frames and background frames use different tags.
const TAG_FRAME: u64 = 0x66_7261_6d65; // "frame"
const TAG_BACKGROUND: u64 = 0x6267; // "bg"
const TAG_SUBJECT: u64 = 0x7375_626a; // "subj"
const TAG_COLORS: u64 = 0x63_6f6c; // "col"

/// One camera of a take: its rasteriser, its background and its reusable render buffers.
#[derive(Debug, Clone)]
pub(super) struct CameraSlot {
    raster: Rasterizer,
    background: RgbImage,
    buffers: RenderBuffers,
}

impl CameraSlot {
    fn new(scene: &Scene, camera: &Camera) -> Self {
        Self {
            background: scene.render(camera),
            buffers: RenderBuffers::new(camera.width_px(), camera.height_px()),
            raster: Rasterizer::new(camera.clone()),
        }
    }
}

/// A synthetic take that renders its frames on request. It holds only the trajectory, the
/// room, and the static background and rasteriser of each camera asked for so far (about
/// 6 MB a camera at 644 × 484, made on first use), so long takes never sit in memory and a
/// run that tracks one of four cameras sets up only that one.
#[derive(Debug, Clone)]
pub struct SyntheticTake {
    info: SequenceInfo,
    model: BodyModel,
    states: Vec<BodyState>,
    scene: Scene,
    slots: Vec<OnceLock<CameraSlot>>,
    colors: [[u8; 3]; SEGMENT_COUNT],
    seed: u64,
    masks: bool,
    noise: Vec<i8>,
}

impl SyntheticTake {
    /// Whether frames come with the rasteriser's exact masks (the default) or without, so that
    /// the tracker must subtract the background. Updates [`SequenceInfo::has_masks`].
    pub fn with_masks(mut self, masks: bool) -> Self {
        self.masks = masks;
        self.info.has_masks = masks;
        self
    }

    /// Sets the sensor noise, gray levels per channel (0 switches it off; negative or
    /// non-finite values count as 0, values above 40 as 40).
    pub fn with_noise_sigma(mut self, sigma: Real) -> Self {
        self.noise = noise_table(sigma);
        self
    }

    /// The subject's body model.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// The body state of every frame, in frame order (frame `1 + k` is `states()[k]`).
    pub fn states(&self) -> &[BodyState] {
        &self.states
    }

    /// The body state of frame `number`, if it is one of the take's frames.
    pub fn state(&self, number: i64) -> Option<&BodyState> {
        self.index(number).ok().map(|k| &self.states[k])
    }

    /// The noise-free background of camera `camera`.
    pub fn background_image(&self, camera: usize) -> Option<&RgbImage> {
        self.slot(camera).map(|s| &s.background)
    }

    /// Camera `camera`'s slot, made on first use.
    fn slot(&self, camera: usize) -> Option<&CameraSlot> {
        let cell = self.slots.get(camera)?;
        Some(cell.get_or_init(|| CameraSlot::new(&self.scene, &self.info.cameras[camera])))
    }

    /// The clothing colour of each segment (indexed by [`ecpf_core::Segment::index`]).
    pub fn segment_colors(&self) -> &[[u8; 3]; SEGMENT_COUNT] {
        &self.colors
    }

    /// The seed the take was built with.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    fn index(&self, number: i64) -> Result<usize> {
        let n = self.states.len();
        let k = number - self.info.frame_start;
        if k < 0 || k >= n as i64 {
            return Err(Error::Argument {
                name: "frame",
                value: number.to_string(),
                expected: format!(
                    "a frame number from {} to {}",
                    self.info.frame_start,
                    self.info.frame_start + n as i64 - 1
                ),
            });
        }
        Ok(k as usize)
    }

    fn assemble(
        name: &str,
        fps: Real,
        states: Vec<BodyState>,
        model: BodyModel,
        cameras: Vec<Camera>,
        scene: &Scene,
        seed: u64,
    ) -> Result<Self> {
        let slots = cameras.iter().map(|_| OnceLock::new()).collect();
        let info = SequenceInfo {
            name: name.to_string(),
            fps,
            frame_start: 1,
            frame_count: states.len(),
            cameras,
            body: *model.shape(),
            body_given: true,
            initial_pose: states.first().copied(),
            background_count: BACKGROUND_FRAMES,
            has_masks: true,
            has_ground_truth: true,
        };
        Ok(Self {
            info,
            model,
            states,
            scene: scene.clone(),
            slots,
            colors: clothing_colors(seed),
            seed,
            masks: true,
            noise: noise_table(DEFAULT_NOISE_SIGMA),
        })
    }
}

impl FrameSource for SyntheticTake {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn frame(&mut self, number: i64) -> Result<Frame> {
        let all: Vec<usize> = (0..self.slots.len()).collect();
        self.frame_of_cameras(number, &all)
    }

    fn frame_of_cameras(&mut self, number: i64, cameras: &[usize]) -> Result<Frame> {
        let k = self.index(number)?;
        let state = self.states[k];
        let model = &self.model;
        let colors = &self.colors;
        let noise = &self.noise;
        let masks = self.masks;
        let seed = self.seed;
        for &c in cameras {
            self.slot(c);
        }
        let views: Vec<Result<Option<View>>> = self
            .slots
            .par_iter_mut()
            .enumerate()
            .map(|(c, slot)| {
                let Some(slot) = slot.get_mut().filter(|_| cameras.contains(&c)) else {
                    return Ok(None);
                };
                slot.raster
                    .render_body_into(model, &state, &mut slot.buffers)?;
                let mut rgb = RgbImage::new(slot.background.width(), slot.background.height());
                slot.raster
                    .shade_into(&slot.buffers, &slot.background, colors, &mut rgb)?;
                add_noise(&mut rgb, noise, noise_seed(seed, TAG_FRAME, c, k as u64));
                Ok(Some(View {
                    image: DynamicImage::ImageRgb8(rgb),
                    mask: masks.then(|| slot.buffers.mask.clone()),
                }))
            })
            .collect();
        let views = views.into_iter().collect::<Result<Vec<_>>>()?;
        Ok(Frame {
            number,
            views: pick_views(views, cameras)?,
        })
    }

    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage> {
        let slot = self.slot(camera).ok_or_else(|| Error::Argument {
            name: "camera",
            value: camera.to_string(),
            expected: format!("a camera index below {}", self.slots.len()),
        })?;
        if index >= BACKGROUND_FRAMES {
            return Err(Error::Argument {
                name: "background index",
                value: index.to_string(),
                expected: format!("an index below {BACKGROUND_FRAMES}"),
            });
        }
        let mut rgb = slot.background.clone();
        add_noise(
            &mut rgb,
            &self.noise,
            noise_seed(self.seed, TAG_BACKGROUND, camera, index as u64),
        );
        Ok(DynamicImage::ImageRgb8(rgb))
    }

    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>> {
        let k = self.index(number)?;
        Ok(Some(
            self.model
                .forward_kinematics(&self.states[k])
                .joints_in_world,
        ))
    }
}

/// The built-in take `name` (one of [`BUILTIN_TAKES`]) with `seed`. An unknown name is an
/// [`Error::Argument`] listing the valid ones.
pub fn builtin(name: &str, seed: u64) -> Result<SyntheticTake> {
    let motion = match name {
        "walk" => Motion::Walk,
        "jog" => Motion::Jog,
        "turn" => Motion::Turn,
        "stopgo" => Motion::StopGo,
        _ => {
            return Err(Error::Argument {
                name: "take",
                value: name.to_string(),
                expected: format!("one of {}", BUILTIN_TAKES.join(", ")),
            });
        }
    };
    let model = body_model(subject_shape(seed))?;
    let params = MotionParams::new(motion).with_seed(seed);
    let states = gait::trajectory(&params, &model)?;
    let cameras = rig_cameras(
        name,
        [0.0, 0.0],
        RIG_DISTANCE_M,
        RIG_TARGET_Z_M + RIG_HEIGHT_ABOVE_TARGET_M,
        RIG_TARGET_Z_M,
    )?;
    let scene = Scene::new([0.0, 0.0], ROOM_HALF_M);
    SyntheticTake::assemble(name, params.fps, states, model, cameras, &scene, seed)
}

/// A take of externally driven motion (e.g. BVH): `states` at `fps` for a subject of `shape`.
/// The rig is centred on the horizontal bounding box of the motion's joints and moved back
/// (from 4.5 m, in 10 % steps) until every joint of every frame, with a margin for the limbs'
/// thickness, projects inside `cam1`'s image; the room grows with the rig. The seed varies the
/// clothing colours and the noise. Fails on an empty or non-finite motion, an invalid shape or
/// frame rate, or a motion too large to frame.
pub fn from_states(
    name: &str,
    fps: Real,
    states: Vec<BodyState>,
    shape: BodyShape,
    seed: u64,
) -> Result<SyntheticTake> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::Argument {
            name: "fps",
            value: fps.to_string(),
            expected: "a positive frame rate".to_string(),
        });
    }
    if states.is_empty() {
        return Err(Error::Argument {
            name: "states",
            value: "0 frames".to_string(),
            expected: "at least one body state".to_string(),
        });
    }
    if let Some(k) = states.iter().position(|s| s.iter().any(|v| !v.is_finite())) {
        return Err(Error::Argument {
            name: "states",
            value: format!("frame {}", k + 1),
            expected: "finite state values".to_string(),
        });
    }
    let model = body_model(shape)?;
    let joints: Vec<Joints> = states
        .iter()
        .map(|s| model.forward_kinematics(s).joints_in_world)
        .collect();
    let (mut x0, mut y0, mut z0) = (Real::INFINITY, Real::INFINITY, Real::INFINITY);
    let (mut x1, mut y1, mut z1) = (Real::NEG_INFINITY, Real::NEG_INFINITY, Real::NEG_INFINITY);
    for p in joints.iter().flatten() {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
        z0 = z0.min(p.z);
        z1 = z1.max(p.z);
    }
    let centre = [0.5 * (x0 + x1), 0.5 * (y0 + y1)];
    let target_z = 0.5 * (z0 + z1);
    let step = (joints.len() / 2000).max(1);
    let mut distance = 4.5;
    for _ in 0..60 {
        let cameras = rig_cameras(
            name,
            centre,
            distance,
            target_z + RIG_HEIGHT_ABOVE_TARGET_M,
            target_z,
        )?;
        if joints
            .iter()
            .step_by(step)
            .all(|j| frames_joints(&cameras[0], j))
        {
            let scene = Scene::new(centre, (distance + 0.6).max(ROOM_HALF_M));
            return SyntheticTake::assemble(name, fps, states, model, cameras, &scene, seed);
        }
        distance *= 1.1;
    }
    Err(Error::Argument {
        name: "states",
        value: format!(
            "a motion spanning {:.1} m × {:.1} m × {:.1} m",
            x1 - x0,
            y1 - y0,
            z1 - z0
        ),
        expected: "a motion small enough to frame from a few hundred metres".to_string(),
    })
}

/// The subject of `seed`: the default shape (the paper's Table 2) with every segment length and
/// both widths scaled by a factor in [0.97, 1.03] and every radius by one in [0.95, 1.05].
pub fn subject_shape(seed: u64) -> BodyShape {
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, TAG_SUBJECT));
    let mut f = |spread: Real| 1.0 + spread * (2.0 * rng.random::<Real>() - 1.0);
    let mut s = BodyShape::default();
    let l = &mut s.lengths_m;
    for v in [
        &mut l.torso,
        &mut l.head,
        &mut l.upper_arm,
        &mut l.lower_arm,
        &mut l.thigh,
        &mut l.calf,
    ] {
        *v *= f(0.03);
    }
    s.shoulder_width_m *= f(0.03);
    s.hip_width_m *= f(0.03);
    let r = &mut s.radii_m;
    for v in [
        &mut r.torso,
        &mut r.head,
        &mut r.upper_arm,
        &mut r.lower_arm,
        &mut r.thigh,
        &mut r.calf,
    ] {
        *v *= f(0.05);
    }
    s
}

pub(super) fn body_model(shape: BodyShape) -> Result<BodyModel> {
    BodyModel::new(shape).map_err(|e| Error::Argument {
        name: "body",
        value: e.to_string(),
        expected: "measurements in a human range".to_string(),
    })
}

/// Whether every joint projects inside `camera`'s image with a margin for the limbs' thickness.
pub(super) fn frames_joints(camera: &Camera, joints: &Joints) -> bool {
    let (w, h) = (camera.width_px() as Real, camera.height_px() as Real);
    joints.iter().all(|p| {
        let depth = camera.to_camera(p).z;
        if depth < 1.0 {
            return false;
        }
        let margin = FOCAL_PX * 0.2 / depth + 4.0;
        camera.project(p).is_some_and(|px| {
            px.x >= margin && px.y >= margin && px.x <= w - 1.0 - margin && px.y <= h - 1.0 - margin
        })
    })
}

/// The four cameras round `centre` at `distance`, `height`, looking at the centre at `target_z`.
pub(super) fn rig_cameras(
    name: &str,
    centre: [Real; 2],
    distance: Real,
    height: Real,
    target_z: Real,
) -> Result<Vec<Camera>> {
    let intrinsics = Intrinsics {
        fx: FOCAL_PX,
        fy: FOCAL_PX,
        cx: 0.5 * IMAGE_WIDTH as Real,
        cy: 0.5 * IMAGE_HEIGHT as Real,
    };
    let target = Pt3::new(centre[0], centre[1], target_z);
    (0..4)
        .map(|k| {
            let a = (RIG_FIRST_AZIMUTH_DEG + 90.0 * k as Real).to_radians();
            let eye = Pt3::new(
                centre[0] + distance * a.cos(),
                centre[1] + distance * a.sin(),
                height,
            );
            Camera::look_at(
                format!("cam{}", k + 1),
                IMAGE_WIDTH,
                IMAGE_HEIGHT,
                intrinsics,
                eye,
                target,
            )
            .map_err(|source| Error::Core {
                path: format!("<synthetic take {name}>").into(),
                location: format!("cameras[{k}]"),
                source,
            })
        })
        .collect()
}

/// Clothing colours of `seed`: a shirt, trousers and skin tone from small palettes.
pub(super) fn clothing_colors(seed: u64) -> [[u8; 3]; SEGMENT_COUNT] {
    const SHIRTS: [[u8; 3]; 6] = [
        [60, 90, 170],
        [170, 45, 45],
        [40, 120, 70],
        [200, 140, 40],
        [110, 60, 140],
        [40, 130, 150],
    ];
    const TROUSERS: [[u8; 3]; 4] = [[50, 50, 60], [45, 60, 95], [95, 80, 60], [30, 30, 32]];
    const SKIN: [[u8; 3]; 3] = [[205, 160, 130], [170, 120, 90], [120, 80, 60]];
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, TAG_COLORS));
    let shirt = SHIRTS[rng.random_range(0..SHIRTS.len())];
    let trousers = TROUSERS[rng.random_range(0..TROUSERS.len())];
    let skin = SKIN[rng.random_range(0..SKIN.len())];
    let darker = |c: [u8; 3]| c.map(|v| (v as Real * 0.9) as u8);
    let mut colors = DEFAULT_SEGMENT_COLORS;
    // Segment order: torso, head, upper arms, lower arms, thighs, calves.
    colors[0] = shirt;
    colors[1] = skin;
    colors[2] = darker(shirt);
    colors[4] = darker(shirt);
    colors[3] = skin;
    colors[5] = skin;
    colors[6] = trousers;
    colors[8] = trousers;
    colors[7] = darker(trousers);
    colors[9] = darker(trousers);
    colors
}
