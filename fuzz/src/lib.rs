//! What each fuzz target does with its bytes, one function per target, in one place: the
//! cargo-fuzz targets (`fuzz/fuzz_targets/<target>.rs`) call these, and so does the stable
//! regression test `tests/cli/fuzz_corpus.rs` (which includes this file as a module) on every
//! file of `fuzz/corpus/<target>/` and `fuzz/regressions/<target>/`, so the fuzzer and CI
//! exercise the same code.
//!
//! Each function feeds the bytes to the library's own entry points, as `ecpf` does with a file
//! of that kind, and returns `Ok` when the input was accepted all the way through or `Err` with
//! the library's message when it was refused. A panic, a hang or an out-of-memory is a bug.
//! The few `assert!`s check promises the library makes about what it accepted (a manifest
//! serialises and parses back to itself, an exemplar file re-serialises to the same bytes, a
//! decoded frame has the size its header gives).

use std::path::Path;

use ecpf::bvh::{
    Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_import, bvh_states, frame_step_for,
};
use ecpf::sequence::{Manifest, decode_frame, decode_mask, parse_ground_truth_csv, probe_image};
use ecpf_cli::config::ConfigFile;
use ecpf_core::BodyModel;
use ecpf_vision::ExemplarSet;
use image::DynamicImage;

/// The fuzz targets, as named under `fuzz/fuzz_targets/`, `fuzz/corpus/` and
/// `fuzz/regressions/`.
pub const TARGETS: [&str; 6] = [
    "manifest",
    "ground_truth",
    "bvh",
    "exemplar_file",
    "frame_decode",
    "config",
];

/// Runs target `target` on `data`; `None` for an unknown target name.
pub fn feed(target: &str, data: &[u8]) -> Option<Result<(), String>> {
    Some(match target {
        "manifest" => manifest(data),
        "ground_truth" => ground_truth(data),
        "bvh" => bvh(data),
        "exemplar_file" => exemplar_file(data),
        "frame_decode" => frame_decode(data),
        "config" => config(data),
        _ => return None,
    })
}

/// Text as `ecpf` reads a text file: UTF-8 or refused.
fn text(data: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(data).map_err(|e| format!("not UTF-8: {e}"))
}

/// `sequence.json`: [`Manifest::parse_json`], then [`Manifest::validate`] (every check of
/// `Sequence::open` that needs no file on disk). An accepted manifest must serialise and parse
/// back to itself (numbers to a few ULP, see `same_json`), as `write_sequence` relies on.
pub fn manifest(data: &[u8]) -> Result<(), String> {
    let path = Path::new("fuzz/sequence.json");
    let manifest = Manifest::parse_json(text(data)?, path).map_err(|e| e.to_string())?;
    let validated = manifest.validate(path).map_err(|e| e.to_string());
    let json = serde_json::to_string_pretty(&manifest)
        .map_err(|e| format!("an accepted manifest does not serialise: {e}"))?;
    match Manifest::parse_json(&json, path) {
        Ok(again) => assert!(
            same_json(&to_value(&again), &to_value(&manifest)),
            "the manifest changed on a round trip:\n{again:?}\n{manifest:?}"
        ),
        Err(e) => panic!("an accepted manifest does not parse back: {e}\n{json}"),
    }
    validated.map(|_warnings| ())
}

fn to_value(manifest: &Manifest) -> serde_json::Value {
    serde_json::to_value(manifest).unwrap_or(serde_json::Value::Null)
}

/// Equal JSON, numbers within a few units in the last place: serde_json's default float
/// parser (without its `float_roundtrip` feature) is not correctly rounded for every decimal
/// string (e.g. 40-digit numbers), so a value may come back one ULP off. Values as
/// `write_sequence` writes them (shortest round-trip form) do read back exactly.
fn same_json(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            x == y
                || match (x.as_f64(), y.as_f64()) {
                    (Some(x), Some(y)) => {
                        (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs())
                    }
                    _ => false,
                }
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same_json(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
}

/// `ground_truth.csv`: [`parse_ground_truth_csv`], what `read_ground_truth_csv` calls.
pub fn ground_truth(data: &[u8]) -> Result<(), String> {
    let path = Path::new("fuzz/ground_truth.csv");
    parse_ground_truth_csv(text(data)?, path)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// A BVH file as `ecpf synth --bvh FILE` reads it with the default options: [`Bvh::parse`],
/// [`bvh_import`] with the default [`BvhImport`] and [`JointMap::generic`],
/// [`body_shape_from_bvh`], the [`BodyModel`] of that shape, [`bvh_states`] and
/// [`frame_step_for`] at the file's own rate.
pub fn bvh(data: &[u8]) -> Result<(), String> {
    let path = Path::new("fuzz/take.bvh");
    let bvh = Bvh::parse(text(data)?, path).map_err(|e| e.to_string())?;
    let import = BvhImport::default();
    let map = JointMap::generic();
    let take = bvh_import(&bvh, &import, &map).map_err(|e| e.to_string())?;
    assert_eq!(take.joints.len(), bvh.frame_count());
    let shape = body_shape_from_bvh(&bvh, &import, &map).map_err(|e| e.to_string())?;
    let model = BodyModel::new(shape).map_err(|e| e.to_string())?;
    let states = bvh_states(&bvh, &import, &map, &model).map_err(|e| e.to_string())?;
    assert_eq!(states.len(), bvh.frame_count());
    frame_step_for(bvh.fps(), bvh.fps()).map_err(|e| e.to_string())?;
    Ok(())
}

/// 64-bit FNV-1a, the exemplar file's checksum (a copy of the private one in
/// `ecpf_vision::exemplar`, for the fuzzer's sake only).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// An exemplar set file: [`ExemplarSet::from_bytes`] on the bytes as given, then on the same
/// bytes with the trailing checksum recomputed, so that mutations reach past the checksum to
/// the records. An accepted file must re-serialise to the same bytes.
pub fn exemplar_file(data: &[u8]) -> Result<(), String> {
    let check = |bytes: &[u8]| -> Result<(), String> {
        let set = ExemplarSet::from_bytes(bytes).map_err(|e| e.to_string())?;
        assert!(
            set.to_bytes() == bytes,
            "an accepted exemplar file re-serialises to other bytes"
        );
        Ok(())
    };
    let as_given = check(data);
    // Magic (8) + version (4) + checksum (8) at least.
    if data.len() < 20 {
        return as_given;
    }
    let mut fixed = data.to_vec();
    let body = fixed.len() - 8;
    let sum = fnv1a64(&fixed[..body]).to_le_bytes();
    fixed[body..].copy_from_slice(&sum);
    if fixed == data {
        return as_given;
    }
    check(&fixed)
}

/// A frame, background or mask image as a sequence reads it: [`probe_image`] (the header
/// check of `Sequence::open`), [`decode_frame`] and [`decode_mask`]. What decodes must be
/// 8-bit gray or RGB of the size the header gives.
pub fn frame_decode(data: &[u8]) -> Result<(), String> {
    let path = Path::new("fuzz/000001.png");
    let probed = probe_image(data, path).map_err(|e| e.to_string());
    let frame = decode_frame(data, path).map_err(|e| e.to_string());
    let mask = decode_mask(data, path).map_err(|e| e.to_string());
    if let Ok(image) = &frame {
        assert!(
            matches!(
                image,
                DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_)
            ),
            "decode_frame returned {:?}",
            image.color()
        );
        let size = (image.width(), image.height());
        assert_eq!(
            probed.as_ref().ok(),
            Some(&size),
            "header size ≠ decoded size"
        );
    }
    if let Ok(mask) = &mask {
        let size = (mask.width(), mask.height());
        assert_eq!(probed.as_ref().ok(), Some(&size), "header size ≠ mask size");
        assert!(mask.pixels().all(|p| p.0[0] == 0 || p.0[0] == 255));
    }
    probed?;
    frame?;
    mask?;
    Ok(())
}

/// A tuning file as `ecpf run --config FILE` reads it: [`ConfigFile::parse`] (TOML syntax,
/// the file's keys merged over the defaults, every value checked).
pub fn config(data: &[u8]) -> Result<(), String> {
    let path = Path::new("fuzz/tuning.toml");
    ConfigFile::parse(text(data)?, path)
        .map(|_| ())
        .map_err(|e| e.to_string())
}
