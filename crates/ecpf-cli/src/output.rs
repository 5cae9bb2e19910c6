//! What a run leaves for people: the summary with stable field names (`--json`,
//! `summary.json`) and the results folder of `ecpf run --out DIR`.
//!
//! # The results folder
//!
//! | file | contents |
//! | --- | --- |
//! | `joints.csv` | `frame,time_s,joint,x_mm,y_mm,z_mm,std_mm`: each estimated joint in the world frame (mm, z up) and its posterior standard deviation over the particles (mm); frames without an estimate have no rows |
//! | `pose.csv` | `frame,time_s` and the 25 state values named as in [`ecpf_core::DOF_NAMES`] (m and rad) |
//! | `errors.csv` | `frame,time_s,error_mm,reprojection_px_<camera>...,confidence,observed,initialized,exemplar_error_mm,root_aligned_error_mm,pelvis_depth_error_mm,exemplar_pelvis_depth_error_mm,effective_sample_size`: `exemplar_error_mm` is the 3D error of the frame's exemplar estimate alone (the joints of EC-PF's `x̂_matched`, before the filter); the next two split the error into the posture (pelvises made to coincide) and the pelvis's signed error along camera 0's line of sight (positive: too far), see [`ecpf::metrics`]; the next is that signed error of the exemplar estimate's pelvis; the last is the particle weights' effective sample size after the frame's update ([`ecpf_vision::FrameResult::effective_sample_size`]); empty cells where there is no ground truth or estimate |
//! | `summary.json` | the [`RunReport`]: identical for identical inputs, seed and threads |
//! | `timing.json` | wall-clock figures (fps, seconds per stage), which vary run to run |
//! | `motion.bvh` | the tracked motion ([`ecpf::bvh_writer`]), from the first estimated frame |
//! | `error.png` | the per-frame error plot ([`crate::plot`]), when the take has ground truth |
//! | `overlay/NNNNNN.png` | with `--overlay`: camera 0's frame with the silhouette the tracker used (its outline, cyan), the estimate (green) and the truth (red) drawn on it |
//! | `smoothed/` | with `ecpf run --smooth SECONDS`: the offline-smoothed trajectory ([`ecpf::run::SmoothedRun`]) as `joints.csv` and `pose.csv` (as above, without `std_mm`), `errors.csv` (`frame,time_s,error_mm,root_aligned_error_mm,pelvis_depth_error_mm`) and `motion.bvh`; `error.png` then plots it too |
//!
//! The folder is written under a temporary name beside `DIR` and renamed when complete, also
//! after Ctrl-C (it then holds the frames done).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use ecpf_core::{BodyModel, BodyState, Camera, DOF_NAMES, JOINT_COUNT, Joint, Pt2, lift::BONES};
use image::{GrayImage, Rgb, RgbImage};
use serde::Serialize;

use crate::plot::{Series, write_error_plot};
use ecpf::atomic::{AtomicFile, Staging, stage_dir};
use ecpf::bvh_writer::{bvh_hierarchy, bvh_motion_header, bvh_motion_line};
use ecpf::metrics::ErrorSummary;
use ecpf::run::{FrameRecord, FrameSink, RunSummary, SmoothedRun};
use ecpf::source::{Joints, SequenceInfo};
use ecpf::{Error, Result};

/// What was run, for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunDescription {
    /// `ecpf`, `pf` or `apf`.
    pub filter: String,
    /// The take's name.
    pub sequence: String,
    /// The cameras used, as indices into the take's cameras.
    pub cameras: Vec<usize>,
    /// Particles.
    pub particles: usize,
    /// Annealing layers (APF only; 1 otherwise).
    pub layers: usize,
    /// The filter's seed.
    pub seed: u64,
    /// `auto` or `gt`.
    pub init: String,
    /// The parts of the exemplar estimate taken from the ground truth (`ecpf run --oracle`,
    /// a diagnosis, see [`ecpf::run::parse_oracle`]); absent from the JSON without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub oracle: Option<String>,
    /// The keypoint file the run is scored against in 2D (`ecpf run --keypoints`); absent from
    /// the JSON without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keypoints_file: Option<String>,
    /// Where the body's measurements come from: `sequence` (the take's `body`), `frames`
    /// (EC-PF on a take without one: Table 2's proportions at the stature read from the
    /// frames) or `table2` (a baseline on a take without one).
    pub body: String,
}

/// The summary of a run, with the field names `--json` and `summary.json` promise. Nothing in
/// it depends on timing, so identical runs give identical reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// What was run (its fields appear at the top level of the JSON).
    #[serde(flatten)]
    pub run: RunDescription,
    /// Frames tracked.
    pub frames: usize,
    /// Frames with an estimate.
    pub estimated_frames: usize,
    /// Frames without ground truth (left out of the error figures).
    pub skipped_frames: usize,
    /// The filter's error figures (their fields appear at the top level of the JSON).
    #[serde(flatten)]
    pub error: ErrorFigures,
    /// Frames without an observation the filter could use.
    pub unobserved_frames: Vec<i64>,
    /// Frames where the track was (re-)initialised.
    pub initialized_frames: Vec<i64>,
    /// Frames not (re-)initialised where a joint moved more than 0.5 m a frame from the last
    /// estimate
    /// ([`ecpf::run::RunSummary::jumps`]).
    pub jump_frames: Vec<i64>,
    /// The 2D distances of camera 0's projections to the keypoint file's joints
    /// ([`ecpf::keypoints`]); absent from the JSON without `--keypoints`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keypoints: Option<ecpf::keypoints::KeypointSummary>,
    /// Likelihood evaluations per frame.
    pub likelihood_evaluations_per_frame: f64,
    /// The particle weights' effective sample size after each frame's update, averaged over
    /// the frames a filter ran on (`null` when none).
    pub mean_effective_sample_size: Option<f64>,
    /// Whether the run was stopped early (Ctrl-C).
    pub interrupted: bool,
    /// The stature of the body the estimate is a state of at the end of the run, m
    /// ([`ecpf::run::RunSummary::stature_m`]: read from the frames by EC-PF on a take without
    /// `body`).
    pub stature_m: Option<f64>,
    /// The figures of the offline-smoothed trajectory (`ecpf run --smooth`); absent from the
    /// JSON without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smoothed: Option<SmoothedReport>,
}

/// The error figures of a trajectory, with the names the JSON promises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorFigures {
    /// Mean 3D joint error, mm (`null` without ground truth).
    pub mean_error_mm: Option<f64>,
    /// Median error, mm.
    pub median_error_mm: Option<f64>,
    /// 90th percentile, mm.
    pub p90_error_mm: Option<f64>,
    /// Largest error, mm.
    pub max_error_mm: Option<f64>,
    /// Share of evaluated frames under 100 mm.
    pub share_under_100mm: Option<f64>,
    /// Mean error with the pelvises made to coincide (the posture alone), mm.
    pub root_aligned_mean_error_mm: Option<f64>,
    /// Mean absolute error of the pelvis along camera 0's line of sight, mm.
    pub pelvis_depth_mean_abs_error_mm: Option<f64>,
}

impl From<&ErrorSummary> for ErrorFigures {
    fn from(e: &ErrorSummary) -> Self {
        Self {
            mean_error_mm: e.mean_mm,
            median_error_mm: e.median_mm,
            p90_error_mm: e.p90_mm,
            max_error_mm: e.max_mm,
            share_under_100mm: e.share_under_100mm,
            root_aligned_mean_error_mm: e.root_aligned_mean_mm,
            pelvis_depth_mean_abs_error_mm: e.pelvis_depth_mean_abs_mm,
        }
    }
}

/// The offline-smoothed trajectory's part of the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SmoothedReport {
    /// The kernel's standard deviation, s.
    pub sigma_s: f64,
    /// Its error figures.
    #[serde(flatten)]
    pub error: ErrorFigures,
}

impl RunReport {
    /// The report of `summary` for the run `description`.
    pub fn new(description: &RunDescription, summary: &RunSummary) -> Self {
        let e = &summary.error;
        Self {
            run: description.clone(),
            frames: summary.frames,
            estimated_frames: summary.estimated,
            skipped_frames: e.skipped,
            error: ErrorFigures::from(e),
            unobserved_frames: summary.unobserved.clone(),
            initialized_frames: summary.initialized.clone(),
            jump_frames: summary.jumps.clone(),
            keypoints: summary.keypoints,
            likelihood_evaluations_per_frame: summary.evaluations_per_frame,
            mean_effective_sample_size: summary.mean_effective_sample_size,
            interrupted: summary.interrupted,
            stature_m: summary.stature_m,
            smoothed: summary.smoothed.as_ref().map(|s| SmoothedReport {
                sigma_s: s.sigma_s,
                error: ErrorFigures::from(&s.error),
            }),
        }
    }
}

/// Wall-clock figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Timing {
    /// Frames per second over the whole run (decoding included).
    pub fps: f64,
    /// Frames per second of the tracker alone (observations, exemplar estimate, particles).
    /// Decoding and silhouettes run beside it on the reader thread, so this is what the run
    /// would reach were they free, and `fps` is lower only where they take longer.
    pub tracking_fps: f64,
    /// Seconds per stage.
    pub seconds: ecpf::run::StageTimes,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
}

impl Timing {
    /// The timing of `summary` over `wall_s` seconds.
    pub fn new(summary: &RunSummary, wall_s: f64) -> Self {
        let t = &summary.times;
        let frames = summary.frames as f64;
        Self {
            fps: frames / wall_s.max(1e-9),
            tracking_fps: frames / t.track_s.max(1e-9),
            seconds: *t,
            wall_s,
        }
    }
}

/// The `--json` object: the report and the timing in one object.
pub fn report_json(report: &RunReport, timing: &Timing) -> serde_json::Value {
    let mut value = serde_json::to_value(report).unwrap_or_default();
    if let (Some(map), Ok(serde_json::Value::Object(t))) =
        (value.as_object_mut(), serde_json::to_value(timing))
    {
        map.extend(t);
    }
    value
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A number for a CSV cell: shortest round-trip form, empty for `None`.
fn cell(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map_or_else(String::new, |v| format!("{v}"))
}

/// The header of `joints.csv`.
const JOINTS_HEADER: &str = "frame,time_s,joint,x_mm,y_mm,z_mm,std_mm\n";

/// The header of `pose.csv`.
fn pose_header() -> String {
    format!("frame,time_s,{}\n", DOF_NAMES.join(","))
}

/// Starts `joints.csv` and `pose.csv` in `dir`, headers written.
fn start_joints_and_pose(dir: &Path) -> Result<(AtomicFile, AtomicFile)> {
    let mut joints = AtomicFile::create(&dir.join("joints.csv"), true)?;
    joints.write_all(JOINTS_HEADER.as_bytes())?;
    let mut pose = AtomicFile::create(&dir.join("pose.csv"), true)?;
    pose.write_all(pose_header().as_bytes())?;
    Ok((joints, pose))
}

/// The `joints.csv` rows of frame `n` at `t` s: every joint in mm, with its spread when known.
fn joints_rows(n: i64, t: f64, joints: &Joints, std_mm: Option<&[f64; JOINT_COUNT]>) -> String {
    let mut text = String::with_capacity(15 * 64);
    for joint in Joint::ALL {
        let p = joints[joint.index()] * 1000.0;
        let std = std_mm.map(|s| s[joint.index()]);
        text.push_str(&format!(
            "{n},{t},{},{},{},{},{}\n",
            joint.name(),
            p.x,
            p.y,
            p.z,
            cell(std)
        ));
    }
    text
}

/// The `pose.csv` row of frame `n` at `t` s.
fn pose_row(n: i64, t: f64, state: &BodyState) -> String {
    let values: Vec<String> = state.iter().map(|v| format!("{v}")).collect();
    format!("{n},{t},{}\n", values.join(","))
}

/// Starts the BVH file `path` of `model`: the hierarchy and the motion header for `frames`
/// frames `frame_time_s` apart; the motion lines follow.
fn start_bvh(
    path: &Path,
    model: &BodyModel,
    frames: usize,
    frame_time_s: f64,
) -> Result<AtomicFile> {
    let mut bvh = AtomicFile::create(path, true)?;
    bvh.write_all(bvh_hierarchy(model).as_bytes())?;
    bvh.write_all(bvh_motion_header(frames, frame_time_s).as_bytes())?;
    Ok(bvh)
}

/// The files written frame by frame.
struct StreamedFiles {
    joints: AtomicFile,
    pose: AtomicFile,
    errors: AtomicFile,
    /// The BVH's motion lines, prefixed with the header at the end.
    bvh_frames: AtomicFile,
}

/// The results folder's subfolder of the offline-smoothed trajectory.
pub const SMOOTHED_DIR: &str = "smoothed";

/// Name of the BVH motion lines while the run goes.
const BVH_FRAMES_FILE: &str = ".motion-frames.txt";

/// The sink behind `--out DIR`: streams the CSV files and the BVH frames while the run goes,
/// writes the summary, the BVH and the plot at [`FrameSink::finish`], then renames the folder
/// into place.
pub struct ResultsWriter {
    dest: PathBuf,
    /// The staging folder's path (see [`ecpf::atomic`]).
    tmp: PathBuf,
    /// The staging folder, until it is moved into place; dropped, it is removed.
    staging: Option<Staging>,
    force: bool,
    description: RunDescription,
    model: BodyModel,
    overlay_camera: Option<Camera>,
    files: Option<StreamedFiles>,
    bvh_count: usize,
    frame_time_s: f64,
    last_number: Option<i64>,
    min_step: Option<i64>,
    timing: Option<Timing>,
    finished: bool,
}

impl ResultsWriter {
    /// Starts the results folder `dest` (refused when it exists and is not empty, unless
    /// `force`) for a run of `description` on `info` with `model`. With `overlay`, camera 0's
    /// frames are drawn too.
    pub fn create(
        dest: &Path,
        force: bool,
        description: RunDescription,
        info: &SequenceInfo,
        model: BodyModel,
        overlay: bool,
    ) -> Result<Self> {
        let staging = stage_dir(dest, force, "run")?;
        let tmp = staging.path().to_path_buf();
        let open = |name: &str| AtomicFile::create(&tmp.join(name), true);
        let (joints, pose) = start_joints_and_pose(&tmp)?;
        let mut errors = open("errors.csv")?;
        let camera_columns: Vec<String> = description
            .cameras
            .iter()
            .map(|&c| format!("reprojection_px_{}", info.cameras[c].name()))
            .collect();
        errors.write_all(
            format!(
                "frame,time_s,error_mm,{},confidence,observed,initialized,exemplar_error_mm,\
                 root_aligned_error_mm,pelvis_depth_error_mm,exemplar_pelvis_depth_error_mm,\
                 effective_sample_size\n",
                camera_columns.join(",")
            )
            .as_bytes(),
        )?;
        let bvh_frames = open(BVH_FRAMES_FILE)?;
        let overlay_camera = description
            .cameras
            .first()
            .filter(|_| overlay)
            .map(|&c| info.cameras[c].clone());
        if overlay_camera.is_some() {
            std::fs::create_dir_all(tmp.join("overlay")).map_err(io(&tmp))?;
        }
        Ok(Self {
            dest: dest.to_path_buf(),
            tmp,
            staging: Some(staging),
            force,
            description,
            model,
            overlay_camera,
            files: Some(StreamedFiles {
                joints,
                pose,
                errors,
                bvh_frames,
            }),
            bvh_count: 0,
            frame_time_s: 1.0 / info.fps,
            last_number: None,
            min_step: None,
            timing: None,
            finished: false,
        })
    }

    /// Sets the timing written to `timing.json` at [`FrameSink::finish`].
    pub fn set_timing(&mut self, timing: Timing) {
        self.timing = Some(timing);
    }

    /// The folder the results end up in.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    fn write_overlay(&self, record: &FrameRecord<'_>, camera: &Camera) -> Result<()> {
        let Some(view) = record.frame.views.first() else {
            return Ok(());
        };
        let mut image = view.image.to_rgb8();
        if let Some(mask) = record.silhouettes.and_then(|s| s.first()) {
            draw_outline(&mut image, mask, OUTLINE_COLOUR);
        }
        if let Some(truth) = record.truth {
            draw_skeleton(&mut image, camera, truth, Rgb([230, 40, 40]));
        }
        if let Some(est) = &record.result.joints_in_world {
            draw_skeleton(&mut image, camera, est, Rgb([40, 220, 60]));
        }
        let path = self
            .tmp
            .join("overlay")
            .join(format!("{:06}.png", record.number));
        image.save(&path).map_err(|e| Error::Image {
            path,
            message: format!("cannot write the overlay: {e}"),
        })
    }

    /// The folder `smoothed/`: the offline-smoothed trajectory's joints, pose, errors and BVH.
    fn write_smoothed(&self, smoothed: &SmoothedRun, bvh_frame_time_s: f64) -> Result<()> {
        let dir = self.tmp.join(SMOOTHED_DIR);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let (mut joints, mut pose) = start_joints_and_pose(&dir)?;
        let mut errors = AtomicFile::create(&dir.join("errors.csv"), true)?;
        errors.write_all(b"frame,time_s,error_mm,root_aligned_error_mm,pelvis_depth_error_mm\n")?;
        let mut bvh = start_bvh(
            &dir.join("motion.bvh"),
            &self.model,
            smoothed.frames.len(),
            bvh_frame_time_s,
        )?;
        for (f, e) in smoothed.frames.iter().zip(&smoothed.per_frame) {
            let (n, t) = (f.number, f.time_s);
            joints.write_all(joints_rows(n, t, &f.joints_in_world, None).as_bytes())?;
            pose.write_all(pose_row(n, t, &f.state).as_bytes())?;
            errors.write_all(
                format!(
                    "{n},{t},{},{},{}\n",
                    cell(e.error_mm),
                    cell(e.root_aligned_error_mm),
                    cell(e.pelvis_depth_error_mm)
                )
                .as_bytes(),
            )?;
            bvh.write_all(bvh_motion_line(&self.model, &f.state).as_bytes())?;
            bvh.write_all(b"\n")?;
        }
        for file in [joints, pose, errors, bvh] {
            file.commit()?;
        }
        Ok(())
    }

    fn finish_inner(&mut self, summary: &RunSummary) -> Result<()> {
        let report = RunReport::new(&self.description, summary);
        let text = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
        ecpf::atomic::write_file(&self.tmp.join("summary.json"), text.as_bytes())?;
        if let Some(timing) = &self.timing {
            let text = serde_json::to_string_pretty(timing).unwrap_or_default() + "\n";
            ecpf::atomic::write_file(&self.tmp.join("timing.json"), text.as_bytes())?;
        }
        if let Some(files) = self.files.take() {
            files.joints.commit()?;
            files.pose.commit()?;
            files.errors.commit()?;
            files.bvh_frames.commit()?;
        }
        // motion.bvh: the hierarchy, the header now that the count is known, then the frames.
        let frames_path = self.tmp.join(BVH_FRAMES_FILE);
        let step = self.min_step.unwrap_or(1).max(1) as f64;
        let bvh_frame_time_s = step * self.frame_time_s;
        let mut bvh = start_bvh(
            &self.tmp.join("motion.bvh"),
            &self.model,
            self.bvh_count,
            bvh_frame_time_s,
        )?;
        let reader = BufReader::new(std::fs::File::open(&frames_path).map_err(io(&frames_path))?);
        for line in reader.lines() {
            let line = line.map_err(io(&frames_path))?;
            bvh.write_all(line.as_bytes())?;
            bvh.write_all(b"\n")?;
        }
        bvh.commit()?;
        std::fs::remove_file(&frames_path).map_err(io(&frames_path))?;
        if let Some(smoothed) = &summary.smoothed {
            self.write_smoothed(smoothed, bvh_frame_time_s)?;
        }
        if summary.error.evaluated > 0 {
            let mut series = vec![Series {
                label: self.description.filter.clone(),
                points: summary
                    .per_frame
                    .iter()
                    .map(|f| (f.frame, f.error_mm))
                    .collect(),
            }];
            if let Some(smoothed) = &summary.smoothed {
                series.push(Series {
                    label: format!("{}, smoothed", self.description.filter),
                    points: smoothed
                        .per_frame
                        .iter()
                        .map(|f| (f.frame, f.error_mm))
                        .collect(),
                });
            }
            write_error_plot(
                &self.tmp.join("error.png"),
                &format!(
                    "{} on {}: mean joint error per frame",
                    self.description.filter, self.description.sequence
                ),
                &series,
            )?;
        }
        match self.staging.take() {
            Some(staging) => staging.commit_dir(self.force),
            None => Ok(()),
        }
    }
}

impl FrameSink for ResultsWriter {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        let Some(files) = self.files.as_mut() else {
            return Err(Error::Io {
                path: self.dest.clone(),
                source: std::io::Error::other("the results were already finished"),
            });
        };
        let r = record.result;
        let n = record.number;
        let t = record.time_s;
        if let Some(last) = self.last_number {
            let step = n - last;
            self.min_step = Some(self.min_step.map_or(step, |s| s.min(step)));
        }
        self.last_number = Some(n);
        if let Some(joints) = &r.joints_in_world {
            let rows = joints_rows(n, t, joints, r.joint_std_mm.as_ref());
            files.joints.write_all(rows.as_bytes())?;
        }
        if let Some(state) = &r.estimate {
            files.pose.write_all(pose_row(n, t, state).as_bytes())?;
            let line = bvh_motion_line(&self.model, state);
            files.bvh_frames.write_all(line.as_bytes())?;
            files.bvh_frames.write_all(b"\n")?;
            self.bvh_count += 1;
        }
        let error = record.error;
        let reprojection: Vec<String> = (0..self.description.cameras.len())
            .map(|k| cell(error.and_then(|e| e.reprojection_px.get(k).copied().flatten())))
            .collect();
        // The exemplar estimate alone: its error, and its pelvis's along camera 0's line of
        // sight (the filter follows the exemplar's distance by `translation_trust`).
        let (exemplar_error_mm, exemplar_depth_error_mm) =
            match (record.exemplar_joints, record.truth) {
                (Some(joints), Some(truth)) => (
                    Some(ecpf::metrics::joint_error_mm(joints, truth)),
                    record.rig.first().and_then(|camera| {
                        ecpf::metrics::pelvis_depth_error_mm(camera, joints, truth)
                    }),
                ),
                _ => (None, None),
            };
        files.errors.write_all(
            format!(
                "{n},{t},{},{},{},{},{},{},{},{},{},{}\n",
                cell(error.and_then(|e| e.error_mm)),
                reprojection.join(","),
                r.confidence,
                u8::from(r.observed),
                u8::from(r.initialized),
                cell(exemplar_error_mm),
                cell(error.and_then(|e| e.root_aligned_error_mm)),
                cell(error.and_then(|e| e.pelvis_depth_error_mm)),
                cell(exemplar_depth_error_mm),
                cell(r.effective_sample_size),
            )
            .as_bytes(),
        )?;
        if let Some(camera) = self.overlay_camera.clone() {
            self.write_overlay(record, &camera)?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let result = self.finish_inner(summary);
        if result.is_err() {
            // Nothing half-written is left: the staging folder goes with everything in it.
            self.files = None;
            self.staging = None;
        }
        result
    }
}

/// The colour of the silhouette's outline in the overlay (cyan).
pub const OUTLINE_COLOUR: Rgb<u8> = Rgb([0, 200, 230]);

/// Paints `colour` on the pixels of `mask`'s foreground (> 0) that touch the background or the
/// image border (4-neighbours): the silhouette's outline. A mask of another size than `image`
/// is left out.
pub fn draw_outline(image: &mut RgbImage, mask: &GrayImage, colour: Rgb<u8>) {
    if image.dimensions() != mask.dimensions() {
        return;
    }
    let (w, h) = mask.dimensions();
    let fg = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < i64::from(w)
            && y < i64::from(h)
            && mask.get_pixel(x as u32, y as u32)[0] > 0
    };
    for y in 0..h {
        for x in 0..w {
            let (xi, yi) = (i64::from(x), i64::from(y));
            if fg(xi, yi) && !(fg(xi - 1, yi) && fg(xi + 1, yi) && fg(xi, yi - 1) && fg(xi, yi + 1))
            {
                image.put_pixel(x, y, colour);
            }
        }
    }
}

/// Projects `joints` with `camera` and draws the bones of [`BONES`] in `colour`.
pub fn draw_skeleton(image: &mut RgbImage, camera: &Camera, joints: &Joints, colour: Rgb<u8>) {
    let pixels: Vec<Option<Pt2>> = joints.iter().map(|p| camera.project(p)).collect();
    for (a, b) in BONES {
        if let (Some(pa), Some(pb)) = (pixels[a.index()], pixels[b.index()]) {
            for d in [-1.0f32, 0.0, 1.0] {
                imageproc::drawing::draw_line_segment_mut(
                    image,
                    (pa.x as f32 + d, pa.y as f32),
                    (pb.x as f32 + d, pb.y as f32),
                    colour,
                );
            }
        }
    }
    for p in pixels.iter().flatten() {
        imageproc::drawing::draw_filled_circle_mut(
            image,
            (p.x.round() as i32, p.y.round() as i32),
            3,
            colour,
        );
    }
}
