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
//!    3D pose against the frame's edges and silhouette (with the body priors, or without the
//!    floor, stance and hanging-arm ones: [`TrackerConfig::candidate_floor_priors`]). `x̂_matched,t` is the candidates' mean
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
//!    0's line of sight, the root's and the joint angles' drift each scaled down where it would
//!    move a joint faster than [`TrackerConfig::max_root_speed_m_s`] and
//!    [`TrackerConfig::max_limb_speed_m_s`], and is weighted by the §4.3 [`ImageLikelihood`]
//!    over the cameras used, whose heading prior is given the direction of travel of the last
//!    estimates and whose joint-angle prior ([`crate::JointPriorParams`]) is learned from the
//!    exemplar set's poses when the tracker is built.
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
//! # A subject of unknown size
//!
//! Given a body whose measurements are a guess (a sequence without `body`),
//! [`Tracker::with_stature_from_frames`] has the exemplar estimate read the subject's stature
//! from the frames (the shape's size against the floor's distance, see [`PoseEstimator`]) and
//! scales the whole body to it before each frame where the two differ by more than
//! [`STATURE_TOLERANCE`].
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
//!
//! # Layout
//!
//! This module holds the [`Tracker`] and its step; around it:
//!
//! - `config.rs`: [`TrackerConfig`], every tuning parameter (read from TOML), and its defaults;
//! - `frame.rs`: what one step takes and gives ([`ViewInput`], [`FrameResult`], [`StepTimes`]);
//! - `observe.rs`: a frame's views turned into the likelihood's observations;
//! - `reference.rs`: [`ReferenceParts`], the parts of the exemplar estimate a diagnosis replaces.

mod config;
mod frame;
mod observe;
mod reference;

pub use config::{FilterKind, TrackerConfig, TravelConfig};
pub use frame::{FrameResult, StepTimes, ViewInput};
pub use reference::ReferenceParts;

use ecpf_core::{
    AnnealedParticleFilter, BodyModel, BodyState, Camera, ConditionalTransition, JOINT_COUNT,
    JointAnglePrior, ParticleFilter, ParticleSet, Pt3, RandomWalk, Real, STATE_DIM, StateVector,
    Vec2, dof, match_confidence, mean_joint_error_mm,
};

use crate::edges::EdgeScratch;
use crate::error::{Result, VisionError};
use crate::estimate::ExemplarMatcher;
use crate::likelihood::{ImageLikelihood, ViewObservation};
use crate::pose::{PoseEstimate, PoseEstimator, PosePrior};
use observe::observe_into;

/// Relative difference between the stature read from the frames and the body's beyond which
/// [`Tracker::with_stature_from_frames`] rescales the body.
pub const STATURE_TOLERANCE: Real = 0.02;

enum Filter {
    Pf(Box<ParticleFilter<STATE_DIM>>),
    Apf(Box<AnnealedParticleFilter<STATE_DIM>>),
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
        let estimator = exemplars.map(|m| {
            PoseEstimator::new(m, model.clone(), config.features)
                .with_contact_calibration(config.contact_calibration)
        });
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

    /// Whether EC-PF reads the subject's stature from the frames (default: no), for a subject
    /// whose measurements are not known (a sequence without `body`): the body given to
    /// [`Tracker::new`] is then scaled, all of it alike, to the stature the exemplar estimate
    /// reads ([`PoseEstimator::stature_estimate_m`]) whenever the two differ by more than
    /// [`STATURE_TOLERANCE`], before the frame is tracked. No effect without exemplars.
    pub fn with_stature_from_frames(mut self, on: bool) -> Self {
        self.estimator = self
            .estimator
            .take()
            .map(|e| e.with_stature_from_frames(on));
        self
    }

    /// Scales the body to the stature read from the frames (see
    /// [`Tracker::with_stature_from_frames`]). The particles keep their states: the next
    /// exemplar move carries the pelvis to the new body's height.
    fn follow_stature(&mut self) -> Result<()> {
        let Some(read_m) = self.estimator.as_ref().and_then(|e| e.stature_estimate_m()) else {
            return Ok(());
        };
        let current_m = self.model.shape().stature_m();
        if (read_m / current_m - 1.0).abs() <= STATURE_TOLERANCE {
            return Ok(());
        }
        let model = BodyModel::new(self.model.shape().scaled(read_m / current_m))?;
        self.likelihood.set_model(model.clone());
        if let Some(e) = self.estimator.as_mut() {
            e.set_model(model.clone());
        }
        self.model = model;
        Ok(())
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
        self.follow_stature()?;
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
                    let seconds = intervals * self.config.trust_interval_s;
                    transition.drift = Self::speed_limited(
                        &self.model,
                        &self.previous,
                        &transition.drift,
                        self.config.max_root_speed_m_s * seconds,
                        self.config.max_limb_speed_m_s * seconds,
                    );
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

    /// `drift` with its root part (the first six DOFs) scaled so that, added to `previous` (the
    /// last estimate) alone, it moves no joint farther than `max_root_move_m`, and its joint
    /// angles scaled so that they alone move no joint farther than `max_limb_move_m`
    /// ([`TrackerConfig::max_root_speed_m_s`], [`TrackerConfig::max_limb_speed_m_s`]; a limit
    /// of 0 leaves that part as it is).
    fn speed_limited(
        model: &BodyModel,
        previous: &BodyState,
        drift: &BodyState,
        max_root_move_m: Real,
        max_limb_move_m: Real,
    ) -> BodyState {
        let root = BodyState::from_fn(|i, _| if i < dof::NECK_FLEX { drift[i] } else { 0.0 });
        let limbs = drift - root;
        if max_root_move_m <= 0.0 && max_limb_move_m <= 0.0 {
            return root + limbs;
        }
        let before = model.forward_kinematics(previous).joints_in_world;
        root * Self::speed_limit_scale(model, previous, &before, &root, max_root_move_m)
            + limbs * Self::speed_limit_scale(model, previous, &before, &limbs, max_limb_move_m)
    }

    /// The factor in `(0, 1]` by which `drift`, added to `previous` (whose joints are
    /// `before`), moves no joint farther than `max_joint_move_m` (1 for a limit of 0).
    fn speed_limit_scale(
        model: &BodyModel,
        previous: &BodyState,
        before: &[Pt3; JOINT_COUNT],
        drift: &BodyState,
        max_joint_move_m: Real,
    ) -> Real {
        if max_joint_move_m <= 0.0 {
            return 1.0;
        }
        let mut moved = previous + drift;
        model.clamp(&mut moved);
        let after = model.forward_kinematics(&moved).joints_in_world;
        let farthest_m = before
            .iter()
            .zip(&after)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        if farthest_m > max_joint_move_m {
            max_joint_move_m / farthest_m
        } else {
            1.0
        }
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
    /// `exp((log L − max log L) / T)`, `log L` the frame's likelihood (without the floor,
    /// stance and hanging-arm priors when [`TrackerConfig::candidate_floor_priors`] is off),
    /// with `T` = [`TrackerConfig::candidate_temperature`],
    /// or the most likely one for `T = 0`. The result carries the most likely candidate's
    /// match and scale; its joints are those of the mean state. `None` when no candidate's
    /// likelihood is finite.
    fn judge_candidates(&self, candidates: &[PoseEstimate]) -> Option<PoseEstimate> {
        let mut scratch = Default::default();
        let params = self.likelihood.params();
        let log_likelihoods: Vec<Real> = candidates
            .iter()
            .map(|c| {
                let terms = self
                    .likelihood
                    .terms_with(&c.state, &self.views[..], &mut scratch);
                if self.config.candidate_floor_priors {
                    terms.log_likelihood(params)
                } else {
                    terms.reading_log_likelihood(params)
                }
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
    fn the_speed_limits_scale_the_drift_to_the_farthest_joint() {
        let model = BodyModel::new(ecpf_core::BodyShape::default()).unwrap();
        let mut previous = BodyState::zeros();
        previous[dof::ROOT_Z] = 1.0;
        let before = model.forward_kinematics(&previous).joints_in_world;
        // A root translation of 0.4 m moves every joint 0.4 m.
        let mut drift = BodyState::zeros();
        drift[dof::ROOT_X] = 0.4;
        let scale = Tracker::speed_limit_scale(&model, &previous, &before, &drift, 0.1);
        assert!((scale - 0.25).abs() < 1e-9, "{scale}");
        assert_eq!(
            Tracker::speed_limit_scale(&model, &previous, &before, &drift, 0.5),
            1.0
        );
        // A joint angle moves the limb's end farther than its root: the limit binds on the
        // farthest joint (here the wrist of a half-radian shoulder swing).
        let mut swing = BodyState::zeros();
        swing[dof::L_SHOULDER_FLEX] = 0.5;
        let farthest = {
            let b = model
                .forward_kinematics(&(previous + swing))
                .joints_in_world;
            before
                .iter()
                .zip(&b)
                .map(|(p, q)| (p - q).norm())
                .fold(0.0, Real::max)
        };
        assert!(farthest > 0.05, "{farthest}");
        let scale = Tracker::speed_limit_scale(&model, &previous, &before, &swing, 0.05);
        assert!((scale - 0.05 / farthest).abs() < 1e-9, "{scale}");
        assert_eq!(
            Tracker::speed_limit_scale(&model, &previous, &before, &swing, 0.0),
            1.0
        );
        // The root's and the joint angles' parts are limited each by its own bound.
        let both = drift + swing;
        let limited = Tracker::speed_limited(&model, &previous, &both, 0.1, 1.0);
        assert!(
            (limited - (drift * 0.25 + swing)).norm() < 1e-9,
            "{limited:?}"
        );
        let limited = Tracker::speed_limited(&model, &previous, &both, 1.0, 0.05);
        assert!((limited - (drift + swing * (0.05 / farthest))).norm() < 1e-9);
        assert_eq!(
            Tracker::speed_limited(&model, &previous, &both, 0.0, 0.0),
            both
        );
    }
}
