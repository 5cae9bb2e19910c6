//! Integration tests of the `ecpf` library, one topic module each.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../common/mod.rs"]
mod common;
pub use common::*;

mod bvh;
mod eval;
mod exemplars;
mod faults;
mod frames;
mod gait;
mod metrics;
mod sequence;
mod synth;
mod track;
