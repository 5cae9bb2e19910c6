//! The evaluation suite: takes ecpf did not make for itself, to measure it on.
//!
//! Every take is a stretch of motion capture that no exemplar was trained on
//! ([`crate::mocap`]: the hop with a spin, and the held-out ends of the jumps and the climb),
//! rendered by a renderer that is not the tracker's ([`studio`]): a figure made of the mocap
//! skeleton's own bones with its own proportions and a bending spine, in clothes that widen
//! its outline ([`figure`]), over another backdrop, with textured clothes, other light, lens
//! blur, sensor noise, an exposure drift and JPEG storage; seen from 3.5 to 8 m, 1.3 to 3 m
//! high, with focal lengths of 560 to 1 100 px ([`suite_takes`]). The takes have no masks: the
//! tracker learns the background from their empty-scene frames. The ground truth is the mocap
//! skeleton's own joints, not a fit of the tracker's body.
//!
//! [`suite::run_take`] runs a filter on a take under a condition (initialised from the truth
//! or automatically, with the subject's measurements or without); `ecpf eval` runs them all and
//! prints the table.

pub mod figure;
pub mod studio;
pub mod suite;
pub mod take;

pub use suite::{
    Condition, SUITE_VERSION, SuiteRow, materialize, run_take, suite_conditions, suite_table,
    suite_takes,
};
pub use take::{EVAL_BACKGROUND_FRAMES, EvalTake, EvalTakeSpec, Shot};
