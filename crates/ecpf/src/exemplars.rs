//! Building, pruning, saving and caching EC-PF exemplar sets (§4.2 step 1, §5.1: "a set of 400
//! exemplars was pruned to a shortlist of representative shape contexts").
//!
//! The default set keeps 3 600 exemplars, nine times the paper's 400, rendered at 36 headings
//! rather than 24. Monocular depth comes from the matched exemplars' 3D poses, so a denser set
//! leaves less depth error in the match. On the nine held-apart takes (seed 0), the sum of
//! EC-PF's mean errors fell from 1 263 mm with 400 exemplars at 24 headings to 1 132 mm with
//! 2 400 at 36 (sets built without the CMU walks, the matching as it was). Also measured
//! then: 1 178 mm for 1 200 exemplars at 24 headings and 1 180 mm for 2 000 from twice the
//! poses at 24 headings. With a shortlist of 16 and the candidates averaged, 3 200
//! exemplars at 48 headings gave 1 047 mm against 1 036 mm for 2 400 at 36:
//! the gain had levelled off at that pose density. Denser poses did not level off: with 24
//! poses a take instead of 12 (34 560 candidates, 3 600 kept, the rest as before), `walk`
//! (particle seeds 0–4) went from 67 / 68 / 68 / 78 / 65 to 64 / 63 / 65 / 67 / 64 mm, the
//! drop from 66 / 68 / 66 / 69 / 64 to 63 / 63 / 67 / 65 / 68 mm, 15 Hz from 76 / 77 / 72 / 72
//! / 76 to 79 / 77 / 80 / 71 / 78 mm, and the nine held-apart takes from 863 to 757 mm (seed
//! 0), at about a tenth fewer frames a second. More poses at fewer headings did not help: 24
//! poses at 18 headings (the old 17 280 candidates) gave `walk` 81 mm. The cost per frame
//! stays small because the shapeme stage ranks the whole set cheaply before the exact
//! pruning.
//!
//! # Training data
//!
//! Exemplars are rendered from *training* takes only: the built-in motions ([`crate::gait`])
//! with seeds outside [`EVALUATION_SEEDS`] (default 101 and 102: other subjects, phases, speeds
//! and arm swings than the evaluation takes), and, when the shared data folder is there, the
//! CMU walks [`CMU_TRAINING_FILES`] (`131_03`, the hop/turn take rendered for evaluation by
//! `ecpf synth --bvh`, is never used). Without the shared folder the set is built from the
//! built-in gaits alone and its [`Provenance`] says so. [`BuildParams::validate`] refuses an
//! evaluation seed, so exemplars never come from the frames or ground truth of a sequence
//! being evaluated.
//!
//! Each take is also used as its mirror image ([`BuildParams::mirror`],
//! [`ecpf_core::BodyModel::mirrored`]: left and right swapped, reflected through the body's
//! sagittal plane; labelled `… mirrored`). A take that circles one way leans into its turn by
//! several degrees (the built-in walk by about 8°), and a person may turn either way, but
//! every built-in training take happened to circle clockwise. The headline take (`walk`,
//! seed 1) circles counter-clockwise, so every exemplar leaned the wrong way for it: its
//! root roll was 4.4° off on average, the same sign on every frame. With the mirrored takes
//! `walk` went from 106 to 78 mm (posture 63 to 47 mm with the pelvises aligned, pelvis
//! distance 78 to 51 mm) and the nine held-apart takes from 955 to 869 mm (particle seed 0);
//! mirroring every second pose instead, at the old candidate count, gave 88 and 890 mm.
//!
//! # Candidates
//!
//! From each take, [`BuildParams::frames_per_motion`] poses are taken evenly over the whole
//! take (frame `⌊(i + ½)·N/F⌋`), which samples the gait phases evenly and includes stops and
//! turns. Each pose is moved to the origin (root x = y = 0, its own pelvis height kept) and
//! turned to [`BuildParams::headings`] evenly spaced headings relative to the camera (its
//! posture, pitch and roll kept), then rendered by [`render_exemplar`] (plain background, the
//! frames' feature pipeline) from every elevation and distance: a 644×484 camera with
//! fx = fy = [`FOCAL_PX`], looking horizontally at the take's mean pelvis height from
//! `distance` away, raised by `elevation`. There is one [`Rasterizer`] per take, elevation and
//! distance, shared by all its poses; poses are rendered in parallel (rayon) and collected in
//! order, so the result does not depend on the thread count. A render whose joints leave the
//! image (with a 4 px margin) or that shows no edges is dropped. The exemplar's view (heading,
//! elevation, distance) is [`render_exemplar`]'s. Each exemplar's source names its take, frame, heading,
//! elevation and distance, e.g. `walk seed 101 frame 340 heading 45° elevation 5° distance
//! 5.5 m`.
//!
//! # Pruning: k-medoids on anchored shape contexts
//!
//! The candidates (thousands) are pruned to [`BuildParams::target`] medoids, actual
//! exemplars. The full eq. (12) Hungarian cost for every pair is far too slow (≈ 1 ms a pair
//! for 100 × 100 points: hours for the 149 million pairs of the default's 17 280 candidates),
//! and even Mori, Belongie & Malik's representative-shape-context distance, symmetrised, costs
//! `2·r·n` eq. (11) evaluations a pair (r = 16, n = 100; [`shortlist`] scores ≈ 25 000
//! candidates a second on two cores, so all pairs would take about 50 minutes). The pruning
//! distance is therefore a cheap shape-context distance with *fixed correspondences*, the
//! **anchored shape context distance** ([`anchored_shape_distance`]):
//!
//! * each candidate's sampled edge points are normalised as shape contexts are (centroid, and
//!   the mean pairwise distance `m` as unit), so it is translation and scale invariant;
//! * 15 anchors are placed on a fixed 3 × 5 grid in these units (x ∈ {−0.4, 0, 0.4},
//!   y ∈ {−1.2, −0.6, 0, 0.6, 1.2}: a standing person spans about ±1.5 `m` vertically);
//! * at each anchor an eq. (10) histogram is built from all points: 5 log-spaced rings (centres
//!   0.14–2.3 `m`; beyond the last centre a point's weight fades out, reaching 0 at 4.5 `m`)
//!   × 12 angular bins, each bin summing the points' folded unit tangents, with bilinear
//!   (soft) binning in log-radius and angle so that the distance varies smoothly with the
//!   pose, divided by the number of points;
//! * the distance is eq. (11) summed over the 900 bins and averaged over the anchors: 0 for
//!   identical shapes, exactly symmetric, at most about 1. It costs ≈ 0.5 µs a pair on one
//!   core (one vectorised pass over 900 bins, bound by the divisions): the matrix of 5 760
//!   candidates (`N²/2` pairs, each kept once, in the upper triangle: `2 N²` bytes, 66 MB)
//!   took 4.4 s on the shared 2-core box, and the default's 34 560 (2.4 GB) take about 36
//!   times as long.
//!
//! The medoids minimise the sum over candidates of the distance to their nearest medoid:
//! seeded k-medoids++ initialisation ([`BuildParams::seed`]; D-weighted sampling), then
//! FasterPAM swaps (Schubert & Rousseeuw 2021: eager best swaps, each candidate's gain for all
//! medoids in one `O(N)` pass) until a full pass finds no improving swap (at most
//! [`MAX_SWAP_PASSES`] passes). Everything is deterministic.
//!
//! # Coverage
//!
//! [`BuildParams::holdout`] extra candidates are rendered from poses *not* used for training
//! (random frames of the same takes at random, continuous headings; seeded). For each, the
//! distance to its nearest medoid is compared with the distance to its nearest candidate, for
//! the anchored distance and for the matcher's own pruning score ([`shortlist`]'s normalised
//! representative-shape-context distance with 16 representatives, scored in one call against
//! all medoids and the [`COVERAGE_NEIGHBOURS`] nearest other candidates by the anchored
//! distance, so that both minima share one normalisation). The figures are in
//! [`Provenance::coverage`], with the median distance to a medoid as the scale of an
//! unrelated pair.
//!
//! # Files and the cache
//!
//! [`save_exemplar_set`] writes [`ExemplarSet::to_bytes`] and a provenance sidecar
//! `FILE.json`, each to a temporary file renamed into place. [`default_exemplar_set`] builds
//! the set of [`BuildParams::default`] once and caches it (see [`default_cache_dir`] and
//! [`cache_file_name`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ecpf_core::{BodyModel, BodyShape, BodyState, Camera, Intrinsics, PI, Pt3, Real, dof};
#[cfg(doc)]
use ecpf_vision::ExemplarView;
use ecpf_vision::{
    EXEMPLAR_FORMAT_VERSION, EdgePoint, Exemplar, ExemplarSet, FeatureParams, MatchParams,
    Rasterizer, ShapeContextScratch, ShapeContexts, VisionError, render_exemplar,
    select_representatives, shortlist,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bvh::{Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_states};
use crate::error::{Error, Result};
use crate::gait::{self, Motion, MotionParams};
use crate::progress::Progress;
use crate::synth::{EVALUATION_SEEDS, FOCAL_PX, IMAGE_HEIGHT, IMAGE_WIDTH, subject_shape};

/// Version of the building procedure. Bumped whenever a change of this module changes the
/// exemplars built from the same parameters, so that cached sets are rebuilt.
pub const BUILDER_VERSION: u32 = 1;

/// The CMU takes used for training, under `<shared>/data/mocap/cmu/`.
pub const CMU_TRAINING_FILES: [&str; 2] = ["131_01.bvh", "131_02.bvh"];

/// The CMU take rendered for evaluation (`ecpf synth --bvh`); never used for training.
pub const CMU_EVALUATION_FILE: &str = "131_03.bvh";

/// Most FasterPAM passes over the candidates.
pub const MAX_SWAP_PASSES: usize = 16;

/// Most candidates accepted (the pruning keeps the upper triangle of an `N × N` matrix of
/// `f32` distances: 3.2 GB at this cap, 2.4 GB for the default's 34 560).
pub const MAX_CANDIDATES: usize = 40_000;

/// Margin inside the image that every joint of a candidate must keep, px.
const JOINT_MARGIN_PX: Real = 4.0;

/// One built-in training take: a motion and its seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainingTake {
    /// The motion.
    pub motion: Motion,
    /// Its seed (subject shape and motion variation); never one of [`EVALUATION_SEEDS`].
    pub seed: u64,
}

/// Everything that defines a built exemplar set. The default renders 34 560 candidates and
/// keeps 3 600 (see [`BuildParams::default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BuildParams {
    /// Number of headings of the subject relative to the camera, evenly spaced over the full
    /// turn (36: every 10°).
    pub headings: usize,
    /// Camera elevations above the pelvis, degrees (positive looks down).
    pub elevations_deg: Vec<Real>,
    /// Camera distances from the pelvis, m.
    pub distances_m: Vec<Real>,
    /// Poses sampled evenly over each training take.
    pub frames_per_motion: usize,
    /// The built-in training takes.
    pub motions: Vec<TrainingTake>,
    /// Also train on [`CMU_TRAINING_FILES`] when the shared data folder is there.
    pub include_cmu: bool,
    /// Also train on every take's mirror image (see the module docs), doubling the
    /// candidates.
    pub mirror: bool,
    /// The shared data folder; `None` looks for it as [`shared_dir`] does.
    pub shared_dir: Option<PathBuf>,
    /// Number of exemplars kept (3 600; the paper kept 400, see the module docs); all
    /// candidates when there are fewer.
    pub target: usize,
    /// Number of held-out candidates rendered to measure coverage (0: no coverage figures).
    pub holdout: usize,
    /// Seed of the k-medoids initialisation and of the held-out poses.
    pub seed: u64,
}

impl Default for BuildParams {
    /// 36 headings (every 10°) × elevations 5° and 15° (the built-in rig sees the subject
    /// from 7–11°) × a distance of 5.5 m, 24 poses from each of walk, jog, turn and stop-go
    /// with seeds 101 and 102 and (when the shared folder is there) from each CMU training
    /// walk, each also mirrored: 72 renders a pose, 34 560 candidates (27 648 without CMU),
    /// 3 600 kept, 32 held out for coverage. 583 s in release on two cores, with a peak of
    /// 3.0 GB (the distance matrix's upper triangle is 2.4 GB); the full matrix, read by rows
    /// without gathering, took 503 s and 5.3 GB on the same day (gathering 16 rows at a time,
    /// to read the column half in runs, gained nothing: 576 s). The previous default (12
    /// poses a take, 17 280 candidates, 2 400 kept) took 140 s with a peak of 1.6 GB;
    /// without the mirrored takes 36 s and 0.5 GB. The one before (24 headings, 400 kept, no
    /// mirror) took 33 s: ≈ 20 s rendering, 4.4 s distance matrix, 0.3 s k-medoids, 1.3 s
    /// coverage.
    fn default() -> Self {
        let mut motions = Vec::new();
        for motion in [Motion::Walk, Motion::Jog, Motion::Turn, Motion::StopGo] {
            for seed in [101, 102] {
                motions.push(TrainingTake { motion, seed });
            }
        }
        Self {
            headings: 36,
            elevations_deg: vec![5.0, 15.0],
            distances_m: vec![5.5],
            frames_per_motion: 24,
            motions,
            include_cmu: true,
            mirror: true,
            shared_dir: None,
            target: 3600,
            holdout: 32,
            seed: 0x00ec_0f5e,
        }
    }
}

impl BuildParams {
    /// Checks the parameters: at least one heading, elevation, distance and pose per take;
    /// elevations in [−60°, 80°], distances in [2, 100] m; no training seed in
    /// [`EVALUATION_SEEDS`]; a target of at least 1.
    pub fn validate(&self) -> Result<()> {
        let arg = |name: &'static str, value: String, expected: &str| {
            Err(Error::Argument {
                name,
                value,
                expected: expected.to_string(),
            })
        };
        if !(1..=3600).contains(&self.headings) {
            return arg("headings", self.headings.to_string(), "1 to 3600 headings");
        }
        if self.elevations_deg.is_empty()
            || !self
                .elevations_deg
                .iter()
                .all(|e| e.is_finite() && (-60.0..=80.0).contains(e))
        {
            return arg(
                "elevations",
                format!("{:?}", self.elevations_deg),
                "at least one elevation, each in [-60, 80] degrees",
            );
        }
        if self.distances_m.is_empty()
            || !self
                .distances_m
                .iter()
                .all(|d| d.is_finite() && (2.0..=100.0).contains(d))
        {
            return arg(
                "distances",
                format!("{:?}", self.distances_m),
                "at least one distance, each in [2, 100] m",
            );
        }
        if !(1..=100_000).contains(&self.frames_per_motion) {
            return arg(
                "frames per motion",
                self.frames_per_motion.to_string(),
                "1 to 100000 poses per take",
            );
        }
        if let Some(t) = self
            .motions
            .iter()
            .find(|t| EVALUATION_SEEDS.contains(&t.seed))
        {
            return arg(
                "training seed",
                t.seed.to_string(),
                &format!(
                    "a seed outside the evaluation seeds {EVALUATION_SEEDS:?} (exemplars must \
                     not come from the takes being evaluated)"
                ),
            );
        }
        if self.target == 0 {
            return arg("target", "0".to_string(), "at least 1 exemplar");
        }
        if self.holdout > 10_000 {
            return arg(
                "holdout",
                self.holdout.to_string(),
                "at most 10000 held-out candidates",
            );
        }
        Ok(())
    }
}

/// Where a set came from and how it was pruned: written beside a saved set as `FILE.json`
/// and printed by `ecpf exemplars info`. Deterministic (no clock, no host names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// [`BUILDER_VERSION`] of the builder.
    pub builder_version: u32,
    /// Exemplar file format version.
    pub format_version: u32,
    /// The built-in motions trained on (`walk`, `jog`, `turn`, `stopgo`), without repeats.
    pub motions: Vec<String>,
    /// Their seeds, without repeats.
    pub seeds: Vec<u64>,
    /// Every training take, e.g. `walk seed 101`, `cmu 131_01`.
    pub takes: Vec<String>,
    /// The CMU files trained on (file names).
    pub cmu_files: Vec<String>,
    /// Why no CMU take was used, when CMU was asked for but not found.
    pub cmu_note: Option<String>,
    /// Headings per pose.
    pub headings: usize,
    /// Camera elevations, degrees.
    pub elevations_deg: Vec<Real>,
    /// Camera distances, m.
    pub distances_m: Vec<Real>,
    /// Poses sampled per take.
    pub frames_per_motion: usize,
    /// Training poses in all.
    pub poses: usize,
    /// Candidates rendered (joints in view, edges found).
    pub candidates: usize,
    /// Renders dropped (joints out of the image, or no edges).
    pub rejected: usize,
    /// The requested number of exemplars.
    pub target: usize,
    /// Exemplars kept.
    pub kept: usize,
    /// The pruning distance, in words.
    pub distance: String,
    /// The k-medoids run.
    pub kmedoids: KMedoidsReport,
    /// Coverage of held-out candidates, when [`BuildParams::holdout`] > 0.
    pub coverage: Option<Coverage>,
    /// Hex digest of the cache key (parameters, feature settings, versions, CMU contents).
    pub params_hash: String,
    /// FNV-1a digest (hex) of the set's bytes, to tell whether a sidecar belongs to a file.
    pub set_digest: String,
}

/// What the k-medoids pruning did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KMedoidsReport {
    /// The algorithm, in words.
    pub method: String,
    /// FasterPAM passes run.
    pub passes: usize,
    /// Swaps made.
    pub swaps: usize,
    /// Mean anchored distance from a candidate to its nearest medoid after initialisation.
    pub initial_mean_distance: Real,
    /// The same after the swaps (the k-medoids objective divided by the candidate count).
    pub mean_distance: Real,
}

/// Distances from held-out candidates to the kept set and to all candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Number of held-out candidates rendered.
    pub holdout: usize,
    /// With the anchored shape-context distance of the pruning.
    pub anchored: CoverageStats,
    /// With the matcher's representative-shape-context pruning score ([`shortlist`],
    /// 16 representatives), scored in one call against all medoids and the
    /// [`COVERAGE_NEIGHBOURS`] nearest other candidates by the anchored distance (so the
    /// "nearest candidate" is the nearest among those).
    pub shortlist: CoverageStats,
}

/// Nearest-medoid and nearest-candidate distances of the held-out candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoverageStats {
    /// Mean distance to the nearest medoid.
    pub mean_to_medoid: Real,
    /// 90th percentile of the distance to the nearest medoid.
    pub p90_to_medoid: Real,
    /// Mean distance to the nearest candidate (any, kept or not).
    pub mean_to_candidate: Real,
    /// 90th percentile of the distance to the nearest candidate.
    pub p90_to_candidate: Real,
    /// Mean over the held-out renders of the median distance to a medoid: the scale of a
    /// typical, unrelated pair.
    pub typical: Real,
}

/// One training pose, before it is moved to the origin and turned to the headings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingPose {
    /// The take, e.g. `walk seed 101` or `cmu 131_01`.
    pub take: String,
    /// The take's seed (built-in takes).
    pub seed: Option<u64>,
    /// Frame index in the take, from 0.
    pub frame: usize,
    /// The subject's measurements.
    pub shape: BodyShape,
    /// The pose, in the take's world.
    pub state: BodyState,
}

// ---------------------------------------------------------------------------------------------
// Training takes
// ---------------------------------------------------------------------------------------------

/// The name of a built-in motion, as [`crate::synth::builtin`] spells it.
pub fn motion_name(motion: Motion) -> &'static str {
    match motion {
        Motion::Walk => "walk",
        Motion::Jog => "jog",
        Motion::Turn => "turn",
        Motion::StopGo => "stopgo",
    }
}

/// The shared data folder: `$ECPF_SHARED_DIR`, else `<repo>/../shared`; `None` when it is not
/// a folder.
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("ECPF_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    dir.is_dir().then_some(dir)
}

/// A whole training take.
struct Take {
    label: String,
    seed: Option<u64>,
    model: BodyModel,
    states: Vec<BodyState>,
}

/// The CMU training files found, or why none were.
struct CmuFiles {
    paths: Vec<PathBuf>,
    note: Option<String>,
}

fn cmu_files(params: &BuildParams) -> CmuFiles {
    if !params.include_cmu {
        return CmuFiles {
            paths: Vec::new(),
            note: None,
        };
    }
    let dir = params.shared_dir.clone().or_else(shared_dir);
    let Some(dir) = dir.filter(|d| d.is_dir()) else {
        return CmuFiles {
            paths: Vec::new(),
            note: Some("shared data folder absent: built from the built-in gaits only".to_string()),
        };
    };
    let cmu = dir.join("data/mocap/cmu");
    let paths: Vec<PathBuf> = CMU_TRAINING_FILES
        .iter()
        .map(|f| cmu.join(f))
        .filter(|p| p.is_file())
        .collect();
    let note = (paths.len() < CMU_TRAINING_FILES.len()).then(|| {
        format!(
            "{} of the CMU training files {CMU_TRAINING_FILES:?} found in {}",
            paths.len(),
            cmu.display()
        )
    });
    CmuFiles { paths, note }
}

fn body_model(shape: BodyShape, what: &str) -> Result<BodyModel> {
    BodyModel::new(shape).map_err(|e| Error::Argument {
        name: "body",
        value: format!("{what}: {e}"),
        expected: "measurements in a human range".to_string(),
    })
}

fn load_takes(params: &BuildParams, cmu: &CmuFiles) -> Result<Vec<Take>> {
    let mut takes = Vec::new();
    for t in &params.motions {
        let label = format!("{} seed {}", motion_name(t.motion), t.seed);
        let model = body_model(subject_shape(t.seed), &label)?;
        let states = gait::trajectory(&MotionParams::new(t.motion).with_seed(t.seed), &model)?;
        takes.push(Take {
            label,
            seed: Some(t.seed),
            model,
            states,
        });
    }
    for path in &cmu.paths {
        let bvh = Bvh::load(path)?;
        let import = BvhImport::default();
        let map = JointMap::generic();
        let shape = body_shape_from_bvh(&bvh, &import, &map)?;
        let stem = path
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let label = format!("cmu {stem}");
        let model = body_model(shape, &label)?;
        let states = bvh_states(&bvh, &import, &map, &model)?;
        takes.push(Take {
            label,
            seed: None,
            model,
            states,
        });
    }
    if params.mirror {
        let mirrored: Vec<Take> = takes.iter().map(mirrored_take).collect::<Result<_>>()?;
        takes.extend(mirrored);
    }
    if takes.iter().all(|t| t.states.is_empty()) {
        return Err(Error::Argument {
            name: "training takes",
            value: "none".to_string(),
            expected: "at least one built-in motion or a CMU take".to_string(),
        });
    }
    Ok(takes)
}

/// `take` as its mirror image, labelled `… mirrored` ([`BodyModel::mirrored`]).
fn mirrored_take(take: &Take) -> Result<Take> {
    let states = take
        .states
        .iter()
        .enumerate()
        .map(|(frame, s)| {
            take.model.mirrored(s).ok_or_else(|| Error::Argument {
                name: "training take",
                value: format!("{} frame {frame}", take.label),
                expected: "a pose whose mirror image solves by IK".to_string(),
            })
        })
        .collect::<Result<_>>()?;
    Ok(Take {
        label: format!("{} mirrored", take.label),
        seed: take.seed,
        model: take.model.clone(),
        states,
    })
}

/// Frame indices of `count` poses spread evenly over `len` frames.
fn even_frames(len: usize, count: usize) -> Vec<usize> {
    let count = count.min(len);
    (0..count)
        .map(|i| ((2 * i + 1) * len / (2 * count)).min(len.saturating_sub(1)))
        .collect()
}

/// The training poses of `params`, in build order (take by take, frame by frame).
pub fn training_poses(params: &BuildParams) -> Result<Vec<TrainingPose>> {
    params.validate()?;
    let takes = load_takes(params, &cmu_files(params))?;
    Ok(takes
        .iter()
        .flat_map(|t| {
            even_frames(t.states.len(), params.frames_per_motion)
                .into_iter()
                .map(|frame| TrainingPose {
                    take: t.label.clone(),
                    seed: t.seed,
                    frame,
                    shape: *t.model.shape(),
                    state: t.states[frame],
                })
        })
        .collect())
}

// ---------------------------------------------------------------------------------------------
// Rendering candidates
// ---------------------------------------------------------------------------------------------

/// The cameras of one take: `[elevation][distance]`, looking at the take's mean pelvis
/// height.
fn take_rasterizers(params: &BuildParams, pelvis_z_m: Real) -> Result<Vec<Vec<Rasterizer>>> {
    let intrinsics = Intrinsics {
        fx: FOCAL_PX,
        fy: FOCAL_PX,
        cx: 0.5 * IMAGE_WIDTH as Real,
        cy: 0.5 * IMAGE_HEIGHT as Real,
    };
    let target = Pt3::new(0.0, 0.0, pelvis_z_m);
    params
        .elevations_deg
        .iter()
        .map(|e| {
            params
                .distances_m
                .iter()
                .map(|d| {
                    let el = e.to_radians();
                    // The camera stands on −y and looks along +y (the rest pose faces away).
                    let eye = Pt3::new(0.0, -d * el.cos(), pelvis_z_m + d * el.sin());
                    Camera::look_at(
                        "exemplar",
                        IMAGE_WIDTH,
                        IMAGE_HEIGHT,
                        intrinsics,
                        eye,
                        target,
                    )
                    .map(Rasterizer::new)
                    .map_err(|source| Error::Core {
                        path: PathBuf::from("<exemplar camera>"),
                        location: format!("elevation {e}°, distance {d} m"),
                        source,
                    })
                })
                .collect()
        })
        .collect()
}

/// `state` at the origin (its pelvis height kept) with root yaw `yaw_rad`.
fn placed(state: &BodyState, yaw_rad: Real) -> BodyState {
    let mut s = *state;
    s[dof::ROOT_X] = 0.0;
    s[dof::ROOT_Y] = 0.0;
    s[dof::ROOT_YAW] = yaw_rad;
    s
}

/// One view to render: a pose of a take at a yaw, from an elevation and distance.
#[derive(Debug, Clone, Copy)]
struct ViewJob {
    take: usize,
    frame: usize,
    yaw_rad: Real,
    elevation: usize,
    distance: usize,
}

/// Renders one job; `None` when dropped.
fn render_job(
    job: &ViewJob,
    takes: &[Take],
    rasters: &[Vec<Vec<Rasterizer>>],
    params: &BuildParams,
    features: &FeatureParams,
) -> Result<Option<Exemplar>> {
    let take = &takes[job.take];
    let raster = &rasters[job.take][job.elevation][job.distance];
    let state = placed(&take.states[job.frame], job.yaw_rad);
    let Some(mut e) = render_exemplar(raster, &take.model, &state, features, String::new())? else {
        return Ok(None);
    };
    let (w, h) = (IMAGE_WIDTH as Real, IMAGE_HEIGHT as Real);
    let m = JOINT_MARGIN_PX;
    let inside = e
        .joints_px
        .iter()
        .all(|p| p.x >= m && p.y >= m && p.x <= w - 1.0 - m && p.y <= h - 1.0 - m);
    if !inside || e.points.len() < 3 {
        return Ok(None);
    }
    e.source = format!(
        "{} frame {} heading {}° elevation {}° distance {} m",
        take.label,
        job.frame,
        (e.view.heading_rad.to_degrees().round() as i64).rem_euclid(360),
        params.elevations_deg[job.elevation],
        params.distances_m[job.distance],
    );
    Ok(Some(e))
}

/// Renders every job, in parallel over groups of `group` consecutive jobs, in order; each
/// group is a step of `progress`, which may stop the work between groups.
fn render_all(
    jobs: &[ViewJob],
    group: usize,
    takes: &[Take],
    rasters: &[Vec<Vec<Rasterizer>>],
    params: &BuildParams,
    features: &FeatureParams,
    progress: &dyn Progress,
) -> Result<(Vec<Exemplar>, usize)> {
    let rendered: Vec<Result<Vec<Option<Exemplar>>>> = jobs
        .par_chunks(group.max(1))
        .map(|chunk| {
            crate::progress::check(progress)?;
            let out = chunk
                .iter()
                .map(|j| render_job(j, takes, rasters, params, features))
                .collect();
            progress.advance(chunk.len());
            out
        })
        .collect();
    let mut out = Vec::with_capacity(jobs.len());
    let mut rejected = 0;
    for chunk in rendered {
        for e in chunk? {
            match e {
                Some(e) => out.push(e),
                None => rejected += 1,
            }
        }
    }
    Ok((out, rejected))
}

// ---------------------------------------------------------------------------------------------
// The anchored shape-context distance
// ---------------------------------------------------------------------------------------------

/// Anchor grid, in mean pairwise distances from the centroid (x right, y down).
const ANCHOR_X: [f32; 3] = [-0.4, 0.0, 0.4];
const ANCHOR_Y: [f32; 5] = [-1.2, -0.6, 0.0, 0.6, 1.2];
const ANCHORS: usize = ANCHOR_X.len() * ANCHOR_Y.len();
/// Rings and angular bins of an anchor's histogram.
const RINGS: usize = 5;
const SECTORS: usize = 12;
/// Radius of the first ring's inner edge, mean distances; rings double outwards, their
/// centres at `R0 · 2^(b + ½)`.
const R0: f32 = 0.1;
/// Bins of one descriptor, padded to the kernel's lanes.
const BINS: usize = ANCHORS * RINGS * SECTORS;
const LANES: usize = 8;
const PADDED: usize = BINS.div_ceil(LANES) * LANES;
/// Floats of one descriptor: planar `[x | y | norm]`.
const DESCRIPTOR_LEN: usize = 3 * PADDED;

/// Folds a tangent to unit length in the half-plane `ty > 0` (or `ty = 0, tx ≥ 0`), as the
/// shape contexts do.
fn fold(tx: f32, ty: f32) -> (f32, f32) {
    let len = tx.hypot(ty);
    let (tx, ty) = if len > 0.0 && len.is_finite() {
        (tx / len, ty / len)
    } else {
        (0.0, 0.0)
    };
    if ty < 0.0 || (ty == 0.0 && tx < 0.0) {
        (-tx, -ty)
    } else {
        (tx, ty)
    }
}

/// The anchored descriptor of `points` into `out` (length [`DESCRIPTOR_LEN`]).
fn anchored_descriptor(points: &[EdgePoint], out: &mut [f32]) {
    out.fill(0.0);
    let n = points.len();
    if n < 2 {
        return;
    }
    let (mut cx, mut cy) = (0.0f64, 0.0f64);
    for p in points {
        cx += f64::from(p.x_px);
        cy += f64::from(p.y_px);
    }
    let (cx, cy) = ((cx / n as f64) as f32, (cy / n as f64) as f32);
    let mut sum = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            sum += f64::from((a.x_px - b.x_px).hypot(a.y_px - b.y_px));
        }
    }
    let mean = (sum / (n as f64 * (n as f64 - 1.0) / 2.0)) as f32;
    if !(mean > 0.0 && mean.is_finite()) {
        return;
    }
    let weight = 1.0 / n as f32;
    let (xs, rest) = out.split_at_mut(PADDED);
    let (ys, norms) = rest.split_at_mut(PADDED);
    let sector = std::f32::consts::TAU / SECTORS as f32;
    for (k, (&ax, &ay)) in ANCHOR_Y
        .iter()
        .flat_map(|y| ANCHOR_X.iter().map(move |x| (x, y)))
        .enumerate()
    {
        let base = k * RINGS * SECTORS;
        for p in points {
            let dx = (p.x_px - cx) / mean - ax;
            let dy = (p.y_px - cy) / mean - ay;
            let r = dx.hypot(dy);
            if !r.is_finite() {
                continue;
            }
            // Ring coordinate: 0 at the first ring's centre, 1 at the next one's.
            let s = (r.max(1e-6) / R0).log2() - 0.5;
            if s >= RINGS as f32 {
                continue;
            }
            let (r0, r1, fr) = if s <= 0.0 {
                (0, 0, 0.0)
            } else {
                let f = s.floor();
                (f as usize, f as usize + 1, s - f)
            };
            let mut t = dy.atan2(dx) / sector - 0.5;
            if t < 0.0 {
                t += SECTORS as f32;
            }
            let f = t.floor();
            let a0 = (f as usize) % SECTORS;
            let a1 = (a0 + 1) % SECTORS;
            let fa = t - f;
            let (tx, ty) = fold(p.tangent_x, p.tangent_y);
            for (ring, wr) in [(r0, 1.0 - fr), (r1, fr)] {
                if ring >= RINGS || wr <= 0.0 {
                    continue;
                }
                for (a, wa) in [(a0, 1.0 - fa), (a1, fa)] {
                    let w = weight * wr * wa;
                    let i = base + ring * SECTORS + a;
                    xs[i] += w * tx;
                    ys[i] += w * ty;
                }
            }
        }
    }
    for ((nrm, &x), &y) in norms.iter_mut().zip(xs.iter()).zip(ys.iter()) {
        *nrm = x.hypot(y);
    }
}

/// Eq. (11) between two anchored descriptors, averaged over the anchors.
#[inline]
fn anchored_distance(a: &[f32], b: &[f32]) -> f32 {
    let (ax, rest) = a.split_at(PADDED);
    let (ay, an) = rest.split_at(PADDED);
    let (bx, rest) = b.split_at(PADDED);
    let (by, bn) = rest.split_at(PADDED);
    let mut acc = [0.0f32; LANES];
    for ((((x1, y1), n1), (x2, y2)), n2) in ax
        .chunks_exact(LANES)
        .zip(ay.chunks_exact(LANES))
        .zip(an.chunks_exact(LANES))
        .zip(bx.chunks_exact(LANES).zip(by.chunks_exact(LANES)))
        .zip(bn.chunks_exact(LANES))
    {
        for l in 0..LANES {
            let dx = x1[l] - x2[l];
            let dy = y1[l] - y2[l];
            acc[l] += (dx * dx + dy * dy) / (n1[l] + n2[l] + f32::MIN_POSITIVE);
        }
    }
    let mut s = 0.0f32;
    for v in acc {
        s += v;
    }
    0.5 * s / ANCHORS as f32
}

/// The anchored shape-context distance between two point sets (see the
/// [module docs](self)): 0 for identical shapes, translation and scale invariant, symmetric.
pub fn anchored_shape_distance(a: &[EdgePoint], b: &[EdgePoint]) -> Real {
    let mut da = vec![0.0f32; DESCRIPTOR_LEN];
    let mut db = vec![0.0f32; DESCRIPTOR_LEN];
    anchored_descriptor(a, &mut da);
    anchored_descriptor(b, &mut db);
    Real::from(anchored_distance(&da, &db))
}

/// Anchored descriptors of many exemplars, `DESCRIPTOR_LEN` floats each (parallel).
fn descriptors_of(exemplars: &[Exemplar]) -> Vec<f32> {
    let mut d = vec![0.0f32; exemplars.len() * DESCRIPTOR_LEN];
    d.par_chunks_mut(DESCRIPTOR_LEN)
        .zip(exemplars.par_iter())
        .for_each(|(out, e)| anchored_descriptor(&e.points, out));
    d
}

/// The symmetric `n × n` matrix of anchored distances between candidates, zero on the
/// diagonal, stored as its strict upper triangle: `2 n (n − 1)` bytes, half the full matrix's
/// (2.4 GB for the default set's 34 560 candidates).
struct DistanceMatrix {
    n: usize,
    /// Row `i`'s entries `j > i`, row after row.
    upper: Vec<f32>,
}

impl DistanceMatrix {
    /// Computes every entry once (parallel over rows; `progress` counts rows and may stop
    /// the work).
    fn of(desc: &[f32], progress: &dyn Progress) -> Result<Self> {
        let n = desc.len() / DESCRIPTOR_LEN;
        let mut upper = vec![0.0f32; n * n.saturating_sub(1) / 2];
        let mut rows = Vec::with_capacity(n);
        let mut rest = upper.as_mut_slice();
        for i in 0..n {
            let (row, tail) = rest.split_at_mut(n - i - 1);
            rows.push((i, row));
            rest = tail;
        }
        rows.into_par_iter().try_for_each(|(i, row)| {
            crate::progress::check(progress)?;
            let a = &desc[i * DESCRIPTOR_LEN..(i + 1) * DESCRIPTOR_LEN];
            for (k, o) in row.iter_mut().enumerate() {
                let j = i + 1 + k;
                *o = anchored_distance(a, &desc[j * DESCRIPTOR_LEN..(j + 1) * DESCRIPTOR_LEN]);
            }
            progress.advance(1);
            Ok::<(), Error>(())
        })?;
        Ok(Self { n, upper })
    }

    /// Where row `i`'s entries `j > i` start in `upper`.
    fn offset(&self, i: usize) -> usize {
        i * (2 * self.n - i - 1) / 2
    }

    /// The distance between candidates `i` and `j`.
    fn get(&self, i: usize, j: usize) -> f32 {
        let (a, b) = match i.cmp(&j) {
            std::cmp::Ordering::Equal => return 0.0,
            std::cmp::Ordering::Less => (i, j),
            std::cmp::Ordering::Greater => (j, i),
        };
        self.upper[self.offset(a) + b - a - 1]
    }

    /// Row `i` of the full matrix into `out`.
    fn row_into(&self, i: usize, out: &mut Vec<f32>) {
        out.clear();
        out.extend((0..i).map(|j| self.get(j, i)));
        out.push(0.0);
        let start = self.offset(i);
        out.extend_from_slice(&self.upper[start..start + self.n - i - 1]);
    }
}

// ---------------------------------------------------------------------------------------------
// k-medoids
// ---------------------------------------------------------------------------------------------

/// The result of [`k_medoids`].
#[derive(Debug, Clone, PartialEq)]
struct Medoids {
    /// Medoid indices, ascending.
    indices: Vec<usize>,
    passes: usize,
    swaps: usize,
    initial_mean: f64,
    mean: f64,
}

/// Nearest and second-nearest medoid (slots) of every point.
struct Assignment {
    nearest: Vec<usize>,
    d_nearest: Vec<f32>,
    second: Vec<usize>,
    d_second: Vec<f32>,
}

impl Assignment {
    fn new(n: usize) -> Self {
        Self {
            nearest: vec![0; n],
            d_nearest: vec![f32::INFINITY; n],
            second: vec![0; n],
            d_second: vec![f32::INFINITY; n],
        }
    }

    /// Recomputes point `o` over all medoids.
    fn refresh(&mut self, o: usize, medoids: &[usize], d: &DistanceMatrix) {
        let (mut b1, mut d1, mut b2, mut d2) = (0, f32::INFINITY, 0, f32::INFINITY);
        for (slot, &m) in medoids.iter().enumerate() {
            let v = d.get(m, o);
            if v < d1 {
                (b2, d2) = (b1, d1);
                (b1, d1) = (slot, v);
            } else if v < d2 {
                (b2, d2) = (slot, v);
            }
        }
        self.nearest[o] = b1;
        self.d_nearest[o] = d1;
        self.second[o] = b2;
        self.d_second[o] = d2;
    }

    fn total(&self) -> f64 {
        self.d_nearest.iter().map(|&v| f64::from(v)).sum()
    }
}

/// k-medoids of `n` points with distance matrix `d`: seeded k-medoids++ initialisation, then
/// FasterPAM swaps (see the [module docs](self)). Requires `1 ≤ k < n`. `progress` counts
/// the swap passes and may stop the work between candidates.
fn k_medoids(d: &DistanceMatrix, k: usize, seed: u64, progress: &dyn Progress) -> Result<Medoids> {
    let n = d.n;
    let mut row = Vec::with_capacity(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut is_medoid = vec![false; n];
    let mut medoids = Vec::with_capacity(k);
    let first = rng.random_range(0..n);
    medoids.push(first);
    is_medoid[first] = true;
    d.row_into(first, &mut row);
    let mut nearest: Vec<f32> = row.clone();
    while medoids.len() < k {
        let total: f64 = nearest.iter().map(|&v| f64::from(v)).sum();
        let pick = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut pick = None;
            for (i, &v) in nearest.iter().enumerate() {
                if is_medoid[i] || v <= 0.0 {
                    continue;
                }
                u -= f64::from(v);
                pick = Some(i);
                if u < 0.0 {
                    break;
                }
            }
            pick
        } else {
            None
        };
        // All remaining points coincide with a medoid: take the first non-medoid.
        let Some(pick) = pick.or_else(|| (0..n).find(|&i| !is_medoid[i])) else {
            break;
        };
        medoids.push(pick);
        is_medoid[pick] = true;
        d.row_into(pick, &mut row);
        for (v, &e) in nearest.iter_mut().zip(&row) {
            if e < *v {
                *v = e;
            }
        }
    }

    let mut a = Assignment::new(n);
    for o in 0..n {
        a.refresh(o, &medoids, d);
    }
    let initial_mean = a.total() / n as f64;
    let kk = medoids.len();
    if kk == 1 {
        // One medoid (no second-nearest distances): the exact 1-medoid, the point with the
        // smallest distance sum (ties: lowest index).
        let sums: Vec<f64> = (0..n)
            .map(|i| {
                d.row_into(i, &mut row);
                row.iter().map(|&v| f64::from(v)).sum()
            })
            .collect();
        let mut best = 0;
        for (i, &v) in sums.iter().enumerate() {
            if v < sums[best] {
                best = i;
            }
        }
        return Ok(Medoids {
            indices: vec![best],
            passes: 1,
            swaps: usize::from(best != medoids[0]),
            initial_mean,
            mean: sums[best] / n as f64,
        });
    }
    let mut removal = vec![0.0f64; kk];
    let compute_removal = |a: &Assignment, removal: &mut [f64]| {
        removal.fill(0.0);
        for o in 0..n {
            removal[a.nearest[o]] += f64::from(a.d_second[o]) - f64::from(a.d_nearest[o]);
        }
    };
    compute_removal(&a, &mut removal);
    let mut delta = vec![0.0f64; kk];
    let (mut passes, mut swaps) = (0, 0);
    let mut last_swap: Option<usize> = None;
    // A tolerance keeps rounding from swapping back and forth between equal configurations.
    let tol = -1e-7 * initial_mean.max(f64::MIN_POSITIVE);
    'passes: while passes < MAX_SWAP_PASSES {
        passes += 1;
        let mut swapped = false;
        for c in 0..n {
            if c % 1024 == 0 {
                crate::progress::check(progress)?;
            }
            if last_swap == Some(c) && !swapped {
                break 'passes;
            }
            if is_medoid[c] {
                continue;
            }
            delta.copy_from_slice(&removal);
            let mut gain = 0.0f64;
            d.row_into(c, &mut row);
            for (o, &v) in row.iter().enumerate() {
                let (dn, ds) = (a.d_nearest[o], a.d_second[o]);
                if v < dn {
                    gain += f64::from(v) - f64::from(dn);
                    delta[a.nearest[o]] += f64::from(dn) - f64::from(ds);
                } else if v < ds {
                    delta[a.nearest[o]] += f64::from(v) - f64::from(ds);
                }
            }
            let mut best = 0;
            for (slot, &v) in delta.iter().enumerate() {
                if v < delta[best] {
                    best = slot;
                }
            }
            let change = delta[best] + gain;
            if change < tol {
                let old = medoids[best];
                is_medoid[old] = false;
                is_medoid[c] = true;
                medoids[best] = c;
                for (o, &v) in row.iter().enumerate() {
                    if a.nearest[o] == best || a.second[o] == best {
                        a.refresh(o, &medoids, d);
                    } else if v < a.d_nearest[o] {
                        a.second[o] = a.nearest[o];
                        a.d_second[o] = a.d_nearest[o];
                        a.nearest[o] = best;
                        a.d_nearest[o] = v;
                    } else if v < a.d_second[o] {
                        a.second[o] = best;
                        a.d_second[o] = v;
                    }
                }
                compute_removal(&a, &mut removal);
                swaps += 1;
                swapped = true;
                last_swap = Some(c);
            }
        }
        progress.advance(1);
        if !swapped {
            break;
        }
    }
    let mean = a.total() / n as f64;
    medoids.sort_unstable();
    Ok(Medoids {
        indices: medoids,
        passes,
        swaps,
        initial_mean,
        mean,
    })
}

// ---------------------------------------------------------------------------------------------
// Building
// ---------------------------------------------------------------------------------------------

/// Mean and 90th percentile.
fn mean_p90(values: &[f64]) -> (Real, Real) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let i = ((0.9 * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    (mean, v[i])
}

fn stats(to_medoid: &[f64], to_candidate: &[f64], typical: &[f64]) -> CoverageStats {
    let (mean_to_medoid, p90_to_medoid) = mean_p90(to_medoid);
    let (mean_to_candidate, p90_to_candidate) = mean_p90(to_candidate);
    CoverageStats {
        mean_to_medoid,
        p90_to_medoid,
        mean_to_candidate,
        p90_to_candidate,
        typical: mean_p90(typical).0,
    }
}

/// The median of finite values (0 when there are none).
fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Candidates compared with each held-out render by the shortlist score, besides the medoids:
/// its nearest by the anchored distance.
pub const COVERAGE_NEIGHBOURS: usize = 256;

/// Coverage of `held` by the medoids `kept` (ascending) of `candidates`.
fn coverage(
    held: &[Exemplar],
    candidates: &[Exemplar],
    desc: &[f32],
    kept: &[usize],
    features: &FeatureParams,
    progress: &dyn Progress,
) -> Result<Coverage> {
    let n = candidates.len();
    let params = features.shape_context;
    let contexts_of = |e: &Exemplar| -> Result<ShapeContexts> {
        let mut sc = ShapeContexts::new();
        let mut scratch = ShapeContextScratch::default();
        ShapeContexts::compute_into(&e.points, &params, &mut scratch, &mut sc)?;
        Ok(sc)
    };
    let kept_contexts: Vec<ShapeContexts> = kept
        .par_iter()
        .map(|&k| contexts_of(&candidates[k]))
        .collect::<Result<_>>()?;
    let mut is_kept = vec![false; n];
    for &k in kept {
        is_kept[k] = true;
    }
    let held_desc = descriptors_of(held);
    let r = MatchParams::default().representatives;
    let mut scratch = ShapeContextScratch::default();
    let mut query = ShapeContexts::new();
    let mut reps = Vec::new();
    let mut ranked = Vec::new();
    let (mut anchored_medoid, mut anchored_all) = (Vec::new(), Vec::new());
    let (mut short_medoid, mut short_all) = (Vec::new(), Vec::new());
    let (mut anchored_typical, mut short_typical) = (Vec::new(), Vec::new());
    for (h, hd) in held.iter().zip(held_desc.chunks_exact(DESCRIPTOR_LEN)) {
        crate::progress::check(progress)?;
        let dist: Vec<f32> = desc
            .par_chunks_exact(DESCRIPTOR_LEN)
            .map(|c| anchored_distance(hd, c))
            .collect();
        let best_kept = kept.iter().map(|&j| dist[j]).fold(f32::INFINITY, f32::min);
        let best_all = dist.iter().copied().fold(f32::INFINITY, f32::min);
        anchored_medoid.push(f64::from(best_kept));
        anchored_all.push(f64::from(best_all));
        anchored_typical.push(median(kept.iter().map(|&j| f64::from(dist[j]))));

        // The shortlist score against the medoids and the nearest non-medoids, in one call
        // so that both minima share one normalisation.
        let mut order: Vec<usize> = (0..n).filter(|&j| !is_kept[j]).collect();
        let by_distance = |a: &usize, b: &usize| dist[*a].total_cmp(&dist[*b]).then(a.cmp(b));
        let m = COVERAGE_NEIGHBOURS.min(order.len());
        if m < order.len() && m > 0 {
            order.select_nth_unstable_by(m - 1, by_distance);
        }
        order.truncate(m);
        order.sort_unstable();
        let neighbour_contexts: Vec<ShapeContexts> = order
            .par_iter()
            .map(|&j| contexts_of(&candidates[j]))
            .collect::<Result<_>>()?;
        let list: Vec<&ShapeContexts> = kept_contexts
            .iter()
            .chain(neighbour_contexts.iter())
            .collect();
        ShapeContexts::compute_into(&h.points, &params, &mut scratch, &mut query)?;
        select_representatives(&h.points, r.min(h.points.len()), &mut reps);
        shortlist(&query, &reps, &list, list.len(), &mut ranked)?;
        let all = ranked.first().map_or(f64::INFINITY, |&(_, s)| s);
        let medoid = ranked
            .iter()
            .find(|&&(j, _)| j < kept.len())
            .map_or(f64::INFINITY, |&(_, s)| s);
        short_all.push(all);
        short_medoid.push(medoid);
        short_typical.push(median(
            ranked
                .iter()
                .filter(|&&(j, _)| j < kept.len())
                .map(|&(_, s)| s),
        ));
        progress.advance(1);
    }
    Ok(Coverage {
        holdout: held.len(),
        anchored: stats(&anchored_medoid, &anchored_all, &anchored_typical),
        shortlist: stats(&short_medoid, &short_all, &short_typical),
    })
}

const DISTANCE_DESCRIPTION: &str = "anchored shape contexts: eq. (11) over 15 fixed anchors \
     (3 x 5 grid in mean-pairwise-distance units about the centroid), 5 rings x 12 sectors of \
     soft-binned folded tangents each, averaged over the anchors";

/// Builds the exemplar set of `params` (see the [module docs](self)): renders the candidates,
/// keeps `target` k-medoids of them, measures coverage on held-out renders. Deterministic:
/// the same parameters (and CMU files) give byte-identical [`ExemplarSet::to_bytes`] and the
/// same provenance.
pub fn build_exemplar_set(params: &BuildParams) -> Result<(ExemplarSet, Provenance)> {
    build_exemplar_set_with(params, &crate::progress::Silent)
}

/// [`build_exemplar_set`], telling `progress` each stage (rendering, distances, k-medoids,
/// coverage) and stopping with [`Error::Interrupted`] when it says so.
pub fn build_exemplar_set_with(
    params: &BuildParams,
    progress: &dyn Progress,
) -> Result<(ExemplarSet, Provenance)> {
    params.validate()?;
    let features = FeatureParams::default();
    let cmu = cmu_files(params);
    let takes = load_takes(params, &cmu)?;
    let rasters: Vec<Vec<Vec<Rasterizer>>> = takes
        .iter()
        .map(|t| {
            let frames = even_frames(t.states.len(), params.frames_per_motion);
            let z = frames
                .iter()
                .map(|&f| t.states[f][dof::ROOT_Z])
                .sum::<Real>()
                / frames.len().max(1) as Real;
            take_rasterizers(params, z)
        })
        .collect::<Result<_>>()?;

    let (ne, nd) = (params.elevations_deg.len(), params.distances_m.len());
    let mut jobs = Vec::new();
    let mut poses = 0;
    for (ti, t) in takes.iter().enumerate() {
        for frame in even_frames(t.states.len(), params.frames_per_motion) {
            poses += 1;
            for h in 0..params.headings {
                let yaw_rad = 2.0 * PI * h as Real / params.headings as Real;
                for elevation in 0..ne {
                    for distance in 0..nd {
                        jobs.push(ViewJob {
                            take: ti,
                            frame,
                            yaw_rad,
                            elevation,
                            distance,
                        });
                    }
                }
            }
        }
    }
    if jobs.len() > MAX_CANDIDATES {
        return Err(Error::Argument {
            name: "candidates",
            value: jobs.len().to_string(),
            expected: format!(
                "at most {MAX_CANDIDATES} renders (poses × headings × elevations × distances)"
            ),
        });
    }
    let group = params.headings * ne * nd;
    progress.stage(&format!("rendering {} candidates", jobs.len()), jobs.len());
    let (candidates, rejected) =
        render_all(&jobs, group, &takes, &rasters, params, &features, progress)?;
    if candidates.is_empty() {
        return Err(Error::Argument {
            name: "candidates",
            value: "0 renders in view".to_string(),
            expected: "views that show the whole body (check the distances)".to_string(),
        });
    }

    // Held-out renders: random frames and continuous headings (not the training poses).
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed ^ 0x0068_6f6c_646f_7574); // "holdout"
    let held_jobs: Vec<ViewJob> = (0..params.holdout)
        .map(|_| {
            let take = rng.random_range(0..takes.len());
            let len = takes[take].states.len().max(1);
            ViewJob {
                take,
                frame: rng.random_range(0..len),
                yaw_rad: rng.random::<Real>() * 2.0 * PI,
                elevation: rng.random_range(0..ne),
                distance: rng.random_range(0..nd),
            }
        })
        .filter(|j| !takes[j.take].states.is_empty())
        .collect();
    let (held, _) = render_all(
        &held_jobs,
        1,
        &takes,
        &rasters,
        params,
        &features,
        &crate::progress::Cancel(progress),
    )?;

    let n = candidates.len();
    let desc = descriptors_of(&candidates);
    let medoids = if params.target >= n {
        Medoids {
            indices: (0..n).collect(),
            passes: 0,
            swaps: 0,
            initial_mean: 0.0,
            mean: 0.0,
        }
    } else {
        progress.stage(&format!("comparing {n} candidates pairwise"), n);
        let distances = DistanceMatrix::of(&desc, progress)?;
        progress.stage(
            &format!("choosing {} exemplars (k-medoids)", params.target),
            MAX_SWAP_PASSES,
        );
        k_medoids(&distances, params.target, params.seed, progress)?
    };
    let coverage = if held.is_empty() {
        None
    } else {
        progress.stage(
            &format!("measuring coverage on {} held-out views", held.len()),
            held.len(),
        );
        Some(coverage(
            &held,
            &candidates,
            &desc,
            &medoids.indices,
            &features,
            progress,
        )?)
    };
    drop(desc);

    let mut is_kept = vec![false; n];
    for &k in &medoids.indices {
        is_kept[k] = true;
    }
    let kept: Vec<Exemplar> = candidates
        .into_iter()
        .zip(is_kept)
        .filter_map(|(e, k)| k.then_some(e))
        .collect();
    let set = ExemplarSet::new(features.shape_context, kept)?;

    let mut motions: Vec<String> = Vec::new();
    let mut seeds: Vec<u64> = Vec::new();
    for t in &params.motions {
        let name = motion_name(t.motion).to_string();
        if !motions.contains(&name) {
            motions.push(name);
        }
        if !seeds.contains(&t.seed) {
            seeds.push(t.seed);
        }
    }
    let provenance = Provenance {
        builder_version: BUILDER_VERSION,
        format_version: EXEMPLAR_FORMAT_VERSION,
        motions,
        seeds,
        takes: takes.iter().map(|t| t.label.clone()).collect(),
        cmu_files: cmu
            .paths
            .iter()
            .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
            .collect(),
        cmu_note: cmu.note.clone(),
        headings: params.headings,
        elevations_deg: params.elevations_deg.clone(),
        distances_m: params.distances_m.clone(),
        frames_per_motion: params.frames_per_motion,
        poses,
        candidates: n,
        rejected,
        target: params.target,
        kept: set.len(),
        distance: DISTANCE_DESCRIPTION.to_string(),
        kmedoids: KMedoidsReport {
            method: format!(
                "k-medoids++ initialisation (seed {}), then FasterPAM swaps to convergence \
                 (at most {MAX_SWAP_PASSES} passes)",
                params.seed
            ),
            passes: medoids.passes,
            swaps: medoids.swaps,
            initial_mean_distance: medoids.initial_mean,
            mean_distance: medoids.mean,
        },
        coverage,
        params_hash: format!("{:016x}", cache_key_with(params, &cmu)?),
        set_digest: format!("{:016x}", fnv1a64(&set.to_bytes())),
    };
    Ok((set, provenance))
}

// ---------------------------------------------------------------------------------------------
// Files
// ---------------------------------------------------------------------------------------------

/// 64-bit FNV-1a.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn io_error(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn cache_key_with(params: &BuildParams, cmu: &CmuFiles) -> Result<u64> {
    let mut text = String::new();
    let motions: Vec<String> = params
        .motions
        .iter()
        .map(|t| format!("{} {}", motion_name(t.motion), t.seed))
        .collect();
    let _ = write!(
        text,
        "ecpf exemplars builder {BUILDER_VERSION} format {EXEMPLAR_FORMAT_VERSION}\n\
         features {:?}\nheadings {}\nelevations {:?}\ndistances {:?}\nframes {}\n\
         motions {:?}\ncmu {}\nmirror {}\ntarget {}\nholdout {}\nseed {}\n",
        FeatureParams::default(),
        params.headings,
        params.elevations_deg,
        params.distances_m,
        params.frames_per_motion,
        motions,
        params.include_cmu,
        params.mirror,
        params.target,
        params.holdout,
        params.seed,
    );
    for path in &cmu.paths {
        let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
        let name = path.file_name().map(|f| f.to_string_lossy().into_owned());
        let _ = writeln!(text, "cmu file {name:?} {:016x}", fnv1a64(&bytes));
    }
    Ok(fnv1a64(text.as_bytes()))
}

/// The cache file name of `params`: `exemplars-v{format}-{hash}.ecpfx`, where the hash covers
/// the parameters, the feature settings, [`BUILDER_VERSION`] and the contents of the CMU files
/// used, so a change of any of them rebuilds.
pub fn cache_file_name(params: &BuildParams) -> Result<String> {
    let key = cache_key_with(params, &cmu_files(params))?;
    Ok(format!(
        "exemplars-v{EXEMPLAR_FORMAT_VERSION}-{key:016x}.ecpfx"
    ))
}

/// The provenance sidecar of an exemplar file: `FILE.json`.
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".json");
    PathBuf::from(name)
}

/// Saves `set` to `path` ([`ExemplarSet::to_bytes`]) and `provenance` to its sidecar
/// ([`sidecar_path`], pretty JSON), each written to a temporary file and renamed into place.
/// An existing `path` is an [`std::io::ErrorKind::AlreadyExists`] error unless `force`.
pub fn save_exemplar_set(
    set: &ExemplarSet,
    provenance: &Provenance,
    path: &Path,
    force: bool,
) -> Result<()> {
    if !force && path.exists() {
        return Err(io_error(
            path,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the file exists (use --force to overwrite it)",
            ),
        ));
    }
    let json = serde_json::to_vec_pretty(provenance).map_err(|e| Error::Invalid {
        path: sidecar_path(path),
        location: "provenance".to_string(),
        message: e.to_string(),
    })?;
    crate::atomic::write_file(&sidecar_path(path), &json)?;
    crate::atomic::write_file(path, &set.to_bytes())
}

/// Loads an exemplar set saved by [`save_exemplar_set`]. A missing file is an
/// [`Error::Io`]; a wrong magic word or version, a truncated or corrupted file is an
/// [`Error::Invalid`] naming the file and the byte offset.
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

// ---------------------------------------------------------------------------------------------
// The cache
// ---------------------------------------------------------------------------------------------

/// The per-user cache folder: `$ECPF_CACHE_DIR`, else `$XDG_CACHE_HOME/ecpf` (an absolute
/// path only, as the XDG specification asks), else `$HOME/.cache/ecpf`; `None` when none is
/// set.
pub fn default_cache_dir() -> Option<PathBuf> {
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

/// How [`cached_exemplar_set_with_status`] got its set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheStatus {
    /// Loaded from this cache file.
    Loaded(PathBuf),
    /// Built and written to this cache file.
    Built(PathBuf),
    /// Built, but the cache could not be written (the reason); the set lives in memory only.
    BuiltUncached(String),
}

/// The set of `params` from the cache folder `dir` ([`cache_file_name`]), or built and cached
/// there. A cache file that cannot be read or is invalid is rebuilt and replaced; a cache that
/// cannot be written leaves the built set in memory ([`CacheStatus::BuiltUncached`]).
pub fn cached_exemplar_set_with_status(
    dir: &Path,
    params: &BuildParams,
    progress: &dyn Progress,
) -> Result<(ExemplarSet, CacheStatus)> {
    params.validate()?;
    let path = dir.join(cache_file_name(params)?);
    if let Ok(set) = load_exemplar_set(&path) {
        return Ok((set, CacheStatus::Loaded(path)));
    }
    let (set, provenance) = build_exemplar_set_with(params, progress)?;
    let status = match std::fs::create_dir_all(dir)
        .map_err(|e| io_error(dir, e))
        .and_then(|()| save_exemplar_set(&set, &provenance, &path, true))
    {
        Ok(()) => CacheStatus::Built(path),
        Err(e) => CacheStatus::BuiltUncached(e.to_string()),
    };
    Ok((set, status))
}

/// [`cached_exemplar_set_with_status`] without the status or progress.
pub fn cached_exemplar_set_in(dir: &Path, params: &BuildParams) -> Result<ExemplarSet> {
    cached_exemplar_set_with_status(dir, params, &crate::progress::Silent).map(|(set, _)| set)
}

/// The default exemplar set ([`BuildParams::default`]): loaded from the cache folder
/// ([`default_cache_dir`]), or built on first use and cached there (`progress` hears of the
/// build and may stop it); built in memory when there is no cache folder or it cannot be
/// written.
pub fn default_exemplar_set(progress: &dyn Progress) -> Result<(ExemplarSet, CacheStatus)> {
    let params = BuildParams::default();
    match default_cache_dir() {
        Some(dir) => cached_exemplar_set_with_status(&dir, &params, progress),
        None => build_exemplar_set_with(&params, progress).map(|(set, _)| {
            (
                set,
                CacheStatus::BuiltUncached("no cache folder".to_string()),
            )
        }),
    }
}

// ---------------------------------------------------------------------------------------------
// Info
// ---------------------------------------------------------------------------------------------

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_triangular_distance_matrix_reads_as_the_full_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [0usize, 1, 2, 5, 9] {
            let desc: Vec<f32> = (0..n * DESCRIPTOR_LEN).map(|_| rng.random()).collect();
            let at = |i: usize| &desc[i * DESCRIPTOR_LEN..(i + 1) * DESCRIPTOR_LEN];
            let d = DistanceMatrix::of(&desc, &crate::progress::Silent).unwrap();
            assert_eq!(d.upper.len(), n * n.saturating_sub(1) / 2);
            let mut row = Vec::new();
            for i in 0..n {
                d.row_into(i, &mut row);
                assert_eq!(row.len(), n);
                for (j, &read) in row.iter().enumerate() {
                    let full = match i.cmp(&j) {
                        std::cmp::Ordering::Equal => 0.0,
                        std::cmp::Ordering::Less => anchored_distance(at(i), at(j)),
                        std::cmp::Ordering::Greater => anchored_distance(at(j), at(i)),
                    };
                    assert_eq!(d.get(i, j).to_bits(), full.to_bits(), "({i}, {j}) of {n}");
                    assert_eq!(read.to_bits(), full.to_bits(), "row {i}, {j} of {n}");
                }
            }
        }
    }
}
