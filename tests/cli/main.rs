//! Integration tests of the `ecpf` binary, one topic module each: bad input, outputs and
//! signals, determinism across thread counts, the fuzz corpus.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../common/mod.rs"]
mod common;
pub use common::*;

mod bad_input;
mod determinism;
mod fuzz_corpus;
mod outputs;
