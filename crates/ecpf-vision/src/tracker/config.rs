//! [`TrackerConfig`]: every tuning parameter of a tracker, as the config file spells it, with its
//! defaults (the tracker's, each part's `Default`) and its checks; [`TrackerConfig::paper`] is the
//! paper's configuration.

use ecpf_core::{AnnealingConfig, BlendConfig, FilterConfig, Real, STATE_DIM, StateVector};

use crate::edges::EdgeMapParams;
use crate::error::{Result, VisionError};
use crate::estimate::FeatureParams;
use crate::likelihood::LikelihoodParams;

/// Which filter runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// The exemplar-based conditional particle filter.
    Ecpf,
    /// The classic particle filter with a Gaussian random walk.
    Pf,
    /// The annealed particle filter.
    Apf,
}

impl FilterKind {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Ecpf => "ecpf",
            FilterKind::Pf => "pf",
            FilterKind::Apf => "apf",
        }
    }
}

/// Every tuning parameter of a tracker. It reads from and writes to TOML (`ecpf config`,
/// `ecpf run --config FILE`): every table and key is optional (defaults fill the rest), an
/// unknown key is an error, and per-DOF vectors are tables keyed by the
/// [`ecpf_core::DOF_NAMES`] that list all 25 values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// The filter.
    pub filter: FilterKind,
    /// Particles, resampling, seed.
    pub particles: FilterConfig,
    /// Layers and survival rate of the APF.
    pub annealing: AnnealingConfig,
    /// Per-DOF noise of the smooth model (the PF's random walk, the APF's base diffusion and
    /// EC-PF's noise when the exemplar match is not trusted), per frame.
    #[serde(with = "ecpf_core::body::state_by_name")]
    pub sigma_smooth: StateVector<STATE_DIM>,
    /// Per-DOF noise of EC-PF around a trusted exemplar move, per frame.
    #[serde(with = "ecpf_core::body::state_by_name")]
    pub sigma_exemplar: StateVector<STATE_DIM>,
    /// Per-DOF spread of the initial particle cloud.
    #[serde(with = "ecpf_core::body::state_by_name")]
    pub sigma_init: StateVector<STATE_DIM>,
    /// The blend between the exemplar-driven and the smooth transition.
    pub blend: BlendConfig,
    /// The §4.3 likelihood.
    pub likelihood: LikelihoodParams,
    /// The edge observation p_e.
    pub edge_map: EdgeMapParams,
    /// Grid step of the foreground samples for the uncovered-silhouette term, px.
    pub foreground_sample_step_px: u32,
    /// Exemplar features (must match the exemplar set's).
    pub features: FeatureParams,
    /// Mean log-likelihood per camera below which the track counts as lost (the likelihood
    /// sums its terms over the cameras, so the threshold is this times the camera count). It
    /// is read on eq. (16)'s scaled SSDs alone: the body priors and the silhouette-extent term
    /// are left out ([`ImageLikelihood::penalty_besides_ssd`]).
    ///
    /// [`ImageLikelihood::penalty_besides_ssd`]: crate::ImageLikelihood::penalty_besides_ssd
    pub lost_log_likelihood: Real,
    /// Share in `[0, 1]` of the exemplar's root-translation move along camera 0's line of sight
    /// through the pelvis that EC-PF applies per [`TrackerConfig::trust_interval_s`] (the move
    /// across it and the root rotation follow
    /// the exemplar fully, the joint angles by [`TrackerConfig::joint_trust`], all scaled by
    /// the confidence).
    pub translation_trust: Real,
    /// Share in `[0, 1]` of the exemplar's move of the joint angles (every DOF but the root's
    /// six) that EC-PF applies per [`TrackerConfig::trust_interval_s`], scaled by the confidence
    /// ([`ConditionalTransition::with_exemplar_gain`]); 1 is the paper's `f`. Below 1 the cloud
    /// trails the matches and the likelihood pulls it to the images, which averages out the
    /// matches' frame-to-frame jitter.
    ///
    /// [`ConditionalTransition::with_exemplar_gain`]: ecpf_core::ConditionalTransition::with_exemplar_gain
    pub joint_trust: Real,
    /// The fastest, m/s, that the root's part of EC-PF's drift (its six DOFs) may move any
    /// joint (0: no limit). Where that part, added to the last estimate, would move a joint
    /// farther than this over the time since the last frame, it is scaled down to that
    /// distance; the joint angles' part is limited apart by
    /// [`TrackerConfig::max_limb_speed_m_s`], and the particles' noise and weights are left as
    /// they are. A wrong match (a distance read off a foot on a step, a body turned the wrong
    /// way) then moves the cloud a few centimetres a frame instead of tens, while a right one
    /// is followed over a few frames. 5 m/s is a brisk run.
    pub max_root_speed_m_s: Real,
    /// The fastest, m/s, that the joint angles' part of EC-PF's drift may move any joint
    /// relative to the body (0: no limit), as [`TrackerConfig::max_root_speed_m_s`] for the
    /// root: an arm read left for right is followed slowly. 10 m/s is about a runner's foot.
    /// The figures that chose both are in `docs/EXPERIMENTS.md` ("A speed limit on the
    /// exemplar's drift").
    pub max_limb_speed_m_s: Real,
    /// Whether the exemplar estimate's floor cue takes the height of the foot's contact from
    /// the frames (the median height at which the shape's size puts the lower ankle, between
    /// the floor and the standing ankle height) rather than always the standing ankle height:
    /// a person's outline ends at the shoe, the exemplars' cylinders at the ankle. See
    /// [`crate::PoseEstimator::contact_cut_height_m`].
    pub contact_calibration: bool,
    /// Whether the floor, stance and hanging-arm priors take part when the likelihood judges
    /// the exemplar estimator's candidate readings of a frame (the particles' weights always
    /// have them). They assume a person walking or standing on the floor: off, the
    /// evaluation suite's hops, jumps and climbs gain (from the truth 204 → 196 mm, with the
    /// Table 2 body 251 → 212 mm) and real walking footage loses (sports2d-walk's median 21
    /// → 25 px), so they are on by default; the figures are in `docs/EXPERIMENTS.md` ("The
    /// contact's height from the frames").
    pub candidate_floor_priors: bool,
    /// Temperature `T >= 0` of the likelihood weights `exp(log L / T)` with which EC-PF
    /// averages the exemplar estimator's candidates into `x̂_matched,t` (see the tracker
    /// module's docs); 0 takes the most likely candidate alone, and a large `T` weighs them
    /// equally. The log-likelihood of a candidate differs from its neighbours' by a few units
    /// where they fit alike (its terms are sums over hundreds of pixels), so `T` of a few units
    /// averages those and leaves out the ones that fit clearly worse.
    pub candidate_temperature: Real,
    /// The frame interval, s, at which [`TrackerConfig::translation_trust`] and
    /// [`TrackerConfig::joint_trust`] are the shares of the exemplar's move taken per step.
    /// A step over `Δt` ([`Tracker::step_at`]) takes `1 − (1 − g)^(Δt / trust_interval_s)` of
    /// it, so the cloud trails the matches by the same time at any frame rate and follows
    /// them almost fully across dropped frames; [`Tracker::step`] counts one interval.
    ///
    /// [`Tracker::step`]: crate::Tracker::step
    /// [`Tracker::step_at`]: crate::Tracker::step_at
    pub trust_interval_s: Real,
    /// The direction of travel that EC-PF's estimator uses to tell front from back and the
    /// likelihood's heading prior compares the facing with.
    pub travel: TravelConfig,
}

/// How the tracker measures the direction the body travels on the floor, for the estimator's
/// choice between a match and its mirror ([`crate::PosePrior::travel_on_ground`]) and for the
/// likelihood's heading prior ([`crate::HeadingParams`]): from the
/// last estimate's pelvis back to the newest earlier estimate at least `distance_m` away on
/// the floor, looking back at most `max_steps` frames. Measured in distance rather than time,
/// it reads the same at any frame rate and through dropped frames; noise in the estimates
/// (a few centimetres across, about 10 cm along the line of sight) moves it by a few degrees.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TravelConfig {
    /// Whether the travel is used (off for subjects that walk backwards or sideways; this turns
    /// the heading prior off too).
    pub enabled: bool,
    /// Travel on the floor needed to tell a direction, m.
    pub distance_m: Real,
    /// Frames looked back at most.
    pub max_steps: usize,
}

impl Default for TravelConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            distance_m: 0.4,
            max_steps: 60,
        }
    }
}

/// The default noise of the smooth model: 3 cm per frame for the root translation, 0.03 rad
/// for its rotation, 0.1 rad for the joints.
fn default_sigma_smooth() -> StateVector<STATE_DIM> {
    StateVector::from_fn(|i, _| match i {
        0..=2 => 0.03,
        3..=5 => 0.03,
        _ => 0.1,
    })
}

/// The default noise of EC-PF around a trusted exemplar move: 0.015 rad per frame for the root
/// rotation, 0.02 rad for the joints, and the smooth model's 3 cm per frame for the root
/// translation. The exemplar's root move is trusted only in part along the line of sight
/// ([`TrackerConfig::translation_trust`]), where one view measures least, so the cloud needs the
/// spread for the likelihood (the floor; the silhouette's extent when it is on) to pull it to the right
/// distance: with half of it (1.5 cm) the nine held-apart takes summed 980 / 1 017 / 1 009 mm
/// (particle seeds 0 / 1 / 2), with 3 cm 965 / 948 / 907, with 5 cm 953 / 971 (seeds 0 / 1); 3
/// cm for the root rotation too gave 953, 0.08 rad for the joints 973 (seed 0).
///
/// The joints need far less: most of their moves come with the exemplar's drift, and the
/// likelihood keeps only a handful of particles, so the noise on top most likely reaches the
/// estimate in the directions one view cannot judge (a limb's depth). On `walk` (five-seed
/// means, normal / `--every 4` / `--drop 154..178`) 0.05 rad gave 64.5 / 77.2 / 65.1 mm and
/// 0.02 rad 61.4 / 76.3 / 61.4; the sweep, the nine held-apart takes and what was tried on top
/// are in the README's status ("Less noise in the joints").
fn default_sigma_exemplar() -> StateVector<STATE_DIM> {
    StateVector::from_fn(|i, _| match i {
        0..=2 => 0.03,
        3..=5 => 0.015,
        _ => 0.02,
    })
}

impl Default for TrackerConfig {
    /// EC-PF with the defaults of every part (each type's `Default` is the tracker's); why
    /// each is what it is, and what was measured, is in `docs/EXPERIMENTS.md`.
    fn default() -> Self {
        Self {
            filter: FilterKind::Ecpf,
            particles: FilterConfig::default(),
            annealing: AnnealingConfig::default(),
            sigma_smooth: default_sigma_smooth(),
            sigma_exemplar: default_sigma_exemplar(),
            sigma_init: default_sigma_smooth(),
            blend: BlendConfig::default(),
            likelihood: LikelihoodParams::default(),
            edge_map: EdgeMapParams::default(),
            foreground_sample_step_px: 6,
            features: FeatureParams::default(),
            lost_log_likelihood: -40.0,
            translation_trust: 0.3,
            joint_trust: 0.3,
            max_root_speed_m_s: 5.0,
            max_limb_speed_m_s: 10.0,
            contact_calibration: true,
            candidate_floor_priors: true,
            candidate_temperature: 3.0,
            trust_interval_s: 1.0 / 60.0,
            travel: TravelConfig::default(),
        }
    }
}

impl TrackerConfig {
    /// The paper's configuration: the default filter with the paper's likelihood
    /// ([`LikelihoodParams::paper`]: the edge and silhouette SSDs alone) and bodytrack's edge
    /// map ([`EdgeMapParams::bodytrack`]), as the tests that reproduce the paper use it.
    pub fn paper() -> Self {
        Self {
            likelihood: LikelihoodParams::paper(),
            edge_map: EdgeMapParams::bodytrack(),
            ..Self::default()
        }
    }

    /// Checks every setting; an error names the setting as in the config file
    /// (`likelihood.scale`, `sigma_smooth`).
    pub fn validate(&self) -> Result<()> {
        self.particles.validate()?;
        self.annealing.validate()?;
        self.blend.validate()?;
        self.edge_map.validate()?;
        self.likelihood.validate()?;
        self.features.canny.validate()?;
        self.features.shape_context.validate()?;
        let invalid = |name: &'static str, value: String, expected: &'static str| {
            Err(VisionError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        for (name, sigma) in [
            ("sigma_smooth", &self.sigma_smooth),
            ("sigma_exemplar", &self.sigma_exemplar),
            ("sigma_init", &self.sigma_init),
        ] {
            if let Some((i, v)) = sigma
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite() || **v < 0.0)
            {
                return invalid(
                    name,
                    format!("{v} at {}", ecpf_core::DOF_NAMES[i]),
                    "finite standard deviations >= 0 (m and rad per frame)",
                );
            }
        }
        if self.foreground_sample_step_px == 0 {
            return invalid(
                "foreground_sample_step_px",
                "0".to_string(),
                "a grid step of at least 1 px",
            );
        }
        if self.features.sample_count < 3 {
            return invalid(
                "features.sample_count",
                self.features.sample_count.to_string(),
                "at least 3 sampled edge points",
            );
        }
        if !self.lost_log_likelihood.is_finite() {
            return invalid(
                "lost_log_likelihood",
                self.lost_log_likelihood.to_string(),
                "a finite mean log-likelihood",
            );
        }
        if !(self.travel.distance_m.is_finite() && self.travel.distance_m > 0.0) {
            return invalid(
                "travel.distance_m",
                self.travel.distance_m.to_string(),
                "a distance > 0 m",
            );
        }
        if !(self.trust_interval_s.is_finite() && self.trust_interval_s > 0.0) {
            return invalid(
                "trust_interval_s",
                self.trust_interval_s.to_string(),
                "a frame interval > 0 s",
            );
        }
        for (name, speed) in [
            ("max_root_speed_m_s", self.max_root_speed_m_s),
            ("max_limb_speed_m_s", self.max_limb_speed_m_s),
        ] {
            if !(speed.is_finite() && speed >= 0.0) {
                return invalid(
                    name,
                    speed.to_string(),
                    "a finite speed >= 0 m/s (0: no limit)",
                );
            }
        }
        if !(self.candidate_temperature.is_finite() && self.candidate_temperature >= 0.0) {
            return invalid(
                "candidate_temperature",
                self.candidate_temperature.to_string(),
                "a finite temperature >= 0",
            );
        }
        for (name, share) in [
            ("translation_trust", self.translation_trust),
            ("joint_trust", self.joint_trust),
        ] {
            if !(0.0..=1.0).contains(&share) {
                return invalid(name, share.to_string(), "a share in [0, 1]");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::match_confidence;

    #[test]
    fn the_default_blend_spans_the_default_matching_costs() {
        // A match is at most `2 · outlier_cost` per point (no point matched): the default
        // thresholds must let a poor match reach the smooth model, and a good one be trusted.
        let no_match = 2.0 * crate::MatchParams::default().outlier_cost;
        let blend = TrackerConfig::default().blend;
        assert!(
            blend.cost_unreliable < no_match,
            "{blend:?} against {no_match}"
        );
        assert!(blend.cost_reliable > 0.0 && blend.cost_reliable < blend.cost_unreliable);
        assert_eq!(match_confidence(Some(no_match), &blend), 0.0);
    }
}
