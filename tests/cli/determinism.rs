//! The same seed gives byte-identical results whatever the thread count (issue 35): EC-PF, PF
//! and APF, on the built-in walk and on a folder take without masks (silhouettes from the
//! background model), each with 1, 2, 3 and 8 threads, through the binary.
//!
//! With `ECPF_DETERMINISM_DIGESTS=FILE` the digests of every output are written to `FILE`;
//! with `ECPF_DETERMINISM_EXPECT=FILE` they must equal the ones in `FILE`. CI writes them from
//! the default build and checks them against the build without rayon, so the serial build
//! gives the same bytes too.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::Scratch;

fn ecpf() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ecpf"))
}

fn run_ok(dir: &Path, args: &[&str]) {
    let out = ecpf()
        .args(args)
        .env("ECPF_CACHE_DIR", dir.join("cache"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ecpf {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// 64-bit FNV-1a, as hex.
fn digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[test]
fn every_filter_gives_the_same_bytes_on_any_thread_count() {
    let scratch = Scratch::new("determinism-threads");
    let dir = scratch.path();
    let set = dir.join("small.ecpfx");
    let (exemplars, provenance) = crate::small_exemplar_set();
    ecpf::exemplars::save_exemplar_set(exemplars, provenance, &set, false).unwrap();
    let take = dir.join("take");
    run_ok(
        dir,
        &[
            "synth",
            "--seq",
            "walk",
            "--frames",
            "1..16",
            "--no-masks",
            "--out",
            take.to_str().unwrap(),
        ],
    );
    let takes: [(&str, Vec<&str>); 2] = [
        ("walk", vec!["--seq", "walk", "--frames", "1..16"]),
        ("folder", vec!["--input", take.to_str().unwrap()]),
    ];
    let filters: [(&str, Vec<&str>); 3] = [
        (
            "ecpf",
            vec![
                "--filter",
                "ecpf",
                "--particles",
                "120",
                "--exemplars",
                set.to_str().unwrap(),
            ],
        ),
        ("pf", vec!["--filter", "pf", "--particles", "120"]),
        (
            "apf",
            vec!["--filter", "apf", "--particles", "40", "--layers", "3"],
        ),
    ];
    let mut lines = Vec::new();
    for (take_name, take_args) in &takes {
        for (filter_name, filter_args) in &filters {
            let mut reference: Option<(Vec<u8>, Vec<u8>)> = None;
            for threads in ["1", "2", "3", "8"] {
                let out: PathBuf = dir.join(format!("{take_name}-{filter_name}-{threads}"));
                let mut args = vec!["run", "--init", "gt", "--quiet", "--threads", threads];
                args.extend(take_args.iter().copied());
                args.extend(filter_args.iter().copied());
                args.extend(["--out", out.to_str().unwrap()]);
                run_ok(dir, &args);
                let joints = std::fs::read(out.join("joints.csv")).unwrap();
                let summary = std::fs::read(out.join("summary.json")).unwrap();
                assert!(joints.len() > 100, "{take_name} {filter_name}: no joints");
                match &reference {
                    None => reference = Some((joints, summary)),
                    Some((j, s)) => {
                        assert!(
                            *j == joints,
                            "{take_name} {filter_name}: joints.csv differs with {threads} threads"
                        );
                        assert!(
                            *s == summary,
                            "{take_name} {filter_name}: summary.json differs with {threads} threads"
                        );
                    }
                }
            }
            let (j, s) = reference.unwrap();
            lines.push(format!(
                "{take_name} {filter_name} joints.csv {}",
                digest(&j)
            ));
            lines.push(format!(
                "{take_name} {filter_name} summary.json {}",
                digest(&s)
            ));
        }
    }
    let text = lines.join("\n") + "\n";
    if let Some(path) = std::env::var_os("ECPF_DETERMINISM_DIGESTS") {
        std::fs::write(path, &text).unwrap();
    }
    if let Some(path) = std::env::var_os("ECPF_DETERMINISM_EXPECT") {
        let expected = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text, expected,
            "this build's outputs differ from the ones in {path:?}"
        );
    }
}
