//! Ctrl-C and SIGTERM: the first asks the work to stop and finish its outputs, the second
//! removes every output not yet complete and exits.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether the first Ctrl-C stops the work and exits at once (work with no partial result to
/// keep, such as writing a sequence folder) rather than asking it to finish.
pub(super) static EXIT_ON_FIRST_STOP: AtomicBool = AtomicBool::new(false);

/// The Ctrl-C flag: the first Ctrl-C (or SIGTERM) asks the run to stop after the current
/// frame and finish its files (or the exemplar build to stop); a second one removes every
/// output not yet complete and exits at once. Installed before any output exists.
pub(super) fn stop_flag() -> &'static AtomicBool {
    static STOP: OnceLock<&'static AtomicBool> = OnceLock::new();
    STOP.get_or_init(|| {
        let flag: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
        let result = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) || EXIT_ON_FIRST_STOP.load(Ordering::SeqCst) {
                // The outputs not yet complete go, and no new one starts, before the exit.
                let _closed = ecpf::atomic::remove_staged();
                eprintln!("\nstopped; the outputs not yet complete were removed");
                std::process::exit(130);
            }
            eprintln!("\nstopping; the outputs keep the frames done (Ctrl-C again to quit now)");
        });
        if let Err(e) = result {
            eprintln!("warning: Ctrl-C will not finish the outputs cleanly: {e}");
        }
        flag
    })
}

/// Ctrl-C stops the work at once, leaving nothing half-written (see [`stop_flag`]).
pub(super) fn exit_on_interrupt() {
    EXIT_ON_FIRST_STOP.store(true, Ordering::SeqCst);
    let _ = stop_flag();
}
