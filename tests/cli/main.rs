//! Integration tests of the `ecpf_cli` library and the `ecpf` binary, one topic module each.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod bad_input;
mod bvh;
mod determinism;
mod exemplars;
mod faults;
mod frames;
mod fuzz_corpus;
mod gait;
mod metrics;
mod outputs;
mod sequence;
mod synth;
mod track;

/// Absolute path of a file under the repository's `tests/data/`.
pub fn data_path(relative: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(relative)
}

/// Absolute path of a file or folder under the repository's `data/` (the motion capture and
/// real footage shipped with ecpf); it must be there.
pub fn repo_data(relative: &str) -> std::path::PathBuf {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data")
        .join(relative);
    assert!(
        path.exists(),
        "{} is missing from the repository",
        path.display()
    );
    path
}

/// A fresh folder under the system temp folder for one test, removed on drop.
pub struct Scratch(std::path::PathBuf);

impl Scratch {
    /// A new, empty folder named after `tag`, this process and a counter.
    pub fn new(tag: &str) -> Scratch {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("ecpf-cli-{}-{n}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    /// The folder.
    pub fn path(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
