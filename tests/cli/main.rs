//! Integration tests of the `ecpf_cli` library and the `ecpf` binary, one topic module each.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod bad_input;
mod bvh;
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

/// The shared data folder (`<repo>/../shared`, or `$ECPF_SHARED_DIR`), or `None` when it is
/// absent; tests that need it fail under CI (`CI` set) and are skipped elsewhere.
pub fn shared_dir() -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("ECPF_SHARED_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
        });
    if dir.is_dir() {
        Some(dir)
    } else if std::env::var_os("CI").is_some() {
        panic!("shared data folder {} is missing under CI", dir.display());
    } else {
        eprintln!("skipping: shared data folder {} is absent", dir.display());
        None
    }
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
