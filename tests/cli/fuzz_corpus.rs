//! The fuzz corpus as a stable regression test: every file of `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/` goes through the same function as the cargo-fuzz target
//! (`fuzz/src/lib.rs`, included here as a module), which must return, `Ok` or `Err`, without
//! panicking. Seeds named `valid-*` must also be accepted.

use std::path::{Path, PathBuf};

#[path = "../../fuzz/src/lib.rs"]
mod feed;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The files of `fuzz/<kind>/<target>/`, sorted; none when the folder is absent.
fn inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    let dir = fuzz_dir().join(kind).join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

fn run(target: &str) {
    let corpus = inputs("corpus", target);
    assert!(!corpus.is_empty(), "fuzz/corpus/{target}/ has no seeds");
    let regressions = inputs("regressions", target);
    for path in corpus.iter().chain(&regressions) {
        let data = std::fs::read(path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy();
        let outcome = std::panic::catch_unwind(|| feed::feed(target, &data))
            .unwrap_or_else(|_| panic!("{target}: {} panicked", path.display()))
            .unwrap_or_else(|| panic!("unknown fuzz target `{target}`"));
        if name.starts_with("valid-")
            && let Err(e) = outcome
        {
            panic!("{target}: seed {} is refused: {e}", path.display());
        }
    }
}

#[test]
fn every_target_has_a_test() {
    let dir = fuzz_dir().join("fuzz_targets");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter_map(|p| Some(p.file_stem()?.to_string_lossy().into_owned()))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = feed::TARGETS.iter().map(|t| t.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed);
}

#[test]
fn manifest() {
    run("manifest");
}

#[test]
fn ground_truth() {
    run("ground_truth");
}

#[test]
fn bvh() {
    run("bvh");
}

#[test]
fn exemplar_file() {
    run("exemplar_file");
}

#[test]
fn frame_decode() {
    run("frame_decode");
}

#[test]
fn config() {
    run("config");
}
