//! `--rrd FILE`, `--spawn`, `--connect ADDR`: the run as a Rerun recording on a `frame`
//! timeline (the source's frame number).
//!
//! | entity | contents |
//! | --- | --- |
//! | `world` | static: view coordinates (right-handed, Z up) and the annotation context that names the 15 joints and draws the bones |
//! | `world/camera/<name>` | the camera's pose (static) and pinhole, with its frame as a JPEG image |
//! | `world/camera/<name>/estimate`, `…/truth` | the 2D projected skeletons |
//! | `world/estimate`, `world/truth` | the 3D skeletons (class 0: estimate, class 1: truth) |
//! | `world/smoothed`, `world/camera/<name>/smoothed` | with `--smooth`: the offline-smoothed skeleton (class 2), logged on every estimated frame once the run is over |
//! | `world/particles` | the particle cloud: every particle's 15 joints |
//! | `error/mean_mm` | the per-frame mean joint error |
//! | `filter/effective_sample_size` | the particle weights' effective sample size after each update |
//!
//! A file recording is written under a temporary name and renamed when the run finishes (also
//! after Ctrl-C).

use std::path::PathBuf;

use ecpf_core::{BodyState, Camera, Joint, lift::BONES};
use rerun::{RecordingStream, RecordingStreamBuilder};

use ecpf::run::{FrameRecord, FrameSink, RunSummary};
use ecpf::source::{Joints, SequenceInfo};
use ecpf::{Error, Result};

/// Particles drawn in `world/particles` at most (an evenly spaced subset of larger clouds).
pub const MAX_PARTICLES_DRAWN: usize = 200;

/// Where the recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// A `.rrd` file.
    File(PathBuf),
    /// A viewer started from `rerun` on the `PATH`.
    Spawn,
    /// A running viewer at this gRPC URL (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    Connect(String),
}

const CLASS_ESTIMATE: u16 = 0;
const CLASS_TRUTH: u16 = 1;
const CLASS_SMOOTHED: u16 = 2;

/// The Rerun sink.
pub struct RerunLogger {
    stream: Option<RecordingStream>,
    /// The staging folder of a file recording ([`ecpf::atomic`]); dropped, it is removed.
    file: Option<ecpf::atomic::Staging>,
    cameras: Vec<(usize, Camera, String)>,
}

fn rerun_error(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: PathBuf::from(what),
        source: std::io::Error::other(format!("Rerun: {e}")),
    }
}

fn points(joints: &Joints) -> Vec<[f32; 3]> {
    joints
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect()
}

fn keypoint_ids() -> Vec<u16> {
    Joint::ALL.iter().map(|j| j.index() as u16).collect()
}

impl RerunLogger {
    /// Opens the recording `target` (a file destination is refused when it exists, unless
    /// `force`) for the cameras `cameras` of `info`.
    pub fn create(
        target: &RerunTarget,
        force: bool,
        info: &SequenceInfo,
        cameras: &[usize],
    ) -> Result<Self> {
        let builder = RecordingStreamBuilder::new("ecpf");
        let (stream, file) = match target {
            RerunTarget::File(dest) => {
                ecpf::atomic::check_target_file(dest, force)?;
                let staging = ecpf::atomic::Staging::beside(dest)?;
                let stream = builder
                    .save(staging.file_path())
                    .map_err(|e| rerun_error(&dest.display().to_string(), e))?;
                (stream, Some(staging))
            }
            RerunTarget::Spawn => (
                builder.spawn().map_err(|e| rerun_error("--spawn", e))?,
                None,
            ),
            RerunTarget::Connect(url) => (
                builder
                    .connect_grpc_opts(url.clone())
                    .map_err(|e| rerun_error(url, e))?,
                None,
            ),
        };
        let logger = Self {
            stream: Some(stream),
            file,
            cameras: cameras
                .iter()
                .map(|&c| {
                    (
                        c,
                        info.cameras[c].clone(),
                        info.cameras[c].name().to_string(),
                    )
                })
                .collect(),
        };
        logger.log_static()?;
        Ok(logger)
    }

    fn stream(&self) -> Result<&RecordingStream> {
        self.stream
            .as_ref()
            .ok_or_else(|| rerun_error("recording", "already finished"))
    }

    fn log_static(&self) -> Result<()> {
        let rec = self.stream()?;
        let err = |e| rerun_error("recording", e);
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(err)?;
        let keypoints: Vec<rerun::AnnotationInfo> = Joint::ALL
            .iter()
            .map(|j| rerun::AnnotationInfo {
                id: j.index() as u16,
                label: Some(j.name().into()),
                color: None,
            })
            .collect();
        let connections: Vec<rerun::KeypointPair> = BONES
            .iter()
            .map(|(a, b)| (a.index() as u16, b.index() as u16).into())
            .collect();
        let class = |id: u16, label: &str, rgb: [u8; 3]| rerun::ClassDescription {
            info: rerun::AnnotationInfo {
                id,
                label: Some(label.into()),
                color: Some(rerun::Rgba32::from_rgb(rgb[0], rgb[1], rgb[2])),
            },
            keypoint_annotations: keypoints.clone(),
            keypoint_connections: connections.clone(),
        };
        rec.log_static(
            "world",
            &rerun::AnnotationContext::new([
                class(CLASS_ESTIMATE, "estimate", [40, 220, 60]),
                class(CLASS_TRUTH, "truth", [230, 40, 40]),
                class(CLASS_SMOOTHED, "smoothed", [240, 170, 30]),
            ]),
        )
        .map_err(err)?;
        for (_, camera, name) in &self.cameras {
            let world_from_camera = camera.world_from_camera();
            let t = world_from_camera.translation.vector;
            let q = world_from_camera.rotation;
            rec.log_static(
                format!("world/camera/{name}"),
                &rerun::Transform3D::from_translation_rotation(
                    [t.x as f32, t.y as f32, t.z as f32],
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                ),
            )
            .map_err(err)?;
            let k = camera.intrinsics();
            rec.log_static(
                format!("world/camera/{name}"),
                &rerun::Pinhole::new([
                    [k.fx as f32, 0.0, 0.0],
                    [0.0, k.fy as f32, 0.0],
                    [k.cx as f32, k.cy as f32, 1.0],
                ])
                .with_resolution([camera.width_px() as f32, camera.height_px() as f32]),
            )
            .map_err(err)?;
        }
        Ok(())
    }

    fn log_skeleton(&self, path: &str, joints: &Joints, class: u16) -> Result<()> {
        let rec = self.stream()?;
        rec.log(
            format!("world/{path}"),
            &rerun::Points3D::new(points(joints))
                .with_keypoint_ids(keypoint_ids())
                .with_class_ids([class])
                .with_radii([0.03f32]),
        )
        .map_err(|e| rerun_error("recording", e))?;
        for (_, camera, name) in &self.cameras {
            let projected: Vec<(u16, [f32; 2])> = joints
                .iter()
                .enumerate()
                .filter_map(|(k, p)| {
                    camera
                        .project(p)
                        .map(|q| (k as u16, [q.x as f32, q.y as f32]))
                })
                .collect();
            rec.log(
                format!("world/camera/{name}/{path}"),
                &rerun::Points2D::new(projected.iter().map(|(_, q)| *q))
                    .with_keypoint_ids(projected.iter().map(|(k, _)| *k))
                    .with_class_ids([class])
                    .with_radii([3.0f32]),
            )
            .map_err(|e| rerun_error("recording", e))?;
        }
        Ok(())
    }
}

impl FrameSink for RerunLogger {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        let err = |e| rerun_error("recording", e);
        self.stream()?.set_time_sequence("frame", record.number);
        for k in 0..self.cameras.len() {
            let name = &self.cameras[k].2;
            let image = rerun::EncodedImage::from_file_contents(record.jpeg(k)?.to_vec())
                .with_media_type(rerun::MediaType::JPEG);
            self.stream()?
                .log(format!("world/camera/{name}"), &image)
                .map_err(err)?;
        }
        if let Some(est) = &record.result.joints_in_world {
            self.log_skeleton("estimate", est, CLASS_ESTIMATE)?;
        }
        if let Some(truth) = record.truth {
            self.log_skeleton("truth", truth, CLASS_TRUTH)?;
        }
        if let Some(particles) = record.particles {
            let step = particles.len().div_ceil(MAX_PARTICLES_DRAWN).max(1);
            let mut cloud: Vec<[f32; 3]> = Vec::new();
            for state in particles.states.iter().step_by(step) {
                let state: &BodyState = state;
                cloud.extend(points(
                    &record.model.forward_kinematics(state).joints_in_world,
                ));
            }
            self.stream()?
                .log(
                    "world/particles",
                    &rerun::Points3D::new(cloud)
                        .with_radii([0.008f32])
                        .with_colors([rerun::Color::from_rgb(120, 160, 255)]),
                )
                .map_err(err)?;
        }
        if let Some(e) = record.error.and_then(|e| e.error_mm) {
            self.stream()?
                .log("error/mean_mm", &rerun::Scalars::new([e]))
                .map_err(err)?;
        }
        if let Some(n) = record.result.effective_sample_size {
            self.stream()?
                .log("filter/effective_sample_size", &rerun::Scalars::new([n]))
                .map_err(err)?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        if let (Some(smoothed), true) = (&summary.smoothed, self.stream.is_some()) {
            for f in &smoothed.frames {
                self.stream()?.set_time_sequence("frame", f.number);
                self.log_skeleton("smoothed", &f.joints_in_world, CLASS_SMOOTHED)?;
            }
        }
        let Some(stream) = self.stream.take() else {
            return Ok(());
        };
        stream
            .flush_blocking()
            .map_err(|e| rerun_error("recording", e))?;
        drop(stream);
        match self.file.take() {
            Some(staging) => staging.commit_file(),
            None => Ok(()),
        }
    }
}

impl Drop for RerunLogger {
    fn drop(&mut self) {
        // The stream closes its file before the staging folder is removed.
        drop(self.stream.take());
        drop(self.file.take());
    }
}
