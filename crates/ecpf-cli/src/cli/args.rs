//! The command line: every subcommand's flags, as clap parses them.

use std::path::PathBuf;

use super::failure::BadInput;
use anyhow::bail;
use clap::{Args, Subcommand};
use ecpf::Error;
use ecpf::frames::{FrameSelection, parse_range};

/// The paper's frame manipulations, with the same meaning for every take.
#[derive(Args, Debug, Default)]
pub(super) struct SelectionArgs {
    /// Keep only source frames A..B (inclusive).
    #[arg(long, value_name = "A..B")]
    pub(super) frames: Option<String>,
    /// Delete source frames A..B (inclusive; §5.1.1: `--frames 1..200 --drop 154..178`).
    #[arg(long, value_name = "A..B")]
    pub(super) drop: Vec<String>,
    /// Keep every K-th frame (§5.1.2: K = 4 turns 60 Hz into 15 Hz).
    #[arg(long, value_name = "K")]
    pub(super) every: Option<u32>,
}

impl SelectionArgs {
    pub(super) fn selection(&self) -> Result<FrameSelection, Error> {
        Ok(FrameSelection {
            frames: self
                .frames
                .as_deref()
                .map(|t| parse_range("--frames", t))
                .transpose()?,
            drop: self
                .drop
                .iter()
                .map(|t| parse_range("--drop", t))
                .collect::<Result<_, _>>()?,
            every: self.every,
        })
    }
}

#[derive(Args, Debug)]
pub(super) struct SynthArgs {
    /// Built-in take: walk, jog, turn or stopgo.
    #[arg(long, default_value = "walk", conflicts_with = "bvh")]
    pub(super) seq: String,
    /// Render this BVH motion instead of a built-in take.
    #[arg(long, value_name = "FILE")]
    pub(super) bvh: Option<PathBuf>,
    /// Output frame rate for a BVH take, Hz; it must divide the file's rate (120 Hz CMU: 60,
    /// 40, 30, ...). Default: the file's rate.
    #[arg(long, requires = "bvh")]
    pub(super) fps: Option<f64>,
    /// Metres per BVH unit (detected when omitted).
    #[arg(long, requires = "bvh")]
    pub(super) bvh_scale: Option<f64>,
    /// The BVH's up axis: x, y, z, -x, -y or -z (detected when omitted).
    #[arg(long, requires = "bvh")]
    pub(super) bvh_up: Option<String>,
    /// Explicit joint mapping for a BVH skeleton, `ours=theirs,...`.
    #[arg(long, requires = "bvh")]
    pub(super) bvh_map: Option<String>,
    /// Seed of the take (subject, path, colours, noise).
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// Leave the precomputed foreground masks out of the folder.
    #[arg(long)]
    pub(super) no_masks: bool,
    /// Output folder.
    #[arg(long)]
    pub(super) out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    pub(super) force: bool,
    #[command(flatten)]
    pub(super) selection: SelectionArgs,
}

/// The offline smoothing's standard deviation when `--smooth` is given without one, s: the
/// best of 0.05–0.2 s on the nine held-apart built-in takes (README, "Offline smoothing").
pub(super) const SMOOTH_DEFAULT_S: &str = "0.1";

/// The offline smoothing of `run` and `compare`.
#[derive(Args, Debug)]
pub(super) struct SmoothingArgs {
    /// Offline: also smooth each estimated trajectory over time with a zero-phase Gaussian of
    /// this standard deviation in seconds once the run is over, and report it beside the
    /// filter's own, which is unchanged (`run`: also written to DIR/smoothed/; `compare`: a
    /// row per filter).
    #[arg(
        long,
        value_name = "SECONDS",
        num_args = 0..=1,
        default_missing_value = SMOOTH_DEFAULT_S,
        allow_negative_numbers = true
    )]
    pub(super) smooth: Option<f64>,
}

impl SmoothingArgs {
    /// The standard deviation, s, refused unless finite and ≥ 0.
    pub(super) fn sigma_s(&self) -> anyhow::Result<Option<f64>> {
        match self.smooth {
            Some(s) if !(s.is_finite() && s >= 0.0) => bail!(BadInput(anyhow::anyhow!(
                "--smooth {s}: expected a standard deviation in seconds ≥ 0, e.g. {SMOOTH_DEFAULT_S}"
            ))),
            s => Ok(s),
        }
    }
}

/// Where a run's frames come from, and the tracker's settings (shared by `run` and
/// `compare`).
#[derive(Args, Debug)]
pub(super) struct TakeArgs {
    /// Built-in take: walk, jog, turn or stopgo.
    #[arg(long, default_value = "walk", conflicts_with = "input")]
    pub(super) seq: String,
    /// Track this sequence folder instead of a built-in take.
    #[arg(long, value_name = "DIR")]
    pub(super) input: Option<PathBuf>,
    /// Seed of the built-in take.
    #[arg(long, default_value_t = 1)]
    pub(super) take_seed: u64,
    /// Seed of the filter [default: 0, or the config's].
    #[arg(long)]
    pub(super) seed: Option<u64>,
    /// Initialisation: auto (initial_pose, else the exemplar estimate) or gt.
    #[arg(long, default_value = "auto", value_parser = ["auto", "gt"])]
    pub(super) init: String,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub(super) threads: usize,
    /// Exemplar set file (default: the built-in set, built and cached on first use).
    #[arg(long, value_name = "FILE")]
    pub(super) exemplars: Option<PathBuf>,
    /// A TOML file of tuning parameters (`ecpf config` prints every one with its default);
    /// flags given on the command line override it.
    #[arg(long, value_name = "FILE")]
    pub(super) config: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub(super) struct RunArgs {
    #[command(flatten)]
    pub(super) take: TakeArgs,
    /// The filter: ecpf, pf or apf [default: ecpf, or the config's].
    #[arg(long, value_parser = ["ecpf", "pf", "apf"])]
    pub(super) filter: Option<String>,
    /// Particles [default: 500, or the config's].
    #[arg(long)]
    pub(super) particles: Option<usize>,
    /// Annealing layers (APF) [default: 5, or the config's].
    #[arg(long)]
    pub(super) layers: Option<usize>,
    /// Cameras: 0, all, or a list like 0,2 (camera 0 is the monocular camera).
    #[arg(long, default_value = "0")]
    pub(super) cameras: String,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the results folder (joints.csv, pose.csv, errors.csv, summary.json,
    /// motion.bvh, error.png).
    #[arg(long, value_name = "DIR")]
    pub(super) out: Option<PathBuf>,
    /// Also draw the estimate on camera 0's frames into DIR/overlay/.
    #[arg(long, requires = "out")]
    pub(super) overlay: bool,
    /// Write an MCAP file (Foxglove) of the estimate, ground truth, error and frames.
    #[arg(long, value_name = "FILE")]
    pub(super) mcap: Option<PathBuf>,
    /// Write a Rerun recording (.rrd).
    #[arg(long, value_name = "FILE")]
    pub(super) rrd: Option<PathBuf>,
    /// Stream to a Rerun viewer started from `rerun` on the PATH.
    #[arg(long)]
    pub(super) spawn: bool,
    /// Stream to a running Rerun viewer.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub(super) connect: Option<String>,
    #[command(flatten)]
    pub(super) smoothing: SmoothingArgs,
    /// Diagnosis only: take these parts of EC-PF's per-frame exemplar estimate from the
    /// ground truth (all, or a list of depth, position, orientation, joints, and candidate:
    /// the candidate nearest the truth) to measure what they cost; the figures are ceilings,
    /// not results.
    #[arg(long, value_name = "PARTS")]
    pub(super) oracle: Option<String>,
    /// Score camera 0's 2D joints against this keypoint CSV (frame,joint,x_px,y_px[,visibility]:
    /// another method's joints on footage without 3D ground truth)
    #[arg(long, value_name = "FILE")]
    pub(super) keypoints: Option<PathBuf>,
    /// Leave out keypoints less visible than this (with --keypoints)
    #[arg(long, value_name = "V", default_value_t = 0.5)]
    pub(super) keypoint_visibility: f64,
    /// Replace existing outputs.
    #[arg(long)]
    pub(super) force: bool,
    /// No progress bar.
    #[arg(long)]
    pub(super) quiet: bool,
    #[command(flatten)]
    pub(super) selection: SelectionArgs,
}

#[derive(Args, Debug)]
pub(super) struct CompareArgs {
    #[command(flatten)]
    pub(super) take: TakeArgs,
    /// Likelihood evaluations per frame for every filter: EC-PF and PF run this many
    /// particles, APF this many divided by its layers.
    #[arg(long, default_value_t = 500)]
    pub(super) evaluations: usize,
    /// Annealing layers of the APF.
    #[arg(long, default_value_t = 5)]
    pub(super) layers: usize,
    /// The frames deleted in the drop condition (§5.1.1).
    #[arg(long, default_value = "154..178", value_name = "A..B")]
    pub(super) drop: String,
    /// K of the low-frame-rate condition (§5.1.2).
    #[arg(long, default_value_t = 4)]
    pub(super) every: u32,
    /// Keep only source frames A..B in every condition.
    #[arg(long, value_name = "A..B")]
    pub(super) frames: Option<String>,
    /// Leave the multi-camera APF out.
    #[arg(long)]
    pub(super) no_multi_camera: bool,
    #[command(flatten)]
    pub(super) smoothing: SmoothingArgs,
    /// Print the results as JSON on stdout.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the table (table.md, table.json), the per-frame errors (errors.csv) and one error
    /// plot per condition with every filter.
    #[arg(long, value_name = "DIR")]
    pub(super) out: Option<PathBuf>,
    /// Replace an existing output folder.
    #[arg(long)]
    pub(super) force: bool,
}

#[derive(Subcommand, Debug)]
pub(super) enum ExemplarsCommand {
    /// Build an exemplar set from the training motions and save it.
    Build(BuildArgs),
    /// Describe an exemplar set file.
    Info {
        /// The file.
        file: PathBuf,
    },
}

#[derive(Args, Debug)]
pub(super) struct EdgesArgs {
    /// Input image (PNG or JPEG; converted to gray).
    pub(super) input: PathBuf,
    /// Output PNG (255 = edge).
    pub(super) output: PathBuf,
    /// Low hysteresis threshold (gradient magnitude of the 3x3 Sobel, 0..255 scale).
    #[arg(long, default_value_t = 50.0)]
    pub(super) low: f32,
    /// High hysteresis threshold.
    #[arg(long, default_value_t = 150.0)]
    pub(super) high: f32,
    /// Use the L2 gradient magnitude instead of L1.
    #[arg(long)]
    pub(super) l2: bool,
    /// Gaussian pre-smoothing sigma in pixels; 0 means none.
    #[arg(long, default_value_t = 1.4)]
    pub(super) sigma: f32,
    /// Replace an existing output file.
    #[arg(long)]
    pub(super) force: bool,
}

#[derive(Args, Debug)]
pub(super) struct EvalArgs {
    /// Only these takes (comma-separated names; default: all).
    #[arg(long, value_name = "NAMES")]
    pub(super) takes: Option<String>,
    /// Only EC-PF, started from the truth with the body given (a quick look).
    #[arg(long)]
    pub(super) quick: bool,
    /// Only these filters' conditions (comma-separated: ecpf, pf, apf; default: all). With
    /// `--quick`, only `ecpf` is allowed.
    #[arg(long, value_name = "NAMES", value_delimiter = ',', value_parser = ["ecpf", "pf", "apf"])]
    pub(super) filters: Option<Vec<String>>,
    /// Where the takes' folders are written once and read from [default: the cache folder's
    /// `eval/`].
    #[arg(long, value_name = "DIR")]
    pub(super) work: Option<PathBuf>,
    /// Exemplar set file (default: the built-in set).
    #[arg(long, value_name = "FILE")]
    pub(super) exemplars: Option<PathBuf>,
    /// A TOML file of tuning parameters.
    #[arg(long, value_name = "FILE")]
    pub(super) config: Option<PathBuf>,
    /// Print the rows as JSON on stdout.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the table (table.md, table.json) into this folder.
    #[arg(long, value_name = "DIR")]
    pub(super) out: Option<PathBuf>,
    /// Replace an existing output folder.
    #[arg(long)]
    pub(super) force: bool,
}

/// `ecpf exemplars build`: every setting defaults to the built-in set's.
#[derive(Args, Debug)]
pub(super) struct BuildArgs {
    /// Output file.
    #[arg(long)]
    pub(super) out: PathBuf,
    /// Replace an existing file.
    #[arg(long)]
    pub(super) force: bool,
    /// Exemplars kept.
    #[arg(long)]
    pub(super) target: Option<usize>,
    /// Headings of the subject relative to the camera, evenly spaced.
    #[arg(long)]
    pub(super) headings: Option<usize>,
    /// Camera elevations above the pelvis, degrees, comma-separated (e.g. 5,15,25).
    #[arg(long, value_name = "DEGREES", value_delimiter = ',')]
    pub(super) elevations: Option<Vec<f64>>,
    /// Camera distances from the pelvis, m, comma-separated.
    #[arg(long, value_name = "METRES", value_delimiter = ',')]
    pub(super) distances: Option<Vec<f64>>,
    /// Poses taken evenly over each built-in training take (and at least as many from each
    /// motion capture take).
    #[arg(long)]
    pub(super) frames_per_motion: Option<usize>,
    /// Poses a second taken from each motion capture take.
    #[arg(long)]
    pub(super) cmu_poses_per_second: Option<f64>,
    /// Poses sampled within the joint limits (raised arms, crouches, lunges, hops).
    #[arg(long)]
    pub(super) sampled: Option<usize>,
    /// Share of the training weight given to motion other than walking (0 to 1).
    #[arg(long)]
    pub(super) other_share: Option<f64>,
    /// Weight of the joints' depth offsets against their image offsets when views are
    /// compared.
    #[arg(long)]
    pub(super) depth_weight: Option<f64>,
    /// Most passes of Voronoi iteration after the k-medoids++ start.
    #[arg(long)]
    pub(super) refine_passes: Option<usize>,
}

impl BuildArgs {
    /// The build's parameters: the built-in set's, with what the flags give.
    pub(super) fn params(&self) -> ecpf::exemplars::BuildParams {
        let mut p = ecpf::exemplars::BuildParams::default();
        let t = &mut p.training;
        t.frames_per_motion = self.frames_per_motion.unwrap_or(t.frames_per_motion);
        t.cmu_poses_per_second = self.cmu_poses_per_second.unwrap_or(t.cmu_poses_per_second);
        t.sampled = self.sampled.unwrap_or(t.sampled);
        t.other_share = self.other_share.unwrap_or(t.other_share);
        p.target = self.target.unwrap_or(p.target);
        p.headings = self.headings.unwrap_or(p.headings);
        p.depth_weight = self.depth_weight.unwrap_or(p.depth_weight);
        p.refine_passes = self.refine_passes.unwrap_or(p.refine_passes);
        if let Some(e) = &self.elevations {
            p.elevations_deg = e.clone();
        }
        if let Some(d) = &self.distances {
            p.distances_m = d.clone();
        }
        p
    }
}
