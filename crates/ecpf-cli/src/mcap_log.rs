//! `--mcap FILE`: the run as an MCAP file that Foxglove and the official MCAP readers open.
//!
//! Every channel is JSON-encoded with a JSON schema. Log and publish times are the frame's time
//! since the take's first frame, ns.
//!
//! | topic | schema | per frame |
//! | --- | --- | --- |
//! | `/ecpf/estimate` | `ecpf.Estimate` | the 15 joints (world, m, z up) with their posterior std (mm), the 25 state values, the exemplar confidence, whether the frame was observed, the particle weights' effective sample size |
//! | `/ecpf/ground_truth` | `ecpf.Joints` | the 15 true joints, where the take has them |
//! | `/ecpf/error` | `ecpf.Error` | the mean joint error (mm), its posture part (pelvises aligned, mm) and the pelvis's signed error along camera 0's line of sight (mm), and the reprojection error per camera (px) |
//! | `/camera/<name>/image` | `foxglove.CompressedImage` | the camera's frame as JPEG, for each tracked camera |
//! | `/ecpf/smoothed` | `ecpf.Smoothed` | with `--smooth`: the offline-smoothed joints and state of every estimated frame, written when the run is over |
//!
//! The file is written under a temporary name and renamed when [`FrameSink::finish`] has
//! written the summary (also after Ctrl-C); a run that fails leaves nothing.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use ecpf_core::{DOF_NAMES, Joint};
use mcap::records::MessageHeader;
use serde_json::json;

use ecpf::run::{FrameRecord, FrameSink, RunSummary};
use ecpf::source::{Joints, SequenceInfo};
use ecpf::{Error, Result};

/// The topics, in the order their channels are added.
pub const TOPIC_ESTIMATE: &str = "/ecpf/estimate";
/// Ground truth topic.
pub const TOPIC_GROUND_TRUTH: &str = "/ecpf/ground_truth";
/// Error topic.
pub const TOPIC_ERROR: &str = "/ecpf/error";
/// Offline-smoothed trajectory topic (`--smooth`).
pub const TOPIC_SMOOTHED: &str = "/ecpf/smoothed";

/// The image topic of a camera.
pub fn image_topic(camera_name: &str) -> String {
    format!("/camera/{camera_name}/image")
}

const COMPRESSED_IMAGE_SCHEMA: &str = r#"{"title":"foxglove.CompressedImage","description":"A compressed image","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of image"},"frame_id":{"type":"string","description":"Frame of reference for the image. The origin of the frame is the optical center of the camera. +x points to the right in the image, +y points down, and +z points into the plane of the image."},"data":{"type":"string","contentEncoding":"base64","description":"Compressed image data"},"format":{"type":"string","description":"Image format: jpeg, png or webp"}}}"#;

fn joints_schema(title: &str, with_std: bool) -> serde_json::Value {
    let mut joint = json!({
        "type": "object",
        "properties": {
            "name": {"type": "string"},
            "x": {"type": "number", "description": "world x, m"},
            "y": {"type": "number", "description": "world y, m"},
            "z": {"type": "number", "description": "world z (up), m"}
        }
    });
    if with_std {
        joint["properties"]["std_mm"] =
            json!({"type": "number", "description": "posterior standard deviation, mm"});
    }
    json!({
        "title": title,
        "type": "object",
        "properties": {
            "frame": {"type": "integer"},
            "time_s": {"type": "number"},
            "joints": {"type": "array", "items": joint}
        }
    })
}

/// A joints schema with the 25 state values as `pose`.
fn pose_schema(title: &str, with_std: bool) -> serde_json::Value {
    let mut schema = joints_schema(title, with_std);
    let pose: serde_json::Map<String, serde_json::Value> = DOF_NAMES
        .iter()
        .map(|n| ((*n).to_string(), json!({"type": "number"})))
        .collect();
    schema["properties"]["pose"] = json!({"type": "object", "description": "the 25 state values, m and rad", "properties": pose});
    schema
}

/// The 25 state values, named.
fn pose_json(state: &ecpf_core::BodyState) -> serde_json::Value {
    serde_json::Value::Object(
        DOF_NAMES
            .iter()
            .zip(state.iter())
            .map(|(n, v)| ((*n).to_string(), json!(v)))
            .collect(),
    )
}

fn estimate_schema() -> serde_json::Value {
    let mut schema = pose_schema("ecpf.Estimate", true);
    let props = &mut schema["properties"];
    props["confidence"] =
        json!({"type": "number", "description": "exemplar-match confidence in [0, 1]"});
    props["observed"] = json!({"type": "boolean"});
    props["initialized"] = json!({"type": "boolean"});
    props["effective_sample_size"] = json!({
        "type": ["number", "null"],
        "description": "effective sample size 1/sum(w^2) of the particle weights after the frame's update"
    });
    schema
}

fn error_schema() -> serde_json::Value {
    json!({
        "title": "ecpf.Error",
        "type": "object",
        "properties": {
            "frame": {"type": "integer"},
            "time_s": {"type": "number"},
            "error_mm": {"type": "number", "description": "mean 3D joint error, mm"},
            "root_aligned_error_mm": {"type": "number", "description": "mean 3D joint error with the pelvises made to coincide, mm"},
            "pelvis_depth_error_mm": {"type": "number", "description": "signed pelvis error along camera 0's line of sight, mm (positive: too far)"},
            "reprojection_px": {"type": "object", "description": "mean 2D error per camera, px"}
        }
    })
}

fn joints_json(joints: &Joints, std_mm: Option<&[f64; 15]>) -> serde_json::Value {
    serde_json::Value::Array(
        Joint::ALL
            .iter()
            .map(|j| {
                let p = joints[j.index()];
                let mut v = json!({"name": j.name(), "x": p.x, "y": p.y, "z": p.z});
                if let Some(s) = std_mm {
                    v["std_mm"] = json!(s[j.index()]);
                }
                v
            })
            .collect(),
    )
}

/// The MCAP sink.
pub struct McapWriter {
    dest: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// The staging folder of the file being written ([`ecpf::atomic`]); dropped, it is removed.
    staging: Option<ecpf::atomic::Staging>,
    estimate: u16,
    truth: u16,
    error: u16,
    images: Vec<(usize, u16, String)>,
    camera_names: Vec<String>,
    sequence: u32,
}

/// A frame's log and publish time: its time since the take's first frame, ns.
fn log_time_ns(time_s: f64) -> u64 {
    (time_s.max(0.0) * 1e9).round() as u64
}

fn mcap_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("MCAP: {e}")),
    }
}

impl McapWriter {
    /// Starts `dest` (refused when it exists, unless `force`) for the cameras `cameras` of
    /// `info`.
    pub fn create(
        dest: &Path,
        force: bool,
        info: &SequenceInfo,
        cameras: &[usize],
    ) -> Result<Self> {
        ecpf::atomic::check_target_file(dest, force)?;
        let staging = ecpf::atomic::Staging::beside(dest)?;
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(staging.file_path())
            .map_err(|source| Error::Io {
                path: dest.to_path_buf(),
                source,
            })?;
        let err = |e: mcap::McapError| mcap_error(dest, e);
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("ecpf ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let mut channel = |name: &str, schema: &[u8], topic: &str| -> Result<u16> {
            let schema_id = writer.add_schema(name, "jsonschema", schema).map_err(err)?;
            writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(err)
        };
        let estimate = channel(
            "ecpf.Estimate",
            estimate_schema().to_string().as_bytes(),
            TOPIC_ESTIMATE,
        )?;
        let truth = channel(
            "ecpf.Joints",
            joints_schema("ecpf.Joints", false).to_string().as_bytes(),
            TOPIC_GROUND_TRUTH,
        )?;
        let error = channel(
            "ecpf.Error",
            error_schema().to_string().as_bytes(),
            TOPIC_ERROR,
        )?;
        let mut images = Vec::new();
        for &c in cameras {
            let name = info.cameras[c].name().to_string();
            let id = channel(
                "foxglove.CompressedImage",
                COMPRESSED_IMAGE_SCHEMA.as_bytes(),
                &image_topic(&name),
            )?;
            images.push((c, id, name));
        }
        Ok(Self {
            dest: dest.to_path_buf(),
            writer: Some(writer),
            staging: Some(staging),
            estimate,
            truth,
            error,
            images,
            camera_names: cameras
                .iter()
                .map(|&c| info.cameras[c].name().to_string())
                .collect(),
            sequence: 0,
        })
    }

    fn write(&mut self, channel_id: u16, time_ns: u64, data: &[u8]) -> Result<()> {
        let dest = self.dest.clone();
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| mcap_error(&dest, "the file was already finished"))?;
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: time_ns,
                    publish_time: time_ns,
                },
                data,
            )
            .map_err(|e| mcap_error(&dest, e))?;
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }
}

impl FrameSink for McapWriter {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        let time_ns = log_time_ns(record.time_s);
        let r = record.result;
        let base = json!({"frame": record.number, "time_s": record.time_s});
        if let (Some(joints), Some(state)) = (&r.joints_in_world, &r.estimate) {
            let mut msg = base.clone();
            msg["joints"] = joints_json(joints, r.joint_std_mm.as_ref());
            msg["pose"] = pose_json(state);
            msg["confidence"] = json!(r.confidence);
            msg["observed"] = json!(r.observed);
            msg["initialized"] = json!(r.initialized);
            msg["effective_sample_size"] = json!(r.effective_sample_size);
            self.write(self.estimate, time_ns, msg.to_string().as_bytes())?;
        }
        if let Some(truth) = record.truth {
            let mut msg = base.clone();
            msg["joints"] = joints_json(truth, None);
            self.write(self.truth, time_ns, msg.to_string().as_bytes())?;
        }
        if let Some(e) = record.error {
            let mut msg = base.clone();
            msg["error_mm"] = json!(e.error_mm);
            msg["root_aligned_error_mm"] = json!(e.root_aligned_error_mm);
            msg["pelvis_depth_error_mm"] = json!(e.pelvis_depth_error_mm);
            msg["reprojection_px"] = serde_json::Value::Object(
                self.camera_names
                    .iter()
                    .zip(&e.reprojection_px)
                    .map(|(n, v)| (n.clone(), json!(v)))
                    .collect(),
            );
            self.write(self.error, time_ns, msg.to_string().as_bytes())?;
        }
        for k in 0..self.images.len() {
            let (_, id, name) = self.images[k].clone();
            let jpeg = record.jpeg(k)?;
            let msg = json!({
                "timestamp": {"sec": time_ns / 1_000_000_000, "nsec": time_ns % 1_000_000_000},
                "frame_id": name,
                "format": "jpeg",
                "data": base64::engine::general_purpose::STANDARD.encode(jpeg),
            });
            self.write(id, time_ns, msg.to_string().as_bytes())?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        if let (Some(smoothed), Some(writer)) = (&summary.smoothed, self.writer.as_mut()) {
            let dest = self.dest.clone();
            let err = |e: mcap::McapError| mcap_error(&dest, e);
            let schema = pose_schema("ecpf.Smoothed", false).to_string();
            let schema_id = writer
                .add_schema("ecpf.Smoothed", "jsonschema", schema.as_bytes())
                .map_err(err)?;
            let channel = writer
                .add_channel(schema_id, TOPIC_SMOOTHED, "json", &BTreeMap::new())
                .map_err(err)?;
            for f in &smoothed.frames {
                let msg = json!({
                    "frame": f.number,
                    "time_s": f.time_s,
                    "joints": joints_json(&f.joints_in_world, None),
                    "pose": pose_json(&f.state),
                });
                self.write(channel, log_time_ns(f.time_s), msg.to_string().as_bytes())?;
            }
        }
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        let dest = self.dest.clone();
        let result = (|| {
            writer.finish().map_err(|e| mcap_error(&dest, e))?;
            let file = writer
                .into_inner()
                .into_inner()
                .map_err(|e| mcap_error(&dest, e.into_error()))?;
            file.sync_all().map_err(|e| mcap_error(&dest, e))?;
            drop(file);
            match self.staging.take() {
                Some(staging) => staging.commit_file(),
                None => Ok(()),
            }
        })();
        // On an error the staging folder goes with the half-written file.
        self.staging = None;
        result
    }
}
