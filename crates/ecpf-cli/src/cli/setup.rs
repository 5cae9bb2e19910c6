//! What `run` and `compare` share: the take, the tuning file, the cameras, the exemplar set
//! (loaded, or built and cached on first use) and the tracker.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::args::TakeArgs;
use super::failure::{BadInput, bad, output_error};
use super::interrupt::stop_flag;
use super::progress::WorkProgress;
use anyhow::{Context, bail};
use ecpf::run::InitMode;
use ecpf::{FrameSource, synth};
use ecpf_cli::config::ConfigFile;
use ecpf_core::BodyModel;
use ecpf_vision::{ExemplarMatcher, ExemplarSet, FilterKind, Tracker, TrackerConfig};

pub(super) fn parse_cameras(text: &str, count: usize) -> anyhow::Result<Vec<usize>> {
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

/// The take, its tracker settings and exemplars: what `run` and `compare` share.
pub(super) struct Setup {
    pub(super) source: Box<dyn FrameSource>,
    pub(super) info: ecpf::SequenceInfo,
    pub(super) config: ConfigFile,
    pub(super) init: InitMode,
}

impl Setup {
    pub(super) fn open(take: &TakeArgs) -> anyhow::Result<Self> {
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
    pub(super) fn needs_exemplars(&self, filter: FilterKind) -> bool {
        filter == FilterKind::Ecpf
            || (self.init == InitMode::Auto && self.info.initial_pose.is_none())
    }

    /// The exemplar matcher over `set` with the configuration's matching settings. Its shapeme
    /// codebook is learned here once (or read from the cache folder, where an earlier command
    /// left it); every tracker of the command gets a copy.
    pub(super) fn matcher(&self, set: &Arc<ExemplarSet>) -> anyhow::Result<ExemplarMatcher> {
        ecpf::exemplars::cached_matcher(
            Arc::clone(set),
            self.config.matching,
            default_cache_dir().as_deref(),
        )
        .map_err(bad)
    }

    pub(super) fn tracker(
        &self,
        tracker_config: &TrackerConfig,
        cameras: &[usize],
        matcher: Option<&ExemplarMatcher>,
    ) -> anyhow::Result<Tracker> {
        tracker_config.validate().map_err(bad)?;
        let matcher = matcher.cloned();
        let model = BodyModel::new(self.info.body).map_err(bad)?;
        let rig: Vec<_> = cameras
            .iter()
            .map(|&c| self.info.cameras[c].clone())
            .collect();
        Ok(Tracker::new(tracker_config.clone(), model, rig, matcher)
            .map_err(bad)?
            .with_stature_from_frames(!self.info.body_given))
    }
}

pub(super) fn load_exemplars(path: Option<&Path>, quiet: bool) -> anyhow::Result<Arc<ExemplarSet>> {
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
pub(super) fn default_cache_dir() -> Option<PathBuf> {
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

/// The inputs of a run or comparison that no output may touch, by their flags.
pub(super) fn take_inputs(take: &TakeArgs) -> Vec<(&'static str, PathBuf)> {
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
pub(super) fn check_apart(
    output: (&str, &Path),
    inputs: &[(&'static str, PathBuf)],
) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
    ecpf::atomic::check_apart(output, &inputs).map_err(output_error)
}

pub(super) fn parse_filter(name: &str) -> FilterKind {
    match name {
        "pf" => FilterKind::Pf,
        "apf" => FilterKind::Apf,
        _ => FilterKind::Ecpf,
    }
}
