//! EC-PF exemplar sets: what the default set is ([`BuildParams`]), building one from the
//! training data ([`build_exemplar_set`], with [`crate::training`] and
//! [`ecpf_vision::build_exemplar_set`]), saving and loading it with its provenance, and a cache
//! that can be trusted ([`cached_exemplar_set`]).
//!
//! # The default set
//!
//! 3 600 exemplars (the paper pruned its set to 400), chosen among every training pose seen at
//! 36 headings and two camera elevations without rendering them, then rendered
//! ([`ecpf_vision::exemplar`]'s build module). Building it takes seconds, not the minutes a
//! pairwise matrix of shape distances needs; the measurements behind the choice are in
//! `docs/EXPERIMENTS.md`.
//!
//! # Files and the cache
//!
//! [`save_exemplar_set`] writes [`ExemplarSet::to_bytes`] and a provenance sidecar `FILE.json`,
//! each through a staged file renamed into place. The cache file name is the hex digest of the
//! [cache key](cache_key): the parameters, the feature settings, [`BUILDER_VERSION`],
//! the file format version and the bytes of every training file, so a change of any of them
//! builds a new set. A cached file is used only when its sidecar's key and digest match the
//! file; otherwise it is rebuilt and the status says why ([`CacheStatus::Rebuilt`]).
//!
//! A matcher's shapeme stage (its codebook and every exemplar's histogram, about half a second
//! to learn) is cached beside the sets by [`cached_matcher`], under a name that carries the
//! set's checksum and the shapeme count ([`shapeme_index_file_name`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ecpf_core::Real;
use ecpf_vision::{
    BuildReport, EXEMPLAR_FORMAT_VERSION, Exemplar, ExemplarMatcher, ExemplarSet, FeatureParams,
    MatchParams, Progress, SHAPEME_INDEX_VERSION, SelectionParams, ShapemeIndex, ViewGrid,
    VisionError,
};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::synth::{FOCAL_PX, IMAGE_HEIGHT, IMAGE_WIDTH};
use crate::training::{TrainingOptions, training_poses};

pub use crate::training::{CMU_EVALUATION_FILE, CMU_TRAINING, TrainingTake};

/// Version of the building procedure: the rendering, the features, the training data's import
/// and the selection. Bump it whenever a change makes the same parameters give other bytes,
/// and add the new canonical digest to [`CANONICAL_DIGESTS`]; a test renders the canonical
/// exemplars and fails when their bytes change while this stays.
pub const BUILDER_VERSION: u32 = 3;

/// The FNV-1a digest of the canonical exemplars' bytes ([`canonical_exemplars`]) for each
/// builder version, oldest first; the last row is [`BUILDER_VERSION`]'s. Version 3 writes each
/// exemplar's body stature (exemplar file format 2).
pub const CANONICAL_DIGESTS: [(u32, u64); 2] =
    [(2, 0xda60_c379_3b3b_24f2), (3, 0x6221_ef98_4243_59e9)];

/// Everything that defines a built exemplar set.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildParams {
    /// Headings of the subject relative to the camera, evenly spaced over the full turn (36:
    /// every 10°).
    pub headings: usize,
    /// Camera elevations above the pelvis, degrees (positive looks down).
    pub elevations_deg: Vec<Real>,
    /// Camera distances from the pelvis, m.
    pub distances_m: Vec<Real>,
    /// What the set is trained on.
    pub training: TrainingOptions,
    /// Exemplars kept.
    pub target: usize,
    /// Held-out poses whose distance to the set is measured (0: none).
    pub holdout: usize,
    /// Weight of the joints' depth offsets in the view descriptor.
    pub depth_weight: Real,
    /// Most passes of Voronoi iteration after the k-medoids++ start.
    pub refine_passes: usize,
    /// Seed of the k-medoids++ start.
    pub seed: u64,
}

impl Default for BuildParams {
    /// 36 headings × elevations 5° and 15° × a distance of 5.5 m, the default
    /// [`TrainingOptions`], 3 600 kept, 200 held out, depth weight 0.5, at most 20 passes of
    /// Voronoi iteration.
    fn default() -> Self {
        Self {
            headings: 36,
            elevations_deg: vec![5.0, 15.0],
            distances_m: vec![5.5],
            training: TrainingOptions::default(),
            target: 3600,
            holdout: 200,
            depth_weight: 0.5,
            refine_passes: 20,
            seed: 0x00ec_0f5e,
        }
    }
}

impl BuildParams {
    /// The views, seen by the built-in rig's camera model (644×484, 760 px).
    pub fn grid(&self) -> ViewGrid {
        ViewGrid {
            headings: self.headings,
            elevations_deg: self.elevations_deg.clone(),
            distances_m: self.distances_m.clone(),
            focal_px: FOCAL_PX,
            width_px: IMAGE_WIDTH,
            height_px: IMAGE_HEIGHT,
        }
    }

    /// How the views are chosen.
    pub fn selection(&self) -> SelectionParams {
        SelectionParams {
            target: self.target,
            depth_weight: self.depth_weight,
            refine_passes: self.refine_passes,
            seed: self.seed,
        }
    }

    /// Checks every parameter: the training options, the grid, a target of at least 1, at
    /// most 10 000 held out.
    pub fn validate(&self) -> Result<()> {
        self.training.validate()?;
        self.grid().validate()?;
        if self.target == 0 {
            return Err(Error::Argument {
                name: "target",
                value: "0".to_string(),
                expected: "at least 1 exemplar".to_string(),
            });
        }
        if self.holdout > 10_000 {
            return Err(Error::Argument {
                name: "holdout",
                value: self.holdout.to_string(),
                expected: "at most 10000 held-out poses".to_string(),
            });
        }
        Ok(())
    }
}

/// Where a set came from and how it was chosen: written beside a saved set as `FILE.json` and
/// printed by `ecpf exemplars info`. Deterministic (no clock, no host names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// [`BUILDER_VERSION`] of the builder.
    pub builder_version: u32,
    /// Exemplar file format version.
    pub format_version: u32,
    /// Every training take, e.g. `walk seed 101`, `cmu 131_01 mirrored`.
    pub takes: Vec<String>,
    /// The motion capture files trained on, with their FNV-1a digests (hex).
    pub files: Vec<(String, String)>,
    /// Headings per pose.
    pub headings: usize,
    /// Camera elevations, degrees.
    pub elevations_deg: Vec<Real>,
    /// Camera distances, m.
    pub distances_m: Vec<Real>,
    /// Poses taken per take.
    pub frames_per_motion: usize,
    /// Training poses in all.
    pub poses: usize,
    /// Candidates: poses × views.
    pub candidates: usize,
    /// The requested number of exemplars.
    pub target: usize,
    /// Kept candidates whose render was dropped.
    pub rejected: usize,
    /// Exemplars kept.
    pub kept: usize,
    /// The selection, in words.
    pub selection: String,
    /// Mean root-mean-square joint offset from a candidate to its nearest exemplar, mm, for a
    /// subject of 1.75 m.
    pub mean_offset_mm: Real,
    /// The largest such offset, mm.
    pub max_offset_mm: Real,
    /// Held-out poses measured (each half-way between two headings of the grid).
    pub holdout: usize,
    /// Their mean offset to the nearest exemplar, mm.
    pub holdout_mean_offset_mm: Option<Real>,
    /// Its 90th percentile, mm.
    pub holdout_p90_offset_mm: Option<Real>,
    /// Hex digest of the cache key.
    pub params_hash: String,
    /// FNV-1a digest (hex) of the set's bytes, to tell whether a sidecar belongs to a file.
    pub set_digest: String,
}

pub use ecpf_vision::fnv1a64;

/// Builds the exemplar set of `params`: the training poses of [`crate::training`], chosen and
/// rendered by [`ecpf_vision::build_exemplar_set`]. Deterministic: the same parameters give
/// byte-identical [`ExemplarSet::to_bytes`] and the same provenance, on any thread count.
/// `progress` hears of each stage and may stop the build ([`Error::Interrupted`]).
pub fn build_exemplar_set(
    params: &BuildParams,
    progress: &dyn Progress,
) -> Result<(ExemplarSet, Provenance)> {
    params.validate()?;
    let training = &params.training;
    let (poses, held) = training_poses(training, params.holdout)?;
    let features = FeatureParams::default();
    let (set, report) = ecpf_vision::build_exemplar_set(
        &poses,
        &held,
        &params.grid(),
        &params.selection(),
        &features,
        progress,
    )?;
    let provenance = provenance(params, training, &poses, &report, &set)?;
    Ok((set, provenance))
}

fn provenance(
    params: &BuildParams,
    training: &TrainingOptions,
    poses: &ecpf_vision::TrainingPoses,
    report: &BuildReport,
    set: &ExemplarSet,
) -> Result<Provenance> {
    let mut takes: Vec<String> = Vec::new();
    for p in &poses.poses {
        let take = p
            .label
            .split(" frame ")
            .next()
            .unwrap_or(&p.label)
            .to_string();
        if takes.last() != Some(&take) {
            takes.push(take);
        }
    }
    let mm = |m: Real| (m * 1000.0 * 10.0).round() / 10.0;
    Ok(Provenance {
        builder_version: BUILDER_VERSION,
        format_version: EXEMPLAR_FORMAT_VERSION,
        takes,
        files: training
            .files()
            .into_iter()
            .map(|(name, digest)| (name.to_string(), format!("{digest:016x}")))
            .collect(),
        headings: params.headings,
        elevations_deg: params.elevations_deg.clone(),
        distances_m: params.distances_m.clone(),
        frames_per_motion: params.training.frames_per_motion,
        poses: report.poses,
        candidates: report.candidates,
        target: params.target,
        rejected: report.rejected,
        kept: report.kept,
        selection: format!(
            "k-medoids per heading over view descriptors (15 joints seen from the camera, depth \
             weight {}): k-medoids++ start (seed {}), {} passes of Voronoi iteration in all",
            params.depth_weight, params.seed, report.selection.passes
        ),
        mean_offset_mm: mm(report.selection.mean_offset_m),
        max_offset_mm: mm(report.selection.max_offset_m),
        holdout: report.coverage.as_ref().map_or(0, |c| c.views),
        holdout_mean_offset_mm: report.coverage.as_ref().map(|c| mm(c.mean_offset_m)),
        holdout_p90_offset_mm: report.coverage.as_ref().map(|c| mm(c.p90_offset_m)),
        params_hash: format!("{:016x}", cache_key(params)),
        set_digest: format!("{:016x}", fnv1a64(&set.to_bytes())),
    })
}

/// The exemplars every builder version is checked by: the default body in a standing pose
/// with one arm raised and one knee bent, and CMU 131_01's frame 500, each imported as the
/// training data is and rendered as the default set renders (heading 30° and 120°, elevation
/// 5°). Their bytes change when the rendering, the features or the import do.
pub fn canonical_exemplars() -> Result<ExemplarSet> {
    use ecpf_core::{BodyModel, BodyState, dof};
    let params = BuildParams::default();
    let grid = params.grid();
    let features = FeatureParams::default();
    let model = BodyModel::default();
    let mut standing = BodyState::zeros();
    let l = &model.shape().lengths_m;
    standing[dof::ROOT_Z] = l.calf + l.thigh + model.shape().ankle_height_m();
    standing[dof::L_SHOULDER_ABD] = 1.2;
    standing[dof::R_KNEE_FLEX] = 0.8;
    let file = crate::mocap::file(CMU_TRAINING[0]).ok_or_else(|| Error::Argument {
        name: "canonical exemplar",
        value: CMU_TRAINING[0].to_string(),
        expected: "a motion capture file of data/mocap/cmu".to_string(),
    })?;
    let (name, text) = (file.name, file.text);
    let bvh = crate::bvh::Bvh::parse(text, Path::new(name))?;
    let import = crate::bvh::BvhImport::default();
    let map = crate::bvh::JointMap::generic();
    let cmu_shape = crate::bvh::body_shape_from_bvh(&bvh, &import, &map)?;
    let cmu_model = BodyModel::new(cmu_shape).map_err(|source| Error::Core {
        path: PathBuf::from(name),
        location: "body".to_string(),
        source,
    })?;
    let cmu_states = crate::bvh::bvh_states(&bvh, &import, &map, &cmu_model)?;
    let cmu_state = cmu_states
        .get(500)
        .copied()
        .ok_or_else(|| Error::Argument {
            name: "canonical exemplar",
            value: format!("{name} frame 500"),
            expected: "a take of at least 501 frames".to_string(),
        })?;
    let mut exemplars: Vec<Exemplar> = Vec::new();
    for (m, state, heading_deg) in [(&model, standing, 30.0), (&cmu_model, cmu_state, 120.0)] {
        let placed = ecpf_vision::placed(&state, (heading_deg as Real).to_radians());
        let camera = grid.camera(0, 0, state[dof::ROOT_Z])?;
        let e = ecpf_vision::render_exemplar_with(
            &camera,
            m,
            &placed,
            &features,
            format!("canonical {heading_deg}"),
        )?
        .ok_or_else(|| Error::Argument {
            name: "canonical exemplar",
            value: format!("heading {heading_deg}"),
            expected: "a render in view".to_string(),
        })?;
        exemplars.push(e);
    }
    Ok(ExemplarSet::new(features.shape_context, exemplars)?)
}

/// The cache key of `params`: a digest of the parameters, the feature settings,
/// [`BUILDER_VERSION`], the file format version and the training files' bytes.
pub fn cache_key(params: &BuildParams) -> u64 {
    let mut text = String::new();
    let motions: Vec<String> = params
        .training
        .motions
        .iter()
        .map(|t| format!("{} {}", crate::training::motion_name(t.motion), t.seed))
        .collect();
    let _ = write!(
        text,
        "ecpf exemplars builder {BUILDER_VERSION} format {EXEMPLAR_FORMAT_VERSION}\n\
         features {:?}\ngrid {:?}\nselection {:?}\ntraining {:?}\nmotions {:?}\nholdout {}\n",
        FeatureParams::default(),
        params.grid(),
        params.selection(),
        (
            params.training.frames_per_motion,
            params.training.include_cmu,
            &params.training.cmu_files,
            params.training.mirror,
            params.training.sampled,
            params.training.cmu_poses_per_second,
            params.training.other_share,
        ),
        motions,
        params.holdout,
    );
    for (name, digest) in params.training.files() {
        let _ = writeln!(text, "file {name} {digest:016x}");
    }
    fnv1a64(text.as_bytes())
}

/// The cache file name of `params`: `exemplars-v{format}-{key}.ecpfx`.
pub fn cache_file_name(params: &BuildParams) -> String {
    format!(
        "exemplars-v{EXEMPLAR_FORMAT_VERSION}-{:016x}.ecpfx",
        cache_key(params)
    )
}

fn io_error(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The provenance sidecar of an exemplar file: `FILE.json`.
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".json");
    PathBuf::from(name)
}

/// Saves `set` to `path` ([`ExemplarSet::to_bytes`]) and `provenance` to its sidecar
/// ([`sidecar_path`], pretty JSON), each staged and renamed into place. An existing `path` is
/// an [`std::io::ErrorKind::AlreadyExists`] error unless `force`.
pub fn save_exemplar_set(
    set: &ExemplarSet,
    provenance: &Provenance,
    path: &Path,
    force: bool,
) -> Result<()> {
    crate::atomic::check_target_file(path, force)?;
    let json = serde_json::to_vec_pretty(provenance).map_err(|e| Error::Invalid {
        path: sidecar_path(path),
        location: "provenance".to_string(),
        message: e.to_string(),
    })?;
    crate::atomic::write_file(&sidecar_path(path), &json)?;
    crate::atomic::write_file(path, &set.to_bytes())
}

/// Loads an exemplar set saved by [`save_exemplar_set`]. A missing file is an [`Error::Io`]; a
/// wrong magic word or version, a truncated or corrupted file is an [`Error::Invalid`] naming
/// the file and the byte offset.
pub fn load_exemplar_set(path: &Path) -> Result<ExemplarSet> {
    let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
    ExemplarSet::from_bytes(&bytes).map_err(|e| {
        let (location, message) = match &e {
            VisionError::Corrupt {
                offset,
                what,
                expected,
            } => (
                format!("byte {offset}"),
                format!("{what} is corrupted: expected {expected}"),
            ),
            VisionError::InvalidParameter { .. } => ("header".to_string(), e.to_string()),
            _ => ("contents".to_string(), e.to_string()),
        };
        Error::Invalid {
            path: path.to_path_buf(),
            location,
            message,
        }
    })
}

/// The provenance sidecar of `path`, or `None` when there is none.
pub fn load_provenance(path: &Path) -> Result<Option<Provenance>> {
    let side = sidecar_path(path);
    let text = match std::fs::read_to_string(&side) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_error(&side, e)),
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::Invalid {
            path: side,
            location: format!("line {}", e.line()),
            message: e.to_string(),
        })
}

/// How [`cached_exemplar_set`] got its set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheStatus {
    /// Loaded from this cache file.
    Loaded(PathBuf),
    /// Built and written to this cache file.
    Built(PathBuf),
    /// The cache file was there but could not be trusted (the reason); rebuilt and replaced.
    Rebuilt {
        /// The cache file.
        path: PathBuf,
        /// Why the old one was not used.
        reason: String,
    },
    /// Built, but the cache could not be written (the reason); the set lives in memory only.
    BuiltUncached(String),
}

/// Why the cache file `path` for `params` cannot be used, or its set when it can: the file
/// must load, and its sidecar must name the key of `params` and the digest of the file.
fn trusted(path: &Path, params: &BuildParams) -> std::result::Result<ExemplarSet, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let provenance = load_provenance(path)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| "it has no provenance sidecar".to_string())?;
    let key = format!("{:016x}", cache_key(params));
    if provenance.params_hash != key {
        return Err(format!(
            "its provenance names key {}, not {key}",
            provenance.params_hash
        ));
    }
    let digest = format!("{:016x}", fnv1a64(&bytes));
    if provenance.set_digest != digest {
        return Err(format!(
            "its bytes have digest {digest}, not the {} its provenance names",
            provenance.set_digest
        ));
    }
    ExemplarSet::from_bytes(&bytes).map_err(|e| e.to_string())
}

/// The set of `params` from the cache folder `dir` ([`cache_file_name`]), or built and cached
/// there (`progress` hears of the build and may stop it). A cache file that cannot be read, is
/// invalid or whose provenance does not match is rebuilt and replaced; a cache that cannot be
/// written leaves the built set in memory ([`CacheStatus::BuiltUncached`]).
pub fn cached_exemplar_set(
    dir: &Path,
    params: &BuildParams,
    progress: &dyn Progress,
) -> Result<(ExemplarSet, CacheStatus)> {
    params.validate()?;
    let path = dir.join(cache_file_name(params));
    let stale = if path.exists() {
        match trusted(&path, params) {
            Ok(set) => return Ok((set, CacheStatus::Loaded(path))),
            Err(reason) => Some(reason),
        }
    } else {
        None
    };
    let (set, provenance) = build_exemplar_set(params, progress)?;
    let written = std::fs::create_dir_all(dir)
        .map_err(|e| io_error(dir, e))
        .and_then(|()| save_exemplar_set(&set, &provenance, &path, true));
    let status = match (written, stale) {
        (Err(e), _) => CacheStatus::BuiltUncached(e.to_string()),
        (Ok(()), Some(reason)) => CacheStatus::Rebuilt { path, reason },
        (Ok(()), None) => CacheStatus::Built(path),
    };
    Ok((set, status))
}

/// The cache file name of `set`'s shapeme index with `shapemes` shapemes: the index format's
/// version, the set's [`ExemplarSet::checksum`] and the count.
pub fn shapeme_index_file_name(set: &ExemplarSet, shapemes: usize) -> String {
    format!(
        "shapemes-v{SHAPEME_INDEX_VERSION}-{:016x}-{shapemes}.ecpfs",
        set.checksum()
    )
}

/// The matcher over `set` with `params`, as [`ExemplarMatcher::new`] makes it, with its
/// shapeme stage read from the cache folder `dir` ([`shapeme_index_file_name`]) when a file
/// for this set and count is there and loads, else learned and written there through a staged
/// file. The cache only saves time: a file that does not load is replaced, and one that
/// cannot be written (or no `dir`) leaves the next start as slow as this one.
pub fn cached_matcher(
    set: Arc<ExemplarSet>,
    params: MatchParams,
    dir: Option<&Path>,
) -> Result<ExemplarMatcher> {
    let Some(dir) = dir else {
        return Ok(ExemplarMatcher::new(set, params)?);
    };
    let path = dir.join(shapeme_index_file_name(&set, params.shapemes));
    let cached = std::fs::read(&path)
        .ok()
        .and_then(|bytes| ShapemeIndex::from_bytes(&bytes, &set).ok());
    if let Some(index) = cached {
        return Ok(ExemplarMatcher::with_shapeme_index(set, params, index)?);
    }
    let matcher = ExemplarMatcher::new(set, params)?;
    if let Some(index) = matcher.shapeme_index() {
        let _ = std::fs::create_dir_all(dir)
            .map_err(|e| io_error(dir, e))
            .and_then(|()| crate::atomic::write_file(&path, &index.to_bytes()));
    }
    Ok(matcher)
}

/// A human-readable summary of `set` for `ecpf exemplars info`: the count, the shape-context
/// bins, points per exemplar, the views, a heading histogram (15° bins), the exemplars per
/// training take and, when given, the provenance as pretty JSON (with a warning when it does
/// not belong to this set).
pub fn info_text(set: &ExemplarSet, provenance: Option<&Provenance>) -> String {
    let mut s = String::new();
    let p = set.params();
    let _ = writeln!(
        s,
        "exemplars: {} (format version {EXEMPLAR_FORMAT_VERSION})",
        set.len()
    );
    let _ = writeln!(
        s,
        "shape contexts: {} radial x {} angular bins, radii {}..{} mean distances",
        p.radial_bins, p.angular_bins, p.r_inner, p.r_outer
    );
    let ex = set.exemplars();
    if ex.is_empty() {
        return s;
    }
    let counts: Vec<usize> = ex.iter().map(|e| e.points.len()).collect();
    let (lo, hi) = (
        counts.iter().copied().min().unwrap_or(0),
        counts.iter().copied().max().unwrap_or(0),
    );
    let mean = counts.iter().sum::<usize>() as f64 / counts.len() as f64;
    let _ = writeln!(s, "points per exemplar: min {lo}, mean {mean:.1}, max {hi}");
    let range = |f: &dyn Fn(&Exemplar) -> Real| {
        ex.iter()
            .map(f)
            .fold((Real::INFINITY, Real::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let (e0, e1) = range(&|e| e.view.elevation_rad.to_degrees());
    let (d0, d1) = range(&|e| e.view.distance_m);
    let (f0, f1) = range(&|e| e.view.focal_px);
    let _ = writeln!(
        s,
        "views: elevation {e0:.1}..{e1:.1} deg, distance {d0:.2}..{d1:.2} m, focal {f0:.0}..{f1:.0} px"
    );
    const BIN_DEG: Real = 15.0;
    let bins = (360.0 / BIN_DEG) as usize;
    let mut hist = vec![0usize; bins];
    for e in ex {
        let deg = e.view.heading_rad.to_degrees().rem_euclid(360.0);
        let b = ((deg + 0.5 * BIN_DEG) / BIN_DEG).floor() as usize % bins;
        hist[b] += 1;
    }
    let top = hist.iter().copied().max().unwrap_or(1).max(1);
    let _ = writeln!(
        s,
        "heading (0 = facing away from the camera), exemplars per {BIN_DEG:.0} deg bin:"
    );
    for (b, &c) in hist.iter().enumerate() {
        let centre = b as Real * BIN_DEG;
        let bar = "#".repeat((c * 40).div_ceil(top));
        let _ = writeln!(s, "  {centre:>5.0} deg {c:>5} {bar}");
    }
    let mut takes: Vec<(String, usize)> = Vec::new();
    for e in ex {
        let take = e
            .source
            .split(" frame ")
            .next()
            .unwrap_or(&e.source)
            .to_string();
        match takes.iter_mut().find(|(t, _)| *t == take) {
            Some((_, c)) => *c += 1,
            None => takes.push((take, 1)),
        }
    }
    let _ = writeln!(s, "exemplars per training take:");
    for (t, c) in &takes {
        let _ = writeln!(s, "  {t}: {c}");
    }
    if let Some(prov) = provenance {
        let digest = format!("{:016x}", fnv1a64(&set.to_bytes()));
        if digest != prov.set_digest {
            let _ = writeln!(
                s,
                "warning: the provenance sidecar was written for another set (digest {} vs {digest})",
                prov.set_digest
            );
        }
        match serde_json::to_string_pretty(prov) {
            Ok(json) => {
                let _ = writeln!(s, "provenance:\n{json}");
            }
            Err(e) => {
                let _ = writeln!(s, "provenance: cannot be shown ({e})");
            }
        }
    }
    s
}
