//! The evaluation suite: the takes ([`suite_takes`]), written once as sequence folders of JPEG
//! frames without masks ([`materialize`]), and every filter run on each under every condition
//! ([`run_take`]) into one table ([`SuiteRow`]).
//!
//! A row is one filter on one take under one condition: the initialisation (`--init gt` or
//! `--init auto`) and whether the tracker is given the subject's measurements (the sequence's
//! `body`) or has to do without: the paper's Table 2 body, which EC-PF scales to the stature it
//! reads from the frames ([`ecpf_vision::Tracker::with_stature_from_frames`]) and the baselines
//! keep as it is. EC-PF runs 500 particles, the classic PF
//! 500 and the APF 100 × 5 layers: the same likelihood evaluations a frame.

use std::path::{Path, PathBuf};

use ecpf_core::{BodyModel, BodyShape, Real};
use ecpf_vision::{
    ExemplarMatcher, FilterKind, Progress, SilhouetteParams, Tracker, TrackerConfig,
};
use serde::Serialize;

use super::figure::Clothing;
use super::studio::{Look, Pattern};
use super::take::{EvalTake, EvalTakeSpec, Shot};
use crate::error::{Error, Result};
use crate::metrics::joint_error_mm;
use crate::run::{FrameRecord, FrameSink, InitMode, RunOptions, run_tracker};
use crate::sequence::{FrameFormat, Sequence, WriteOptions, write_sequence};
use crate::source::FrameSource;

/// Version of the suite's takes: bump it when a take's frames change, so that materialised
/// folders are written anew.
pub const SUITE_VERSION: u32 = 1;

const fn shot(
    distance_m: Real,
    height_m: Real,
    azimuth_deg: Real,
    focal_px: Real,
    size: (u32, u32),
) -> Shot {
    Shot {
        distance_m,
        height_m,
        azimuth_deg,
        focal_px,
        width_px: size.0,
        height_px: size.1,
    }
}

/// The suite's takes: the hop with a spin (CMU 131_03, never trained on) and the held-out
/// stretches of the jumps (01_01) and the climb (01_03), each seen twice, from near and far,
/// low and high, in other clothes, light, lenses and sensors than the training renders.
pub fn suite_takes() -> Vec<EvalTakeSpec> {
    let look = |seed: u64| Look {
        upper: [0.15, 0.2, 0.45],
        lower: [0.35, 0.33, 0.3],
        skin: [0.75, 0.55, 0.45],
        pattern: Pattern::Plain,
        light_dir: [-0.4, -0.3, 0.85],
        ambient: 0.35,
        floor: [0.55, 0.42, 0.3],
        wall: [0.8, 0.78, 0.72],
        shadow: 0.35,
        exposure_drift: 0.0,
        blur_px: 0.6,
        noise_sigma: 3.0,
        seed,
    };
    vec![
        EvalTakeSpec {
            name: "hop-near",
            file: "131_03.bvh",
            fps: 30.0,
            shot: shot(3.5, 1.3, 200.0, 560.0, (640, 480)),
            look: look(1),
            clothing: Clothing { bulk: 1.0 },
            jpeg_quality: 80,
        },
        EvalTakeSpec {
            name: "hop-far",
            file: "131_03.bvh",
            fps: 60.0,
            shot: shot(8.0, 2.2, 330.0, 1100.0, (800, 600)),
            look: Look {
                upper: [0.5, 0.45, 0.2],
                lower: [0.12, 0.12, 0.15],
                pattern: Pattern::Checks {
                    cell_m: 0.06,
                    contrast: 0.45,
                },
                light_dir: [0.5, -0.2, 0.8],
                wall: [0.35, 0.45, 0.4],
                exposure_drift: 0.06,
                blur_px: 1.0,
                noise_sigma: 2.0,
                ..look(2)
            },
            clothing: Clothing { bulk: 1.25 },
            jpeg_quality: 70,
        },
        EvalTakeSpec {
            name: "jumps-side",
            file: "01_01.bvh",
            fps: 30.0,
            shot: shot(6.0, 1.6, 100.0, 780.0, (640, 480)),
            look: Look {
                upper: [0.7, 0.7, 0.72],
                lower: [0.2, 0.25, 0.45],
                pattern: Pattern::Stripes {
                    period_m: 0.08,
                    contrast: 0.5,
                },
                light_dir: [0.9, 0.1, 0.4],
                ambient: 0.2,
                floor: [0.3, 0.3, 0.32],
                ..look(3)
            },
            clothing: Clothing { bulk: 1.1 },
            jpeg_quality: 85,
        },
        EvalTakeSpec {
            name: "jumps-above",
            file: "01_01.bvh",
            fps: 60.0,
            shot: shot(5.0, 3.0, 20.0, 700.0, (640, 480)),
            look: Look {
                upper: [0.65, 0.12, 0.1],
                lower: [0.25, 0.2, 0.15],
                noise_sigma: 4.0,
                shadow: 0.5,
                ..look(4)
            },
            clothing: Clothing { bulk: 1.15 },
            jpeg_quality: 75,
        },
        EvalTakeSpec {
            name: "climb-front",
            file: "01_03.bvh",
            fps: 30.0,
            shot: shot(5.0, 1.4, 250.0, 720.0, (640, 480)),
            look: Look {
                upper: [0.2, 0.4, 0.2],
                lower: [0.4, 0.35, 0.25],
                pattern: Pattern::Checks {
                    cell_m: 0.1,
                    contrast: 0.3,
                },
                floor: [0.45, 0.5, 0.35],
                ..look(5)
            },
            clothing: Clothing { bulk: 1.0 },
            jpeg_quality: 80,
        },
        EvalTakeSpec {
            name: "climb-far",
            file: "01_03.bvh",
            fps: 30.0,
            shot: shot(7.5, 1.9, 150.0, 1000.0, (800, 600)),
            look: Look {
                upper: [0.85, 0.85, 0.82],
                lower: [0.1, 0.1, 0.1],
                wall: [0.25, 0.22, 0.2],
                floor: [0.2, 0.18, 0.16],
                blur_px: 1.2,
                ..look(6)
            },
            clothing: Clothing { bulk: 1.0 },
            jpeg_quality: 65,
        },
    ]
}

/// The folder of take `spec` under `dir`, written (as JPEG frames, empty-scene frames, ground
/// truth and a manifest with the measured body, and no masks) when it is not there yet.
pub fn materialize(spec: &EvalTakeSpec, dir: &Path) -> Result<PathBuf> {
    let folder = dir.join(format!("{}-v{SUITE_VERSION}", spec.name));
    if folder.join(crate::sequence::MANIFEST_FILE).is_file() {
        return Ok(folder);
    }
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut take = EvalTake::new(spec)?;
    let frames: Vec<i64> = take.info().frame_numbers().collect();
    write_sequence(
        &mut take,
        &frames,
        &folder,
        &WriteOptions {
            force: true,
            frame_format: FrameFormat::Jpeg {
                quality: spec.jpeg_quality,
            },
        },
    )?;
    Ok(folder)
}

/// One condition of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Condition {
    /// The filter.
    #[serde(serialize_with = "filter_name")]
    pub filter: FilterKind,
    /// Started from the ground truth (`true`) or automatically.
    pub init_gt: bool,
    /// Given the sequence's body (`true`) or not: the paper's Table 2 body, scaled by EC-PF to
    /// the stature read from the frames.
    pub body_given: bool,
}

fn filter_name<S: serde::Serializer>(f: &FilterKind, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(f.name())
}

/// The conditions of the table: EC-PF, PF and APF from the truth and automatically with the
/// body given, and EC-PF both ways without it.
pub fn suite_conditions() -> Vec<Condition> {
    let mut out = Vec::new();
    for init_gt in [true, false] {
        for filter in [FilterKind::Ecpf, FilterKind::Pf, FilterKind::Apf] {
            out.push(Condition {
                filter,
                init_gt,
                body_given: true,
            });
        }
        out.push(Condition {
            filter: FilterKind::Ecpf,
            init_gt,
            body_given: false,
        });
    }
    out
}

/// One row of the table: a filter on a take under a condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuiteRow {
    /// The take.
    pub take: String,
    /// The condition.
    pub condition: Condition,
    /// Frames tracked.
    pub frames: usize,
    /// Mean 3D joint error, mm.
    pub mean_mm: Option<Real>,
    /// Mean error with the pelvises made to coincide (posture), mm.
    pub posture_mm: Option<Real>,
    /// Mean absolute pelvis error along the camera's line of sight (depth), mm.
    pub depth_mm: Option<Real>,
    /// Mean error of the per-frame exemplar estimate alone (EC-PF's `x̂_matched,t`), mm.
    pub exemplar_mm: Option<Real>,
    /// Frames where the track was (re-)initialised.
    pub reinitialised: usize,
    /// Frames not re-initialised where a joint moved more than 0.5 m a frame from the last estimate
    /// ([`crate::run::RunSummary::jumps`]).
    pub jumps: usize,
    /// Likelihood evaluations per frame, on average.
    pub evaluations_per_frame: Real,
}

/// Collects what a row needs beyond the run summary.
#[derive(Default)]
struct RowSink {
    exemplar_errors: Vec<Real>,
}

impl FrameSink for RowSink {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        if let (Some(e), Some(t)) = (record.exemplar_joints, record.truth) {
            self.exemplar_errors.push(joint_error_mm(e, t));
        }
        Ok(())
    }
}

/// Particles and layers of a filter at the suite's 500 likelihood evaluations a frame.
fn budget(filter: FilterKind, config: &mut TrackerConfig) {
    config.filter = filter;
    if filter == FilterKind::Apf {
        config.particles.particles = 100;
        config.annealing.layers = 5;
    } else {
        config.particles.particles = 500;
    }
}

/// Runs `condition` on the sequence folder `folder` with a copy of `matcher` (EC-PF always
/// uses it; the baselines only to start automatically; one matcher learns its shapeme codebook
/// once for every take), the tracker settings `base` (the condition sets the filter and its
/// budget) and the silhouettes `silhouettes` (the takes have no masks).
pub fn run_take(
    folder: &Path,
    condition: &Condition,
    matcher: &ExemplarMatcher,
    base: &TrackerConfig,
    silhouettes: &SilhouetteParams,
    progress: &dyn Progress,
) -> Result<SuiteRow> {
    let mut source = Sequence::open(folder)?;
    let info = source.info().clone();
    let mut config = base.clone();
    budget(condition.filter, &mut config);
    let body = if condition.body_given {
        info.body
    } else {
        BodyShape::default()
    };
    let model = BodyModel::new(body).map_err(|source| Error::Core {
        path: folder.to_path_buf(),
        location: "body".to_string(),
        source,
    })?;
    let needs = condition.filter == FilterKind::Ecpf || !condition.init_gt;
    let matcher = needs.then(|| matcher.clone());
    let mut tracker = Tracker::new(config, model, vec![info.cameras[0].clone()], matcher)?
        .with_stature_from_frames(!condition.body_given);
    let frames: Vec<i64> = info.frame_numbers().collect();
    let mut sink = RowSink::default();
    let options = RunOptions {
        init: if condition.init_gt {
            InitMode::GroundTruth
        } else {
            InitMode::Auto
        },
        stop: None,
        silhouettes: *silhouettes,
        ..RunOptions::default()
    };
    if progress.cancelled() {
        return Err(Error::Interrupted);
    }
    let summary = run_tracker(
        &mut source,
        &frames,
        &[0],
        &mut tracker,
        &mut sink,
        &options,
    )?;
    let mean = |v: &[Real]| (!v.is_empty()).then(|| v.iter().sum::<Real>() / v.len() as Real);
    Ok(SuiteRow {
        take: info.name.clone(),
        condition: *condition,
        frames: summary.frames,
        mean_mm: summary.error.mean_mm,
        posture_mm: summary.error.root_aligned_mean_mm,
        depth_mm: summary.error.pelvis_depth_mean_abs_mm,
        exemplar_mm: mean(&sink.exemplar_errors),
        reinitialised: summary.initialized.len(),
        jumps: summary.jumps.len(),
        evaluations_per_frame: summary.evaluations_per_frame,
    })
}

/// The rows as a Markdown table: a line per take and condition.
pub fn suite_table(rows: &[SuiteRow]) -> String {
    let mm = |v: Option<Real>| v.map_or_else(|| "–".to_string(), |v| format!("{v:.0}"));
    let mut t = String::from(
        "| take | filter | init | body | mean (mm) | posture (mm) | depth (mm) | exemplar (mm) | re-inits | jumps > 0.5 m |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        let c = &r.condition;
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.take,
            c.filter.name(),
            if c.init_gt { "gt" } else { "auto" },
            if c.body_given { "given" } else { "from frames" },
            mm(r.mean_mm),
            mm(r.posture_mm),
            mm(r.depth_mm),
            mm(r.exemplar_mm),
            r.reinitialised,
            r.jumps,
        ));
    }
    t
}
