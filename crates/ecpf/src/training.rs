//! What the default exemplar set is trained on, and nothing it is evaluated on.
//!
//! - **Built-in motions** ([`crate::gait`]): walking, jogging, turning and stop-and-go with
//!   seeds outside [`EVALUATION_SEEDS`] (other subjects, phases, speeds and arm swings than
//!   the evaluation takes). [`TrainingOptions::validate`] refuses an evaluation seed.
//! - **Motion capture** compiled into the library ([`crate::mocap`]), so that a clone, an
//!   installed binary and any working folder train on the same bytes: the training frames of
//!   the files [`TrainingOptions::cmu_files`] names. Frames kept for evaluation are never
//!   trained on (the hop with a spin, `131_03`, is kept apart whole).
//! - Each take also as its **mirror image** ([`ecpf_core::BodyModel::mirrored`]: left and
//!   right swapped). A take that circles one way leans into its turn by several degrees, and a
//!   person may turn either way.
//!
//! From each take [`TrainingOptions::frames_per_motion`] poses are taken evenly over the take
//! (frame `⌊(i + ½)·N/F⌋`), which samples gait phases evenly and includes stops and turns; the
//! held-out poses used to measure a set's coverage are the frames half-way between those.

use ecpf_core::{BodyModel, BodyState};
use ecpf_vision::{TrainingPose, TrainingPoses};

use crate::bvh::{Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_states};
use crate::error::{Error, Result};
use crate::gait::{self, Motion, MotionParams};
use crate::synth::{EVALUATION_SEEDS, subject_shape};

/// The motion capture files the default set trains on (their training frames, see
/// [`crate::mocap::CMU`]).
pub const CMU_TRAINING: [&str; 2] = ["131_01.bvh", "131_02.bvh"];

/// The CMU take rendered for evaluation; never trained on.
pub const CMU_EVALUATION_FILE: &str = "131_03.bvh";

/// One built-in training take: a motion and its seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainingTake {
    /// The motion.
    pub motion: Motion,
    /// Its seed (subject shape and motion variation); never one of [`EVALUATION_SEEDS`].
    pub seed: u64,
}

/// Which takes are trained on, and how many poses of each.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingOptions {
    /// The built-in training takes.
    pub motions: Vec<TrainingTake>,
    /// Also train on the motion capture files [`TrainingOptions::cmu_files`] names.
    pub include_cmu: bool,
    /// The motion capture files trained on (their training frames).
    pub cmu_files: Vec<&'static str>,
    /// Also train on every take's mirror image.
    pub mirror: bool,
    /// Poses taken evenly over each take.
    pub frames_per_motion: usize,
}

impl Default for TrainingOptions {
    /// Walk, jog, turn and stop-go with seeds 101 and 102, the CMU walks, all mirrored too, 48
    /// poses from each.
    fn default() -> Self {
        let mut motions = Vec::new();
        for motion in [Motion::Walk, Motion::Jog, Motion::Turn, Motion::StopGo] {
            for seed in [101, 102] {
                motions.push(TrainingTake { motion, seed });
            }
        }
        Self {
            motions,
            include_cmu: true,
            cmu_files: CMU_TRAINING.to_vec(),
            mirror: true,
            frames_per_motion: 48,
        }
    }
}

impl TrainingOptions {
    /// Checks the options: 1 to 100 000 poses a take, no seed in [`EVALUATION_SEEDS`] (the
    /// exemplars must not come from the takes being evaluated), at least one take.
    pub fn validate(&self) -> Result<()> {
        if !(1..=100_000).contains(&self.frames_per_motion) {
            return Err(Error::Argument {
                name: "frames per motion",
                value: self.frames_per_motion.to_string(),
                expected: "1 to 100000 poses per take".to_string(),
            });
        }
        if let Some(t) = self
            .motions
            .iter()
            .find(|t| EVALUATION_SEEDS.contains(&t.seed))
        {
            return Err(Error::Argument {
                name: "training seed",
                value: t.seed.to_string(),
                expected: format!(
                    "a seed outside the evaluation seeds {EVALUATION_SEEDS:?} (exemplars must \
                     not come from the takes being evaluated)"
                ),
            });
        }
        if self.motions.is_empty() && !self.include_cmu {
            return Err(Error::Argument {
                name: "training takes",
                value: "none".to_string(),
                expected: "at least one built-in motion or the CMU takes".to_string(),
            });
        }
        Ok(())
    }

    /// The motion capture files trained on, with their training frames.
    pub fn mocap(&self) -> Result<Vec<&'static crate::mocap::MocapFile>> {
        if !self.include_cmu {
            return Ok(Vec::new());
        }
        self.cmu_files
            .iter()
            .map(|name| {
                crate::mocap::file(name)
                    .filter(|f| !f.training.is_empty())
                    .ok_or_else(|| Error::Argument {
                        name: "motion capture file",
                        value: (*name).to_string(),
                        expected: "a file of data/mocap/cmu with training frames".to_string(),
                    })
            })
            .collect()
    }

    /// The training files' names and the FNV-1a digests of their text and training frames,
    /// for the cache key.
    pub fn files(&self) -> Vec<(&'static str, u64)> {
        self.mocap()
            .unwrap_or_default()
            .iter()
            .map(|f| {
                let mut bytes = f.text.as_bytes().to_vec();
                bytes.extend_from_slice(format!("{:?}", f.training).as_bytes());
                (f.name, crate::exemplars::fnv1a64(&bytes))
            })
            .collect()
    }
}

/// The name of a built-in motion, as [`crate::synth::builtin`] spells it.
pub fn motion_name(motion: Motion) -> &'static str {
    match motion {
        Motion::Walk => "walk",
        Motion::Jog => "jog",
        Motion::Turn => "turn",
        Motion::StopGo => "stopgo",
    }
}

/// A whole training take.
struct Take {
    label: String,
    model: BodyModel,
    /// The source frame of `states[0]` (for the labels).
    first_frame: usize,
    states: Vec<BodyState>,
}

fn body_model(shape: ecpf_core::BodyShape, what: &str) -> Result<BodyModel> {
    BodyModel::new(shape).map_err(|e| Error::Argument {
        name: "body",
        value: format!("{what}: {e}"),
        expected: "measurements in a human range".to_string(),
    })
}

fn load_takes(options: &TrainingOptions) -> Result<Vec<Take>> {
    options.validate()?;
    let mut takes = Vec::new();
    for t in &options.motions {
        let label = format!("{} seed {}", motion_name(t.motion), t.seed);
        let model = body_model(subject_shape(t.seed), &label)?;
        let states = gait::trajectory(&MotionParams::new(t.motion).with_seed(t.seed), &model)?;
        takes.push(Take {
            label,
            model,
            first_frame: 0,
            states,
        });
    }
    for file in options.mocap()? {
        {
            let (name, text) = (file.name, file.text);
            let path = std::path::PathBuf::from("data/mocap/cmu").join(name);
            let bvh = Bvh::parse(text, &path)?;
            let import = BvhImport::default();
            let map = JointMap::generic();
            let shape = body_shape_from_bvh(&bvh, &import, &map)?;
            let stem = name.trim_end_matches(".bvh");
            let label = format!("cmu {stem}");
            let model = body_model(shape, &label)?;
            let states = bvh_states(&bvh, &import, &map, &model)?;
            let end = file.training.end.min(states.len());
            takes.push(Take {
                label,
                model,
                first_frame: file.training.start,
                states: states[file.training.start.min(end)..end].to_vec(),
            });
        }
    }
    if options.mirror {
        let mirrored: Vec<Take> = takes.iter().map(mirrored_take).collect::<Result<_>>()?;
        takes.extend(mirrored);
    }
    Ok(takes)
}

/// `take` as its mirror image, labelled `… mirrored`.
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
        model: take.model.clone(),
        first_frame: take.first_frame,
        states,
    })
}

/// Frame indices of `count` poses spread evenly over `len` frames; with `between`, the frames
/// half-way between those.
fn even_frames(len: usize, count: usize, between: bool) -> Vec<usize> {
    let count = count.min(len);
    let offset = if between { 2 } else { 1 };
    (0..count)
        .map(|i| ((2 * i + offset) * len / (2 * count)).min(len.saturating_sub(1)))
        .collect()
}

/// The training poses of `options` (take by take, frame by frame), and the held-out poses
/// half-way between them, at most `holdout` of those spread over all takes.
pub fn training_poses(
    options: &TrainingOptions,
    holdout: usize,
) -> Result<(TrainingPoses, TrainingPoses)> {
    let takes = load_takes(options)?;
    let mut training = TrainingPoses::default();
    let mut held = TrainingPoses::default();
    for (body, take) in takes.iter().enumerate() {
        training.bodies.push(take.model.clone());
        held.bodies.push(take.model.clone());
        for frame in even_frames(take.states.len(), options.frames_per_motion, false) {
            training.poses.push(TrainingPose {
                body,
                state: take.states[frame],
                label: format!("{} frame {}", take.label, take.first_frame + frame),
            });
        }
        for frame in even_frames(take.states.len(), options.frames_per_motion, true) {
            held.poses.push(TrainingPose {
                body,
                state: take.states[frame],
                label: format!("{} frame {}", take.label, take.first_frame + frame),
            });
        }
    }
    if held.poses.len() > holdout {
        let step = held.poses.len() as f64 / holdout.max(1) as f64;
        held.poses = (0..holdout)
            .map(|i| held.poses[(i as f64 * step) as usize].clone())
            .collect();
    }
    Ok((training, held))
}
