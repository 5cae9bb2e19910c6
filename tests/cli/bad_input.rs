//! The bad-input corpus (issue 8), through the real `ecpf` binary: every case must exit with
//! code 2, print exactly one `error: ...` line on stderr that names the offending file, field or
//! line, never panic, print nothing on stdout and write nothing (no output folder, no temporary
//! file left beside it: the case folder lists the same files before and after).
//!
//! Broken sequence folders start from one valid short take written by `ecpf synth --seq walk
//! --frames 1..6` (built once, kept in memory, written into each case's own folder) with one
//! thing broken. `ecpf run` cases use `--filter pf --init gt --particles 50`, which needs no
//! exemplar set, so a run that should fail only while streaming gets going at once.
//!
//! The library-level corpus of the sequence reader is in `sequence.rs`; this one checks what a
//! user sees.

use crate::Scratch;
use std::collections::BTreeSet;
use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use image::ImageFormat;
use serde_json::{Value, json};

// ---------------------------------------------------------------------------------------------
// Scratch folders, the binary, the valid inputs

/// The binary, with its exemplar cache pointed into `dir` so that no case can touch the user's
/// cache (a case that tried to build the default set would show up as a written file).
fn ecpf(dir: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_ecpf"));
    command.env("ECPF_CACHE_DIR", dir.join("cache"));
    command
}

fn text(path: &Path) -> &str {
    path.to_str().expect("temporary paths are UTF-8")
}

/// Every file of a folder, by relative path, with its bytes.
type Tree = Vec<(PathBuf, Vec<u8>)>;

fn read_tree(root: &Path) -> Tree {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.push((rel, fs::read(&path).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The valid base take: `ecpf synth --seq walk --frames 1..6`, read into memory once.
fn base_take() -> &'static Tree {
    static BASE: OnceLock<Tree> = OnceLock::new();
    BASE.get_or_init(|| {
        let scratch = Scratch::new("base");
        let out = scratch.path().join("seq");
        let result = ecpf(scratch.path())
            .args([
                "synth",
                "--seq",
                "walk",
                "--frames",
                "1..6",
                "--out",
                text(&out),
            ])
            .output()
            .unwrap();
        assert!(
            result.status.success(),
            "synth of the base take failed: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        read_tree(&out)
    })
}

/// Writes the base take into `dir/seq` and returns that folder.
fn write_base(dir: &Path) -> PathBuf {
    let seq = dir.join("seq");
    for (rel, bytes) in base_take() {
        let path = seq.join(rel);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(&path, bytes).unwrap();
    }
    seq
}

/// The bytes of the first 4 frames of CMU 131_03 (hierarchy intact).
fn short_bvh() -> &'static str {
    static BVH: OnceLock<String> = OnceLock::new();
    BVH.get_or_init(|| {
        let full = fs::read_to_string(crate::repo_data("mocap/cmu/131_03.bvh")).unwrap();
        let mut out = String::new();
        let mut lines = full.lines();
        for line in lines.by_ref() {
            out.push_str(line);
            out.push('\n');
            if line.trim() == "MOTION" {
                break;
            }
        }
        let _frames = lines.next().unwrap();
        let time = lines.next().unwrap();
        out.push_str("Frames: 4\n");
        out.push_str(time);
        out.push('\n');
        for line in lines.take(4) {
            out.push_str(line);
            out.push('\n');
        }
        out
    })
}

/// Number of channels the hierarchy of `bvh` declares.
fn channel_count(bvh: &str) -> usize {
    bvh.lines()
        .filter_map(|l| l.trim().strip_prefix("CHANNELS"))
        .map(|rest| {
            rest.split_whitespace()
                .next()
                .unwrap()
                .parse::<usize>()
                .unwrap()
        })
        .sum()
}

/// The bytes of a small, valid exemplar file (the set of `crate::small_exemplar_params`).
fn exemplar_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| crate::small_exemplar_set().0.to_bytes())
}

// ---------------------------------------------------------------------------------------------
// Editing a take

fn manifest_path(seq: &Path) -> PathBuf {
    seq.join("sequence.json")
}

fn edit_manifest(seq: &Path, edit: impl FnOnce(&mut Value)) {
    let path = manifest_path(seq);
    let mut value: Value = serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut value);
    fs::write(&path, serde_json::to_string_pretty(&value).unwrap()).unwrap();
}

/// Sets a field to a marker number through [`edit_manifest`], then replaces the marker in the
/// text by `literal` (for what JSON cannot hold: `1e999`, `NaN`).
fn set_literal(seq: &Path, edit: impl FnOnce(&mut Value, Value), literal: &str) {
    const MARKER: f64 = 98765.4321;
    edit_manifest(seq, |v| edit(v, json!(MARKER)));
    let path = manifest_path(seq);
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("98765.4321"));
    fs::write(&path, text.replace("98765.4321", literal)).unwrap();
}

fn edit_text(path: &Path, edit: impl FnOnce(String) -> String) {
    let text = fs::read_to_string(path).unwrap();
    fs::write(path, edit(text)).unwrap();
}

fn truncate(path: &Path, keep: impl FnOnce(usize) -> usize) {
    let bytes = fs::read(path).unwrap();
    let n = keep(bytes.len());
    fs::write(path, &bytes[..n]).unwrap();
}

fn frame(seq: &Path, camera: usize, number: i64) -> PathBuf {
    seq.join(format!("cam{camera}/{number:06}.png"))
}

fn load(path: &Path) -> image::DynamicImage {
    image::load_from_memory(&fs::read(path).unwrap()).unwrap()
}

fn encode(image: &image::DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    image.write_to(&mut out, format).unwrap();
    out.into_inner()
}

/// Replaces line `line` (1-based) of a text file.
fn replace_line(path: &Path, line: usize, edit: impl FnOnce(&str) -> String) {
    edit_text(path, |text| {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[line - 1] = edit(&lines[line - 1]);
        lines.join("\n") + "\n"
    });
}

// A minimal PNG writer for 8-bit palette images (the `image` crate writes no palette PNGs):
// stored deflate blocks, CRC-32 and Adler-32 by hand.

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// `gray` as an 8-bit palette PNG with a 256-entry gray palette.
fn palette_png(gray: &image::GrayImage) -> Vec<u8> {
    let (w, h) = gray.dimensions();
    let mut raw = Vec::with_capacity(((w + 1) * h) as usize);
    for row in gray.rows() {
        raw.push(0); // filter type None
        raw.extend(row.map(|p| p[0]));
    }
    let mut zlib = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
    for (i, block) in blocks.iter().enumerate() {
        zlib.push(u8::from(i + 1 == blocks.len()));
        let n = block.len() as u16;
        zlib.extend_from_slice(&n.to_le_bytes());
        zlib.extend_from_slice(&(!n).to_le_bytes());
        zlib.extend_from_slice(block);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &byte in &raw {
        a = (a + u32::from(byte)) % 65_521;
        b = (b + a) % 65_521;
    }
    zlib.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 3, 0, 0, 0]); // 8 bits, palette, deflate, no filter, no interlace
    let palette: Vec<u8> = (0..=255u8).flat_map(|v| [v, v, v]).collect();
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    png_chunk(&mut out, b"IHDR", &ihdr);
    png_chunk(&mut out, b"PLTE", &palette);
    png_chunk(&mut out, b"IDAT", &zlib);
    png_chunk(&mut out, b"IEND", &[]);
    out
}

// ---------------------------------------------------------------------------------------------
// Cases

/// Prepares the case folder and returns the command line; the output, when the command has
/// one, is `DIR/out`.
type Prepare = Box<dyn Fn(&Path) -> Vec<String>>;

struct Case {
    name: &'static str,
    prepare: Prepare,
    /// Substrings the error line must hold (the file, the field or line, the value).
    expect: Vec<String>,
}

fn case(
    name: &'static str,
    expect: &[&str],
    prepare: impl Fn(&Path) -> Vec<String> + 'static,
) -> Case {
    Case {
        name,
        prepare: Box::new(prepare),
        expect: expect.iter().map(|s| s.to_string()).collect(),
    }
}

/// `ecpf run` of the sequence folder `seq` into `dir/out`, with a filter that needs no
/// exemplars. `extra` holds flag-value pairs: a flag already given gets the new value (clap
/// refuses a repeated flag), another is appended.
fn run_args(seq: &Path, dir: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "run",
        "--input",
        text(seq),
        "--filter",
        "pf",
        "--init",
        "gt",
        "--particles",
        "50",
        "--quiet",
        "--out",
        text(&dir.join("out")),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for pair in extra.chunks(2) {
        let (flag, value) = (pair[0], pair[1]);
        match args.iter().position(|a| a == flag) {
            Some(at) => args[at + 1] = value.to_string(),
            None => args.extend([flag.to_string(), value.to_string()]),
        }
    }
    args
}

/// A case that breaks the base take with `edit` and runs it.
fn take_case(name: &'static str, expect: &[&str], edit: impl Fn(&Path) + 'static) -> Case {
    case(name, expect, move |dir| {
        let seq = write_base(dir);
        edit(&seq);
        run_args(&seq, dir, &[])
    })
}

/// A case that runs the valid base take with extra arguments.
fn args_case(name: &'static str, expect: &[&str], extra: &'static [&'static str]) -> Case {
    case(name, expect, move |dir| {
        let seq = write_base(dir);
        run_args(&seq, dir, extra)
    })
}

/// A case that writes `bvh` (the short take, edited) to `dir/NAME.bvh` and renders it.
fn bvh_case(
    name: &'static str,
    expect: Vec<String>,
    edit: impl Fn(&str) -> String + 'static,
) -> Case {
    Case {
        name,
        expect,
        prepare: Box::new(move |dir| {
            let path = dir.join(format!("{name}.bvh"));
            fs::write(&path, edit(short_bvh())).unwrap();
            vec![
                "synth".into(),
                "--bvh".into(),
                text(&path).into(),
                "--out".into(),
                text(&dir.join("out")).into(),
            ]
        }),
    }
}

/// A case that runs EC-PF on the base take with the exemplar file `edit` makes of a valid one.
fn exemplar_case(name: &'static str, expect: &[&str], edit: fn(&mut Vec<u8>)) -> Case {
    case(name, expect, move |dir| {
        let seq = write_base(dir);
        let path = dir.join(format!("{name}.ecpfx"));
        let mut bytes = exemplar_bytes().to_vec();
        edit(&mut bytes);
        fs::write(&path, bytes).unwrap();
        // EC-PF always loads its exemplars (PF with `--init gt` does not).
        run_args(&seq, dir, &["--filter", "ecpf", "--exemplars", text(&path)])
    })
}

/// Every file and folder under `dir`, relative.
fn listing(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            out.insert(path.strip_prefix(dir).unwrap().to_path_buf());
            if path.is_dir() && !path.is_symlink() {
                stack.push(path);
            }
        }
    }
    out
}

/// Runs one case; returns what is wrong with its outcome.
fn check(case: &Case) -> Option<String> {
    let scratch = Scratch::new(case.name);
    let dir = scratch.path();
    let args = (case.prepare)(dir);
    let before = listing(dir);
    let Output {
        status,
        stdout,
        stderr,
    } = ecpf(dir).args(&args).output().unwrap();
    let stderr = String::from_utf8_lossy(&stderr);
    let stdout = String::from_utf8_lossy(&stdout);
    let mut problems = Vec::new();
    if status.code() != Some(2) {
        problems.push(format!("exit code {:?}, expected 2", status.code()));
    }
    if stderr.contains("panicked") {
        problems.push("it panicked".to_string());
    }
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        problems.push("stderr is not exactly one `error: ...` line".to_string());
    }
    for part in &case.expect {
        if !stderr.contains(part.as_str()) {
            problems.push(format!("the message lacks `{part}`"));
        }
    }
    if !stdout.trim().is_empty() {
        problems.push(format!("stdout is not empty: {stdout}"));
    }
    let after = listing(dir);
    let added: Vec<_> = after.difference(&before).collect();
    let removed: Vec<_> = before.difference(&after).collect();
    if !added.is_empty() || !removed.is_empty() {
        problems.push(format!(
            "files changed: added {added:?}, removed {removed:?}"
        ));
    }
    println!("{:<36} {}", case.name, stderr.trim_end());
    (!problems.is_empty()).then(|| {
        format!(
            "case `{}`: {}\n  command: ecpf {}\n  stderr: {}",
            case.name,
            problems.join("; "),
            args.join(" "),
            stderr.trim_end()
        )
    })
}

fn run_corpus(cases: Vec<Case>) {
    let mut names = BTreeSet::new();
    for c in &cases {
        assert!(names.insert(c.name), "case name `{}` used twice", c.name);
    }
    let failures: Vec<String> = cases.iter().filter_map(check).collect();
    assert!(
        failures.is_empty(),
        "{} of {} bad-input cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// The corpus

#[test]
fn bad_manifests() {
    run_corpus(vec![
        case(
            "input-is-a-file",
            &["seq/sequence.json/sequence.json", "Not a directory"],
            |dir| {
                let seq = write_base(dir);
                run_args(&manifest_path(&seq), dir, &[])
            },
        ),
        take_case(
            "manifest-missing",
            &["seq/sequence.json", "No such file"],
            |seq| {
                fs::remove_file(manifest_path(seq)).unwrap();
            },
        ),
        take_case(
            "manifest-truncated",
            &["seq/sequence.json", "invalid JSON", "line "],
            |seq| truncate(&manifest_path(seq), |n| n / 2),
        ),
        take_case(
            "manifest-not-json",
            &["seq/sequence.json", "line 1, column ", "invalid JSON"],
            |seq| fs::write(manifest_path(seq), "format = ecpf-sequence/1\n").unwrap(),
        ),
        take_case(
            "manifest-not-utf8",
            &["seq/sequence.json", "UTF-8"],
            |seq| fs::write(manifest_path(seq), b"{\"format\": \"\xff\xfe\"}").unwrap(),
        ),
        take_case(
            "format-version-2",
            &[
                "sequence.json: format:",
                "ecpf-sequence/2",
                "ecpf-sequence/1",
            ],
            |seq| edit_manifest(seq, |v| v["format"] = json!("ecpf-sequence/2")),
        ),
        take_case(
            "format-missing",
            &["sequence.json: format:", "missing"],
            |seq| {
                edit_manifest(seq, |v| {
                    v.as_object_mut().unwrap().remove("format");
                })
            },
        ),
        take_case(
            "fps-missing",
            &["sequence.json", "missing field `fps`"],
            |seq| {
                edit_manifest(seq, |v| {
                    v.as_object_mut().unwrap().remove("fps");
                })
            },
        ),
        take_case(
            "camera-fy-missing",
            &["sequence.json: cameras[0]", "missing field `fy`"],
            |seq| {
                edit_manifest(seq, |v| {
                    v["cameras"][0].as_object_mut().unwrap().remove("fy");
                })
            },
        ),
        take_case("fps-negative", &["sequence.json: fps:", "-60"], |seq| {
            edit_manifest(seq, |v| v["fps"] = json!(-60.0))
        }),
        take_case(
            "width-negative",
            &["sequence.json: cameras[0].width:", "-644"],
            |seq| edit_manifest(seq, |v| v["cameras"][0]["width"] = json!(-644)),
        ),
        take_case(
            "frame-count-negative",
            &["sequence.json: frame_count:", "-6"],
            |seq| edit_manifest(seq, |v| v["frame_count"] = json!(-6)),
        ),
        take_case(
            "fx-1e999",
            &[
                "sequence.json: line ",
                "number out of range",
                "cameras[0].fx",
            ],
            |seq| set_literal(seq, |v, m| v["cameras"][0]["fx"] = m, "1e999"),
        ),
        take_case(
            "cx-nan",
            &["sequence.json", "invalid JSON", "cameras[0].cx"],
            |seq| set_literal(seq, |v, m| v["cameras"][0]["cx"] = m, "NaN"),
        ),
        take_case(
            "translation-infinity",
            &["sequence.json", "invalid JSON", "cameras[2].translation[1]"],
            |seq| {
                set_literal(
                    seq,
                    |v, m| v["cameras"][2]["translation"][1] = m,
                    "Infinity",
                )
            },
        ),
        take_case("fx-zero", &["sequence.json: cameras[0].fx:"], |seq| {
            edit_manifest(seq, |v| v["cameras"][0]["fx"] = json!(0.0))
        }),
        take_case(
            "fy-negative-camera-2",
            &["sequence.json: cameras[1].fy:", "-760"],
            |seq| edit_manifest(seq, |v| v["cameras"][1]["fy"] = json!(-760.0)),
        ),
        take_case(
            "rotation-scaled",
            &["sequence.json: cameras[0].rotation:", "not a rotation"],
            |seq| {
                edit_manifest(seq, |v| {
                    v["cameras"][0]["rotation"] = json!([[1.1, 0, 0], [0, 0, -1], [0, 1, 0]])
                })
            },
        ),
        take_case(
            "rotation-reflection",
            &["sequence.json: cameras[3].rotation:", "det"],
            |seq| {
                edit_manifest(seq, |v| {
                    v["cameras"][3]["rotation"] = json!([[-1, 0, 0], [0, 0, -1], [0, 1, 0]])
                })
            },
        ),
        take_case(
            "zero-cameras",
            &["sequence.json: cameras:", "at least one"],
            |seq| edit_manifest(seq, |v| v["cameras"] = json!([])),
        ),
        take_case(
            "unknown-camera-field",
            &["sequence.json: cameras[0].fxx:", "unknown field `fxx`"],
            |seq| {
                edit_manifest(seq, |v| {
                    let c = v["cameras"][0].as_object_mut().unwrap();
                    let fx = c.remove("fx").unwrap();
                    c.insert("fxx".into(), fx);
                })
            },
        ),
        take_case(
            "unknown-top-field",
            &["sequence.json: frame_cont:", "unknown field"],
            |seq| edit_manifest(seq, |v| v["frame_cont"] = json!(6)),
        ),
        take_case(
            "cx-wrong-type",
            &["sequence.json: cameras[0].cx:", "invalid type"],
            |seq| edit_manifest(seq, |v| v["cameras"][0]["cx"] = json!("322")),
        ),
        take_case(
            "pattern-without-conversion",
            &["sequence.json: cameras[0].frames:", "%d"],
            |seq| {
                edit_manifest(seq, |v| {
                    v["cameras"][0]["frames"] = json!("cam1/000001.png")
                })
            },
        ),
        take_case(
            "pattern-outside-the-folder",
            &["sequence.json: cameras[1].masks:", "relative"],
            |seq| {
                edit_manifest(seq, |v| {
                    v["cameras"][1]["masks"] = json!("../cam2_fg/%06d.png")
                })
            },
        ),
        take_case(
            "frame-count-beyond-the-disk",
            &["sequence.json: frame_count:", "cam1/000009.png"],
            |seq| edit_manifest(seq, |v| v["frame_count"] = json!(9)),
        ),
        take_case(
            "initial-pose-24-values",
            &["sequence.json: initial_pose:", "25"],
            |seq| edit_manifest(seq, |v| v["initial_pose"] = json!(vec![0.0; 24])),
        ),
        take_case(
            "body-thigh-4m",
            &["sequence.json: body.lengths_m.thigh:", "4.3"],
            |seq| edit_manifest(seq, |v| v["body"]["lengths_m"]["thigh"] = json!(4.3)),
        ),
        take_case(
            "ground-truth-file-missing",
            &["sequence.json: ground_truth:", "ground_truth.csv"],
            |seq| fs::remove_file(seq.join("ground_truth.csv")).unwrap(),
        ),
        take_case(
            "background-frame-missing",
            &[
                "sequence.json: cameras[0].background_count:",
                "cam1_bg/000030.png",
            ],
            |seq| fs::remove_file(seq.join("cam1_bg/000030.png")).unwrap(),
        ),
        case(
            "input-folder-missing",
            &["no-such-take/sequence.json"],
            |dir| run_args(&dir.join("no-such-take"), dir, &[]),
        ),
    ]);
}

#[test]
fn bad_frames() {
    run_corpus(vec![
        take_case("frame-missing-mid-take", &["seq/cam1/000003.png"], |seq| {
            fs::remove_file(frame(seq, 1, 3)).unwrap();
        }),
        // Only the tracked cameras' frames are read: the gap matters with `--cameras all`.
        case("frame-missing-camera-3", &["seq/cam3/000004.png"], |dir| {
            let seq = write_base(dir);
            fs::remove_file(frame(&seq, 3, 4)).unwrap();
            run_args(&seq, dir, &["--cameras", "all"])
        }),
        take_case(
            "png-truncated-mid-take",
            &["seq/cam1/000003.png", "decode"],
            |seq| truncate(&frame(seq, 1, 3), |n| n / 2),
        ),
        take_case(
            "png-truncated-header",
            &["seq/cam1/000001.png", "decode"],
            |seq| truncate(&frame(seq, 1, 1), |_| 20),
        ),
        take_case(
            "jpeg-truncated-mid-take",
            &["seq/cam1/000003.jpg", "decode"],
            |seq| {
                for n in 1..=6 {
                    let jpeg = encode(&load(&frame(seq, 1, n)), ImageFormat::Jpeg);
                    fs::remove_file(frame(seq, 1, n)).unwrap();
                    let path = seq.join(format!("cam1/{n:06}.jpg"));
                    let keep = if n == 3 { jpeg.len() / 3 } else { jpeg.len() };
                    fs::write(path, &jpeg[..keep]).unwrap();
                }
                edit_manifest(seq, |v| v["cameras"][0]["frames"] = json!("cam1/%06d.jpg"));
            },
        ),
        take_case(
            "frame-zero-bytes",
            &["seq/cam1/000003.png", "0 bytes"],
            |seq| fs::write(frame(seq, 1, 3), b"").unwrap(),
        ),
        take_case(
            "first-frame-zero-bytes",
            &["seq/cam2/000001.png", "0 bytes"],
            |seq| fs::write(frame(seq, 2, 1), b"").unwrap(),
        ),
        take_case(
            "frame-is-a-folder",
            &["seq/cam1/000003.png", "folder"],
            |seq| {
                fs::remove_file(frame(seq, 1, 3)).unwrap();
                fs::create_dir(frame(seq, 1, 3)).unwrap();
            },
        ),
        take_case(
            "frame-not-an-image",
            &["seq/cam1/000003.png", "PNG or JPEG"],
            |seq| fs::write(frame(seq, 1, 3), "hello, not a picture").unwrap(),
        ),
        take_case(
            "frame-of-another-size",
            &["seq/cam1/000003.png", "320×240", "644×484"],
            |seq| {
                let small = load(&frame(seq, 1, 3)).resize_exact(
                    320,
                    240,
                    image::imageops::FilterType::Nearest,
                );
                fs::write(frame(seq, 1, 3), encode(&small, ImageFormat::Png)).unwrap();
            },
        ),
        take_case(
            "first-frame-of-another-size",
            &["seq/cam1/000001.png", "643×484", "644×484"],
            |seq| {
                let small = load(&frame(seq, 1, 1)).crop_imm(0, 0, 643, 484);
                fs::write(frame(seq, 1, 1), encode(&small, ImageFormat::Png)).unwrap();
            },
        ),
        take_case(
            "sixteen-bit-frame-of-another-size",
            &["seq/cam1/000004.png", "644×483"],
            |seq| {
                let image = load(&frame(seq, 1, 4)).crop_imm(0, 0, 644, 483);
                let deep = image::DynamicImage::ImageRgb16(image.to_rgb16());
                fs::write(frame(seq, 1, 4), encode(&deep, ImageFormat::Png)).unwrap();
            },
        ),
        take_case(
            "palette-frame-of-another-size",
            &["seq/cam1/000005.png", "600×484"],
            |seq| {
                let gray = load(&frame(seq, 1, 5)).crop_imm(0, 0, 600, 484).to_luma8();
                fs::write(frame(seq, 1, 5), palette_png(&gray)).unwrap();
            },
        ),
        take_case(
            "png-corrupted-byte",
            &["seq/cam1/000003.png", "CRC"],
            |seq| {
                let path = frame(seq, 1, 3);
                let mut bytes = fs::read(&path).unwrap();
                let mid = bytes.len() / 2;
                bytes[mid] ^= 0x10;
                fs::write(&path, bytes).unwrap();
            },
        ),
        take_case(
            "mask-truncated-mid-take",
            &["seq/cam1_fg/000003.png", "decode"],
            |seq| truncate(&seq.join("cam1_fg/000003.png"), |n| n / 2),
        ),
    ]);
}

#[test]
fn bad_ground_truth() {
    // The base take's ground truth: a header, then 15 rows per frame, pelvis first.
    let gt = |seq: &Path| seq.join("ground_truth.csv");
    run_corpus(vec![
        take_case(
            "gt-unknown-joint",
            &["seq/ground_truth.csv: line 2:", "unknown joint `pelvix`"],
            move |seq| replace_line(&gt(seq), 2, |l| l.replace("pelvis", "pelvix")),
        ),
        take_case(
            "gt-non-numeric",
            &[
                "seq/ground_truth.csv: line 5:",
                "`y` must be a number",
                "1.5m",
            ],
            move |seq| {
                replace_line(&gt(seq), 5, |l| {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f[3] = "1.5m";
                    f.join(",")
                })
            },
        ),
        take_case(
            "gt-nan",
            &["seq/ground_truth.csv: line 7:", "`z` must be finite"],
            move |seq| {
                replace_line(&gt(seq), 7, |l| {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f[4] = "NaN";
                    f.join(",")
                })
            },
        ),
        take_case(
            "gt-duplicate-row",
            &[
                "seq/ground_truth.csv: line 92:",
                "duplicate row",
                "first given on line 17",
            ],
            move |seq| {
                edit_text(&gt(seq), |text| {
                    let row = text.lines().nth(16).unwrap().to_string();
                    text + &row + "\n"
                })
            },
        ),
        take_case(
            "gt-missing-joint",
            &["seq/ground_truth.csv: line 2:", "missing: thorax"],
            move |seq| {
                edit_text(&gt(seq), |text| {
                    let lines: Vec<&str> = text.lines().collect();
                    let mut out: Vec<&str> = lines[..2].to_vec();
                    out.extend(&lines[3..]);
                    out.join("\n") + "\n"
                })
            },
        ),
        take_case(
            "gt-not-utf8",
            &["seq/ground_truth.csv: line 4:", "not UTF-8"],
            move |seq| {
                let mut bytes = fs::read(gt(seq)).unwrap();
                let third_row = bytes
                    .iter()
                    .enumerate()
                    .filter(|&(_, &b)| b == b'\n')
                    .nth(2)
                    .unwrap()
                    .0;
                bytes[third_row + 3] = 0xff;
                fs::write(gt(seq), bytes).unwrap();
            },
        ),
        take_case(
            "gt-empty",
            &["seq/ground_truth.csv: line 1:", "empty"],
            move |seq| fs::write(gt(seq), b"").unwrap(),
        ),
        take_case(
            "gt-wrong-header",
            &["seq/ground_truth.csv: line 1:", "frame,joint,x,y,z"],
            move |seq| replace_line(&gt(seq), 1, |_| "frame;joint;x;y;z".to_string()),
        ),
        take_case(
            "gt-frame-outside-the-take",
            &["seq/ground_truth.csv: frame 99:", "1..6"],
            move |seq| {
                edit_text(&gt(seq), |text| {
                    let lines: Vec<String> = text
                        .lines()
                        .map(|l| match l.strip_prefix("6,") {
                            Some(rest) => format!("99,{rest}"),
                            None => l.to_string(),
                        })
                        .collect();
                    lines.join("\n") + "\n"
                })
            },
        ),
    ]);
}

#[test]
fn bad_bvh() {
    let bvh = short_bvh();
    let channels = channel_count(bvh);
    let motion = bvh.lines().position(|l| l.trim() == "MOTION").unwrap() + 1;
    // Line numbers (1-based) of the header after MOTION and of the frames.
    let frames_line = motion + 1;
    let second_frame = motion + 4;
    let lines = |text: &str| -> Vec<String> { text.lines().map(str::to_string).collect() };
    let join = |lines: Vec<String>| lines.join("\n") + "\n";
    run_corpus(vec![
        bvh_case(
            "bvh-truncated-hierarchy",
            vec![
                "bvh-truncated-hierarchy.bvh: line ".into(),
                "truncated".into(),
            ],
            move |t| join(lines(t)[..40].to_vec()),
        ),
        bvh_case(
            "bvh-truncated-motion",
            vec![
                format!("bvh-truncated-motion.bvh: line {second_frame}:"),
                "file ends after 2 frames".into(),
                "declares 4".into(),
            ],
            move |t| join(lines(t)[..second_frame].to_vec()),
        ),
        bvh_case(
            "bvh-truncated-mid-line",
            vec![
                format!("bvh-truncated-mid-line.bvh: line {}", second_frame + 1),
                format!("frame 3 has 5 values, expected {channels}"),
            ],
            move |t| {
                let mut l = lines(t)[..second_frame + 1].to_vec();
                let last = l.pop().unwrap();
                let cut: Vec<&str> = last.split_whitespace().take(5).collect();
                l.push(cut.join(" "));
                join(l)
            },
        ),
        bvh_case(
            "bvh-channels-4",
            vec![
                "bvh-channels-4.bvh: line ".into(),
                "`CHANNELS 4`".into(),
                "3 or 6".into(),
            ],
            |t| t.replacen("CHANNELS 3", "CHANNELS 4", 1),
        ),
        bvh_case(
            "bvh-channels-count-short",
            vec![
                "bvh-channels-count-short.bvh: line 5:".into(),
                "unknown keyword `Zrotation`".into(),
            ],
            |t| t.replacen("CHANNELS 6", "CHANNELS 3", 1),
        ),
        bvh_case(
            "bvh-unknown-channel",
            vec![
                "bvh-unknown-channel.bvh: line ".into(),
                "unknown channel `Wrotation`".into(),
            ],
            |t| t.replacen("Xrotation", "Wrotation", 1),
        ),
        bvh_case(
            "bvh-value-too-many",
            vec![
                format!("bvh-value-too-many.bvh: line {second_frame}:"),
                format!("frame 2 has {} values, expected {channels}", channels + 1),
            ],
            move |t| {
                let mut l = lines(t);
                l[second_frame - 1].push_str(" 0.5");
                join(l)
            },
        ),
        bvh_case(
            "bvh-value-too-few",
            vec![
                format!("bvh-value-too-few.bvh: line {second_frame}:"),
                format!("frame 2 has {} values, expected {channels}", channels - 1),
            ],
            move |t| {
                let mut l = lines(t);
                let values: Vec<&str> = l[second_frame - 1].split_whitespace().collect();
                l[second_frame - 1] = values[..values.len() - 1].join(" ");
                join(l)
            },
        ),
        bvh_case(
            "bvh-more-frames-than-declared",
            vec![
                format!(
                    "bvh-more-frames-than-declared.bvh: line {}:",
                    second_frame + 2
                ),
                "more frame lines than the 3".into(),
            ],
            move |t| {
                let mut l = lines(t);
                l[frames_line - 1] = "Frames: 3".into();
                join(l)
            },
        ),
        bvh_case(
            "bvh-fewer-frames-than-declared",
            vec![
                "bvh-fewer-frames-than-declared.bvh: line ".into(),
                "declares 40".into(),
                "fewer frames than declared".into(),
            ],
            move |t| {
                let mut l = lines(t);
                l[frames_line - 1] = "Frames: 40".into();
                join(l)
            },
        ),
        bvh_case(
            "bvh-non-numeric-value",
            vec![
                format!("bvh-non-numeric-value.bvh: line {second_frame}:"),
                "frame 2, value 2".into(),
                "`abc` is not a number".into(),
            ],
            move |t| {
                let mut l = lines(t);
                let mut values: Vec<String> = l[second_frame - 1]
                    .split_whitespace()
                    .map(str::to_string)
                    .collect();
                values[1] = "abc".into();
                l[second_frame - 1] = values.join(" ");
                join(l)
            },
        ),
        bvh_case(
            "bvh-infinite-value",
            vec![
                format!("bvh-infinite-value.bvh: line {}:", second_frame + 1),
                "`1e999` is not a finite number".into(),
            ],
            move |t| {
                let mut l = lines(t);
                let mut values: Vec<String> = l[second_frame]
                    .split_whitespace()
                    .map(str::to_string)
                    .collect();
                values[7] = "1e999".into();
                l[second_frame] = values.join(" ");
                join(l)
            },
        ),
        bvh_case(
            "bvh-frame-time-zero",
            vec![
                format!("bvh-frame-time-zero.bvh: line {}:", frames_line + 1),
                "Frame Time".into(),
            ],
            move |t| {
                let mut l = lines(t);
                l[frames_line] = "Frame Time: 0".into();
                join(l)
            },
        ),
        bvh_case(
            "bvh-empty",
            vec!["bvh-empty.bvh: line 1:".into(), "HIERARCHY".into()],
            |_| String::new(),
        ),
        case(
            "bvh-missing-file",
            &["no-such.bvh", "No such file"],
            |dir| {
                let out = dir.join("out");
                let bvh = dir.join("no-such.bvh");
                vec![
                    "synth".into(),
                    "--bvh".into(),
                    text(&bvh).into(),
                    "--out".into(),
                    text(&out).into(),
                ]
            },
        ),
    ]);
}

#[test]
fn bad_command_lines() {
    run_corpus(vec![
        args_case(
            "drop-reversed",
            &["--drop", "178..154"],
            &["--drop", "178..154"],
        ),
        args_case(
            "frames-beyond-the-take",
            &["--frames", "1..400", "1..6"],
            &["--frames", "1..400"],
        ),
        args_case(
            "frames-not-a-range",
            &["--frames", "1-6"],
            &["--frames", "1-6"],
        ),
        args_case("every-zero", &["--every"], &["--every", "0"]),
        args_case("particles-zero", &["--particles 0"], &["--particles", "0"]),
        args_case("layers-zero", &["--layers 0"], &["--layers", "0"]),
        args_case(
            "smooth-negative",
            &["--smooth -0.1", "seconds"],
            &["--smooth", "-0.1"],
        ),
        args_case(
            "smooth-nan",
            &["--smooth NaN", "seconds"],
            &["--smooth", "NaN"],
        ),
        case(
            "keypoints-bad-row",
            &["kp.csv", "line 3", "joint `wrist`"],
            |dir| {
                let seq = write_base(dir);
                let path = dir.join("kp.csv");
                fs::write(&path, "frame,joint,x_px,y_px\n1,l_wrist,1,2\n2,wrist,3,4\n").unwrap();
                run_args(&seq, dir, &["--keypoints", text(&path)])
            },
        ),
        case("keypoints-missing", &["absent.csv"], |dir| {
            let seq = write_base(dir);
            run_args(&seq, dir, &["--keypoints", text(&dir.join("absent.csv"))])
        }),
        case(
            "keypoint-visibility-out-of-range",
            &["--keypoint-visibility 1.5", "[0, 1]"],
            |dir| {
                let seq = write_base(dir);
                let path = dir.join("kp.csv");
                fs::write(&path, "frame,joint,x_px,y_px\n1,l_wrist,1,2\n").unwrap();
                run_args(
                    &seq,
                    dir,
                    &["--keypoints", text(&path), "--keypoint-visibility", "1.5"],
                )
            },
        ),
        args_case(
            "oracle-unknown-part",
            &["--oracle depth,feet", "orientation"],
            &["--oracle", "depth,feet"],
        ),
        args_case(
            "oracle-with-the-pf",
            &["--oracle depth", "--filter ecpf", "pf"],
            &["--oracle", "depth"],
        ),
        case(
            "oracle-without-ground-truth",
            &["--oracle all", "no ground truth"],
            |dir| {
                let seq = write_base(dir);
                edit_manifest(&seq, |v| {
                    v.as_object_mut().unwrap().remove("ground_truth");
                });
                fs::remove_file(seq.join("ground_truth.csv")).unwrap();
                let path = dir.join("set.ecpfx");
                fs::write(&path, exemplar_bytes()).unwrap();
                run_args(
                    &seq,
                    dir,
                    &[
                        "--filter",
                        "ecpf",
                        "--exemplars",
                        text(&path),
                        "--init",
                        "auto",
                        "--oracle",
                        "all",
                    ],
                )
            },
        ),
        args_case(
            "cameras-9",
            &["--cameras", "camera 9", "4"],
            &["--cameras", "9"],
        ),
        args_case(
            "cameras-not-a-list",
            &["--cameras", "0;1"],
            &["--cameras", "0;1"],
        ),
        case("out-exists", &["out", "exists"], |dir| {
            let seq = write_base(dir);
            fs::create_dir_all(dir.join("out")).unwrap();
            fs::write(dir.join("out/keep.txt"), "mine").unwrap();
            run_args(&seq, dir, &[])
        }),
        case(
            "synth-frames-beyond-the-take",
            &["--frames", "1..100000"],
            |dir| {
                let out = dir.join("out");
                [
                    "synth",
                    "--seq",
                    "walk",
                    "--frames",
                    "1..100000",
                    "--out",
                    text(&out),
                ]
                .map(String::from)
                .to_vec()
            },
        ),
        case("synth-every-zero", &["--every"], |dir| {
            let out = dir.join("out");
            [
                "synth",
                "--seq",
                "walk",
                "--every",
                "0",
                "--out",
                text(&out),
            ]
            .map(String::from)
            .to_vec()
        }),
        case("synth-unknown-take", &["`sprint`", "walk"], |dir| {
            let out = dir.join("out");
            ["synth", "--seq", "sprint", "--out", text(&out)]
                .map(String::from)
                .to_vec()
        }),
        exemplar_case(
            "exemplars-wrong-version",
            &[
                "exemplars-wrong-version.ecpfx",
                "exemplar file version` = 1",
            ],
            |b| b[8] ^= 0x03,
        ),
        exemplar_case(
            "exemplars-payload-flipped",
            &["exemplars-payload-flipped.ecpfx", "checksum"],
            |b| {
                let mid = b.len() / 2;
                b[mid] ^= 0x40;
            },
        ),
        exemplar_case(
            "exemplars-truncated",
            &["exemplars-truncated.ecpfx", "byte "],
            |b| b.truncate(b.len() / 2),
        ),
        exemplar_case(
            "exemplars-truncated-header",
            &["exemplars-truncated-header.ecpfx", "header"],
            |b| b.truncate(14),
        ),
        exemplar_case(
            "exemplars-not-an-exemplar-file",
            &["exemplars-not-an-exemplar-file.ecpfx", "magic"],
            |b| b[..4].copy_from_slice(b"\x89PNG"),
        ),
        exemplar_case(
            "exemplars-empty-file",
            &["exemplars-empty-file.ecpfx"],
            Vec::clear,
        ),
        case(
            "exemplars-missing-file",
            &["no-such.ecpfx", "No such file"],
            |dir| {
                let seq = write_base(dir);
                let missing = dir.join("no-such.ecpfx");
                run_args(
                    &seq,
                    dir,
                    &["--filter", "ecpf", "--exemplars", text(&missing)],
                )
            },
        ),
        case(
            "exemplars-info-corrupted",
            &["corrupted.ecpfx", "checksum"],
            |dir| {
                let path = dir.join("corrupted.ecpfx");
                let mut bytes = exemplar_bytes().to_vec();
                let last = bytes.len() - 1;
                bytes[last] ^= 1;
                fs::write(&path, bytes).unwrap();
                vec!["exemplars".into(), "info".into(), text(&path).into()]
            },
        ),
    ]);
}

// ---------------------------------------------------------------------------------------------
// Controls: what the corpus breaks is accepted unbroken, and what the reader converts is not
// bad input.

fn run_ok(dir: &Path, args: &[String]) {
    let out = ecpf(dir).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "ecpf {}: {:?}\n{}",
        args.join(" "),
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("out").is_dir());
}

#[test]
fn the_unbroken_take_runs() {
    let scratch = Scratch::new("control");
    let seq = write_base(scratch.path());
    run_ok(scratch.path(), &run_args(&seq, scratch.path(), &[]));
}

#[test]
fn sixteen_bit_and_palette_frames_are_converted_and_accepted() {
    let scratch = Scratch::new("convert");
    let seq = write_base(scratch.path());
    let deep = image::DynamicImage::ImageRgb16(load(&frame(&seq, 1, 3)).to_rgb16());
    fs::write(frame(&seq, 1, 3), encode(&deep, ImageFormat::Png)).unwrap();
    let palette = palette_png(&load(&frame(&seq, 1, 4)).to_luma8());
    assert_eq!(palette[25], 3, "colour type 3: palette");
    fs::write(frame(&seq, 1, 4), palette).unwrap();
    // The first frame, checked at open time, as 16-bit gray.
    let gray = image::DynamicImage::ImageLuma16(load(&frame(&seq, 1, 1)).to_luma16());
    fs::write(frame(&seq, 1, 1), encode(&gray, ImageFormat::Png)).unwrap();
    run_ok(scratch.path(), &run_args(&seq, scratch.path(), &[]));
}

#[test]
fn the_short_bvh_renders() {
    let bvh = short_bvh();
    let scratch = Scratch::new("bvh-control");
    let path = scratch.path().join("short.bvh");
    fs::write(&path, bvh).unwrap();
    let out = scratch.path().join("out");
    run_ok(
        scratch.path(),
        &["synth", "--bvh", text(&path), "--out", text(&out)].map(String::from),
    );
}

// ---------------------------------------------------------------------------------------------
// Outputs that would destroy an input or a file ecpf did not write (issue 35): refused before
// any work, whatever the flags, and nothing in the case folder changes.

/// The bytes of every file under `dir`, to check that a refused case left them alone.
fn same_bytes(before: &Tree, dir: &Path) -> bool {
    *before == read_tree(dir)
}

#[test]
fn outputs_never_replace_inputs_or_files_ecpf_did_not_write() {
    run_corpus(vec![
        case(
            "out-is-the-input-take",
            &["--out", "is the input", "--input"],
            |dir| {
                let seq = write_base(dir);
                let mut args = run_args(&seq, dir, &["--out", text(&seq)]);
                args.push("--force".into());
                args
            },
        ),
        case(
            "out-inside-the-input-take",
            &["--out", "lies inside the input", "--input"],
            |dir| {
                let seq = write_base(dir);
                let mut args = run_args(&seq, dir, &["--out", text(&seq.join("results"))]);
                args.push("--force".into());
                args
            },
        ),
        case(
            "out-contains-the-input-take",
            &["--out", "contains the input", "--input"],
            |dir| {
                let seq = write_base(dir);
                let mut args = run_args(&seq, dir, &["--out", text(dir)]);
                args.push("--force".into());
                args
            },
        ),
        case(
            "out-is-the-input-through-dot-dot",
            &["is the input", "--input"],
            |dir| {
                let seq = write_base(dir);
                let detour = seq.join("cam1").join("..").join("..").join("seq");
                let mut args = run_args(&seq, dir, &["--out", text(&detour)]);
                args.push("--force".into());
                args
            },
        ),
        #[cfg(unix)]
        case(
            "out-is-the-input-through-a-link",
            &["is the input", "--input"],
            |dir| {
                let seq = write_base(dir);
                let link = dir.join("link");
                std::os::unix::fs::symlink(&seq, &link).unwrap();
                let mut args = run_args(&seq, dir, &["--out", text(&link)]);
                args.push("--force".into());
                args
            },
        ),
        case(
            "mcap-is-the-exemplar-file",
            &["--mcap", "is the input", "--exemplars"],
            |dir| {
                let seq = write_base(dir);
                let set = dir.join("set.ecpfx");
                fs::write(&set, exemplar_bytes()).unwrap();
                let mut args = run_args(
                    &seq,
                    dir,
                    &[
                        "--filter",
                        "ecpf",
                        "--exemplars",
                        text(&set),
                        "--mcap",
                        text(&set),
                    ],
                );
                args.push("--force".into());
                args
            },
        ),
        case(
            "rrd-is-the-config",
            &["--rrd", "is the input", "--config"],
            |dir| {
                let seq = write_base(dir);
                let config = dir.join("tuning.toml");
                fs::write(&config, "").unwrap();
                let mut args = run_args(
                    &seq,
                    dir,
                    &["--config", text(&config), "--rrd", text(&config)],
                );
                args.push("--force".into());
                args
            },
        ),
        case(
            "force-on-a-folder-ecpf-did-not-write",
            &["out", "precious.txt", "did not write"],
            |dir| {
                let seq = write_base(dir);
                fs::create_dir_all(dir.join("out")).unwrap();
                fs::write(dir.join("out/precious.txt"), "keep me").unwrap();
                let mut args = run_args(&seq, dir, &[]);
                args.push("--force".into());
                args
            },
        ),
        case(
            "compare-force-on-a-folder-ecpf-did-not-write",
            &["out", "precious.txt", "did not write"],
            |dir| {
                fs::create_dir_all(dir.join("out")).unwrap();
                fs::write(dir.join("out/precious.txt"), "keep me").unwrap();
                [
                    "compare",
                    "--seq",
                    "walk",
                    "--frames",
                    "1..4",
                    "--init",
                    "gt",
                    "--evaluations",
                    "10",
                    "--out",
                    text(&dir.join("out")),
                    "--force",
                ]
                .map(String::from)
                .to_vec()
            },
        ),
        case(
            "synth-force-over-the-bvh-folder",
            &["--out", "contains the input", "--bvh"],
            |dir| {
                let path = dir.join("take.bvh");
                fs::write(&path, "HIERARCHY\n").unwrap();
                ["synth", "--bvh", text(&path), "--out", text(dir), "--force"]
                    .map(String::from)
                    .to_vec()
            },
        ),
        case(
            "eval-quick-without-ecpf",
            &["--filters pf", "--quick"],
            |dir| {
                [
                    "eval",
                    "--quick",
                    "--filters",
                    "pf",
                    "--work",
                    text(&dir.join("work")),
                ]
                .map(String::from)
                .to_vec()
            },
        ),
        case("edges-output-is-the-input", &["is the input"], |dir| {
            let seq = write_base(dir);
            let image = frame(&seq, 1, 1);
            ["edges", text(&image), text(&image), "--force"]
                .map(String::from)
                .to_vec()
        }),
    ]);
}

#[test]
fn force_replaces_a_folder_ecpf_made_and_nothing_else() {
    let scratch = Scratch::new("force-marker");
    let dir = scratch.path();
    let seq = write_base(dir);
    let args = run_args(&seq, dir, &[]);
    run_ok(dir, &args);
    let out = dir.join("out");
    assert!(
        out.join(".ecpf-output").is_file(),
        "the results carry the marker"
    );
    // Without --force an earlier output stays.
    let again = ecpf(dir).args(&args).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    // With --force it is replaced.
    let mut forced = args.clone();
    forced.push("--force".into());
    run_ok(dir, &forced);
    // The take ecpf synth wrote carries the marker too.
    assert!(seq.join(".ecpf-output").is_file());
    // The working folder is never an output: it has no name of its own.
    let before = read_tree(dir);
    let dot = ecpf(dir)
        .current_dir(&out)
        .args(run_args(&seq, dir, &["--out", "."]))
        .arg("--force")
        .output()
        .unwrap();
    assert_eq!(
        dot.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&dot.stderr)
    );
    assert!(same_bytes(&before, dir));
}

// ---------------------------------------------------------------------------------------------
// Nesting without a bound (issue 35): every parser refuses any depth with one clean error.

/// `open` repeated `depth` times, then `close` as often.
fn nested(open: &str, close: &str, depth: usize) -> String {
    let mut s = open.repeat(depth);
    s.push_str(&close.repeat(depth));
    s
}

/// A BVH whose root holds `depth` joints, each inside the last.
fn nested_bvh(depth: usize) -> String {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n",
    );
    for i in 0..depth {
        s.push_str(&format!(
            "JOINT j{i}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
        ));
    }
    s.push_str("End Site\n{\n OFFSET 0 1 0\n}\n");
    s.push_str(&"}\n".repeat(depth + 1));
    s.push_str("MOTION\nFrames: 1\nFrame Time: 0.008333\n");
    s.push_str(&"0 ".repeat(6 + 3 * depth));
    s.push('\n');
    s
}

#[test]
fn deep_nesting_is_refused_cleanly() {
    run_corpus(vec![
        take_case(
            "manifest-100000-nested-brackets",
            &["sequence.json", "recursion limit"],
            |seq| fs::write(manifest_path(seq), nested("[", "]", 100_000)).unwrap(),
        ),
        take_case(
            "manifest-100000-nested-objects",
            &["sequence.json", "recursion limit"],
            |seq| fs::write(manifest_path(seq), nested("{\"a\":", "}", 100_000)).unwrap(),
        ),
        take_case(
            "manifest-field-100000-deep",
            &["sequence.json", "recursion limit"],
            |seq| {
                let text = format!(
                    "{{\"format\": \"ecpf-sequence/1\", \"cameras\": {}}}",
                    nested("[", "]", 100_000)
                );
                fs::write(manifest_path(seq), text).unwrap()
            },
        ),
        case("config-100000-nested-arrays", &["deep.toml"], |dir| {
            let seq = write_base(dir);
            let config = dir.join("deep.toml");
            fs::write(&config, format!("x = {}\n", nested("[", "]", 100_000))).unwrap();
            run_args(&seq, dir, &["--config", text(&config)])
        }),
        case("config-100000-nested-tables", &["deep.toml"], |dir| {
            let seq = write_base(dir);
            let config = dir.join("deep.toml");
            fs::write(&config, format!("x = {}\n", nested("{a=", "}", 100_000))).unwrap();
            run_args(&seq, dir, &["--config", text(&config)])
        }),
        case("bvh-100000-nested-joints", &["deep.bvh"], |dir| {
            let path = dir.join("deep.bvh");
            fs::write(&path, nested_bvh(100_000)).unwrap();
            [
                "synth",
                "--bvh",
                text(&path),
                "--out",
                text(&dir.join("out")),
            ]
            .map(String::from)
            .to_vec()
        }),
        take_case(
            "ground-truth-100000-nested-quotes",
            &["ground_truth.csv"],
            |seq| {
                fs::write(
                    seq.join("ground_truth.csv"),
                    format!("frame,joint,x,y,z\n{}\n", nested("\"", "\"", 100_000)),
                )
                .unwrap()
            },
        ),
    ]);
}

#[cfg(unix)]
#[test]
fn edges_never_writes_through_a_planted_link() {
    let scratch = Scratch::new("edges-link");
    let dir = scratch.path();
    let seq = write_base(dir);
    let victim = dir.join("victim.txt");
    fs::write(&victim, "precious").unwrap();
    let out = dir.join("edges.png");
    // The temporary name the old `ecpf edges` wrote to.
    std::os::unix::fs::symlink(&victim, dir.join("edges.tmp.png")).unwrap();
    let result = ecpf(dir)
        .args(["edges", text(&frame(&seq, 1, 1)), text(&out)])
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
    assert!(load(&out).width() > 0);
}
