//! # ecpf_cli
//!
//! The library behind the `ecpf` command line: sequence folders (the ecpf sequence format,
//! version 1), built-in synthetic takes, BVH motion capture, the paper's frame manipulations,
//! the HumanEva error metrics, and the run's outputs (results folder, BVH, error plots, MCAP and
//! Rerun logs) behind the [`run::FrameSink`] trait.
//!
//! Tracking the first frames of the built-in walk with the classic PF, started from the ground
//! truth (no exemplar set needed), and writing the motion as BVH:
//!
//! ```
//! use ecpf_cli::run::{FrameRecord, FrameSink, InitMode, RunOptions, run_tracker};
//! use ecpf_core::BodyModel;
//! use ecpf_vision::{FilterKind, Tracker, TrackerConfig};
//!
//! /// Keeps the estimated states.
//! struct States(Vec<ecpf_core::BodyState>);
//! impl FrameSink for States {
//!     fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf_cli::Result<()> {
//!         self.0.extend(record.result.estimate);
//!         Ok(())
//!     }
//! }
//!
//! let mut take = ecpf_cli::synth::builtin("walk", 1)?;
//! let info = ecpf_cli::FrameSource::info(&take).clone();
//! let mut config = TrackerConfig { filter: FilterKind::Pf, ..TrackerConfig::default() };
//! config.particles.particles = 50;
//! let model = BodyModel::new(info.body)?;
//! let mut tracker = Tracker::new(config, model.clone(), vec![info.cameras[0].clone()], None)?;
//! let mut states = States(Vec::new());
//! let options = RunOptions { init: InitMode::GroundTruth, ..RunOptions::default() };
//! let summary = run_tracker(&mut take, &[1, 2, 3], &[0], &mut tracker, &mut states, &options)?;
//! assert_eq!(summary.frames, 3);
//! assert!(summary.error.mean_mm.is_some_and(|e| e < 500.0));
//! let bvh = ecpf_cli::bvh_writer::bvh_text(&model, &states.0, 1.0 / info.fps);
//! assert!(bvh.starts_with("HIERARCHY") && bvh.contains("Frames: 3"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod atomic;
pub mod bvh;
pub mod bvh_writer;
pub mod config;
pub mod error;
pub mod exemplars;
pub mod frames;
pub mod gait;
pub mod mcap_log;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod progress;
#[cfg(feature = "rerun")]
pub mod rerun_log;
pub mod run;
pub mod sequence;
pub mod source;
pub mod synth;

pub use error::{Result, SequenceError};
pub use source::{Frame, FrameSource, Joints, SequenceInfo, View};
