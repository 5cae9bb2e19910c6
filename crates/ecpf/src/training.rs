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
/// [`crate::mocap::CMU`]): every file that has training frames.
pub const CMU_TRAINING: [&str; 4] = ["131_01.bvh", "131_02.bvh", "01_01.bvh", "01_03.bvh"];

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
    /// Poses sampled within the joint limits beyond what the takes show: raised, aiming and
    /// reaching arms, crouches, lunges, a leg lifted, hops (see [`sampled_pose`]).
    pub sampled: usize,
    /// Poses a second taken from each motion capture take (at least `frames_per_motion`).
    pub cmu_poses_per_second: ecpf_core::Real,
    /// The share of the training weight that motion other than everyday locomotion gets (the
    /// jumps and the climb, the sampled poses); the rest goes to the gaits and the walks. The
    /// views are chosen where weighted poses are dense, so this shares the set out.
    pub other_share: ecpf_core::Real,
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
    /// Walk, jog, turn and stop-go with seeds 101 and 102 (48 poses each), the training frames
    /// of every motion capture file (5 poses a second), all mirrored too, and 600 sampled
    /// poses; other motion than locomotion gets a fifth of the weight.
    fn default() -> Self {
        let mut motions = Vec::new();
        for motion in [Motion::Walk, Motion::Jog, Motion::Turn, Motion::StopGo] {
            for seed in [101, 102] {
                motions.push(TrainingTake { motion, seed });
            }
        }
        Self {
            sampled: 600,
            cmu_poses_per_second: 5.0,
            other_share: 0.2,
            motions,
            include_cmu: true,
            cmu_files: CMU_TRAINING.to_vec(),
            mirror: true,
            frames_per_motion: 48,
        }
    }
}

impl TrainingOptions {
    /// Checks the options: a share in [0, 1], 1 to 100 000 poses a take, at most 100 000
    /// sampled, no seed in [`EVALUATION_SEEDS`] (the exemplars must not come from the takes
    /// being evaluated), at least one take.
    pub fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.other_share) {
            return Err(Error::Argument {
                name: "other share",
                value: self.other_share.to_string(),
                expected: "a share from 0 to 1".to_string(),
            });
        }
        if !(self.cmu_poses_per_second.is_finite() && self.cmu_poses_per_second >= 0.0) {
            return Err(Error::Argument {
                name: "motion capture poses per second",
                value: self.cmu_poses_per_second.to_string(),
                expected: "a finite rate >= 0".to_string(),
            });
        }
        if self.sampled > 100_000 {
            return Err(Error::Argument {
                name: "sampled poses",
                value: self.sampled.to_string(),
                expected: "at most 100000".to_string(),
            });
        }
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
    /// Everyday locomotion (the gaits, the CMU walks), as opposed to other motion.
    locomotion: bool,
    model: BodyModel,
    /// The source frame of `states[0]` (for the labels).
    first_frame: usize,
    states: Vec<BodyState>,
    /// Poses taken from it.
    count: usize,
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
            locomotion: true,
            model,
            first_frame: 0,
            states,
            count: options.frames_per_motion,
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
            let states = states[file.training.start.min(end)..end].to_vec();
            let seconds = states.len() as ecpf_core::Real / bvh.fps();
            let count = ((seconds * options.cmu_poses_per_second).round() as usize)
                .max(options.frames_per_motion);
            takes.push(Take {
                label,
                locomotion: file.locomotion,
                model,
                first_frame: file.training.start,
                states,
                count,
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
        locomotion: take.locomotion,
        model: take.model.clone(),
        first_frame: take.first_frame,
        states,
        count: take.count,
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
    // Locomotion and other motion share the weight as `other_share` says, each spread evenly
    // over its poses.
    let count = |locomotion: bool| -> usize {
        takes
            .iter()
            .filter(|t| t.locomotion == locomotion)
            .map(|t| t.count.min(t.states.len()))
            .sum::<usize>()
            + if locomotion { 0 } else { options.sampled }
    };
    let (n_loc, n_other) = (count(true), count(false));
    let share = if n_other == 0 {
        0.0
    } else if n_loc == 0 {
        1.0
    } else {
        options.other_share
    };
    let total = (n_loc + n_other) as ecpf_core::Real;
    let weight = |locomotion: bool| -> ecpf_core::Real {
        if locomotion {
            (1.0 - share) * total / n_loc.max(1) as ecpf_core::Real
        } else {
            share * total / n_other.max(1) as ecpf_core::Real
        }
    };
    for (body, take) in takes.iter().enumerate() {
        training.bodies.push(take.model.clone());
        held.bodies.push(take.model.clone());
        for (between, poses) in [(false, &mut training), (true, &mut held)] {
            for frame in even_frames(take.states.len(), take.count, between) {
                poses.poses.push(TrainingPose {
                    body,
                    state: take.states[frame],
                    label: format!("{} frame {}", take.label, take.first_frame + frame),
                    weight: weight(take.locomotion),
                });
            }
        }
    }
    // Poses within the joint limits, on bodies of a few built-in subjects; the held-out ones
    // are drawn from another stream.
    for (poses, stream, count) in [
        (&mut training, 0u64, options.sampled),
        (&mut held, 1, options.sampled / 4),
    ] {
        for i in 0..count {
            let body_seed = SAMPLED_BODY_SEEDS[i % SAMPLED_BODY_SEEDS.len()];
            let model = body_model(subject_shape(body_seed), "sampled pose")?;
            let state = sampled_pose(&model, stream * 1_000_003 + i as u64);
            poses.bodies.push(model);
            poses.poses.push(TrainingPose {
                body: poses.bodies.len() - 1,
                state,
                label: format!("sampled pose {}{i}", if stream == 0 { "" } else { "held " }),
                weight: weight(false),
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

/// The subjects (seeds of [`subject_shape`]) the sampled poses are put on.
const SAMPLED_BODY_SEEDS: [u64; 4] = [201, 202, 203, 204];

/// A pose of `model` sampled within the joint limits (seed `seed`): the arms anywhere their
/// limits allow (raised, aiming, reaching, folded), the trunk leaning, and the legs in one of
/// five stances (standing, crouching, lunging, one leg lifted, both off the floor in a hop),
/// the pelvis placed so that the lower ankle stands at its height above the floor (or the hop's
/// above it). The root stays at the origin facing +y; the views turn it.
pub fn sampled_pose(model: &BodyModel, seed: u64) -> BodyState {
    use ecpf_core::{Joint, dof};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(crate::gait::mix_seed(seed, 0x7361_6d70));
    let deg = ecpf_core::PI / 180.0;
    let mut u = |lo: ecpf_core::Real, hi: ecpf_core::Real| rng.random_range(lo..=hi) * deg;
    let mut s = BodyState::zeros();
    s[dof::ROOT_PITCH] = u(-10.0, 35.0);
    s[dof::ROOT_ROLL] = u(-8.0, 8.0);
    s[dof::NECK_FLEX] = u(-20.0, 30.0);
    s[dof::NECK_LATERAL] = u(-15.0, 15.0);
    s[dof::NECK_TWIST] = u(-40.0, 40.0);
    for (flex, abd, twist, elbow) in [
        (
            dof::L_SHOULDER_FLEX,
            dof::L_SHOULDER_ABD,
            dof::L_SHOULDER_TWIST,
            dof::L_ELBOW_FLEX,
        ),
        (
            dof::R_SHOULDER_FLEX,
            dof::R_SHOULDER_ABD,
            dof::R_SHOULDER_TWIST,
            dof::R_ELBOW_FLEX,
        ),
    ] {
        s[flex] = u(-40.0, 175.0);
        s[abd] = u(-10.0, 160.0);
        s[twist] = u(-60.0, 60.0);
        s[elbow] = u(0.0, 140.0);
    }
    let legs = [
        (
            dof::L_HIP_FLEX,
            dof::L_HIP_ABD,
            dof::L_HIP_TWIST,
            dof::L_KNEE_FLEX,
        ),
        (
            dof::R_HIP_FLEX,
            dof::R_HIP_ABD,
            dof::R_HIP_TWIST,
            dof::R_KNEE_FLEX,
        ),
    ];
    let stance = (u(0.0, 5.0) / deg) as u32;
    let first = usize::from(u(0.0, 1.0) > 0.5 * deg);
    let mut lift_m = 0.0;
    for (k, (flex, abd, twist, knee)) in legs.into_iter().enumerate() {
        let lead = k == first;
        let (f, kn) = match stance {
            // Standing or walking.
            0 => (u(-20.0, 35.0), u(0.0, 40.0)),
            // Crouching.
            1 => (u(50.0, 115.0), u(70.0, 145.0)),
            // A lunge.
            2 if lead => (u(40.0, 90.0), u(40.0, 100.0)),
            2 => (u(-25.0, 5.0), u(0.0, 60.0)),
            // One leg lifted.
            3 if lead => (u(30.0, 110.0), u(20.0, 130.0)),
            3 => (u(-10.0, 15.0), u(0.0, 20.0)),
            // Both off the floor.
            _ => (u(0.0, 70.0), u(20.0, 110.0)),
        };
        s[flex] = f;
        s[knee] = kn;
        s[abd] = u(-15.0, 30.0);
        s[twist] = u(-25.0, 25.0);
    }
    if stance >= 4 {
        lift_m = u(5.0, 40.0) / deg / 100.0;
    }
    model.clamp(&mut s);
    let joints = model.forward_kinematics(&s).joints_in_world;
    let lowest = joints[Joint::LAnkle.index()]
        .z
        .min(joints[Joint::RAnkle.index()].z);
    s[dof::ROOT_Z] = model.shape().ankle_height_m() - lowest + lift_m;
    s
}
