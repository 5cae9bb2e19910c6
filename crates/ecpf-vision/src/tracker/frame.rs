//! What one tracker step takes ([`ViewInput`], one per camera) and what it says about the frame
//! ([`FrameResult`], with the time each stage took in [`StepTimes`]).

use ecpf_core::{BodyState, JOINT_COUNT, Pt3, Real};
use image::GrayImage;

use crate::pose::PoseEstimate;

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
    ///
    /// [`TrackerConfig::candidate_temperature`]: crate::TrackerConfig::candidate_temperature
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
///
/// [`Tracker::step`]: crate::Tracker::step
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
