//! # ecpf_cli
//!
//! The outputs of the `ecpf` command line, as [`ecpf::run::FrameSink`]s: the results folder
//! ([`output`]), error plots ([`plot`]), MCAP ([`mcap_log`]) and Rerun ([`rerun_log`])
//! recordings, and the tuning file ([`config`]). An application that tracks people depends on
//! the `ecpf` crate instead, which has none of these dependencies.
#![deny(missing_docs)]

pub mod config;
pub mod mcap_log;
pub mod output;
pub mod plot;
#[cfg(feature = "rerun")]
pub mod rerun_log;
