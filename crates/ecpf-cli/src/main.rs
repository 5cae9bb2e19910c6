//! `ecpf`: track full 3D body motion from calibrated cameras with EC-PF.
//!
//! Exit codes: 0 on success, 2 on bad input (arguments, files), 1 on other failures.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};
use ecpf::bvh::{Axis, Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_states, frame_step_for};
use ecpf::frames::{FrameSelection, parse_range};
use ecpf::run::{
    FrameRecord, FrameSink, InitMode, NullSink, RunOptions, RunSummary, SinkSet, run_tracker,
};
use ecpf::sequence::{WriteOptions, write_sequence};
use ecpf::{Error, FrameSource, synth};
use ecpf_cli::config::ConfigFile;
use ecpf_cli::mcap_log::McapWriter;
use ecpf_cli::output::{
    ErrorFigures, ResultsWriter, RunDescription, RunReport, Timing, report_json,
};
use ecpf_cli::plot::{Series, write_error_plot};
use ecpf_core::BodyModel;
use ecpf_vision::{
    CannyParams, EdgeScratch, ExemplarMatcher, ExemplarSet, FilterKind, Tracker, TrackerConfig,
    canny_into,
};

#[derive(Parser, Debug)]
#[command(
    name = "ecpf",
    version,
    about = "3D human motion tracking with the exemplar-based conditional particle filter"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Track a person through a built-in take or a sequence folder and report the error.
    Run(RunArgs),
    /// Run EC-PF, PF and APF under the paper's conditions (normal, drop, every 4) and print
    /// the table of errors.
    Compare(CompareArgs),
    /// Print every tuning parameter with its default value, as TOML for `run --config`.
    Config,
    /// Build or inspect exemplar sets.
    #[command(subcommand)]
    Exemplars(ExemplarsCommand),
    /// Render a built-in synthetic take or a BVH motion into a sequence folder.
    Synth(SynthArgs),
    /// Write the Canny-like edge map of an image (to tune thresholds on your footage).
    Edges(EdgesArgs),
}

/// The paper's frame manipulations, with the same meaning for every take.
#[derive(Args, Debug, Default)]
struct SelectionArgs {
    /// Keep only source frames A..B (inclusive).
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    /// Delete source frames A..B (inclusive; §5.1.1: `--frames 1..200 --drop 154..178`).
    #[arg(long, value_name = "A..B")]
    drop: Vec<String>,
    /// Keep every K-th frame (§5.1.2: K = 4 turns 60 Hz into 15 Hz).
    #[arg(long, value_name = "K")]
    every: Option<u32>,
}

impl SelectionArgs {
    fn selection(&self) -> Result<FrameSelection, Error> {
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
struct SynthArgs {
    /// Built-in take: walk, jog, turn or stopgo.
    #[arg(long, default_value = "walk", conflicts_with = "bvh")]
    seq: String,
    /// Render this BVH motion instead of a built-in take.
    #[arg(long, value_name = "FILE")]
    bvh: Option<PathBuf>,
    /// Output frame rate for a BVH take, Hz; it must divide the file's rate (120 Hz CMU: 60,
    /// 40, 30, ...). Default: the file's rate.
    #[arg(long, requires = "bvh")]
    fps: Option<f64>,
    /// Metres per BVH unit (detected when omitted).
    #[arg(long, requires = "bvh")]
    bvh_scale: Option<f64>,
    /// The BVH's up axis: x, y, z, -x, -y or -z (detected when omitted).
    #[arg(long, requires = "bvh")]
    bvh_up: Option<String>,
    /// Explicit joint mapping for a BVH skeleton, `ours=theirs,...`.
    #[arg(long, requires = "bvh")]
    bvh_map: Option<String>,
    /// Seed of the take (subject, path, colours, noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Leave the precomputed foreground masks out of the folder.
    #[arg(long)]
    no_masks: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    selection: SelectionArgs,
}

/// The offline smoothing's standard deviation when `--smooth` is given without one, s: the
/// best of 0.05–0.2 s on the nine held-apart built-in takes (README, "Offline smoothing").
const SMOOTH_DEFAULT_S: &str = "0.1";

/// The offline smoothing of `run` and `compare`.
#[derive(Args, Debug)]
struct SmoothingArgs {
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
    smooth: Option<f64>,
}

impl SmoothingArgs {
    /// The standard deviation, s, refused unless finite and ≥ 0.
    fn sigma_s(&self) -> anyhow::Result<Option<f64>> {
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
struct TakeArgs {
    /// Built-in take: walk, jog, turn or stopgo.
    #[arg(long, default_value = "walk", conflicts_with = "input")]
    seq: String,
    /// Track this sequence folder instead of a built-in take.
    #[arg(long, value_name = "DIR")]
    input: Option<PathBuf>,
    /// Seed of the built-in take.
    #[arg(long, default_value_t = 1)]
    take_seed: u64,
    /// Seed of the filter [default: 0, or the config's].
    #[arg(long)]
    seed: Option<u64>,
    /// Initialisation: auto (initial_pose, else the exemplar estimate) or gt.
    #[arg(long, default_value = "auto", value_parser = ["auto", "gt"])]
    init: String,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Exemplar set file (default: the built-in set, built and cached on first use).
    #[arg(long, value_name = "FILE")]
    exemplars: Option<PathBuf>,
    /// A TOML file of tuning parameters (`ecpf config` prints every one with its default);
    /// flags given on the command line override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    take: TakeArgs,
    /// The filter: ecpf, pf or apf [default: ecpf, or the config's].
    #[arg(long, value_parser = ["ecpf", "pf", "apf"])]
    filter: Option<String>,
    /// Particles [default: 500, or the config's].
    #[arg(long)]
    particles: Option<usize>,
    /// Annealing layers (APF) [default: 5, or the config's].
    #[arg(long)]
    layers: Option<usize>,
    /// Cameras: 0, all, or a list like 0,2 (camera 0 is the monocular camera).
    #[arg(long, default_value = "0")]
    cameras: String,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the results folder (joints.csv, pose.csv, errors.csv, summary.json,
    /// motion.bvh, error.png).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Also draw the estimate on camera 0's frames into DIR/overlay/.
    #[arg(long, requires = "out")]
    overlay: bool,
    /// Write an MCAP file (Foxglove) of the estimate, ground truth, error and frames.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Write a Rerun recording (.rrd).
    #[arg(long, value_name = "FILE")]
    rrd: Option<PathBuf>,
    /// Stream to a Rerun viewer started from `rerun` on the PATH.
    #[arg(long)]
    spawn: bool,
    /// Stream to a running Rerun viewer.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    connect: Option<String>,
    #[command(flatten)]
    smoothing: SmoothingArgs,
    /// Diagnosis only: take these parts of EC-PF's per-frame exemplar estimate from the
    /// ground truth (all, or a list of depth, position, orientation, joints, and candidate:
    /// the candidate nearest the truth) to measure what they cost; the figures are ceilings,
    /// not results.
    #[arg(long, value_name = "PARTS")]
    oracle: Option<String>,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    selection: SelectionArgs,
}

#[derive(Args, Debug)]
struct CompareArgs {
    #[command(flatten)]
    take: TakeArgs,
    /// Likelihood evaluations per frame for every filter: EC-PF and PF run this many
    /// particles, APF this many divided by its layers.
    #[arg(long, default_value_t = 500)]
    evaluations: usize,
    /// Annealing layers of the APF.
    #[arg(long, default_value_t = 5)]
    layers: usize,
    /// The frames deleted in the drop condition (§5.1.1).
    #[arg(long, default_value = "154..178", value_name = "A..B")]
    drop: String,
    /// K of the low-frame-rate condition (§5.1.2).
    #[arg(long, default_value_t = 4)]
    every: u32,
    /// Keep only source frames A..B in every condition.
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    /// Leave the multi-camera APF out.
    #[arg(long)]
    no_multi_camera: bool,
    #[command(flatten)]
    smoothing: SmoothingArgs,
    /// Print the results as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Write the table (table.md, table.json), the per-frame errors (errors.csv) and one error
    /// plot per condition with every filter.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
}

#[derive(Subcommand, Debug)]
enum ExemplarsCommand {
    /// Build an exemplar set from the training motions and save it.
    Build {
        /// Output file.
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing file.
        #[arg(long)]
        force: bool,
        /// Exemplars kept after pruning [default: the built-in set's].
        #[arg(long)]
        target: Option<usize>,
        /// Headings of the subject relative to the camera, evenly spaced [default: the
        /// built-in set's].
        #[arg(long)]
        headings: Option<usize>,
        /// Poses sampled evenly over each training take [default: the built-in set's].
        #[arg(long)]
        frames_per_motion: Option<usize>,
        /// Weight of the joints' depth offsets against their image offsets when views are
        /// compared [default: the built-in set's].
        #[arg(long)]
        depth_weight: Option<f64>,
        /// Passes of Voronoi iteration after the farthest-point choice [default: the
        /// built-in set's].
        #[arg(long)]
        refine_passes: Option<usize>,
    },
    /// Describe an exemplar set file.
    Info {
        /// The file.
        file: PathBuf,
    },
}

#[derive(Args, Debug)]
struct EdgesArgs {
    /// Input image (PNG or JPEG; converted to gray).
    input: PathBuf,
    /// Output PNG (255 = edge).
    output: PathBuf,
    /// Low hysteresis threshold (gradient magnitude of the 3x3 Sobel, 0..255 scale).
    #[arg(long, default_value_t = 50.0)]
    low: f32,
    /// High hysteresis threshold.
    #[arg(long, default_value_t = 150.0)]
    high: f32,
    /// Use the L2 gradient magnitude instead of L1.
    #[arg(long)]
    l2: bool,
    /// Gaussian pre-smoothing sigma in pixels; 0 means none.
    #[arg(long, default_value_t = 1.4)]
    sigma: f32,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
}

/// An error caused by the user's input: exit code 2.
#[derive(Debug)]
struct BadInput(anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&error_chain(&self.0))
    }
}

impl std::error::Error for BadInput {}

fn bad(e: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.into()))
}

fn synth_command(args: &SynthArgs) -> anyhow::Result<()> {
    exit_on_interrupt();
    let selection = args.selection.selection().map_err(bad)?;
    if let Some(bvh) = &args.bvh {
        check_apart(("--out", &args.out), &[("--bvh", bvh.clone())])?;
    }
    let mut take = match &args.bvh {
        None => synth::builtin(&args.seq, args.seed).map_err(bad)?,
        Some(path) => {
            let bvh = Bvh::load(path).map_err(bad)?;
            let up_axis = args
                .bvh_up
                .as_deref()
                .map(|t| {
                    t.parse::<Axis>()
                        .map_err(|e| bad(anyhow::anyhow!("--bvh-up: {e}")))
                })
                .transpose()?;
            let import = BvhImport {
                scale_m_per_unit: args.bvh_scale,
                up_axis,
            };
            let map = match &args.bvh_map {
                Some(text) => JointMap::parse(text).map_err(bad)?,
                None => JointMap::generic(),
            };
            let shape = body_shape_from_bvh(&bvh, &import, &map).map_err(bad)?;
            let model = BodyModel::new(shape)
                .with_context(|| format!("{}: the measured body", path.display()))
                .map_err(bad)?;
            let states = bvh_states(&bvh, &import, &map, &model).map_err(bad)?;
            let source_fps = bvh.fps();
            let fps = args.fps.unwrap_or(source_fps);
            let step = frame_step_for(source_fps, fps).map_err(bad)?;
            let states: Vec<_> = states.into_iter().step_by(step).collect();
            let name = path
                .file_stem()
                .map_or_else(|| "bvh".to_string(), |s| s.to_string_lossy().into_owned());
            synth::from_states(&name, source_fps / step as f64, states, shape, args.seed)
                .map_err(bad)?
        }
    };
    take = take.with_masks(!args.no_masks);
    let info = take.info().clone();
    let frames = selection
        .apply(info.frame_start, info.frame_count)
        .map_err(|e| bad(flag_terms(e)))?;
    write_sequence(
        &mut take,
        &frames,
        &args.out,
        &WriteOptions { force: args.force },
    )
    .map_err(|e| match &e {
        // A failure to write (disk full, permissions) is not the input's fault; an output
        // folder that already exists is.
        Error::Io { source, .. } if source.kind() != std::io::ErrorKind::AlreadyExists => {
            anyhow::Error::new(e)
        }
        _ => bad(e),
    })?;
    println!(
        "wrote {} frames of `{}` ({} cameras) to {}",
        frames.len(),
        info.name,
        info.cameras.len(),
        args.out.display()
    );
    Ok(())
}

fn parse_cameras(text: &str, count: usize) -> anyhow::Result<Vec<usize>> {
    if text == "all" {
        return Ok((0..count).collect());
    }
    let mut out = Vec::new();
    for part in text.split(',') {
        let c: usize = part.trim().parse().map_err(|_| {
            bad(anyhow::anyhow!(
                "--cameras `{text}`: expected 0, all or a list like 0,2"
            ))
        })?;
        if c >= count {
            bail!(BadInput(anyhow::anyhow!(
                "--cameras: camera {c} does not exist (the take has {count})"
            )));
        }
        if !out.contains(&c) {
            out.push(c);
        }
    }
    if out.is_empty() {
        bail!(BadInput(anyhow::anyhow!("--cameras: no camera given")));
    }
    Ok(out)
}

/// Whether the first Ctrl-C stops the work and exits at once (work with no partial result to
/// keep, such as writing a sequence folder) rather than asking it to finish.
static EXIT_ON_FIRST_STOP: AtomicBool = AtomicBool::new(false);

/// The Ctrl-C flag: the first Ctrl-C (or SIGTERM) asks the run to stop after the current
/// frame and finish its files (or the exemplar build to stop); a second one removes every
/// output not yet complete and exits at once. Installed before any output exists.
fn stop_flag() -> &'static AtomicBool {
    static STOP: OnceLock<&'static AtomicBool> = OnceLock::new();
    STOP.get_or_init(|| {
        let flag: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
        let result = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) || EXIT_ON_FIRST_STOP.load(Ordering::SeqCst) {
                // The outputs not yet complete go, and no new one starts, before the exit.
                let _closed = ecpf::atomic::remove_staged();
                eprintln!("\nstopped; the outputs not yet complete were removed");
                std::process::exit(130);
            }
            eprintln!("\nstopping; the outputs keep the frames done (Ctrl-C again to quit now)");
        });
        if let Err(e) = result {
            eprintln!("warning: Ctrl-C will not finish the outputs cleanly: {e}");
        }
        flag
    })
}

/// Ctrl-C stops the work at once, leaving nothing half-written (see [`stop_flag`]).
fn exit_on_interrupt() {
    EXIT_ON_FIRST_STOP.store(true, Ordering::SeqCst);
    let _ = stop_flag();
}

/// The take, its tracker settings and exemplars: what `run` and `compare` share.
struct Setup {
    source: Box<dyn FrameSource>,
    info: ecpf::SequenceInfo,
    config: ConfigFile,
    init: InitMode,
}

impl Setup {
    fn open(take: &TakeArgs) -> anyhow::Result<Self> {
        if take.threads > 0 {
            rayon::ThreadPoolBuilder::new()
                .num_threads(take.threads)
                .build_global()
                .context("--threads: cannot start the thread pool")?;
        }
        let mut config = match &take.config {
            Some(path) => ConfigFile::load(path).map_err(bad)?,
            None => ConfigFile::default(),
        };
        if let Some(seed) = take.seed {
            config.tracker.particles.seed = seed;
        }
        let source: Box<dyn FrameSource> = match &take.input {
            Some(dir) => Box::new(ecpf::sequence::Sequence::open(dir).map_err(bad)?),
            None => Box::new(synth::builtin(&take.seq, take.take_seed).map_err(bad)?),
        };
        let info = source.info().clone();
        let init = if take.init == "gt" {
            InitMode::GroundTruth
        } else {
            InitMode::Auto
        };
        Ok(Self {
            source,
            info,
            config,
            init,
        })
    }

    /// Whether a run of `filter` needs exemplars: EC-PF always, the baselines only to start
    /// a take that gives no initial pose.
    fn needs_exemplars(&self, filter: FilterKind) -> bool {
        filter == FilterKind::Ecpf
            || (self.init == InitMode::Auto && self.info.initial_pose.is_none())
    }

    fn tracker(
        &self,
        tracker_config: &TrackerConfig,
        cameras: &[usize],
        exemplars: Option<&Arc<ExemplarSet>>,
    ) -> anyhow::Result<Tracker> {
        tracker_config.validate().map_err(bad)?;
        let matcher = exemplars
            .map(|set| ExemplarMatcher::new(Arc::clone(set), self.config.matching))
            .transpose()
            .map_err(bad)?;
        let model = BodyModel::new(self.info.body).map_err(bad)?;
        let rig: Vec<_> = cameras
            .iter()
            .map(|&c| self.info.cameras[c].clone())
            .collect();
        Tracker::new(tracker_config.clone(), model, rig, matcher).map_err(bad)
    }
}

fn load_exemplars(path: Option<&Path>, quiet: bool) -> anyhow::Result<Arc<ExemplarSet>> {
    use ecpf::exemplars::{BuildParams, CacheStatus, build_exemplar_set, cached_exemplar_set};
    if let Some(path) = path {
        return Ok(Arc::new(
            ecpf::exemplars::load_exemplar_set(path).map_err(bad)?,
        ));
    }
    let params = BuildParams::default();
    let reporter = WorkProgress::new(stop_flag(), quiet);
    let started = std::time::Instant::now();
    let dir = default_cache_dir();
    let (set, status) = match &dir {
        Some(dir) => {
            let path = dir.join(ecpf::exemplars::cache_file_name(&params));
            if !quiet && !path.exists() {
                eprintln!(
                    "building the default exemplar set (first use, about half a minute; it is \
                     cached for later runs in {})",
                    path.display()
                );
            }
            cached_exemplar_set(dir, &params, &reporter)?
        }
        None => {
            if !quiet {
                eprintln!(
                    "building the default exemplar set (about half a minute; set \
                     ECPF_CACHE_DIR to keep it for later runs)"
                );
            }
            let (set, _) = build_exemplar_set(&params, &reporter)?;
            (
                set,
                CacheStatus::BuiltUncached("no cache folder".to_string()),
            )
        }
    };
    reporter.done();
    if !quiet {
        let took = started.elapsed().as_secs_f64();
        match &status {
            CacheStatus::Loaded(_) => {}
            CacheStatus::Built(path) => {
                eprintln!(
                    "built {} exemplars in {took:.1} s, cached in {}",
                    set.len(),
                    path.display()
                );
            }
            CacheStatus::Rebuilt { path, reason } => eprintln!(
                "rebuilt the cached exemplar set {} in {took:.1} s: the old file could not be trusted ({reason})",
                path.display()
            ),
            CacheStatus::BuiltUncached(why) if dir.is_some() => {
                eprintln!("note: the exemplar set was built but not cached ({why})");
            }
            CacheStatus::BuiltUncached(_) => {}
        }
    }
    Ok(Arc::new(set))
}

/// The per-user cache folder of exemplar sets: `$ECPF_CACHE_DIR`, else `$XDG_CACHE_HOME/ecpf`
/// (an absolute path only, as the XDG specification asks), else `$HOME/.cache/ecpf`; `None`
/// when none is set.
fn default_cache_dir() -> Option<PathBuf> {
    let non_empty = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    non_empty("ECPF_CACHE_DIR")
        .or_else(|| {
            non_empty("XDG_CACHE_HOME")
                .filter(|p| p.is_absolute())
                .map(|p| p.join("ecpf"))
        })
        .or_else(|| non_empty("HOME").map(|h| h.join(".cache/ecpf")))
}

/// Whether `e` is the library's [`Error::Interrupted`] (a stop request, Ctrl-C).
fn is_interrupted(e: &anyhow::Error) -> bool {
    e.chain()
        .any(|c| matches!(c.downcast_ref::<Error>(), Some(Error::Interrupted)))
}

/// Output errors: an output that exists, or a bad output path, is the user's input; a failure
/// to write (disk full) is not.
fn output_error(e: Error) -> anyhow::Error {
    match &e {
        Error::Io { source, .. }
            if !matches!(
                source.kind(),
                std::io::ErrorKind::AlreadyExists
                    | std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidInput
                    | std::io::ErrorKind::NotADirectory
                    | std::io::ErrorKind::IsADirectory
                    | std::io::ErrorKind::ReadOnlyFilesystem
            ) =>
        {
            anyhow::Error::new(e)
        }
        _ => bad(e),
    }
}

/// How often plain progress lines are printed when stderr is not a terminal, s.
const PROGRESS_LINE_EVERY_S: f64 = 5.0;

/// The run's progress on stderr: a bar with frame, fps and the running error on a terminal;
/// otherwise a line after the first frame and then every [`PROGRESS_LINE_EVERY_S`].
struct RunProgress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: usize,
    start: std::time::Instant,
    last_line: Option<std::time::Instant>,
    error_sum: f64,
    error_count: usize,
}

impl RunProgress {
    fn new(frames: usize, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = indicatif::ProgressBar::new(frames as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:32} {pos}/{len} frames  {msg}  [{elapsed_precise}, {eta} left]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        if bar.is_none() {
            eprintln!("tracking {frames} frames");
        }
        Self {
            bar,
            total: frames,
            done: 0,
            start: std::time::Instant::now(),
            last_line: None,
            error_sum: 0.0,
            error_count: 0,
        }
    }
}

impl FrameSink for RunProgress {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        if let Some(e) = record.error.and_then(|e| e.error_mm) {
            self.error_sum += e;
            self.error_count += 1;
        }
        if self.done == 0 {
            // The clock starts with the first frame, after the exemplars have loaded.
            self.start = std::time::Instant::now();
        }
        self.done += 1;
        let fps = (self.done - 1) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let error = if self.error_count > 0 {
            format!(
                ", mean error {:.0} mm",
                self.error_sum / self.error_count as f64
            )
        } else {
            String::new()
        };
        match &self.bar {
            Some(bar) => {
                bar.set_message(format!("frame {}  {fps:.1} fps{error}", record.number));
                bar.inc(1);
            }
            None => {
                let due = self
                    .last_line
                    .is_none_or(|t| t.elapsed().as_secs_f64() >= PROGRESS_LINE_EVERY_S);
                if due {
                    let left = if self.done > 1 {
                        let left_s = (self.total - self.done) as f64 / fps.max(1e-9);
                        format!(", about {left_s:.0} s left")
                    } else {
                        String::new()
                    };
                    eprintln!(
                        "frame {} ({} of {}){}{error}{left}",
                        record.number,
                        self.done,
                        self.total,
                        if self.done > 1 {
                            format!(", {fps:.1} frames/s")
                        } else {
                            String::new()
                        }
                    );
                    self.last_line = Some(std::time::Instant::now());
                }
            }
        }
        Ok(())
    }

    fn finish(&mut self, _summary: &RunSummary) -> ecpf::Result<()> {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        Ok(())
    }
}

/// Long library work (building the exemplar set) on stderr: a bar per stage on a terminal,
/// otherwise a line when a stage starts and every [`PROGRESS_LINE_EVERY_S`] with the share
/// done and about how long is left. Stops the work when Ctrl-C sets `stop`.
struct WorkProgress {
    stop: &'static AtomicBool,
    quiet: bool,
    state: std::sync::Mutex<WorkState>,
}

struct WorkState {
    bar: Option<indicatif::ProgressBar>,
    what: String,
    total: usize,
    done: usize,
    started: std::time::Instant,
    last_line: std::time::Instant,
}

impl WorkProgress {
    fn new(stop: &'static AtomicBool, quiet: bool) -> Self {
        let now = std::time::Instant::now();
        Self {
            stop,
            quiet,
            state: std::sync::Mutex::new(WorkState {
                bar: None,
                what: String::new(),
                total: 0,
                done: 0,
                started: now,
                last_line: now,
            }),
        }
    }

    fn state(&self) -> std::sync::MutexGuard<'_, WorkState> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Clears the last bar.
    fn done(&self) {
        if let Some(bar) = self.state().bar.take() {
            bar.finish_and_clear();
        }
    }
}

impl ecpf::Progress for WorkProgress {
    fn stage(&self, what: &str, total: usize) {
        if self.quiet {
            return;
        }
        let mut st = self.state();
        if let Some(bar) = st.bar.take() {
            bar.finish_and_clear();
        }
        let now = std::time::Instant::now();
        st.what = what.to_string();
        st.total = total;
        st.done = 0;
        st.started = now;
        st.last_line = now;
        if std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} {bar:32} {percent:>3} %  [{elapsed_precise}, {eta} left]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_message(what.to_string());
            st.bar = Some(bar);
        } else {
            eprintln!("  {what}");
        }
    }

    fn advance(&self, steps: usize) {
        if self.quiet {
            return;
        }
        let mut st = self.state();
        st.done += steps;
        if let Some(bar) = &st.bar {
            bar.inc(steps as u64);
            return;
        }
        if st.last_line.elapsed().as_secs_f64() >= PROGRESS_LINE_EVERY_S && st.total > 0 {
            let share = st.done as f64 / st.total as f64;
            let elapsed = st.started.elapsed().as_secs_f64();
            let left = if share > 0.0 {
                format!(", about {:.0} s left", elapsed * (1.0 - share) / share)
            } else {
                String::new()
            };
            eprintln!(
                "  {}: {:.0} % ({elapsed:.0} s{left})",
                st.what,
                100.0 * share.min(1.0)
            );
            st.last_line = std::time::Instant::now();
        }
    }

    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// The inputs of a run or comparison that no output may touch, by their flags.
fn take_inputs(take: &TakeArgs) -> Vec<(&'static str, PathBuf)> {
    let mut inputs: Vec<(&'static str, PathBuf)> = Vec::new();
    if let Some(dir) = &take.input {
        inputs.push(("--input", dir.clone()));
    }
    if let Some(file) = &take.exemplars {
        inputs.push(("--exemplars", file.clone()));
        inputs.push(("--exemplars", ecpf::exemplars::sidecar_path(file)));
    }
    if let Some(file) = &take.config {
        inputs.push(("--config", file.clone()));
    }
    inputs
}

/// Refuses an output (with its flag) that is, contains or lies inside one of `inputs`.
fn check_apart(output: (&str, &Path), inputs: &[(&'static str, PathBuf)]) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
    ecpf::atomic::check_apart(output, &inputs).map_err(output_error)
}

/// Checks before the run that every output can be written, so a bad path fails at once.
fn check_outputs(args: &RunArgs) -> anyhow::Result<()> {
    let inputs = take_inputs(&args.take);
    for (flag, path) in [
        ("--out", &args.out),
        ("--mcap", &args.mcap),
        ("--rrd", &args.rrd),
    ] {
        if let Some(path) = path {
            check_apart((flag, path), &inputs)?;
        }
    }
    if let Some(dir) = &args.out {
        ecpf::atomic::check_target_dir(dir, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(dir).map_err(output_error)?;
    }
    for file in [&args.mcap, &args.rrd].into_iter().flatten() {
        ecpf::atomic::check_target_file(file, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(file).map_err(output_error)?;
    }
    let paths: Vec<&PathBuf> = [&args.out, &args.mcap, &args.rrd]
        .into_iter()
        .flatten()
        .collect();
    for (i, a) in paths.iter().enumerate() {
        if paths[..i].contains(a) {
            bail!(BadInput(anyhow::anyhow!(
                "{} is given for two outputs",
                a.display()
            )));
        }
    }
    Ok(())
}

#[cfg(feature = "rerun")]
fn rerun_sink(
    args: &RunArgs,
    info: &ecpf::SequenceInfo,
    cameras: &[usize],
) -> anyhow::Result<Vec<Box<dyn FrameSink>>> {
    use ecpf_cli::rerun_log::{RerunLogger, RerunTarget};
    let mut targets = Vec::new();
    if let Some(path) = &args.rrd {
        targets.push(RerunTarget::File(path.clone()));
    }
    if args.spawn {
        targets.push(RerunTarget::Spawn);
    }
    if let Some(url) = &args.connect {
        targets.push(RerunTarget::Connect(url.clone()));
    }
    let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
    for target in &targets {
        sinks.push(Box::new(
            RerunLogger::create(target, args.force, info, cameras).map_err(output_error)?,
        ));
    }
    Ok(sinks)
}

#[cfg(not(feature = "rerun"))]
fn rerun_sink(
    args: &RunArgs,
    _info: &ecpf::SequenceInfo,
    _cameras: &[usize],
) -> anyhow::Result<Vec<Box<dyn FrameSink>>> {
    if args.rrd.is_some() || args.spawn || args.connect.is_some() {
        bail!(BadInput(anyhow::anyhow!(
            "--rrd, --spawn and --connect need the `rerun` feature of ecpf-cli (on by default)"
        )));
    }
    Ok(Vec::new())
}

fn run_command(args: &RunArgs) -> anyhow::Result<ExitCode> {
    // In place before any output exists.
    let stop = stop_flag();
    let mut setup = Setup::open(&args.take)?;
    let mut tracker_config = setup.config.tracker.clone();
    if let Some(filter) = &args.filter {
        tracker_config.filter = parse_filter(filter);
    }
    if let Some(n) = args.particles {
        tracker_config.particles.particles = n;
    }
    if let Some(n) = args.layers {
        tracker_config.annealing.layers = n;
    }
    if tracker_config.particles.particles == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--particles 0: at least 1 particle is needed"
        )));
    }
    if tracker_config.annealing.layers == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--layers 0: at least 1 layer is needed"
        )));
    }
    let smoothing_sigma_s = args.smoothing.sigma_s()?;
    let oracle = args
        .oracle
        .as_deref()
        .map(|value| {
            let parts = ecpf::run::parse_oracle(value).ok_or_else(|| {
                BadInput(anyhow::anyhow!(
                    "--oracle {value}: expected all, or a comma-separated list of depth, position, orientation, joints and candidate"
                ))
            })?;
            if tracker_config.filter != FilterKind::Ecpf {
                bail!(BadInput(anyhow::anyhow!(
                    "--oracle {value}: replaces parts of EC-PF's exemplar estimate, so it needs --filter ecpf (not {})",
                    tracker_config.filter.name()
                )));
            }
            if !setup.info.has_ground_truth {
                bail!(BadInput(anyhow::anyhow!(
                    "--oracle {value}: the take `{}` has no ground truth to take the exemplar estimate from",
                    setup.info.name
                )));
            }
            Ok(parts)
        })
        .transpose()?;
    let info = setup.info.clone();
    let frames = args
        .selection
        .selection()
        .map_err(bad)?
        .apply(info.frame_start, info.frame_count)
        .map_err(|e| bad(flag_terms(e)))?;
    let cameras = parse_cameras(&args.cameras, info.cameras.len())?;
    check_outputs(args)?;
    let filter = tracker_config.filter;
    let description = RunDescription {
        filter: filter.name().to_string(),
        sequence: info.name.clone(),
        cameras: cameras.clone(),
        particles: tracker_config.particles.particles,
        layers: if filter == FilterKind::Apf {
            tracker_config.annealing.layers
        } else {
            1
        },
        seed: tracker_config.particles.seed,
        init: args.take.init.clone(),
        oracle: oracle.as_ref().map(ecpf::run::oracle_name),
    };
    // The outputs exist from here on; whatever stops the run (Ctrl-C included) finishes them
    // with the frames done, none if it stops while the exemplars load.
    let mut sinks = SinkSet::new();
    let terminal = std::io::stderr().is_terminal();
    if !args.quiet {
        sinks.push(Box::new(RunProgress::new(frames.len(), terminal)));
    }
    if let Some(path) = &args.mcap {
        sinks.push(Box::new(
            McapWriter::create(path, args.force, &info, &cameras).map_err(output_error)?,
        ));
    }
    for sink in rerun_sink(args, &info, &cameras)? {
        sinks.push(sink);
    }
    // The results folder goes last: it is told the timing once the others are done.
    let mut results = match &args.out {
        Some(dir) => Some(
            ResultsWriter::create(
                dir,
                args.force,
                description.clone(),
                &info,
                BodyModel::new(info.body).map_err(bad)?,
                args.overlay,
            )
            .map_err(output_error)?,
        ),
        None => None,
    };
    let mut both = OutputsThenResults {
        sinks: &mut sinks,
        results: results.as_mut(),
        start: std::time::Instant::now(),
        quiet: args.quiet,
    };
    let exemplars = if setup.needs_exemplars(filter) {
        match load_exemplars(args.take.exemplars.as_deref(), args.quiet) {
            Ok(set) => Some(set),
            Err(e) if is_interrupted(&e) => {
                eprintln!(
                    "interrupted while the exemplar set was loading; the outputs hold no frame"
                );
                both.finish(&RunSummary::interrupted_before_start())
                    .map_err(output_error)?;
                return Ok(ExitCode::from(130));
            }
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let mut tracker = setup.tracker(&tracker_config, &cameras, exemplars.as_ref())?;
    // The speed is the run's, without the exemplar set's loading.
    let start = std::time::Instant::now();
    both.start = start;
    let summary = {
        let options = RunOptions {
            init: setup.init,
            smoothing_sigma_s,
            stop: Some(stop),
            silhouettes: setup.config.silhouettes,
            oracle,
        };
        run_tracker(
            setup.source.as_mut(),
            &frames,
            &cameras,
            &mut tracker,
            &mut both,
            &options,
        )
        .map_err(run_error)?
    };
    let timing = Timing::new(&summary, start.elapsed().as_secs_f64());
    let report = RunReport::new(&description, &summary);
    if args.json {
        println!("{}", report_json(&report, &timing));
    } else {
        print_report(&report, &timing, info.cameras.len());
        if let Some(r) = &results {
            println!("results written to {}", r.dest().display());
        }
    }
    Ok(if summary.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// The run's sinks, then the results folder, which gets the timing before it finishes.
struct OutputsThenResults<'a> {
    sinks: &'a mut SinkSet,
    results: Option<&'a mut ResultsWriter>,
    start: std::time::Instant,
    /// No line on stderr.
    quiet: bool,
}

impl FrameSink for OutputsThenResults<'_> {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        self.sinks.frame(record)?;
        if let Some(r) = self.results.as_mut() {
            r.frame(record)?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> ecpf::Result<()> {
        if !self.quiet && (self.results.is_some() || self.sinks.len() > 1) {
            eprintln!("writing the outputs");
        }
        let first = self.sinks.finish(summary);
        if let Some(r) = self.results.as_mut() {
            r.set_timing(Timing::new(summary, self.start.elapsed().as_secs_f64()));
            r.finish(summary)?;
        }
        first
    }
}

/// The library's error with what it names in its own terms (`selection.drop`, `init`) named
/// by the flag that set it (`--drop`, `--init gt`).
fn flag_terms(e: Error) -> Error {
    match e {
        Error::Argument {
            name,
            value,
            expected,
        } => {
            let (name, value) = match name {
                "selection.frames" => ("--frames", value),
                "selection.drop" => ("--drop", value),
                "selection.every" => ("--every", value),
                "init" => ("--init", "gt".to_string()),
                "oracle" => ("--oracle", value),
                other => (other, value),
            };
            Error::Argument {
                name,
                value,
                expected,
            }
        }
        other => other,
    }
}

/// A run's error: reading the take's files is the input's fault (exit 2), writing outputs is
/// judged as [`output_error`].
fn run_error(e: Error) -> anyhow::Error {
    let e = flag_terms(e);
    match &e {
        Error::Io { path, .. } if !path.exists() || path.is_dir() => bad(e),
        Error::Io { .. } => output_error(e),
        _ => bad(e),
    }
}

fn parse_filter(name: &str) -> FilterKind {
    match name {
        "pf" => FilterKind::Pf,
        "apf" => FilterKind::Apf,
        _ => FilterKind::Ecpf,
    }
}

fn print_report(report: &RunReport, timing: &Timing, take_cameras: usize) {
    let mm = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.0} mm"));
    let n = report.run.cameras.len();
    println!(
        "{} on `{}` ({n} of {take_cameras} camera{}): {} frames, {} with an estimate{}",
        report.run.filter,
        report.run.sequence,
        if take_cameras == 1 { "" } else { "s" },
        report.frames,
        report.estimated_frames,
        if report.interrupted {
            " (interrupted)"
        } else {
            ""
        }
    );
    let ess = report
        .mean_effective_sample_size
        .map_or_else(|| "n/a".to_string(), |v| format!("{v:.1}"));
    println!(
        "particles: {}{}, {:.0} likelihood evaluations a frame, effective sample size {ess} on average",
        report.run.particles,
        if report.run.layers > 1 {
            format!(" × {} layers", report.run.layers)
        } else {
            String::new()
        },
        report.likelihood_evaluations_per_frame,
    );
    if let Some(oracle) = &report.run.oracle {
        println!(
            "oracle: the exemplar estimate's {oracle} from the ground truth (a diagnosis: these figures are ceilings, not results)"
        );
    }
    if report.error.mean_error_mm.is_none() && report.skipped_frames == report.frames {
        println!("error: not scored, the take has no ground truth");
    } else {
        println!(
            "error: mean {}, median {}, max {} ({} frames without ground truth)",
            mm(report.error.mean_error_mm),
            mm(report.error.median_error_mm),
            mm(report.error.max_error_mm),
            report.skipped_frames
        );
    }
    let parts = |e: &ErrorFigures| {
        println!(
            "  posture (pelvises aligned): mean {}; pelvis along camera 0's line of sight: mean {} off",
            mm(e.root_aligned_mean_error_mm),
            mm(e.pelvis_depth_mean_abs_error_mm),
        );
    };
    if report.error.mean_error_mm.is_some() {
        parts(&report.error);
    }
    if let Some(s) = &report.smoothed {
        if s.error.mean_error_mm.is_some() {
            println!(
                "smoothed offline (σ {} s): mean {}, median {}, max {}",
                s.sigma_s,
                mm(s.error.mean_error_mm),
                mm(s.error.median_error_mm),
                mm(s.error.max_error_mm),
            );
            parts(&s.error);
        } else {
            println!(
                "smoothed offline (σ {} s): no ground truth to score it",
                s.sigma_s
            );
        }
    }
    if !report.unobserved_frames.is_empty() {
        let frames = &report.unobserved_frames;
        let list: Vec<String> = frames.iter().take(8).map(|n| n.to_string()).collect();
        println!(
            "no usable observation in {} frame{}: {}{}",
            frames.len(),
            if frames.len() == 1 { "" } else { "s" },
            list.join(", "),
            if frames.len() > 8 { ", ..." } else { "" }
        );
    }
    println!(
        "speed: {:.1} frames/s ({:.1} s; {:.1} frames/s without frame decoding)",
        timing.fps, timing.wall_s, timing.fps_excluding_decode
    );
}

/// One condition of the paper's experiments.
struct Condition {
    name: &'static str,
    selection: FrameSelection,
}

fn compare_command(args: &CompareArgs) -> anyhow::Result<ExitCode> {
    let stop = stop_flag();
    let mut setup = Setup::open(&args.take)?;
    let info = setup.info.clone();
    if args.evaluations == 0 || args.layers == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--evaluations and --layers must be at least 1"
        )));
    }
    if args.evaluations < args.layers {
        bail!(BadInput(anyhow::anyhow!(
            "--evaluations {} is below --layers {}: the APF needs a particle per layer",
            args.evaluations,
            args.layers
        )));
    }
    if args.every == 0 {
        bail!(BadInput(anyhow::anyhow!("--every 0: K must be at least 1")));
    }
    let smoothing_sigma_s = args.smoothing.sigma_s()?;
    let frames_range = args
        .frames
        .as_deref()
        .map(|t| parse_range("--frames", t))
        .transpose()
        .map_err(bad)?;
    let drop = parse_range("--drop", &args.drop).map_err(bad)?;
    let conditions = [
        Condition {
            name: "normal",
            selection: FrameSelection {
                frames: frames_range,
                ..FrameSelection::default()
            },
        },
        Condition {
            name: "drop",
            selection: FrameSelection {
                frames: frames_range,
                drop: vec![drop],
                every: None,
            },
        },
        Condition {
            name: "every",
            selection: FrameSelection {
                frames: frames_range,
                drop: Vec::new(),
                every: Some(args.every),
            },
        },
    ];
    let mut selections = Vec::new();
    for c in &conditions {
        selections.push(
            c.selection
                .apply(info.frame_start, info.frame_count)
                .map_err(|e| bad(flag_terms(e)))?,
        );
    }
    if let Some(dir) = &args.out {
        check_apart(("--out", dir), &take_inputs(&args.take))?;
        ecpf::atomic::check_target_dir(dir, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(dir).map_err(output_error)?;
    }
    let all: Vec<usize> = (0..info.cameras.len()).collect();
    let mut runs: Vec<(FilterKind, Vec<usize>)> = vec![
        (FilterKind::Ecpf, vec![0]),
        (FilterKind::Pf, vec![0]),
        (FilterKind::Apf, vec![0]),
    ];
    if info.cameras.len() > 1 && !args.no_multi_camera {
        runs.push((FilterKind::Apf, all));
    }
    let exemplars = if runs.iter().any(|(f, _)| setup.needs_exemplars(*f)) {
        match load_exemplars(args.take.exemplars.as_deref(), false) {
            Ok(set) => Some(set),
            Err(e) if is_interrupted(&e) => {
                eprintln!("interrupted; nothing written");
                return Ok(ExitCode::from(130));
            }
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let mut rows = Vec::new();
    for (filter, cameras) in &runs {
        let mut config = setup.config.tracker.clone();
        config.filter = *filter;
        if *filter == FilterKind::Apf {
            config.annealing.layers = args.layers;
            config.particles.particles = args.evaluations / args.layers;
        } else {
            config.particles.particles = args.evaluations;
        }
        let label = format!(
            "{} ({} cam{})",
            filter.name(),
            cameras.len(),
            if cameras.len() == 1 { "" } else { "s" }
        );
        for (condition, frames) in conditions.iter().zip(&selections) {
            // The baselines get no exemplars unless they need them to start: they are never
            // re-initialised from the exemplar estimate.
            let exemplars = exemplars
                .as_ref()
                .filter(|_| setup.needs_exemplars(*filter));
            let mut tracker = setup.tracker(&config, cameras, exemplars)?;
            let started = std::time::Instant::now();
            let options = RunOptions {
                init: setup.init,
                smoothing_sigma_s,
                stop: Some(stop),
                silhouettes: setup.config.silhouettes,
                oracle: None,
            };
            let summary = run_tracker(
                setup.source.as_mut(),
                frames,
                cameras,
                &mut tracker,
                &mut NullSink,
                &options,
            )
            .map_err(run_error)?;
            if summary.interrupted {
                eprintln!("interrupted; nothing written");
                return Ok(ExitCode::from(130));
            }
            let row = CompareRow {
                filter: filter.name().to_string(),
                cameras: cameras.clone(),
                label: label.clone(),
                condition: condition.name.to_string(),
                particles: config.particles.particles,
                layers: if *filter == FilterKind::Apf {
                    args.layers
                } else {
                    1
                },
                frames: summary.frames,
                smoothing_sigma_s: None,
                mean_error_mm: summary.error.mean_mm,
                max_error_mm: summary.error.max_mm,
                likelihood_evaluations_per_frame: summary.evaluations_per_frame,
                fps: summary.frames as f64 / started.elapsed().as_secs_f64().max(1e-9),
                per_frame: summary
                    .per_frame
                    .iter()
                    .map(|f| (f.frame, f.error_mm))
                    .collect(),
            };
            let smoothed = summary.smoothed.as_ref().map(|s| CompareRow {
                label: format!("{label}, smoothed {} s", s.sigma_s),
                smoothing_sigma_s: Some(s.sigma_s),
                mean_error_mm: s.error.mean_mm,
                max_error_mm: s.error.max_mm,
                per_frame: s.per_frame.iter().map(|f| (f.frame, f.error_mm)).collect(),
                filter: row.filter.clone(),
                cameras: row.cameras.clone(),
                condition: row.condition.clone(),
                ..row
            });
            for row in std::iter::once(row).chain(smoothed) {
                if !args.json {
                    eprintln!(
                        "{:<16} {:<7} mean {:>6} mm, max {:>6} mm",
                        row.label,
                        condition.name,
                        fmt_mm(row.mean_error_mm),
                        fmt_mm(row.max_error_mm)
                    );
                }
                rows.push(row);
            }
        }
    }
    let table = compare_table(&rows, args);
    if args.json {
        println!("{}", serde_json::to_string(&compare_json(&rows))?);
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.out {
        write_compare(dir, args, &info.name, &rows, &table)?;
        if !args.json {
            println!("written to {}", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One filter under one condition.
struct CompareRow {
    filter: String,
    cameras: Vec<usize>,
    label: String,
    condition: String,
    particles: usize,
    layers: usize,
    frames: usize,
    /// The offline smoothing's standard deviation, s, for a smoothed row.
    smoothing_sigma_s: Option<f64>,
    mean_error_mm: Option<f64>,
    max_error_mm: Option<f64>,
    likelihood_evaluations_per_frame: f64,
    fps: f64,
    per_frame: Vec<(i64, Option<f64>)>,
}

fn fmt_mm(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.0}"))
}

fn compare_json(rows: &[CompareRow]) -> serde_json::Value {
    serde_json::Value::Array(
        rows.iter()
            .map(|r| {
                serde_json::json!({
                    "filter": r.filter,
                    "cameras": r.cameras,
                    "condition": r.condition,
                    "particles": r.particles,
                    "layers": r.layers,
                    "frames": r.frames,
                    "smoothing_sigma_s": r.smoothing_sigma_s,
                    "mean_error_mm": r.mean_error_mm,
                    "max_error_mm": r.max_error_mm,
                    "likelihood_evaluations_per_frame": r.likelihood_evaluations_per_frame,
                    "fps": r.fps,
                })
            })
            .collect(),
    )
}

/// The paper-style table: a row per filter, mean / max error per condition.
fn compare_table(rows: &[CompareRow], args: &CompareArgs) -> String {
    let mut labels: Vec<&str> = Vec::new();
    for r in rows {
        if !labels.contains(&r.label.as_str()) {
            labels.push(&r.label);
        }
    }
    let mut t = format!(
        "| filter | normal: mean / max (mm) | drop {}: mean / max (mm) | every {}: mean / max (mm) | evaluations per frame |\n| --- | --- | --- | --- | --- |\n",
        args.drop, args.every
    );
    for label in labels {
        let cell = |c: &str| {
            rows.iter()
                .find(|r| r.label == label && r.condition == c)
                .map_or_else(String::new, |r| {
                    format!("{} / {}", fmt_mm(r.mean_error_mm), fmt_mm(r.max_error_mm))
                })
        };
        let evals = rows
            .iter()
            .find(|r| r.label == label)
            .map_or(0.0, |r| r.likelihood_evaluations_per_frame);
        t.push_str(&format!(
            "| {label} | {} | {} | {} | {evals:.0} |\n",
            cell("normal"),
            cell("drop"),
            cell("every")
        ));
    }
    t
}

fn write_compare(
    dir: &Path,
    args: &CompareArgs,
    sequence: &str,
    rows: &[CompareRow],
    table: &str,
) -> anyhow::Result<()> {
    let staging = ecpf::atomic::stage_dir(dir, args.force, "compare").map_err(output_error)?;
    let tmp = staging.path();
    ecpf::atomic::write_file(&tmp.join("table.md"), table.as_bytes())?;
    let json = serde_json::to_string_pretty(&compare_json(rows))? + "\n";
    ecpf::atomic::write_file(&tmp.join("table.json"), json.as_bytes())?;
    let mut csv = String::from("filter,cameras,smoothing_sigma_s,condition,frame,error_mm\n");
    for r in rows {
        let cameras: Vec<String> = r.cameras.iter().map(|c| c.to_string()).collect();
        let smoothing = r
            .smoothing_sigma_s
            .map_or_else(String::new, |s| s.to_string());
        for (frame, error) in &r.per_frame {
            let error = error.map_or_else(String::new, |e| e.to_string());
            csv.push_str(&format!(
                "{},{},{smoothing},{},{frame},{error}\n",
                r.filter,
                cameras.join(" "),
                r.condition
            ));
        }
    }
    ecpf::atomic::write_file(&tmp.join("errors.csv"), csv.as_bytes())?;
    for condition in ["normal", "drop", "every"] {
        let series: Vec<Series> = rows
            .iter()
            .filter(|r| r.condition == condition)
            .map(|r| Series {
                label: r.label.clone(),
                points: r.per_frame.clone(),
            })
            .collect();
        let title = match condition {
            "drop" => format!("{sequence}, frames {} dropped", args.drop),
            "every" => format!("{sequence}, every {}th frame", args.every),
            _ => format!("{sequence}, all frames"),
        };
        write_error_plot(&tmp.join(format!("error-{condition}.png")), &title, &series)?;
    }
    staging.commit_dir(args.force).map_err(output_error)
}

fn config_command() -> anyhow::Result<ExitCode> {
    print!("{}", ConfigFile::default_toml());
    Ok(ExitCode::SUCCESS)
}

fn exemplars_command(command: &ExemplarsCommand) -> anyhow::Result<ExitCode> {
    use ecpf::exemplars::{
        BuildParams, build_exemplar_set, info_text, load_exemplar_set, load_provenance,
        save_exemplar_set,
    };
    match command {
        ExemplarsCommand::Build {
            out,
            force,
            target,
            headings,
            frames_per_motion,
            depth_weight,
            refine_passes,
        } => {
            let default = BuildParams::default();
            let params = BuildParams {
                depth_weight: depth_weight.unwrap_or(default.depth_weight),
                refine_passes: refine_passes.unwrap_or(default.refine_passes),
                target: target.unwrap_or(default.target),
                headings: headings.unwrap_or(default.headings),
                frames_per_motion: frames_per_motion.unwrap_or(default.frames_per_motion),
                ..default
            };
            ecpf::atomic::check_target_file(out, *force).map_err(output_error)?;
            ecpf::atomic::check_writable(out).map_err(output_error)?;
            let reporter = WorkProgress::new(stop_flag(), false);
            let started = std::time::Instant::now();
            let (set, provenance) = match build_exemplar_set(&params, &reporter) {
                Ok(built) => built,
                Err(Error::Interrupted) => {
                    reporter.done();
                    eprintln!("interrupted; nothing written");
                    return Ok(ExitCode::from(130));
                }
                Err(e) => return Err(bad(e)),
            };
            reporter.done();
            eprintln!(
                "built {} exemplars from {} candidates in {:.1} s",
                set.len(),
                provenance.candidates,
                started.elapsed().as_secs_f64()
            );
            save_exemplar_set(&set, &provenance, out, *force).map_err(|e| match &e {
                Error::Io { source, .. } if source.kind() != std::io::ErrorKind::AlreadyExists => {
                    anyhow::Error::new(e)
                }
                _ => bad(e),
            })?;
            println!("wrote {} exemplars to {}", set.len(), out.display());
        }
        ExemplarsCommand::Info { file } => {
            let set = load_exemplar_set(file).map_err(bad)?;
            let provenance = load_provenance(file).map_err(bad)?;
            print!("{}", info_text(&set, provenance.as_ref()));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn edges_command(args: &EdgesArgs) -> anyhow::Result<()> {
    ecpf::atomic::check_apart(("OUTPUT", &args.output), &[("INPUT", &args.input)])
        .map_err(output_error)?;
    ecpf::atomic::check_target_file(&args.output, args.force).map_err(output_error)?;
    let image = image::open(&args.input)
        .with_context(|| format!("{}: cannot read the image", args.input.display()))
        .map_err(bad)?
        .to_luma8();
    let params = CannyParams {
        low: args.low,
        high: args.high,
        l2: args.l2,
        sigma: args.sigma,
        ..CannyParams::default()
    };
    let mut out = image::GrayImage::new(image.width(), image.height());
    canny_into(&image, &params, &mut EdgeScratch::new(), &mut out).map_err(bad)?;
    let mut png = Vec::new();
    out.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot encode the PNG", args.output.display()))?;
    let mut file =
        ecpf::atomic::AtomicFile::create(&args.output, args.force).map_err(output_error)?;
    file.write_all(&png).map_err(output_error)?;
    file.commit().map_err(output_error)?;
    let edge_px = out.as_raw().iter().filter(|&&v| v > 0).count();
    println!("{edge_px} edge pixels written to {}", args.output.display());
    Ok(())
}

/// The error and its causes on one line, leaving out causes whose text the line already holds
/// (library errors print their source in their own message).
fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(args) => run_command(args),
        Command::Compare(args) => compare_command(args),
        Command::Config => config_command(),
        Command::Exemplars(command) => exemplars_command(command),
        Command::Synth(args) => synth_command(args).map(|()| ExitCode::SUCCESS),
        Command::Edges(args) => edges_command(args).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            if e.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
