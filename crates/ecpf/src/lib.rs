//! # ecpf
//!
//! Track a person's full 3D body motion from one or more calibrated cameras with the
//! exemplar-based conditional particle filter (EC-PF) of Liu, Liu, Dauwels & Seah (Signal
//! Processing, 2014), or with the baselines it is compared against (the classic particle
//! filter and the annealed particle filter). This is the crate an application depends on:
//!
//! - [`sequence`]: sequence folders (the ecpf sequence format, version 1), read frame by frame
//!   and written atomically; [`FrameSource`] is what the run loop reads;
//! - [`bvh`]: BVH motion capture, mapped onto the body model's 15 joints;
//! - [`synth`]: built-in synthetic takes rendered on the fly, with ground truth;
//! - [`exemplars`]: building, saving, loading and caching EC-PF exemplar sets;
//! - [`keypoints`]: scoring a run against 2D keypoints of another method (footage without 3D
//!   ground truth);
//! - [`run`]: the run loop, which streams frames through a tracker ([`ecpf_vision::Tracker`])
//!   into a [`run::FrameSink`] and scores the result ([`metrics`]).
//!
//! The algorithms live in [`ecpf_core`] (body model, particle filters) and [`ecpf_vision`]
//! (image features, likelihood, tracker); this crate adds files, data and the loop. It has no
//! terminal, plotting or logging dependencies: the `ecpf` command line (crate `ecpf-cli`) adds
//! those.
//!
//! Tracking the first frames of the built-in walk with the classic PF, started from the ground
//! truth (no exemplar set needed), and writing the motion as BVH:
//!
//! ```
//! use ecpf::run::{FrameRecord, FrameSink, InitMode, RunOptions, run_tracker};
//! use ecpf_core::BodyModel;
//! use ecpf_vision::{FilterKind, Tracker, TrackerConfig};
//!
//! /// Keeps the estimated states.
//! struct States(Vec<ecpf_core::BodyState>);
//! impl FrameSink for States {
//!     fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
//!         self.0.extend(record.result.estimate);
//!         Ok(())
//!     }
//! }
//!
//! let mut take = ecpf::synth::builtin("walk", 1)?;
//! let info = ecpf::FrameSource::info(&take).clone();
//! let mut config = TrackerConfig { filter: FilterKind::Pf, ..TrackerConfig::default() };
//! config.particles.particles = 50;
//! let model = BodyModel::new(info.body)?;
//! let mut tracker = Tracker::new(config, model.clone(), vec![info.cameras[0].clone()], None)?;
//! let mut states = States(Vec::new());
//! let options = RunOptions { init: InitMode::GroundTruth, ..RunOptions::default() };
//! let summary = run_tracker(&mut take, &[1, 2, 3], &[0], &mut tracker, &mut states, &options)?;
//! assert_eq!(summary.frames, 3);
//! assert!(summary.error.mean_mm.is_some_and(|e| e < 500.0));
//! let bvh = ecpf::bvh_writer::bvh_text(&model, &states.0, 1.0 / info.fps);
//! assert!(bvh.starts_with("HIERARCHY") && bvh.contains("Frames: 3"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod atomic;
pub mod bvh;
pub mod bvh_writer;
pub mod error;
pub mod eval;
pub mod exemplars;
pub mod frames;
pub mod gait;
pub mod keypoints;
pub mod metrics;
pub mod mocap;
pub mod run;
pub mod sequence;
pub mod source;
pub mod synth;
pub mod training;

pub use ecpf_vision::{Progress, Silent};
pub use error::{Error, Result};
pub use source::{Frame, FrameSource, Joints, SequenceInfo, View};

/// The README's code, compiled by `cargo test --doc` so that it stays true.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
