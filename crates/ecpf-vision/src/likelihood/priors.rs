//! The body priors of the likelihood: terms about the pose alone, not the images, each counted
//! once rather than per camera. Each has its settings and penalty here ([`GroundParams`],
//! [`PostureParams`], [`HeadingParams`], [`JointPriorParams`]), and
//! [`ImageLikelihood::body_terms`] evaluates them for a state. The paper has none of them
//! ([`LikelihoodParams::paper`](super::LikelihoodParams::paper) turns them off).
//!
//! # Floor contact
//!
//! One camera sees the body's distance only through its size in the image, which the image
//! terms barely feel. A person who walks, runs or stands has a foot on the floor, and the
//! floor is the format's ground plane `z = 0`; so, optionally ([`GroundParams`]), a soft prior
//! on the height `h` of the lower ankle above it joins the weight:
//! `ground = weight · ½ ((h − h₀)/σ)²` with `h₀` the body's standing ankle height
//! ([`ecpf_core::BodyShape::ankle_height_m`]) and `σ` = `sigma_below_m` under it (sinking into
//! the floor) or `sigma_above_m` over it (the float phase of running, a step up). Seen from
//! above, a shift along the line of sight moves the feet up or down, so the prior pins the
//! depth that the images leave loose.
//!
//! The same prior keeps the leg on the floor nearly straight, as it is when a person stands,
//! walks or runs: `stance = weight · ½ (max(0, e₀ − e)/σ_leg)²`, with `e` the pelvis's height
//! above the lower ankle and `e₀` the standing leg's (the rest pose's,
//! [`ecpf_core::BodyModel::rest_joints`]); `σ_leg` is [`GroundParams::leg_sigma_m`]. One view
//! cannot tell a leg swung in the image plane from one swung towards or away from the camera
//! by the same foreshortening, and the readings that tilt the legs out of the image plane more
//! than the truth shorten them vertically. Neither term is an image term: each is counted once,
//! not per camera.
//!
//! Both are on by default (weight 1; 3 cm under and 6 cm over the standing ankle height, 3 cm
//! on the stance): with the hanging-arm prior, the stance term took the sum of EC-PF's mean
//! errors on the nine held-apart takes from 1 496 to 1 385 mm; the measurements are in
//! `docs/EXPERIMENTS.md`.
//!
//! # Hanging upper arms
//!
//! The arm is the other limb one view leaves loose in depth, and the readings raise it.
//! Optionally ([`PostureParams`]), a prior on each upper arm's angle `θ` from straight down
//! joins the weight: `posture = weight · Σ ½ (θ/σ)²`, with `σ`
//! [`PostureParams::upper_arm_sigma_rad`]. It assumes a person walking, running or standing
//! with the arms down; turn it off for footage of arms held up. The forearms (bent 90° when
//! running) are left free. Like the floor prior it is counted once, not per camera.
//!
//! It is on by default with `σ` 29° (0.5 rad), loose enough for the arm swing of running; with
//! the stance term it took the nine held-apart takes from 1 496 to 1 385 mm (above); the
//! measurements are in `docs/EXPERIMENTS.md`.
//!
//! # Facing the travel
//!
//! The third loose part of one view is the body's heading. A person who walks or runs faces the
//! way they go, and the direction of travel on the floor is what one view measures well: the
//! pelvis moves across the image precisely, and tens of centimetres of travel outweigh its
//! depth noise. So, optionally ([`HeadingParams`]), the tracker tells the likelihood the
//! direction the pelvis has been travelling ([`ImageLikelihood::set_travel_on_ground`]; see
//! [`crate::TravelConfig`]) and a von Mises prior on the facing
//! ([`ecpf_core::facing_on_ground`]) joins the weight: `heading = weight · (1 − cos Δ)/σ²`,
//! about `weight · ½ (Δ/σ)²` for a small angle `Δ` between the facing and the travel, with
//! `σ` [`HeadingParams::sigma_rad`]. Without travel (standing, the first steps, a lost track)
//! the term is 0. It assumes a subject who does not walk sideways or backwards: turn `travel`
//! off in the tracker's settings for one who does. Counted once, not per camera.
//!
//! It is on by default with `σ` 17° (0.3 rad), the pelvis's own swing in a stride plus the
//! travel's noise: before it, 149 of `walk`'s 480 estimates faced more than 30° away from the
//! truth, and it took the nine held-apart takes from 1 385 to 1 325 mm; the measurements are in
//! `docs/EXPERIMENTS.md`.
//!
//! # Natural joint angles
//!
//! What one view leaves loose is each limb's depth, and the image terms cannot tell the
//! readings apart. The poses the readings drift to are ones people rarely take, though: a thigh
//! swung out to the side, the legs not in opposition, the trunk leant towards the camera.
//! Optionally ([`JointPriorParams`]), a Gaussian over the pelvis's lean and the 19 joint angles
//! ([`ecpf_core::JointAnglePrior`], given with [`ImageLikelihood::set_joint_prior`]) joins the
//! weight: `joint = weight · ½ d²`, with `d²` the pose's squared Mahalanobis distance from the
//! Gaussian's mean; [`JointPriorParams::floor_rad`] widens every angle's spread so that poses
//! outside the training set stay reachable. The tracker learns it from the exemplar set's poses
//! ([`crate::Tracker::new`]), for EC-PF only. It assumes motion like the training set's
//! (walking, running, turning, stopping); turn it off for other motion. Counted once, not per
//! camera.
//!
//! It is on by default with weight 1 and a floor of 0.2 rad: it took the nine held-apart takes
//! from 1 071 / 1 080 to 1 054 / 1 040 mm and `walk` from 134 to 124 mm (the running take `jog 1`
//! lost 5–20 mm of it); the measurements are in `docs/EXPERIMENTS.md`.

use ecpf_core::{BodyState, Real, Segment, dof};

use super::{ImageLikelihood, LikelihoodTerms};
use crate::raster::Cylinder;

/// The joint-angle prior of the likelihood (see the module docs): its weight and the spread
/// added to the learned covariance. The Gaussian itself is learned from poses and given with
/// [`ImageLikelihood::set_joint_prior`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointPriorParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread added to every joint angle's learned spread, rad
    /// ([`ecpf_core::JointAnglePrior::fit`]'s `floor_rad`).
    pub floor_rad: Real,
}

impl Default for JointPriorParams {
    /// Weight 1, a floor of 0.2 rad on every angle's spread.
    fn default() -> Self {
        Self {
            weight: 1.0,
            floor_rad: 0.2,
        }
    }
}

impl JointPriorParams {
    /// The penalty `weight · ½ d²` of a pose at squared Mahalanobis distance `d²`.
    pub fn penalty(&self, mahalanobis_squared: Real) -> Real {
        self.weight * 0.5 * mahalanobis_squared
    }
}

/// The facing-the-travel prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeadingParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread of the facing about the direction of travel, rad.
    pub sigma_rad: Real,
}

impl Default for HeadingParams {
    /// Weight 1, a spread of 0.3 rad.
    fn default() -> Self {
        Self {
            weight: 1.0,
            sigma_rad: 0.3,
        }
    }
}

impl HeadingParams {
    /// The penalty `weight · (1 − cos Δ)/σ²` of a body facing `facing` (a unit vector on the
    /// floor) while travelling along `travel` (a unit vector, `cos Δ` their dot product).
    pub fn penalty(&self, facing: ecpf_core::Vec2, travel: ecpf_core::Vec2) -> Real {
        let cos = facing.dot(&travel).clamp(-1.0, 1.0);
        self.weight * (1.0 - cos) / (self.sigma_rad * self.sigma_rad)
    }
}

/// The hanging-arm prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureParams {
    /// Weight of the term (0 turns it off, e.g. for a subject with the arms up).
    pub weight: Real,
    /// Spread of each upper arm's angle from straight down, rad.
    pub upper_arm_sigma_rad: Real,
}

impl Default for PostureParams {
    /// Weight 1, a spread of 0.5 rad.
    fn default() -> Self {
        Self {
            weight: 1.0,
            upper_arm_sigma_rad: 0.5,
        }
    }
}

impl PostureParams {
    /// The penalty `weight · ½ (θ/σ)²` of an upper arm at `angle_rad` from straight down.
    pub fn upper_arm_penalty(&self, angle_rad: Real) -> Real {
        let z = angle_rad / self.upper_arm_sigma_rad;
        self.weight * 0.5 * z * z
    }
}

/// The floor-contact prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundParams {
    /// Weight of the term (0 turns it off, e.g. for footage whose floor is not at `z = 0`).
    pub weight: Real,
    /// Spread of the lower ankle's height under its standing height, m.
    pub sigma_below_m: Real,
    /// Spread of the lower ankle's height over its standing height, m.
    pub sigma_above_m: Real,
    /// Spread of the pelvis's height above the lower ankle under the standing leg's, m (the
    /// stance term; see the module docs).
    pub leg_sigma_m: Real,
}

impl Default for GroundParams {
    /// Weight 1, 3 cm below and 6 cm above the standing height, 3 cm on the stance.
    fn default() -> Self {
        Self {
            weight: 1.0,
            sigma_below_m: 0.03,
            sigma_above_m: 0.06,
            leg_sigma_m: 0.03,
        }
    }
}

impl GroundParams {
    /// The penalty `weight · ½ ((h − h₀)/σ)²` for the lower ankle at `ankle_height_m` with the
    /// standing height `standing_m`.
    pub fn penalty(&self, ankle_height_m: Real, standing_m: Real) -> Real {
        let d = ankle_height_m - standing_m;
        let sigma = if d < 0.0 {
            self.sigma_below_m
        } else {
            self.sigma_above_m
        };
        self.weight * 0.5 * (d / sigma) * (d / sigma)
    }

    /// The stance penalty `weight · ½ (max(0, e₀ − e)/σ_leg)²` for the pelvis at
    /// `extension_m` above the lower ankle, with the standing leg's `standing_m`.
    pub fn stance_penalty(&self, extension_m: Real, standing_m: Real) -> Real {
        let shortfall = (standing_m - extension_m).max(0.0) / self.leg_sigma_m;
        self.weight * 0.5 * shortfall * shortfall
    }
}
impl ImageLikelihood {
    pub(super) fn body_terms(&self, state: &BodyState, cylinders: &[Cylinder]) -> LikelihoodTerms {
        let mut terms = LikelihoodTerms::default();
        if self.params.ground.weight > 0.0 {
            let ankle = |s: Segment| cylinders[s.index()].end_in_world.z;
            let lower = ankle(Segment::LCalf).min(ankle(Segment::RCalf));
            terms.ground = self.params.ground.penalty(lower, self.standing_ankle_m);
            terms.stance = self
                .params
                .ground
                .stance_penalty(state[dof::ROOT_Z] - lower, self.standing_leg_m);
        }
        if let (true, Some(travel)) = (self.params.heading.weight > 0.0, self.travel_on_ground) {
            terms.heading = self
                .params
                .heading
                .penalty(ecpf_core::facing_on_ground(state), travel);
        }
        if let (true, Some(prior)) = (self.params.joint_prior.weight > 0.0, &self.joint_prior) {
            terms.joint = self
                .params
                .joint_prior
                .penalty(prior.mahalanobis_squared(state));
        }
        if self.params.posture.weight > 0.0 {
            for arm in [Segment::LUpperArm, Segment::RUpperArm] {
                let c = &cylinders[arm.index()];
                let along = c.end_in_world - c.start_in_world;
                let down = (-along.z / along.norm()).clamp(-1.0, 1.0);
                if down.is_finite() {
                    terms.posture += self.params.posture.upper_arm_penalty(down.acos());
                }
            }
        }
        terms
    }
}
