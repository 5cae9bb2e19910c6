//! # ecpf-core
//!
//! The pure core of ecpf, a tracker of full 3D body motion from calibrated cameras that
//! implements the exemplar-based conditional particle filter (EC-PF) of Liu, Liu, Dauwels &
//! Seah (Signal Processing, 2014) and the baselines it is compared with.
//!
//! - [`BodyModel`]: the 25-DOF body of ten cylinders (§4.1, Table 2), its [state
//!   layout](body), forward kinematics to the 15 HumanEva joints, joint limits.
//! - [`Camera`]: a pinhole camera with OpenCV distortion and world-to-camera extrinsics.
//! - [`ParticleFilter`]: the classic particle filter (§3.1, Table 1) with any [`Proposal`], e.g.
//!   a [`RandomWalk`], [`ConstantVelocity`] or the EC-PF exemplar-driven transition.
//! - [`AnnealedParticleFilter`]: the APF of Deutscher et al. (2000).
//! - [`ConditionalTransition`]: the EC-PF proposal (§3.2, Table 1), driven by each frame's
//!   exemplar pose and blended towards the smooth model when the match is unreliable.
//! - [`lift`]: Taylor's (2000) lifting of 2D joints to 3D with relative-depth labels, and
//!   [`BodyModel::inverse_kinematics`] from 3D joints back to the state.
//! - [`JointAnglePrior`]: a Gaussian over the pelvis's lean and the joint angles, learned from
//!   example poses.
//! - Log-weight normalisation, N_eff, four [`ResamplingScheme`]s, angle-aware means.
//! - [`smooth_trajectory`]: offline, zero-phase smoothing of an estimated trajectory in time.
//!
//! It does no IO of any kind. Every random draw comes from a seeded stream per particle
//! ([`rng`]), so a seed gives bit-identical results with or without rayon.
//!
//! ## Embedding a filter
//!
//! An app brings its own likelihood; here a 2D position is observed with noise:
//!
//! ```
//! use ecpf_core::{FilterConfig, Likelihood, ParticleFilter, RandomWalk, Real, StateSpace,
//!     StateVector};
//!
//! struct Gps { sigma_m: Real }
//! impl Likelihood<2> for Gps {
//!     type Observation = StateVector<2>;
//!     type Scratch = ();
//!     fn log_likelihood(&self, x: &StateVector<2>, z: &StateVector<2>, _: &mut ()) -> Real {
//!         -(x - z).norm_squared() / (2.0 * self.sigma_m * self.sigma_m)
//!     }
//! }
//!
//! let config = FilterConfig { particles: 1000, seed: 7, ..FilterConfig::default() };
//! let start = StateVector::<2>::zeros();
//! let spread = StateVector::<2>::repeat(0.5);
//! let mut pf = ParticleFilter::around(config, StateSpace::euclidean(), &start, &spread)?;
//! let walk = RandomWalk { sigma: StateVector::<2>::repeat(0.1) };
//! let gps = Gps { sigma_m: 0.2 };
//! for t in 1..=20 {
//!     let truth = StateVector::<2>::new(0.05 * t as Real, -0.02 * t as Real);
//!     let report = pf.step(&walk, &gps, &truth);
//!     assert!(!report.degenerate);
//! }
//! let truth = StateVector::<2>::new(1.0, -0.4);
//! assert!((pf.estimate() - truth).norm() < 0.2);
//! # Ok::<(), ecpf_core::CoreError>(())
//! ```
#![deny(missing_docs)]

mod annealed;
pub mod body;
mod camera;
mod conditional;
mod error;
mod filter;
pub mod lift;
mod math;
mod prior;
mod resample;
pub mod rng;
mod smooth;
mod space;
mod weights;

pub use annealed::{AnnealedParticleFilter, AnnealingConfig, AnnealingReport, anneal_beta};
pub use body::{
    BodyModel, BodyShape, BodyState, DOF_NAMES, JOINT_COUNT, Joint, SEGMENT_COUNT, STATE_DIM,
    Segment, SegmentLengths, SegmentRadii, Skeleton, body_state_space, dof, facing_on_ground,
    mean_joint_error_mm, root_aligned_joint_error_mm, world_from_pelvis,
};
pub use camera::{Camera, Distortion, Intrinsics, MIN_DEPTH_M, ROTATION_TOLERANCE};
pub use conditional::{BlendConfig, ConditionalTransition, match_confidence};
pub use error::{CoreError, Result};
pub use filter::{
    ConstantVelocity, FilterConfig, Likelihood, ParticleFilter, ParticleSet, Proposal, RandomWalk,
    StepReport, evaluate_log_likelihoods, gaussian_cloud, propose_all,
};
pub use math::{Iso3, PI, Pt2, Pt3, Real, Rot3, StateVector, Vec2, Vec3, wrap_angle};
pub use prior::{FIRST_PRIOR_DOF, JOINT_ANGLE_DIM, JointAnglePrior};
pub use resample::{
    Resampler, ResamplingScheme, multinomial_into, residual_into, stratified_into, systematic_into,
};
pub use rng::FilterRng;
pub use smooth::{KERNEL_REACH_SIGMAS, smooth_trajectory};
pub use space::StateSpace;
pub use weights::{Normalization, effective_sample_size, normalize_log_weights, tempered_weights};
