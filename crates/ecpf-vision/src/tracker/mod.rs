//! The tracking loop: per frame, the image observations (p_e and silhouette), the exemplar
//! estimate, the filter step and the estimate with its uncertainty, for EC-PF and for the
//! baselines (classic PF, APF) on the same observations.
//!
//! # EC-PF (Table 3)
//!
//! 1. The exemplar estimate `x̂_matched,t` of camera 0 ([`PoseEstimator`]), with the previous
//!    estimate as the fallback for what joints cannot tell. Once tracking, the estimator
//!    offers one candidate per match within its cost tolerance (front or back read by
//!    nearness to the last estimate, see [`PoseEstimator`]), and the §4.3 likelihood of the
//!    frame judges them: the shape-context cost compares 2D outlines, the likelihood the whole
//!    3D pose against the frame's edges and silhouette. `x̂_matched,t` is the candidates' mean
//!    weighted by their likelihood tempered by [`TrackerConfig::candidate_temperature`]
//!    (`exp(log L / T)`; 0 takes the most likely one): candidates that fit the frame about
//!    equally well are averaged, which shrinks the error each exemplar's own depths carry,
//!    and those that fit clearly worse drop out. These few evaluations (at most the
//!    estimator's shortlist) count in the frame's `likelihood_evaluations`.
//! 2. Its confidence from the matching cost ([`match_confidence`]); 0 when the frame has no
//!    silhouette or no match.
//! 3. Every particle moves by the [`ConditionalTransition`] built from `x̂_matched,t` and the
//!    last estimates, with the share [`TrackerConfig::joint_trust`] of the exemplar's move of
//!    the joint angles and [`TrackerConfig::translation_trust`] of its root move along camera
//!    0's line of sight, and is weighted by the §4.3 [`ImageLikelihood`] over the cameras used,
//!    whose heading prior is given the direction of travel of the last estimates and whose
//!    joint-angle prior ([`crate::JointPriorParams`]) is learned from the exemplar set's poses
//!    when the tracker is built.
//! 4. The weighted mean is the estimate; resampling when `N_eff < N_T`.
//!
//! # Losing and finding the track
//!
//! When every particle's likelihood underflows, or the mean log-likelihood of the SSDs falls
//! below [`TrackerConfig::lost_log_likelihood`] per camera, the track is lost and the frame is
//! reported as without observation. The particles are re-initialised around the frame's
//! exemplar estimate when it is confident and, unless every likelihood underflowed, fits the
//! frame better by the SSDs ([`crate::LikelihoodTerms::ssd_log_likelihood`]) than the filter's
//! estimate does; otherwise the filter keeps its track, so that a stretch of poor
//! silhouettes (real footage) does not replace it with exemplar readings that fit no better.
//! The test's evaluations (the estimate's terms with the extent term on, and the two fits
//! compared) count in the frame's `likelihood_evaluations`. Before the first initialisation
//! (no `initial_pose`, no `--init gt`), frames wait for a confident exemplar estimate and
//! produce no estimate.
//!
//! # Diagnosis: the exemplar estimate from a reference
//!
//! How much each part of `x̂_matched,t` limits the filter is measured by replacing that part
//! with the truth's and tracking again ([`Tracker::set_exemplar_reference`],
//! [`ReferenceParts`]; `ecpf run --oracle`): the distance along camera 0's line of sight, the
//! whole root position, the root orientation, or the joint angles; or the choice among the
//! estimator's candidates, the one nearest the truth. Everything else (the matching, its
//! confidence, the transition, the likelihood) runs as usual. The figures are ceilings, never
//! results: the truth is read only when a caller hands it over.

use ecpf_core::{
    AnnealedParticleFilter, AnnealingConfig, BlendConfig, BodyModel, BodyState, Camera,
    ConditionalTransition, FilterConfig, JOINT_COUNT, JointAnglePrior, ParticleFilter, ParticleSet,
    Pt3, RandomWalk, Real, STATE_DIM, StateVector, Vec2, dof, match_confidence,
    mean_joint_error_mm,
};
use image::GrayImage;

use crate::edges::{EdgeMap, EdgeMapParams, EdgeScratch, edge_map_into};
use crate::error::{Result, VisionError};
use crate::estimate::{ExemplarMatcher, FeatureParams};
use crate::likelihood::{ImageLikelihood, LikelihoodParams, ViewObservation};
use crate::pose::{PoseEstimate, PoseEstimator, PosePrior};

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
    pub joint_trust: Real,
    /// Temperature `T >= 0` of the likelihood weights `exp(log L / T)` with which EC-PF
    /// averages the exemplar estimator's candidates into `x̂_matched,t` (see the module docs);
    /// 0 takes the most likely candidate alone, and a large `T` weighs them equally. The
    /// log-likelihood of a candidate differs from its neighbours' by a few units where they
    /// fit alike (its terms are sums over hundreds of pixels), so `T` of a few units averages
    /// those and leaves out the ones that fit clearly worse.
    pub candidate_temperature: Real,
    /// The frame interval, s, at which [`TrackerConfig::translation_trust`] and
    /// [`TrackerConfig::joint_trust`] are the shares of the exemplar's move taken per step.
    /// A step over `Δt` ([`Tracker::step_at`]) takes `1 − (1 − g)^(Δt / trust_interval_s)` of
    /// it, so the cloud trails the matches by the same time at any frame rate and follows
    /// them almost fully across dropped frames; [`Tracker::step`] counts one interval.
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
/// spread for the likelihood (the floor and the silhouette's extent) to pull it to the right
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

/// One camera's picture of a frame, as the tracker takes it.
#[derive(Debug, Clone, Copy)]
pub struct ViewInput<'a> {
    /// The frame in gray.
    pub gray: &'a GrayImage,
    /// The person's silhouette (0 = background), when known.
    pub mask: Option<&'a GrayImage>,
}

/// What the tracker says about one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// The estimate, `None` before the track is first initialised.
    pub estimate: Option<BodyState>,
    /// Its joints in the world, m.
    pub joints_in_world: Option<[Pt3; JOINT_COUNT]>,
    /// Posterior spread of each joint over the particles, mm (RMS distance from the weighted
    /// mean joint).
    pub joint_std_mm: Option<[Real; JOINT_COUNT]>,
    /// The exemplar estimate of the frame, when there is one. For EC-PF with several
    /// candidates this is the filter's `x̂_matched,t`: its state the likelihood-weighted mean
    /// of the candidates (see [`TrackerConfig::candidate_temperature`]), its match the most
    /// likely candidate's.
    pub exemplar: Option<PoseEstimate>,
    /// Its confidence in `[0, 1]`.
    pub confidence: Real,
    /// Whether the frame had an observation the filter could use (a silhouette or edges on the
    /// person and a likelihood that did not collapse).
    pub observed: bool,
    /// Whether the particles were (re-)initialised on this frame.
    pub initialized: bool,
    /// Likelihood evaluations spent on the frame.
    pub likelihood_evaluations: usize,
    /// Log of the mean likelihood of the predicted particles.
    pub log_mean_likelihood: Real,
    /// The effective sample size `1 / Σ w²` of the particle weights after this frame's
    /// update, before any resampling: between 1 (one particle holds all the weight) and the
    /// particle count (all weigh alike); the APF's is that of its last layer. A small share
    /// means the likelihood is much narrower than the cloud the proposal spreads, so the
    /// weighted mean rests on few particles. `None` when no filter ran on the frame.
    pub effective_sample_size: Option<Real>,
    /// Where the step's time went.
    pub times: StepTimes,
}

/// Wall-clock time of one [`Tracker::step`] per stage, s. The observations and the exemplar
/// estimate run side by side (with rayon), so their times overlap.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StepTimes {
    /// The observations: edge maps and silhouette samples of every view.
    pub observe_s: f64,
    /// The exemplar estimate: features, pruning, matching, transfer, lifting, IK and (EC-PF)
    /// the likelihood's choice among its candidates.
    pub exemplar_s: f64,
    /// The particles: transition, likelihoods, weights, resampling and the estimate.
    pub particles_s: f64,
}

enum Filter {
    Pf(Box<ParticleFilter<STATE_DIM>>),
    Apf(Box<AnnealedParticleFilter<STATE_DIM>>),
}

/// Parts of the exemplar estimate `x̂_matched,t` that a diagnosis replaces by a reference
/// state (see the module docs). Never for results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReferenceParts {
    /// The pelvis's distance along camera 0's viewing ray through the estimate's pelvis: the
    /// estimate's root moves along that ray to the reference's distance, so its place in
    /// camera 0's image is kept.
    pub depth: bool,
    /// The whole root translation (so also the depth).
    pub position: bool,
    /// The root's yaw, pitch and roll.
    pub orientation: bool,
    /// The joint angles (every value after the root's six).
    pub joints: bool,
    /// Instead of the likelihood's judgement of the estimator's candidates, the candidate
    /// whose state is nearest the reference (mean joint error) is taken; the parts above are
    /// then replaced in it. A frame with a single candidate keeps it.
    pub candidate: bool,
}

impl ReferenceParts {
    /// Every part: the estimate becomes the reference.
    pub const ALL: Self = Self {
        depth: true,
        position: true,
        orientation: true,
        joints: true,
        candidate: false,
    };

    /// `estimate` with the parts taken from `reference`; the depth is measured from
    /// `camera_center_in_world` (camera 0's centre).
    pub fn replace(
        &self,
        estimate: &BodyState,
        reference: &BodyState,
        camera_center_in_world: &Pt3,
    ) -> BodyState {
        let mut out = *estimate;
        let root = |s: &BodyState| Pt3::new(s[dof::ROOT_X], s[dof::ROOT_Y], s[dof::ROOT_Z]);
        if self.position {
            out.fixed_rows_mut::<3>(dof::ROOT_X)
                .copy_from(&reference.fixed_rows::<3>(dof::ROOT_X));
        } else if self.depth
            && let Some(ray) = (root(estimate) - camera_center_in_world).try_normalize(1e-9)
        {
            let shift = ray * (root(reference) - root(estimate)).dot(&ray);
            for (i, v) in shift.iter().enumerate() {
                out[dof::ROOT_X + i] += v;
            }
        }
        if self.orientation {
            out.fixed_rows_mut::<3>(dof::ROOT_YAW)
                .copy_from(&reference.fixed_rows::<3>(dof::ROOT_YAW));
        }
        if self.joints {
            out.rows_mut(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX)
                .copy_from(&reference.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX));
        }
        out
    }
}

/// A tracker of one person over a sequence.
pub struct Tracker {
    config: TrackerConfig,
    model: BodyModel,
    likelihood: ImageLikelihood,
    estimator: Option<PoseEstimator>,
    filter: Option<Filter>,
    previous: BodyState,
    before_previous: BodyState,
    /// The pelvis on the floor (world x, y) of the last estimates, oldest first.
    pelvis_track: std::collections::VecDeque<Vec2>,
    edge_scratch: EdgeScratch,
    views: Vec<ViewObservation>,
    frames: u64,
    /// The reference for the next frame's exemplar estimate (diagnosis only).
    exemplar_reference: Option<(BodyState, ReferenceParts)>,
    /// The time of the last [`Tracker::step_at`], s.
    last_time_s: Option<Real>,
}

impl std::fmt::Debug for Tracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("filter", &self.config.filter)
            .field("cameras", &self.likelihood.cameras().len())
            .field("frames", &self.frames)
            .finish()
    }
}

impl Tracker {
    /// A tracker for a subject of `model`'s shape seen by `cameras` (camera 0 first: it is the
    /// one the exemplar estimate uses). `exemplars` is required for EC-PF and for automatic
    /// initialisation; the baselines may run without it when initialised explicitly. For EC-PF
    /// with a joint-prior weight above 0, the likelihood's joint-angle Gaussian is fitted to the
    /// exemplars' poses ([`ecpf_core::JointAnglePrior::fit`]).
    pub fn new(
        config: TrackerConfig,
        model: BodyModel,
        cameras: Vec<Camera>,
        exemplars: Option<ExemplarMatcher>,
    ) -> Result<Self> {
        config.validate()?;
        if config.filter == FilterKind::Ecpf && exemplars.is_none() {
            return Err(VisionError::Empty {
                what: "exemplar set (EC-PF needs one)",
            });
        }
        let mut likelihood = ImageLikelihood::new(model.clone(), cameras, config.likelihood)?;
        // The joint-angle prior is learned from the exemplar set's poses, EC-PF's training
        // data; the baselines have none and keep the likelihood without it.
        let learns_prior =
            config.filter == FilterKind::Ecpf && config.likelihood.joint_prior.weight > 0.0;
        if let (true, Some(m)) = (learns_prior, &exemplars) {
            let poses: Vec<BodyState> = m.set().exemplars().iter().map(|e| e.pose).collect();
            likelihood.set_joint_prior(Some(JointAnglePrior::fit(
                &poses,
                config.likelihood.joint_prior.floor_rad,
            )?));
        }
        let estimator = exemplars.map(|m| PoseEstimator::new(m, model.clone(), config.features));
        Ok(Self {
            config,
            model,
            likelihood,
            estimator,
            filter: None,
            previous: BodyState::zeros(),
            before_previous: BodyState::zeros(),
            pelvis_track: std::collections::VecDeque::new(),
            edge_scratch: EdgeScratch::new(),
            views: Vec::new(),
            frames: 0,
            exemplar_reference: None,
            last_time_s: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The body model.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// The cameras.
    pub fn cameras(&self) -> &[Camera] {
        self.likelihood.cameras()
    }

    /// The likelihood the particles are weighted by, with its learned joint-angle prior (for
    /// scoring poses outside the filter).
    pub fn likelihood(&self) -> &ImageLikelihood {
        &self.likelihood
    }

    /// The last frame's observations, one per camera used (camera 0 first): the edge maps and
    /// silhouettes as the likelihood saw them.
    pub fn observations(&self) -> &[ViewObservation] {
        &self.views
    }

    /// For the next frame only, replaces `parts` of EC-PF's exemplar estimate `x̂_matched,t`
    /// (when the frame gives one) by those of `reference`, such as the truth's state: a
    /// diagnosis of what limits the filter (see the module docs), never for results.
    pub fn set_exemplar_reference(&mut self, reference: &BodyState, parts: ReferenceParts) {
        self.exemplar_reference = Some((*reference, parts));
    }

    /// The particles, once initialised.
    pub fn particles(&self) -> Option<&ParticleSet<STATE_DIM>> {
        match &self.filter {
            Some(Filter::Pf(f)) => Some(f.particles()),
            Some(Filter::Apf(f)) => Some(f.particles()),
            None => None,
        }
    }

    /// Starts (or restarts) the particles around `state`.
    pub fn initialize(&mut self, state: &BodyState) -> Result<()> {
        let mut s = *state;
        self.model.clamp(&mut s);
        let space = self.model.state_space().clone();
        let sigma = self.config.sigma_init;
        let mut particles = self.config.particles;
        particles.seed ^= ecpf_core::rng::splitmix64(self.frames);
        self.filter = Some(match self.config.filter {
            FilterKind::Ecpf | FilterKind::Pf => Filter::Pf(Box::new(ParticleFilter::around(
                particles, space, &s, &sigma,
            )?)),
            FilterKind::Apf => Filter::Apf(Box::new(AnnealedParticleFilter::around(
                particles,
                self.config.annealing,
                space,
                self.config.sigma_smooth,
                &s,
                &sigma,
            )?)),
        });
        self.previous = s;
        self.before_previous = s;
        self.pelvis_track.clear();
        Ok(())
    }

    /// Tracks one frame, one [`TrackerConfig::trust_interval_s`] after the last.
    pub fn step(&mut self, views: &[ViewInput<'_>]) -> Result<FrameResult> {
        self.step_over(views, 1.0)
    }

    /// Tracks the frame taken at `time_s` (any clock, s): the exemplar's move is trusted by
    /// the time since the last frame given so ([`TrackerConfig::trust_interval_s`]). The
    /// first frame, a time that does not advance or is not finite count one interval.
    pub fn step_at(&mut self, views: &[ViewInput<'_>], time_s: Real) -> Result<FrameResult> {
        let intervals = match self.last_time_s {
            Some(last) if time_s.is_finite() && time_s > last => {
                (time_s - last) / self.config.trust_interval_s
            }
            _ => 1.0,
        };
        if time_s.is_finite() {
            self.last_time_s = Some(time_s);
        }
        self.step_over(views, intervals)
    }

    /// The share of the exemplar's move taken over `intervals` trust intervals by a share
    /// `per_interval` per interval.
    fn trust_over(per_interval: Real, intervals: Real) -> Real {
        1.0 - (1.0 - per_interval).powf(intervals)
    }

    fn step_over(&mut self, views: &[ViewInput<'_>], intervals: Real) -> Result<FrameResult> {
        self.frames += 1;
        let travel_on_ground = self.travel_on_ground();
        self.likelihood.set_travel_on_ground(travel_on_ground);
        let cameras = self.likelihood.cameras();
        let camera0 = &cameras[0];
        let prior = self.filter.is_some().then_some(PosePrior {
            state: self.previous,
            travel_on_ground,
        });
        let previous = self.previous;
        let camera0_center = camera0.center_in_world();
        // The edge maps and the exemplar estimate need only the frame: they run side by side.
        let observe = || {
            let t = std::time::Instant::now();
            let r = observe_into(
                &mut self.views,
                &mut self.edge_scratch,
                &self.config,
                cameras.len(),
                views,
            );
            (r, t.elapsed().as_secs_f64())
        };
        let estimate = || {
            let t = std::time::Instant::now();
            let r = match (&mut self.estimator, views.first()) {
                (Some(est), Some(v)) => {
                    est.estimate(v.gray, v.mask, camera0, &previous, prior.as_ref())
                }
                _ => Ok(None),
            };
            (r, t.elapsed().as_secs_f64())
        };
        let ((observed, observe_s), (estimated, exemplar_s)) = both(observe, estimate);
        observed?;
        let mut exemplar = estimated?;
        let mut judged = 0;
        let t_judge = std::time::Instant::now();
        let reference = self.exemplar_reference.take();
        if let Some(est) = &self.estimator
            && self.config.filter == FilterKind::Ecpf
            && exemplar.is_some()
            && est.candidates().len() > 1
        {
            exemplar = match reference {
                Some((reference, parts)) if parts.candidate => {
                    let wanted = self.model.forward_kinematics(&reference).joints_in_world;
                    let error = |c: &PoseEstimate| {
                        let joints = self.model.forward_kinematics(&c.state).joints_in_world;
                        mean_joint_error_mm(&joints, &wanted)
                    };
                    est.candidates()
                        .iter()
                        .min_by(|a, b| error(a).total_cmp(&error(b)))
                        .cloned()
                }
                _ => {
                    judged = est.candidates().len();
                    self.judge_candidates(est.candidates())
                }
            }
            .or(exemplar);
        }
        if let (Some((reference, parts)), Some(e)) = (reference, exemplar.as_mut()) {
            e.state = parts.replace(&e.state, &reference, &camera0_center);
            e.joints_in_world = self.model.forward_kinematics(&e.state).joints_in_world;
        }
        let t2 = std::time::Instant::now();
        let mut times = StepTimes {
            observe_s,
            exemplar_s: exemplar_s + (t2 - t_judge).as_secs_f64(),
            particles_s: 0.0,
        };
        let has_silhouette = views.first().is_some_and(|v| v.mask.is_some());
        let confidence = if has_silhouette {
            match_confidence(
                exemplar.as_ref().map(|e| e.matched.cost),
                &self.config.blend,
            )
        } else {
            0.0
        };
        let mut initialized = false;
        if self.filter.is_none() {
            match &exemplar {
                Some(e) if confidence > 0.0 => {
                    let state = e.state;
                    self.initialize(&state)?;
                    initialized = true;
                }
                _ => {
                    return Ok(FrameResult {
                        estimate: None,
                        joints_in_world: None,
                        joint_std_mm: None,
                        exemplar,
                        confidence,
                        observed: false,
                        initialized: false,
                        likelihood_evaluations: 0,
                        log_mean_likelihood: Real::NEG_INFINITY,
                        effective_sample_size: None,
                        times,
                    });
                }
            }
        }
        let space = self.model.state_space().clone();
        let report = match self.filter.as_mut() {
            Some(Filter::Pf(pf)) => match self.config.filter {
                FilterKind::Ecpf => {
                    let joint_trust = Self::trust_over(self.config.joint_trust, intervals);
                    let translation_trust =
                        Self::trust_over(self.config.translation_trust, intervals);
                    let mut transition = ConditionalTransition::new(
                        &space,
                        &self.previous,
                        &self.before_previous,
                        exemplar.as_ref().map(|e| &e.state),
                        confidence,
                        &self.config.sigma_exemplar,
                        &self.config.sigma_smooth,
                        &self.config.blend,
                    )
                    .with_exemplar_gain(&StateVector::from_fn(|i, _| {
                        if i < dof::NECK_FLEX { 1.0 } else { joint_trust }
                    }));
                    // The exemplar's absolute depth is its least reliable part (a few percent
                    // of scale error is tens of centimetres along the line of sight), while
                    // its place across the line of sight is as good as the matched joints: the
                    // root translation follows the exemplar fully across camera 0's viewing
                    // ray through the pelvis and only partly along it.
                    let pelvis =
                        ecpf_core::Pt3::new(self.previous[0], self.previous[1], self.previous[2]);
                    if let Some(ray) = (pelvis - camera0_center).try_normalize(1e-9) {
                        let root_move = ecpf_core::Vec3::new(
                            transition.drift[0],
                            transition.drift[1],
                            transition.drift[2],
                        );
                        let along = ray * root_move.dot(&ray);
                        let trusted = root_move - along * (1.0 - translation_trust);
                        for (i, v) in trusted.iter().enumerate() {
                            transition.drift[i] = *v;
                        }
                    }
                    pf.step(&transition, &self.likelihood, &self.views[..])
                }
                _ => {
                    let walk = RandomWalk {
                        sigma: self.config.sigma_smooth,
                    };
                    pf.step(&walk, &self.likelihood, &self.views[..])
                }
            },
            Some(Filter::Apf(apf)) => apf.step(&self.likelihood, &self.views[..]).step,
            None => unreachable_filter()?,
        };
        // The track is lost when the images no longer fit by the SSDs: the body priors and the
        // extent term are left out (the cloud is tight, so the estimate's stand for every
        // particle's).
        let lost_below = self.config.lost_log_likelihood * self.views.len().max(1) as Real;
        let image_log_mean = report.log_mean_likelihood
            + self
                .likelihood
                .penalty_besides_ssd(&report.estimate, &self.views[..]);
        let mut lost_test_evaluations = usize::from(self.likelihood.params().extent.weight > 0.0);
        let lost = report.degenerate || image_log_mean < lost_below;
        let mut estimate = report.estimate;
        if let (true, Some(e)) = (lost && confidence > 0.0 && !initialized, &exemplar) {
            // Re-initialise only on a better reading of the frame: where the images fit
            // nothing well (a poor silhouette), the track is kept.
            let fit = |state: &BodyState| {
                self.likelihood
                    .terms(state, &self.views[..])
                    .ssd_log_likelihood(self.likelihood.params())
            };
            let better = report.degenerate || {
                lost_test_evaluations += 2;
                fit(&e.state) > fit(&report.estimate)
            };
            if better {
                let state = e.state;
                self.initialize(&state)?;
                initialized = true;
                estimate = state;
            }
        }
        self.before_previous = self.previous;
        self.previous = estimate;
        if self.pelvis_track.len() > self.config.travel.max_steps {
            self.pelvis_track.pop_front();
        }
        self.pelvis_track
            .push_back(Vec2::new(estimate[dof::ROOT_X], estimate[dof::ROOT_Y]));
        let joints = self.model.forward_kinematics(&estimate).joints_in_world;
        let spread = self.joint_spread_mm(&joints);
        times.particles_s = t2.elapsed().as_secs_f64();
        Ok(FrameResult {
            estimate: Some(estimate),
            joints_in_world: Some(joints),
            joint_std_mm: spread,
            exemplar,
            confidence,
            observed: !lost,
            initialized,
            likelihood_evaluations: report.likelihood_evaluations + judged + lost_test_evaluations,
            log_mean_likelihood: report.log_mean_likelihood,
            effective_sample_size: Some(report.effective_sample_size),
            times,
        })
    }

    /// The unit direction of the pelvis's travel on the floor up to the last estimate (see
    /// [`TravelConfig`]), `None` when it is off or the body has not moved far enough.
    fn travel_on_ground(&self) -> Option<Vec2> {
        let travel = &self.config.travel;
        if !travel.enabled || self.config.filter != FilterKind::Ecpf {
            return None;
        }
        let now = self.pelvis_track.back()?;
        self.pelvis_track
            .iter()
            .rev()
            .skip(1)
            .take(travel.max_steps)
            .map(|p| now - p)
            .find(|d| d.norm() >= travel.distance_m)
            .and_then(|d| d.try_normalize(1e-9))
    }

    /// `x̂_matched,t` from the estimator's candidates: their mean weighted by
    /// `exp((log L − max log L) / T)` with `T` = [`TrackerConfig::candidate_temperature`],
    /// or the most likely one for `T = 0`. The result carries the most likely candidate's
    /// match and scale; its joints are those of the mean state. `None` when no candidate's
    /// likelihood is finite.
    fn judge_candidates(&self, candidates: &[PoseEstimate]) -> Option<PoseEstimate> {
        use ecpf_core::Likelihood;
        let mut scratch = Default::default();
        let log_likelihoods: Vec<Real> = candidates
            .iter()
            .map(|c| {
                self.likelihood
                    .log_likelihood(&c.state, &self.views[..], &mut scratch)
            })
            .collect();
        let temperature = self.config.candidate_temperature;
        let mut weights = Vec::new();
        let best = ecpf_core::tempered_weights(&log_likelihoods, temperature, &mut weights)?;
        let mut estimate = candidates[best].clone();
        if temperature > 0.0 {
            let states: Vec<BodyState> = candidates.iter().map(|c| c.state).collect();
            if let Some(mean) = self.model.state_space().weighted_mean(&states, &weights) {
                estimate.state = mean;
                estimate.joints_in_world = self.model.forward_kinematics(&mean).joints_in_world;
            }
        }
        Some(estimate)
    }

    fn joint_spread_mm(&self, mean_joints: &[Pt3; JOINT_COUNT]) -> Option<[Real; JOINT_COUNT]> {
        let set = self.particles()?;
        // Weighted squared distances summed per fixed chunk of particles, then over chunks in
        // order: the same result with any number of threads.
        let chunk_sum = |(states, weights): (&[BodyState], &[Real])| {
            let mut var = [0.0; JOINT_COUNT];
            for (x, &w) in states.iter().zip(weights) {
                let j = self.model.forward_kinematics(x).joints_in_world;
                for (v, (a, m)) in var.iter_mut().zip(j.iter().zip(mean_joints)) {
                    *v += w * (a - m).norm_squared();
                }
            }
            var
        };
        const CHUNK: usize = 256;
        #[cfg(feature = "rayon")]
        let partial: Vec<[Real; JOINT_COUNT]> = {
            use rayon::prelude::*;
            set.states
                .par_chunks(CHUNK)
                .zip(set.weights.par_chunks(CHUNK))
                .map(chunk_sum)
                .collect()
        };
        #[cfg(not(feature = "rayon"))]
        let partial: Vec<[Real; JOINT_COUNT]> = set
            .states
            .chunks(CHUNK)
            .zip(set.weights.chunks(CHUNK))
            .map(chunk_sum)
            .collect();
        let mut var = [0.0; JOINT_COUNT];
        for p in &partial {
            for (v, x) in var.iter_mut().zip(p) {
                *v += x;
            }
        }
        Some(var.map(|v| 1000.0 * v.sqrt()))
    }
}

/// Runs `a` and `b`, side by side when built with rayon.
fn both<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "rayon")]
    return rayon::join(a, b);
    #[cfg(not(feature = "rayon"))]
    (a(), b())
}

/// The observations of every camera's view into `out`: edge maps and silhouette samples.
fn observe_into(
    out: &mut Vec<ViewObservation>,
    scratch: &mut EdgeScratch,
    config: &TrackerConfig,
    cameras: usize,
    views: &[ViewInput<'_>],
) -> Result<()> {
    if views.len() < cameras {
        return Err(VisionError::DimensionMismatch {
            what: "frame views",
            expected: format!("{cameras} (one per camera)"),
            got: views.len().to_string(),
        });
    }
    // The previous frame's maps are reused as buffers.
    let mut old: Vec<ViewObservation> = std::mem::take(out);
    old.reverse();
    for view in views.iter().take(cameras) {
        let (mut edges, mut mask) = match old.pop() {
            Some(o) => (o.edges, o.foreground),
            None => (EdgeMap::new(0, 0), None),
        };
        edge_map_into(view.gray, &config.edge_map, scratch, &mut edges)?;
        let mask = match (view.mask, mask.take()) {
            (Some(m), Some(mut buf))
                if buf.dimensions() == m.dimensions() && buf.len() == m.len() =>
            {
                buf.copy_from_slice(m);
                Some(buf)
            }
            (Some(m), _) => Some(m.clone()),
            (None, _) => None,
        };
        out.push(ViewObservation::new(
            edges,
            mask,
            config.foreground_sample_step_px,
        )?);
    }
    Ok(())
}

/// The filter exists once the tracker is initialised; this is never reached.
fn unreachable_filter() -> Result<ecpf_core::StepReport<STATE_DIM>> {
    Err(VisionError::Empty {
        what: "particle filter (not initialised)",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trust_compounds_over_intervals() {
        for g in [0.0, 0.3, 0.7, 1.0] {
            assert!((Tracker::trust_over(g, 1.0) - g).abs() < 1e-12);
            let twice = g + (1.0 - g) * g;
            assert!((Tracker::trust_over(g, 2.0) - twice).abs() < 1e-12, "{g}");
            assert!(Tracker::trust_over(g, 0.5) <= g + 1e-12);
        }
        // Across a long gap the exemplar's move is taken almost fully.
        assert!(Tracker::trust_over(0.3, 25.0) > 0.999);
    }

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

    #[test]
    fn a_reference_replaces_only_the_parts_named() {
        let estimate = BodyState::from_fn(|i, _| 0.01 * i as Real + 0.5);
        let reference = BodyState::from_fn(|i, _| -0.02 * i as Real - 0.3);
        let eye = Pt3::new(2.0, -6.0, 1.9);
        let root = |s: &BodyState| Pt3::new(s[0], s[1], s[2]);
        // Everything after the root translation.
        let rest = |s: &BodyState| s.rows(3, STATE_DIM - 3).into_owned();
        let replace = |parts: ReferenceParts| parts.replace(&estimate, &reference, &eye);
        assert_eq!(replace(ReferenceParts::default()), estimate);
        assert_eq!(replace(ReferenceParts::ALL), reference);
        // The choice of candidate is the tracker's, not a part of the state.
        let choice = ReferenceParts {
            candidate: true,
            ..ReferenceParts::default()
        };
        assert_eq!(replace(choice), estimate);

        // Depth: the root slides along the ray from the camera through it, to the reference's
        // distance along that ray; nothing else moves.
        let depth = replace(ReferenceParts {
            depth: true,
            ..ReferenceParts::default()
        });
        let ray = (root(&estimate) - eye).try_normalize(1e-9).unwrap();
        let moved = root(&depth) - eye;
        assert!(moved.cross(&ray).norm() < 1e-12 * moved.norm());
        let along = |p: Pt3| (p - eye).dot(&ray);
        assert!((along(root(&depth)) - along(root(&reference))).abs() < 1e-12);
        assert_ne!(root(&depth), root(&reference));
        assert_eq!(rest(&depth), rest(&estimate));

        let position = replace(ReferenceParts {
            position: true,
            ..ReferenceParts::default()
        });
        assert_eq!(root(&position), root(&reference));
        assert_eq!(rest(&position), rest(&estimate));

        let turned = replace(ReferenceParts {
            orientation: true,
            joints: true,
            ..ReferenceParts::default()
        });
        assert_eq!(root(&turned), root(&estimate));
        assert_eq!(rest(&turned), rest(&reference));
        let orientation = replace(ReferenceParts {
            orientation: true,
            ..ReferenceParts::default()
        });
        assert_eq!(orientation.rows(3, 3), reference.rows(3, 3));
        assert_eq!(
            orientation.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX),
            estimate.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX)
        );
    }
}
