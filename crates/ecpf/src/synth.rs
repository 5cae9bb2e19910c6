//! Built-in synthetic takes, rendered on the fly: a subject walking (or jogging, turning,
//! stopping) in a cluttered room, seen by four calibrated cameras, with exact masks and ground
//! truth.
//!
//! # The takes
//!
//! [`builtin`] makes the takes named in [`BUILTIN_TAKES`], modelled on the Brown circular walk of
//! the paper's §5.1: 60 Hz, 644×484 pixels, four cameras.
//!
//! | name | motion ([`crate::gait`]) | frames |
//! | --- | --- | --- |
//! | `walk` | walking round a 1.25 m circle at ≈ 1.3 m/s | 480 (8 s) |
//! | `jog` | jogging round a 1.4 m circle at ≈ 2.5 m/s, float phases | 360 (6 s) |
//! | `turn` | walking straight 1.6 s, a 135° turn within 0.5 s, repeated (a star path) | 360 (6 s) |
//! | `stopgo` | walking a circle, stopping within 0.5 s, standing 1 s, walking on 40 % faster or slower | 420 (7 s) |
//!
//! [`from_states`] makes a take of any motion (e.g. from a BVH file) and places the rig around
//! it so that the subject stays in view of `cam1` throughout.
//!
//! # The rig and the scene
//!
//! Four ideal pinhole cameras (fx = fy = 760 px, principal point at the image centre) stand on a
//! circle of 6 m round the walking area at 90° steps (`cam1` at −70° from the +x axis, so every
//! camera sees a room corner obliquely), 1.9 m high, all looking at the centre of the area at
//! 0.95 m height. The room is a 13 m × 13 m × 3 m box: a tiled floor (0.5 m tiles, grout lines,
//! two tones with per-tile variation, a pool of light in the middle), four walls of different
//! paint with skirting, dado rails, doors, a bookshelf, a window with a radiator, a whiteboard,
//! posters, a calibration checkerboard, a clock, a television and a cork board, a ceiling with
//! light panels, and furniture against the walls (a cabinet, a table, crates, a bin) — high
//! contrast edges everywhere, the clutter the edge likelihood has to cope with. Nothing stands
//! between a camera and the walking area, so the person is never occluded. The background of
//! each camera is ray-cast once (2×2 supersampling, slight vignetting) when the take is built.
//!
//! # Frames
//!
//! Each frame is rendered when asked for: the body's cylinders by [`Rasterizer`], shaded in
//! seeded clothing colours over the camera's background, plus Gaussian sensor noise
//! (σ = [`DEFAULT_NOISE_SIGMA`] gray levels per channel) from a ChaCha8 stream seeded by (seed,
//! camera, frame), so a frame's pixels do not depend on the order frames are requested in.
//! Views are 8-bit RGB; the exact mask of the rasteriser comes with them unless switched off
//! ([`SyntheticTake::with_masks`]), to test background subtraction. Every camera also has
//! [`BACKGROUND_FRAMES`] empty-scene frames (the background with fresh noise). Ground truth is
//! the forward kinematics of the trajectory, for every frame.
//!
//! # Seeds: evaluation versus training
//!
//! The seed varies the subject's measurements (±3 % per segment length and width, ±5 % radii:
//! [`subject_shape`]), the clothing colours, the motion ([`crate::gait::generate`]: phase,
//! speed ±5 %, start point and direction, arm swing) and the noise. Evaluation takes use the
//! seeds in [`EVALUATION_SEEDS`]; exemplars for EC-PF must be trained on takes of *other* seeds
//! (or other motions or subjects), so that train and test subjects and paths differ.

use ecpf_core::{
    BodyModel, BodyShape, BodyState, Camera, Intrinsics, Pt2, Pt3, Real, SEGMENT_COUNT, Vec3,
};
use ecpf_vision::{DEFAULT_SEGMENT_COLORS, Rasterizer, RenderBuffers};
use image::{DynamicImage, RgbImage};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::gait::{self, Motion, MotionParams, mix_seed};
use crate::source::{Frame, FrameSource, Joints, SequenceInfo, View};

/// The names [`builtin`] accepts.
pub const BUILTIN_TAKES: [&str; 4] = ["walk", "jog", "turn", "stopgo"];

/// Seeds of the evaluation takes. Exemplar training must use seeds outside this list.
pub const EVALUATION_SEEDS: [u64; 4] = [1, 2, 3, 4];

/// Number of empty-scene background frames per camera.
pub const BACKGROUND_FRAMES: usize = 30;

/// Image width, px (as the Brown sequence).
pub const IMAGE_WIDTH: u32 = 644;

/// Image height, px.
pub const IMAGE_HEIGHT: u32 = 484;

/// Focal length of the rig's cameras, px.
pub const FOCAL_PX: Real = 760.0;

/// Standard deviation of the sensor noise, gray levels per channel.
pub const DEFAULT_NOISE_SIGMA: Real = 2.5;

/// Distance of the built-in rig's cameras from the centre of the walking area, m.
const RIG_DISTANCE_M: Real = 6.0;
/// Height of the cameras, m.
const RIG_HEIGHT_ABOVE_TARGET_M: Real = 0.95;
/// Height of the point the cameras look at, m.
const RIG_TARGET_Z_M: Real = 0.95;
/// Azimuth of `cam1` round the centre, degrees; the others follow at 90° steps.
const RIG_FIRST_AZIMUTH_DEG: Real = -70.0;
/// Half the room's side for the built-in rig, m.
const ROOM_HALF_M: Real = 6.5;
/// Room height, m.
const ROOM_HEIGHT_M: Real = 3.0;

/// Noise streams: frames and background frames use different tags.
const TAG_FRAME: u64 = 0x66_7261_6d65; // "frame"
const TAG_BACKGROUND: u64 = 0x6267; // "bg"
const TAG_SUBJECT: u64 = 0x7375_626a; // "subj"
const TAG_COLORS: u64 = 0x63_6f6c; // "col"

/// One camera of a take: its rasteriser, its background and its reusable render buffers.
#[derive(Debug, Clone)]
struct CameraSlot {
    raster: Rasterizer,
    background: RgbImage,
    buffers: RenderBuffers,
}

/// A synthetic take that renders its frames on request. It holds only the trajectory, the
/// static background of each camera and the rasterisers, so long takes never sit in memory.
#[derive(Debug, Clone)]
pub struct SyntheticTake {
    info: SequenceInfo,
    model: BodyModel,
    states: Vec<BodyState>,
    slots: Vec<CameraSlot>,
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
        self.slots.get(camera).map(|s| &s.background)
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
        let slots: Vec<CameraSlot> = cameras
            .iter()
            .map(|camera| CameraSlot {
                background: scene.render(camera),
                buffers: RenderBuffers::new(camera.width_px(), camera.height_px()),
                raster: Rasterizer::new(camera.clone()),
            })
            .collect();
        let info = SequenceInfo {
            name: name.to_string(),
            fps,
            frame_start: 1,
            frame_count: states.len(),
            cameras,
            body: *model.shape(),
            initial_pose: states.first().copied(),
            background_count: BACKGROUND_FRAMES,
            has_masks: true,
            has_ground_truth: true,
        };
        Ok(Self {
            info,
            model,
            states,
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
        let k = self.index(number)?;
        let state = self.states[k];
        let model = &self.model;
        let colors = &self.colors;
        let noise = &self.noise;
        let masks = self.masks;
        let seed = self.seed;
        let views: Vec<Result<View>> = self
            .slots
            .par_iter_mut()
            .enumerate()
            .map(|(c, slot)| {
                slot.raster
                    .render_body_into(model, &state, &mut slot.buffers)?;
                let mut rgb = RgbImage::new(slot.background.width(), slot.background.height());
                slot.raster
                    .shade_into(&slot.buffers, &slot.background, colors, &mut rgb)?;
                add_noise(&mut rgb, noise, noise_seed(seed, TAG_FRAME, c, k as u64));
                Ok(View {
                    image: DynamicImage::ImageRgb8(rgb),
                    mask: masks.then(|| slot.buffers.mask.clone()),
                })
            })
            .collect();
        Ok(Frame {
            number,
            views: views.into_iter().collect::<Result<Vec<_>>>()?,
        })
    }

    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage> {
        let slot = self.slots.get(camera).ok_or_else(|| Error::Argument {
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

fn body_model(shape: BodyShape) -> Result<BodyModel> {
    BodyModel::new(shape).map_err(|e| Error::Argument {
        name: "body",
        value: e.to_string(),
        expected: "measurements in a human range".to_string(),
    })
}

/// Whether every joint projects inside `camera`'s image with a margin for the limbs' thickness.
fn frames_joints(camera: &Camera, joints: &Joints) -> bool {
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
fn rig_cameras(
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
fn clothing_colors(seed: u64) -> [[u8; 3]; SEGMENT_COUNT] {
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

// ---------------------------------------------------------------------------------------------
// Sensor noise

/// 65,536 quantiles of N(0, σ²), rounded to whole gray levels: indexing it with uniform 16-bit
/// numbers draws Gaussian noise (quantised to 1/65,536 in probability).
fn noise_table(sigma: Real) -> Vec<i8> {
    let sigma = if sigma.is_finite() {
        sigma.clamp(0.0, 40.0)
    } else {
        0.0
    };
    (0..65_536)
        .map(|i| {
            let p = (i as Real + 0.5) / 65_536.0;
            (sigma * inverse_normal_cdf(p)).round().clamp(-127.0, 127.0) as i8
        })
        .collect()
}

/// The stream seed of one image's noise.
fn noise_seed(seed: u64, tag: u64, camera: usize, index: u64) -> u64 {
    mix_seed(mix_seed(mix_seed(seed, tag), camera as u64 + 1), index + 1)
}

/// Adds table noise to every channel of `image` from a ChaCha8 stream seeded with `seed`.
fn add_noise(image: &mut RgbImage, table: &[i8], seed: u64) {
    if table.iter().all(|&v| v == 0) {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let raw: &mut [u8] = image;
    for chunk in raw.chunks_mut(4) {
        let r = rng.next_u64();
        for (k, px) in chunk.iter_mut().enumerate() {
            let n = table[((r >> (16 * k)) & 0xFFFF) as usize];
            *px = (*px as i16 + n as i16).clamp(0, 255) as u8;
        }
    }
}

/// Φ⁻¹(p) by Acklam's rational approximation (relative error below 1.2e-9).
fn inverse_normal_cdf(p: Real) -> Real {
    const A: [Real; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [Real; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [Real; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [Real; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: Real = 0.02425;
    let tail = |q: Real| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p <= 0.0 {
        Real::NEG_INFINITY
    } else if p >= 1.0 {
        Real::INFINITY
    } else if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

// ---------------------------------------------------------------------------------------------
// The scene

type Color = [Real; 3];

/// How a wall decoration is painted.
#[derive(Debug, Clone, Copy)]
enum Paint {
    /// One colour.
    Solid(Color),
    /// A checkerboard of square cells.
    Checker { cell: Real, a: Color, b: Color },
    /// Shelves of books (the seed picks the books).
    Books(u64),
    /// Vertical stripes.
    Stripes { period: Real, a: Color, b: Color },
    /// The disc inscribed in the rectangle (outside it, the layers below show).
    Disc(Color),
    /// A window's view: sky over a skyline.
    Sky,
}

/// A rectangle on a wall: `u` along the wall (m from its middle), `v` the height (m).
#[derive(Debug, Clone, Copy)]
struct Deco {
    u0: Real,
    v0: Real,
    u1: Real,
    v1: Real,
    paint: Paint,
}

const fn deco(u0: Real, v0: Real, u1: Real, v1: Real, paint: Paint) -> Deco {
    Deco {
        u0,
        v0,
        u1,
        v1,
        paint,
    }
}

/// An axis-aligned box of furniture.
#[derive(Debug, Clone, Copy)]
struct SceneBox {
    min: [Real; 3],
    max: [Real; 3],
    color: Color,
}

/// The room: floor, four walls with decorations, ceiling and furniture.
#[derive(Debug, Clone)]
struct Scene {
    centre: [Real; 2],
    half: Real,
    height: Real,
    walls: [Vec<Deco>; 4],
    wall_colors: [Color; 4],
    boxes: Vec<SceneBox>,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy)]
enum Surface {
    Floor,
    Ceiling,
    Wall(usize),
    Box(usize),
}

fn hash_unit(a: i64, b: i64, c: u64) -> Real {
    let h = mix_seed(mix_seed(a as u64, b as u64 ^ 0x5bd1_e995), c);
    (h >> 11) as Real / (1u64 << 53) as Real
}

fn scale(c: Color, f: Real) -> Color {
    c.map(|v| v * f)
}

impl Scene {
    /// The room round `centre` (x, y) with walls at `±half` m.
    fn new(centre: [Real; 2], half: Real) -> Self {
        let wood_dark = [75.0, 52.0, 36.0];
        let door = [150.0, 108.0, 68.0];
        let door_inset = [132.0, 94.0, 58.0];
        let black = [18.0, 18.0, 20.0];
        let white = [240.0, 240.0, 236.0];
        let alu = [160.0, 162.0, 168.0];
        // Wall 0 (y = +half): a door, a light switch, a poster, a whiteboard.
        let wall0 = vec![
            deco(-3.05, 0.0, -1.95, 2.16, Paint::Solid(wood_dark)),
            deco(-2.99, 0.0, -2.01, 2.10, Paint::Solid(door)),
            deco(-2.85, 1.20, -2.15, 1.95, Paint::Solid(door_inset)),
            deco(-2.85, 0.20, -2.15, 1.00, Paint::Solid(door_inset)),
            deco(-2.22, 0.98, -2.12, 1.04, Paint::Solid([40.0, 40.0, 42.0])),
            deco(-1.80, 1.15, -1.72, 1.27, Paint::Solid(white)),
            deco(-0.40, 1.15, 0.40, 2.25, Paint::Solid(black)),
            deco(-0.36, 1.19, 0.36, 1.50, Paint::Solid([40.0, 70.0, 150.0])),
            deco(-0.36, 1.50, 0.36, 1.85, Paint::Solid([220.0, 190.0, 60.0])),
            deco(-0.36, 1.85, 0.36, 2.21, Paint::Solid([190.0, 40.0, 40.0])),
            deco(-0.15, 1.78, 0.15, 2.08, Paint::Disc(white)),
            deco(1.20, 0.88, 3.20, 2.00, Paint::Solid(alu)),
            deco(1.23, 0.93, 3.17, 1.97, Paint::Solid([236.0, 236.0, 232.0])),
            deco(1.40, 1.60, 2.30, 1.63, Paint::Solid([30.0, 40.0, 120.0])),
            deco(1.40, 1.45, 2.00, 1.48, Paint::Solid([30.0, 40.0, 120.0])),
            deco(1.40, 1.30, 2.15, 1.33, Paint::Solid([30.0, 40.0, 120.0])),
            deco(2.45, 1.15, 2.95, 1.75, Paint::Disc([170.0, 30.0, 30.0])),
            deco(2.50, 1.20, 2.90, 1.70, Paint::Disc([236.0, 236.0, 232.0])),
        ];
        // Wall 1 (x = +half): a bookshelf, a window over a radiator, an exit sign.
        let wall1 = vec![
            deco(-2.40, 0.0, -0.80, 2.00, Paint::Books(7)),
            deco(1.20, 0.95, 2.80, 2.20, Paint::Solid(white)),
            deco(1.25, 1.00, 1.98, 2.15, Paint::Sky),
            deco(2.02, 1.00, 2.75, 2.15, Paint::Sky),
            deco(
                1.30,
                0.20,
                2.70,
                0.75,
                Paint::Stripes {
                    period: 0.07,
                    a: [222.0, 222.0, 218.0],
                    b: [180.0, 180.0, 176.0],
                },
            ),
            deco(3.50, 2.20, 3.90, 2.40, Paint::Solid([30.0, 150.0, 70.0])),
            deco(3.54, 2.24, 3.86, 2.36, Paint::Solid(white)),
        ];
        // Wall 2 (y = −half): a checkerboard, three posters, a clock, a door, a fire sign.
        let wall2 = vec![
            deco(-1.06, 0.94, -0.22, 1.60, Paint::Solid(white)),
            deco(
                -1.00,
                1.00,
                -0.28,
                1.54,
                Paint::Checker {
                    cell: 0.06,
                    a: black,
                    b: white,
                },
            ),
            deco(0.30, 1.30, 0.80, 2.00, Paint::Solid([40.0, 130.0, 60.0])),
            deco(0.35, 1.35, 0.75, 1.70, Paint::Solid([235.0, 140.0, 40.0])),
            deco(1.00, 1.30, 1.50, 2.00, Paint::Solid([100.0, 50.0, 130.0])),
            deco(
                1.05,
                1.35,
                1.45,
                1.95,
                Paint::Stripes {
                    period: 0.08,
                    a: [100.0, 50.0, 130.0],
                    b: [230.0, 220.0, 240.0],
                },
            ),
            deco(1.70, 1.30, 2.20, 2.00, Paint::Solid(black)),
            deco(1.74, 1.34, 2.16, 1.70, Paint::Solid([90.0, 140.0, 200.0])),
            deco(1.74, 1.70, 2.16, 1.96, Paint::Solid([230.0, 230.0, 220.0])),
            deco(2.80, 2.20, 3.20, 2.60, Paint::Disc(black)),
            deco(2.83, 2.23, 3.17, 2.57, Paint::Disc(white)),
            deco(2.99, 2.40, 3.01, 2.55, Paint::Solid(black)),
            deco(2.99, 2.39, 3.12, 2.41, Paint::Solid(black)),
            deco(-3.60, 0.0, -2.50, 2.16, Paint::Solid(wood_dark)),
            deco(-3.54, 0.0, -2.56, 2.10, Paint::Solid([110.0, 120.0, 130.0])),
            deco(-2.72, 0.98, -2.62, 1.04, Paint::Solid([30.0, 30.0, 30.0])),
            deco(-2.20, 1.40, -1.90, 1.70, Paint::Solid([200.0, 30.0, 30.0])),
            deco(-2.15, 1.45, -1.95, 1.65, Paint::Solid(white)),
        ];
        // Wall 3 (x = −half): a television, a cork board with notes, a door.
        let wall3 = vec![
            deco(-1.00, 1.10, 0.60, 2.00, Paint::Solid([30.0, 30.0, 32.0])),
            deco(-0.97, 1.13, 0.57, 1.97, Paint::Solid([14.0, 20.0, 32.0])),
            deco(1.20, 1.00, 2.40, 1.80, Paint::Solid([165.0, 122.0, 80.0])),
            deco(1.30, 1.50, 1.55, 1.72, Paint::Solid([240.0, 230.0, 90.0])),
            deco(1.65, 1.40, 1.95, 1.70, Paint::Solid(white)),
            deco(2.05, 1.48, 2.30, 1.74, Paint::Solid([240.0, 160.0, 190.0])),
            deco(1.35, 1.08, 1.70, 1.35, Paint::Solid([150.0, 200.0, 240.0])),
            deco(1.85, 1.10, 2.25, 1.38, Paint::Solid(white)),
            deco(3.00, 0.0, 4.10, 2.16, Paint::Solid(wood_dark)),
            deco(3.06, 0.0, 4.04, 2.10, Paint::Solid(door)),
            deco(3.88, 0.98, 3.98, 1.04, Paint::Solid([40.0, 40.0, 42.0])),
        ];
        let h = half;
        let (cx, cy) = (centre[0], centre[1]);
        let b =
            |x0: Real, y0: Real, z0: Real, x1: Real, y1: Real, z1: Real, color: Color| SceneBox {
                min: [cx + x0, cy + y0, z0],
                max: [cx + x1, cy + y1, z1],
                color,
            };
        let table = [120.0, 90.0, 60.0];
        let boxes = vec![
            // A cabinet against wall 3.
            b(-h, -3.5, 0.0, -h + 0.5, -2.7, 1.3, [120.0, 126.0, 138.0]),
            // A table against wall 1 (top and four legs), a box on it.
            b(h - 0.55, 3.0, 0.72, h, 4.4, 0.77, table),
            b(h - 0.52, 3.03, 0.0, h - 0.47, 3.08, 0.72, table),
            b(h - 0.52, 4.32, 0.0, h - 0.47, 4.37, 0.72, table),
            b(h - 0.08, 3.03, 0.0, h - 0.03, 3.08, 0.72, table),
            b(h - 0.08, 4.32, 0.0, h - 0.03, 4.37, 0.72, table),
            b(
                h - 0.45,
                3.4,
                0.77,
                h - 0.1,
                3.9,
                1.05,
                [200.0, 200.0, 205.0],
            ),
            // Crates against wall 0.
            b(3.6, h - 0.5, 0.0, 4.2, h, 0.45, [170.0, 128.0, 82.0]),
            b(
                3.66,
                h - 0.47,
                0.45,
                4.14,
                h - 0.03,
                0.85,
                [150.0, 110.0, 68.0],
            ),
            // A bin against wall 2.
            b(-2.0, -h, 0.0, -1.65, -h + 0.35, 0.5, [40.0, 90.0, 50.0]),
        ];
        Self {
            centre,
            half,
            height: ROOM_HEIGHT_M,
            walls: [wall0, wall1, wall2, wall3],
            wall_colors: [
                [205.0, 200.0, 185.0],
                [178.0, 192.0, 204.0],
                [212.0, 196.0, 170.0],
                [188.0, 200.0, 178.0],
            ],
            boxes,
        }
    }

    /// Ray-casts the background of `camera`: 2×2 samples per pixel, slight vignetting.
    fn render(&self, camera: &Camera) -> RgbImage {
        let (w, h) = (camera.width_px(), camera.height_px());
        let origin = camera.center_in_world();
        let k = camera.intrinsics();
        let corner2 = k.cx * k.cx + k.cy * k.cy;
        let mut image = RgbImage::new(w, h);
        let raw: &mut [u8] = &mut image;
        raw.par_chunks_mut(3 * w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.chunks_mut(3).enumerate() {
                    let mut sum = [0.0; 3];
                    for (ox, oy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                        let pixel = Pt2::new(x as Real + ox, y as Real + oy);
                        let c = self.trace(&origin, &camera.ray_in_world(&pixel));
                        for (s, v) in sum.iter_mut().zip(c) {
                            *s += 0.25 * v;
                        }
                    }
                    let dx = x as Real - k.cx;
                    let dy = y as Real - k.cy;
                    let vignette = 1.0 - 0.22 * (dx * dx + dy * dy) / corner2;
                    for (p, s) in px.iter_mut().zip(sum) {
                        *p = (s * vignette).round().clamp(0.0, 255.0) as u8;
                    }
                }
            });
        image
    }

    /// The colour seen along the ray `origin + t·dir`.
    fn trace(&self, origin: &Pt3, dir: &Vec3) -> Color {
        let (cx, cy, l) = (self.centre[0], self.centre[1], self.half);
        let mut best = (Real::INFINITY, Surface::Floor);
        let mut consider = |t: Real, s: Surface| {
            if t > 1e-9 && t < best.0 {
                best = (t, s);
            }
        };
        if dir.z < -1e-12 {
            consider(-origin.z / dir.z, Surface::Floor);
        }
        if dir.z > 1e-12 {
            consider((self.height - origin.z) / dir.z, Surface::Ceiling);
        }
        if dir.y > 1e-12 {
            consider((cy + l - origin.y) / dir.y, Surface::Wall(0));
        }
        if dir.x > 1e-12 {
            consider((cx + l - origin.x) / dir.x, Surface::Wall(1));
        }
        if dir.y < -1e-12 {
            consider((cy - l - origin.y) / dir.y, Surface::Wall(2));
        }
        if dir.x < -1e-12 {
            consider((cx - l - origin.x) / dir.x, Surface::Wall(3));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if let Some(t) = ray_box(origin, dir, b) {
                consider(t, Surface::Box(i));
            }
        }
        let (t, surface) = best;
        if !t.is_finite() {
            return [0.0; 3];
        }
        let p = origin + dir * t;
        let (rx, ry) = (p.x - cx, p.y - cy);
        match surface {
            Surface::Floor => self.floor(rx, ry),
            Surface::Ceiling => self.ceiling(rx, ry),
            Surface::Wall(w) => {
                let u = match w {
                    0 => rx,
                    1 => ry,
                    2 => -rx,
                    _ => -ry,
                };
                self.wall(w, u, p.z)
            }
            Surface::Box(i) => self.box_color(i, &p),
        }
    }

    fn floor(&self, rx: Real, ry: Real) -> Color {
        const TILE: Real = 0.5;
        const GROUT: Real = 0.012 / TILE;
        let (u, v) = (rx / TILE, ry / TILE);
        let (i, j) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - j);
        let light = 0.7 + 0.35 * (-(rx * rx + ry * ry) / (2.0 * 3.0 * 3.0)).exp();
        let base = if fu < GROUT || fv < GROUT || fu > 1.0 - GROUT || fv > 1.0 - GROUT {
            [72.0, 70.0, 68.0]
        } else {
            let tone = if (i as i64 + j as i64).rem_euclid(2) == 0 {
                [178.0, 170.0, 152.0]
            } else {
                [146.0, 139.0, 126.0]
            };
            let jitter = 1.0 + 0.08 * (hash_unit(i as i64, j as i64, 11) - 0.5);
            scale(tone, jitter)
        };
        scale(base, light)
    }

    fn ceiling(&self, rx: Real, ry: Real) -> Color {
        const GRID: Real = 2.4;
        let fu = (rx.rem_euclid(GRID) - 0.5 * GRID).abs();
        let fv = (ry.rem_euclid(GRID) - 0.5 * GRID).abs();
        if fu < 0.6 && fv < 0.3 {
            if fu > 0.57 || fv > 0.27 {
                [175.0, 175.0, 178.0]
            } else {
                [252.0, 252.0, 246.0]
            }
        } else {
            [218.0, 218.0, 214.0]
        }
    }

    fn wall(&self, w: usize, u: Real, v: Real) -> Color {
        let base = self.wall_colors[w];
        let mut color = if v < 0.1 {
            [68.0, 54.0, 44.0]
        } else if !w.is_multiple_of(2) && (0.95..1.0).contains(&v) {
            [120.0, 88.0, 60.0]
        } else if w.is_multiple_of(2) && v < 1.0 {
            scale(base, 0.82)
        } else {
            base
        };
        for d in self.walls[w].iter().rev() {
            if !(d.u0..d.u1).contains(&u) || !(d.v0..d.v1).contains(&v) {
                continue;
            }
            if let Some(c) = paint(d, u, v) {
                color = c;
                break;
            }
        }
        let light = 0.8 + 0.15 * (v / self.height) - 0.1 * (u / self.half).powi(2);
        scale(color, light)
    }

    fn box_color(&self, i: usize, p: &Pt3) -> Color {
        let b = &self.boxes[i];
        // The face is the axis along which the hit point is closest to a bound.
        let mut face = 0;
        let mut best = Real::INFINITY;
        for a in 0..3 {
            let d = (p[a] - b.min[a]).abs().min((p[a] - b.max[a]).abs());
            if d < best {
                best = d;
                face = a;
            }
        }
        let shade = match face {
            0 => 0.82,
            1 => 0.68,
            _ => 1.0,
        };
        // Dark lines along the box's edges.
        let edge = (0..3)
            .filter(|&a| a != face)
            .any(|a| (p[a] - b.min[a]).abs().min((p[a] - b.max[a]).abs()) < 0.012);
        scale(b.color, if edge { shade * 0.55 } else { shade })
    }
}

/// The colour of decoration `d` at wall point (u, v), or `None` where it is transparent.
fn paint(d: &Deco, u: Real, v: Real) -> Option<Color> {
    let (lu, lv) = (u - d.u0, v - d.v0);
    let (w, h) = (d.u1 - d.u0, d.v1 - d.v0);
    match d.paint {
        Paint::Solid(c) => Some(c),
        Paint::Checker { cell, a, b } => {
            let k = (lu / cell).floor() as i64 + (lv / cell).floor() as i64;
            Some(if k.rem_euclid(2) == 0 { a } else { b })
        }
        Paint::Stripes { period, a, b } => Some(if (lu / period).fract() < 0.5 { a } else { b }),
        Paint::Disc(c) => {
            let (du, dv) = (lu - 0.5 * w, lv - 0.5 * h);
            let r = 0.5 * w.min(h);
            (du * du + dv * dv <= r * r).then_some(c)
        }
        Paint::Sky => {
            let t = lv / h;
            let skyline = 0.22 + 0.12 * ((u * 9.0).sin() * (u * 3.7).cos()).abs();
            Some(if t < skyline {
                [150.0, 150.0, 158.0]
            } else {
                [170.0 + 45.0 * (1.0 - t), 200.0 + 25.0 * (1.0 - t), 236.0]
            })
        }
        Paint::Books(seed) => {
            const SHELF: Real = 0.4;
            const BOARD: Real = 0.03;
            const BOOK: Real = 0.045;
            let wood = [95.0, 65.0, 40.0];
            if lu < BOARD || lu > w - BOARD || lv.rem_euclid(SHELF) < BOARD || lv > h - BOARD {
                return Some(wood);
            }
            let shelf = (lv / SHELF).floor() as i64;
            let book = (lu / BOOK).floor() as i64;
            let r = hash_unit(shelf, book, seed);
            let height = BOARD + (SHELF - BOARD) * (0.55 + 0.4 * hash_unit(shelf, book, seed + 1));
            if lv.rem_euclid(SHELF) > height || r < 0.08 {
                return Some([45.0, 35.0, 30.0]);
            }
            const SPINES: [Color; 7] = [
                [150.0, 30.0, 30.0],
                [30.0, 60.0, 130.0],
                [40.0, 110.0, 60.0],
                [210.0, 180.0, 80.0],
                [230.0, 225.0, 210.0],
                [70.0, 40.0, 90.0],
                [20.0, 20.0, 22.0],
            ];
            let c = SPINES[((r * 7.0) as usize).min(6)];
            Some(if (lu / BOOK).fract() < 0.1 {
                scale(c, 0.6)
            } else {
                c
            })
        }
    }
}

/// Nearest positive hit distance of the ray with an axis-aligned box (slab test).
fn ray_box(origin: &Pt3, dir: &Vec3, b: &SceneBox) -> Option<Real> {
    let mut t0: Real = 0.0;
    let mut t1 = Real::INFINITY;
    for a in 0..3 {
        if dir[a].abs() < 1e-12 {
            if origin[a] < b.min[a] || origin[a] > b.max[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dir[a];
        let (mut ta, mut tb) = ((b.min[a] - origin[a]) * inv, (b.max[a] - origin[a]) * inv);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 1e-9).then_some(t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_normal_cdf_matches_known_quantiles() {
        assert!(inverse_normal_cdf(0.5).abs() < 1e-12);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_985).abs() < 1e-6);
        assert!((inverse_normal_cdf(0.001) + 3.090_232_306).abs() < 1e-6);
    }

    #[test]
    fn noise_table_has_the_requested_spread() {
        let t = noise_table(2.5);
        let n = t.len() as Real;
        let mean = t.iter().map(|&v| v as Real).sum::<Real>() / n;
        let var = t.iter().map(|&v| (v as Real - mean).powi(2)).sum::<Real>() / n;
        assert!(mean.abs() < 0.01);
        // Rounding to integers adds 1/12 to the variance.
        assert!(
            (var.sqrt() - (2.5f64 * 2.5 + 1.0 / 12.0).sqrt()).abs() < 0.05,
            "{var}"
        );
    }
}
