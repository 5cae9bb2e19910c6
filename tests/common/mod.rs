//! What the integration-test binaries share (included by `tests/ecpf/main.rs` and
//! `tests/cli/main.rs`): paths to the repository's data, scratch folders, a small exemplar set.
#![allow(dead_code)]

use std::sync::OnceLock;

use ecpf::exemplars::{BuildParams, Provenance, TrainingTake, build_exemplar_set};
use ecpf::gait::Motion;
use ecpf::training::TrainingOptions;
use ecpf_vision::ExemplarSet;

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

/// A set that builds in about a second: 2 takes and their mirror images × 6 poses × 8
/// headings = 192 candidates.
pub fn small_exemplar_params() -> BuildParams {
    BuildParams {
        headings: 8,
        elevations_deg: vec![10.0],
        distances_m: vec![5.5],
        training: TrainingOptions {
            frames_per_motion: 6,
            motions: vec![
                TrainingTake {
                    motion: Motion::Walk,
                    seed: 101,
                },
                TrainingTake {
                    motion: Motion::Jog,
                    seed: 102,
                },
            ],
            include_cmu: false,
            sampled: 0,
            ..TrainingOptions::default()
        },
        target: 24,
        holdout: 6,
        ..BuildParams::default()
    }
}

/// The set of [`small_exemplar_params`], built once per test binary.
pub fn small_exemplar_set() -> &'static (ExemplarSet, Provenance) {
    static SET: OnceLock<(ExemplarSet, Provenance)> = OnceLock::new();
    SET.get_or_init(|| build_exemplar_set(&small_exemplar_params(), &ecpf::Silent).unwrap())
}
