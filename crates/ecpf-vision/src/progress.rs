//! Reporting long work as it goes: what is being done, how far it is, and whether to stop.
//!
//! Long work (building an exemplar set) takes a [`Progress`] and tells it each stage and step;
//! the `ecpf` binary draws a bar on a terminal and prints plain lines otherwise, and answers
//! [`Progress::cancelled`] from its Ctrl-C flag. Work that sees `cancelled` stops between
//! steps with [`VisionError::Interrupted`].

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Result, VisionError};

/// Receives the progress of long work. Every method has a do-nothing default; the methods
/// take `&self` and the trait is `Sync`, since steps finish on worker threads.
pub trait Progress: Sync {
    /// A stage of `total` steps begins, described in a few words (`rendering 3 600
    /// exemplars`).
    fn stage(&self, _what: &str, _total: usize) {}

    /// `steps` more steps of the current stage are done.
    fn advance(&self, _steps: usize) {}

    /// Whether the work should stop; long loops look between steps.
    fn cancelled(&self) -> bool {
        false
    }
}

/// Reports nothing and never stops.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {}

/// A stop flag alone (set by a Ctrl-C handler): reports nothing, stops when the flag is set.
impl Progress for AtomicBool {
    fn cancelled(&self) -> bool {
        self.load(Ordering::Relaxed)
    }
}

/// Another [`Progress`]'s stop request alone: for steps not worth reporting.
pub struct Cancel<'a>(pub &'a dyn Progress);

impl Progress for Cancel<'_> {
    fn cancelled(&self) -> bool {
        self.0.cancelled()
    }
}

/// [`VisionError::Interrupted`] when `progress` says stop.
pub fn check_cancelled(progress: &dyn Progress) -> Result<()> {
    if progress.cancelled() {
        Err(VisionError::Interrupted)
    } else {
        Ok(())
    }
}
