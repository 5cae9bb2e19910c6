//! An evaluation take ([`EvalTake`]): a held-out stretch of motion capture, its figure
//! ([`super::figure`]) rendered by the evaluation renderer ([`super::studio`]) from a shot
//! ([`Shot`]) unlike the training renders', with no masks (only empty-scene frames to learn
//! the background from) and the mocap skeleton's own joints as ground truth.

use ecpf_core::{BodyShape, Camera, Intrinsics, Pt3, Real};
use image::DynamicImage;

use super::figure::{Capsule, Clothing, Figure};
use super::studio::{Backdrop, Look, develop, render};
use crate::bvh::{Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_import};
use crate::error::{Error, Result};
use crate::source::{Frame, FrameSource, Joints, SequenceInfo, View};

/// Where the camera stands: on a circle round the motion's centre on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    /// Horizontal distance from the motion's centre, m.
    pub distance_m: Real,
    /// Height of the camera centre above the floor, m.
    pub height_m: Real,
    /// Direction from the centre to the camera, degrees from the world's +x towards +y.
    pub azimuth_deg: Real,
    /// Focal length, px (lowered in 5 % steps until every joint of the take is in view).
    pub focal_px: Real,
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
}

/// Everything that defines an evaluation take.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalTakeSpec {
    /// The take's name.
    pub name: &'static str,
    /// The motion capture file ([`crate::mocap::CMU`]); its evaluation frames are used.
    pub file: &'static str,
    /// Frame rate of the take, Hz (the file's 120 Hz divided by a whole step).
    pub fps: Real,
    /// The camera.
    pub shot: Shot,
    /// The look.
    pub look: Look,
    /// How the figure is dressed.
    pub clothing: Clothing,
    /// JPEG quality the frames are stored with.
    pub jpeg_quality: u8,
}

/// Empty-scene frames each evaluation take has.
pub const EVAL_BACKGROUND_FRAMES: usize = 20;

/// Pixels every joint of an evaluation take keeps inside the image.
const FRAME_MARGIN_PX: Real = 20.0;

/// An evaluation take, rendered on request.
#[derive(Debug, Clone)]
pub struct EvalTake {
    info: SequenceInfo,
    bvh: Bvh,
    figure: Figure,
    /// The BVH frame of each take frame.
    bvh_frames: Vec<usize>,
    /// The mocap skeleton's 15 joints at each take frame, world, m.
    truth: Vec<Joints>,
    look: Look,
    camera: Camera,
    backdrop: Backdrop,
    capsules: Vec<Capsule>,
    points: Vec<Pt3>,
    pixels: Vec<[Real; 3]>,
}

impl EvalTake {
    /// The take of `spec`.
    pub fn new(spec: &EvalTakeSpec) -> Result<Self> {
        let argument = |name: &'static str, value: String, expected: &str| Error::Argument {
            name,
            value,
            expected: expected.to_string(),
        };
        let file = crate::mocap::file(spec.file).ok_or_else(|| {
            argument(
                "evaluation file",
                spec.file.to_string(),
                "a file of data/mocap/cmu",
            )
        })?;
        if file.evaluation.is_empty() {
            return Err(argument(
                "evaluation file",
                spec.file.to_string(),
                "a file with evaluation frames",
            ));
        }
        let path = std::path::PathBuf::from("data/mocap/cmu").join(file.name);
        let bvh = Bvh::parse(file.text, &path)?;
        let step = crate::bvh::frame_step_for(bvh.fps(), spec.fps)?;
        let import = BvhImport::default();
        let map = JointMap::generic();
        let take = bvh_import(&bvh, &import, &map)?;
        let bvh_frames: Vec<usize> = file
            .evaluation
            .clone()
            .step_by(step)
            .filter(|&f| f < take.joints.len())
            .collect();
        let truth: Vec<Joints> = bvh_frames.iter().map(|&f| take.joints[f]).collect();
        if truth.is_empty() {
            return Err(argument(
                "evaluation frames",
                format!("{:?}", file.evaluation),
                "at least one frame",
            ));
        }
        let body: BodyShape = body_shape_from_bvh(&bvh, &import, &map)?;
        // The motion's centre on the floor, and the camera on its circle.
        let n = truth.len() as Real;
        let cx = truth.iter().map(|j| j[0].x).sum::<Real>() / n;
        let cy = truth.iter().map(|j| j[0].y).sum::<Real>() / n;
        let reach = truth
            .iter()
            .flat_map(|j| j.iter())
            .map(|p| (p.x - cx).hypot(p.y - cy))
            .fold(0.0, Real::max);
        let az = spec.shot.azimuth_deg.to_radians();
        let eye = Pt3::new(
            cx + spec.shot.distance_m * az.cos(),
            cy + spec.shot.distance_m * az.sin(),
            spec.shot.height_m,
        );
        let target = Pt3::new(cx, cy, 0.9);
        let mut focal = spec.shot.focal_px;
        let (w, h) = (spec.shot.width_px, spec.shot.height_px);
        let camera = loop {
            let k = Intrinsics {
                fx: focal,
                fy: focal,
                cx: 0.5 * Real::from(w) - 0.5,
                cy: 0.5 * Real::from(h) - 0.5,
            };
            let camera = Camera::look_at(spec.name, w, h, k, eye, target).map_err(|e| {
                argument("shot", e.to_string(), "a camera that can look at the take")
            })?;
            let inside = truth.iter().flat_map(|j| j.iter()).all(|p| {
                camera.project(p).is_some_and(|q| {
                    q.x >= FRAME_MARGIN_PX
                        && q.y >= FRAME_MARGIN_PX
                        && q.x <= Real::from(w) - FRAME_MARGIN_PX
                        && q.y <= Real::from(h) - FRAME_MARGIN_PX
                })
            });
            if inside {
                break camera;
            }
            focal *= 0.95;
            if focal < 0.2 * spec.shot.focal_px {
                return Err(argument(
                    "shot",
                    format!("{} m from the motion", spec.shot.distance_m),
                    "a distance from which the whole motion can be framed",
                ));
            }
        };
        let backdrop = Backdrop::new(&camera, &spec.look, [cx, cy], reach + 1.5);
        let figure = Figure::new(&bvh, take.import, spec.clothing);
        let info = SequenceInfo {
            name: spec.name.to_string(),
            fps: bvh.fps() / step as Real,
            frame_start: 1,
            frame_count: truth.len(),
            cameras: vec![camera.clone()],
            body,
            body_given: true,
            initial_pose: None,
            background_count: EVAL_BACKGROUND_FRAMES,
            has_masks: false,
            has_ground_truth: true,
        };
        Ok(Self {
            info,
            bvh,
            figure,
            bvh_frames,
            truth,
            look: spec.look,
            camera,
            backdrop,
            capsules: Vec::new(),
            points: Vec::new(),
            pixels: Vec::new(),
        })
    }

    fn index(&self, number: i64) -> Result<usize> {
        usize::try_from(number - self.info.frame_start)
            .ok()
            .filter(|&k| k < self.truth.len())
            .ok_or_else(|| Error::Argument {
                name: "frame",
                value: number.to_string(),
                expected: format!("a frame number from 1 to {}", self.truth.len()),
            })
    }

    /// The camera's picture with `body` in it at exposure `exposure`, noise seeded by `seed`.
    fn picture(
        &mut self,
        with_body: bool,
        frame: usize,
        exposure: Real,
        seed: u64,
    ) -> DynamicImage {
        if with_body {
            let f = self.bvh_frames[frame];
            self.figure
                .pose_into(&self.bvh, f, &mut self.points, &mut self.capsules);
        } else {
            self.capsules.clear();
        }
        render(
            &self.camera,
            &self.backdrop,
            &self.look,
            &self.capsules,
            exposure,
            &mut self.pixels,
        );
        DynamicImage::ImageRgb8(develop(
            &self.pixels,
            self.camera.width_px(),
            self.camera.height_px(),
            &self.look,
            seed,
        ))
    }
}

impl FrameSource for EvalTake {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn frame(&mut self, number: i64) -> Result<Frame> {
        let k = self.index(number)?;
        // A slow drift of the exposure, one period every four seconds.
        let phase = 2.0 * ecpf_core::PI * k as Real / (4.0 * self.info.fps);
        let exposure = 1.0 + self.look.exposure_drift * phase.sin();
        let seed = self.look.seed ^ (k as u64).wrapping_mul(0x9e37_79b9);
        let image = self.picture(true, k, exposure, seed);
        Ok(Frame {
            number,
            views: vec![View { image, mask: None }],
        })
    }

    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage> {
        if camera != 0 || index >= EVAL_BACKGROUND_FRAMES {
            return Err(Error::Argument {
                name: "background frame",
                value: format!("camera {camera}, frame {index}"),
                expected: format!("camera 0, frames 0 to {}", EVAL_BACKGROUND_FRAMES - 1),
            });
        }
        let seed = self.look.seed ^ 0x6267_0000_0000 ^ index as u64;
        Ok(self.picture(false, 0, 1.0, seed))
    }

    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>> {
        Ok(Some(self.truth[self.index(number)?]))
    }
}
