//! Sequence folders: reading, writing, round trips and a corpus of bad inputs.

use crate::Scratch;
use std::fs;
use std::path::Path;

use ecpf::sequence::{Sequence, WriteOptions, read_ground_truth_csv, write_sequence};
use ecpf::{Error, Frame, FrameSource, Joints, Result, SequenceInfo, View};
use ecpf_core::{BodyShape, BodyState, Camera, Distortion, Intrinsics, Joint, Pt3};
use image::{DynamicImage, GrayImage, Luma, Rgb, RgbImage};
use serde_json::{Value, json};

// ---------------------------------------------------------------------------------------------
// Helpers

const W: u32 = 16;
const H: u32 = 12;

fn rgb(n: i64) -> RgbImage {
    RgbImage::from_fn(W, H, |x, y| {
        Rgb([
            (x * 10 + n as u32) as u8,
            (y * 20) as u8,
            ((x + y) * 5) as u8,
        ])
    })
}

fn camera_json(name: &str, frames: &str) -> Value {
    json!({
        "name": name,
        "width": W, "height": H,
        "fx": 20.0, "fy": 20.0, "cx": 7.5, "cy": 5.5,
        "rotation": [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
        "translation": [0.0, 1.0, 5.0],
        "frames": frames
    })
}

fn manifest(frame_count: u64) -> Value {
    json!({
        "format": "ecpf-sequence/1",
        "name": "bad",
        "fps": 30.0,
        "frame_start": 1,
        "frame_count": frame_count,
        "cameras": [camera_json("cam1", "cam1/%06d.png")],
        "initial_pose": null
    })
}

fn write_json(dir: &Path, value: &Value) {
    fs::write(
        dir.join("sequence.json"),
        serde_json::to_string_pretty(value).unwrap(),
    )
    .unwrap();
}

/// A one-camera sequence of `frames` RGB PNG frames in `dir/cam1`, with `value` as manifest.
fn make(dir: &Path, value: &Value, frames: i64) {
    fs::create_dir_all(dir.join("cam1")).unwrap();
    for n in 1..=frames {
        rgb(n).save(dir.join(format!("cam1/{n:06}.png"))).unwrap();
    }
    write_json(dir, value);
}

/// A valid 3-frame sequence, then `edit` on its manifest and `files` on its folder; returns the
/// error of opening it.
fn open_error(tag: &str, edit: impl FnOnce(&mut Value), files: impl FnOnce(&Path)) -> String {
    let scratch = Scratch::new(tag);
    let mut value = manifest(3);
    edit(&mut value);
    make(scratch.path(), &value, 3);
    files(scratch.path());
    match Sequence::open(scratch.path()) {
        Ok(_) => panic!("{tag}: opened a bad sequence"),
        Err(e) => e.to_string(),
    }
}

/// A valid 3-frame sequence whose frame files `files` spoils; returns the error of reading
/// frame `number` (the folder must still open).
fn frame_error(tag: &str, files: impl FnOnce(&Path), number: i64) -> String {
    let scratch = Scratch::new(tag);
    make(scratch.path(), &manifest(3), 3);
    files(scratch.path());
    let mut seq = Sequence::open(scratch.path()).unwrap_or_else(|e| panic!("{tag}: {e}"));
    seq.frame(1).unwrap();
    match seq.frame(number) {
        Ok(_) => panic!("{tag}: read a bad frame"),
        Err(e) => e.to_string(),
    }
}

fn assert_has(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(message.contains(part), "message lacks `{part}`:\n{message}");
    }
}

fn gt_rows(frame: i64) -> String {
    Joint::ALL
        .iter()
        .enumerate()
        .map(|(j, joint)| format!("{frame},{},{},0.5,1.0\n", joint.name(), j as f64 * 0.1))
        .collect()
}

/// Opens a sequence whose ground truth is `csv`; returns the error.
fn gt_error(tag: &str, csv: &str) -> String {
    open_error(
        tag,
        |v| v["ground_truth"] = json!("ground_truth.csv"),
        |dir| fs::write(dir.join("ground_truth.csv"), csv).unwrap(),
    )
}

// ---------------------------------------------------------------------------------------------
// An in-memory source for the writer

struct MemorySource {
    info: SequenceInfo,
    fail_at: Option<i64>,
}

const MW: u32 = 24;
const MH: u32 = 16;

fn memory_source() -> MemorySource {
    let k = Intrinsics {
        fx: 31.25,
        fy: 30.1,
        cx: 11.5,
        cy: 7.5,
    };
    let cam0 = Camera::look_at(
        "front",
        MW,
        MH,
        k,
        Pt3::new(0.3, -4.7, 1.31),
        Pt3::new(0.01, 0.2, 0.93),
    )
    .unwrap();
    let cam1 = Camera::new(
        "side",
        MW,
        MH,
        Intrinsics {
            fx: 29.0,
            fy: 29.5,
            cx: 12.25,
            cy: 8.0,
        },
        Distortion([-0.31729785, 0.13872895, 0.001, -0.002, 0.0003]),
        [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]],
        [0.1, 1.1, 4.3],
    )
    .unwrap();
    let mut body = BodyShape::default();
    body.lengths_m.thigh = 0.447;
    body.radii_m.head = 0.1;
    body.shoulder_width_m = 0.3712345678901;
    let mut pose = BodyState::zeros();
    pose[2] = 0.951;
    pose[3] = 0.1 + 0.2;
    MemorySource {
        info: SequenceInfo {
            name: "memory take".to_string(),
            fps: 60.0,
            frame_start: 10,
            frame_count: 5,
            cameras: vec![cam0, cam1],
            body,
            body_given: true,
            initial_pose: Some(pose),
            background_count: 3,
            has_masks: true,
            has_ground_truth: true,
        },
        fail_at: None,
    }
}

fn memory_image(camera: usize, n: i64) -> DynamicImage {
    let n = n as u32;
    if camera == 0 {
        DynamicImage::ImageRgb8(RgbImage::from_fn(MW, MH, |x, y| {
            Rgb([
                (x * 7 + n * 13) as u8,
                (y * 11 + n) as u8,
                ((x * y + n * 3) % 251) as u8,
            ])
        }))
    } else {
        DynamicImage::ImageLuma8(GrayImage::from_fn(MW, MH, |x, y| {
            Luma([((x + 2 * y) * 5 + n * 17) as u8])
        }))
    }
}

fn memory_mask(camera: usize, n: i64) -> GrayImage {
    GrayImage::from_fn(MW, MH, |x, y| {
        let on = (x as i64 + y as i64 + n + camera as i64) % 3 == 0;
        Luma([if on { 255 } else { 0 }])
    })
}

fn memory_joints(n: i64) -> Joints {
    std::array::from_fn(|j| {
        let t = n as f64 * 0.1 + j as f64;
        Pt3::new(t.sin() * 1.234_567_890_123, t.cos() / 3.0, 1e-17 * t - 0.0)
    })
}

impl FrameSource for MemorySource {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn frame(&mut self, number: i64) -> Result<Frame> {
        if Some(number) == self.fail_at {
            return Err(Error::Argument {
                name: "frame",
                value: number.to_string(),
                expected: "a frame that does not fail".to_string(),
            });
        }
        let views = (0..2)
            .map(|c| View {
                image: memory_image(c, number),
                mask: Some(memory_mask(c, number)),
            })
            .collect();
        Ok(Frame { number, views })
    }

    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage> {
        Ok(memory_image(camera, 100 + index as i64))
    }

    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>> {
        // Frames 12 and 14 have no motion capture.
        Ok((number != 12 && number != 14).then(|| memory_joints(number)))
    }
}

fn assert_same_cameras(a: &[Camera], b: &[Camera]) {
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(b) {
        assert_eq!(a.name(), b.name());
        assert_eq!((a.width_px(), a.height_px()), (b.width_px(), b.height_px()));
        assert_eq!(a.intrinsics(), b.intrinsics());
        assert_eq!(a.distortion(), b.distortion());
        let (ra, rb) = (
            a.camera_from_world().rotation.to_rotation_matrix(),
            b.camera_from_world().rotation.to_rotation_matrix(),
        );
        assert!((ra.matrix() - rb.matrix()).abs().max() < 1e-12);
        let (ta, tb) = (
            a.camera_from_world().translation.vector,
            b.camera_from_world().translation.vector,
        );
        assert!((ta - tb).abs().max() < 1e-12);
    }
}

fn bits(joints: &Joints) -> Vec<u64> {
    joints
        .iter()
        .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Round trips

#[test]
fn writing_a_take_and_reading_it_back_gives_identical_frames_and_ground_truth() {
    let scratch = Scratch::new("roundtrip");
    let out = scratch.path().join("take");
    let mut source = memory_source();
    let frames: Vec<i64> = source.info().frame_numbers().collect();
    write_sequence(&mut source, &frames, &out, &WriteOptions::default()).unwrap();

    let mut seq = Sequence::open(&out).unwrap();
    assert!(seq.warnings().is_empty(), "{:?}", seq.warnings());
    let (a, b) = (source.info().clone(), seq.info().clone());
    assert_eq!(b.name, a.name);
    assert_eq!(b.fps, a.fps);
    assert_eq!(b.frame_start, 10);
    assert_eq!(b.frame_count, 5);
    assert_eq!(b.body, a.body);
    assert_eq!(b.initial_pose, a.initial_pose);
    assert_eq!(b.background_count, 3);
    assert!(b.has_masks && b.has_ground_truth);
    assert_same_cameras(&a.cameras, &b.cameras);

    for n in 10..15 {
        let fa = source.frame(n).unwrap();
        let fb = seq.frame(n).unwrap();
        assert_eq!(fb.number, n);
        for (va, vb) in fa.views.iter().zip(&fb.views) {
            assert_eq!(va.image, vb.image, "frame {n}");
            assert_eq!(va.mask, vb.mask, "mask {n}");
        }
        match (
            source.ground_truth(n).unwrap(),
            seq.ground_truth(n).unwrap(),
        ) {
            (Some(ja), Some(jb)) => assert_eq!(bits(&ja), bits(&jb), "frame {n}"),
            (None, None) => assert!(n == 12 || n == 14),
            other => panic!("frame {n}: {other:?}"),
        }
    }
    for c in 0..2 {
        for i in 0..3 {
            assert_eq!(
                source.background(c, i).unwrap(),
                seq.background(c, i).unwrap()
            );
        }
    }
    assert!(seq.frame(15).is_err());
    assert!(seq.background(0, 3).is_err());
}

/// `frame_of_cameras` gives the same views as `frame`, only those asked for and in that
/// order, from a folder, the built-in renderer and the trait's default (the memory source);
/// a camera that is not there is an error.
#[test]
fn frames_of_some_cameras_are_the_full_frame_s_views() {
    let scratch = Scratch::new("frame-of-cameras");
    let out = scratch.path().join("take");
    let mut memory = memory_source();
    let frames: Vec<i64> = memory.info().frame_numbers().collect();
    write_sequence(&mut memory, &frames, &out, &WriteOptions::default()).unwrap();
    let mut folder = Sequence::open(&out).unwrap();
    let mut builtin = ecpf::synth::builtin("walk", 1).unwrap();
    let sources: [(&str, &mut dyn FrameSource, i64); 3] = [
        ("memory", &mut memory, 11),
        ("folder", &mut folder, 11),
        ("built-in", &mut builtin, 3),
    ];
    for (name, source, n) in sources {
        let full = source.frame(n).unwrap();
        for cameras in [vec![1], vec![1, 0], vec![0, 1, 1]] {
            let some = source.frame_of_cameras(n, &cameras).unwrap();
            assert_eq!(some.number, n);
            assert_eq!(some.views.len(), cameras.len(), "{name} {cameras:?}");
            for (view, &c) in some.views.iter().zip(&cameras) {
                assert_eq!(view.image, full.views[c].image, "{name} {cameras:?}");
                assert_eq!(view.mask, full.views[c].mask, "{name} {cameras:?}");
            }
        }
        let cameras = source.info().cameras.len();
        let err = source.frame_of_cameras(n, &[0, cameras]).unwrap_err();
        assert!(err.to_string().contains("camera"), "{name}: {err}");
    }
}

#[test]
fn a_sparse_selection_is_renumbered_from_its_first_frame() {
    let scratch = Scratch::new("sparse");
    let out = scratch.path().join("every2");
    let mut source = memory_source();
    write_sequence(&mut source, &[10, 12, 14], &out, &WriteOptions::default()).unwrap();
    let mut seq = Sequence::open(&out).unwrap();
    assert_eq!(seq.info().frame_start, 10);
    assert_eq!(seq.info().frame_count, 3);
    assert_eq!(seq.info().fps, 30.0, "every 2nd frame of 60 Hz");
    assert!(
        seq.info().initial_pose.is_some(),
        "starts at the take's first frame"
    );
    // Written frame 11 is source frame 12.
    assert_eq!(
        seq.frame(11).unwrap().views[0].image,
        source.frame(12).unwrap().views[0].image
    );
    assert_eq!(
        bits(&seq.ground_truth(10).unwrap().unwrap()),
        bits(&memory_joints(10))
    );
    assert!(seq.ground_truth(11).unwrap().is_none());
    assert!(seq.ground_truth(12).unwrap().is_none());

    // Not starting at the take's first frame: no initial pose; uneven: source fps.
    let out = scratch.path().join("late");
    write_sequence(&mut source, &[11, 13, 14], &out, &WriteOptions::default()).unwrap();
    let seq = Sequence::open(&out).unwrap();
    assert!(seq.info().initial_pose.is_none());
    assert_eq!(seq.info().fps, 60.0);
    assert_eq!(seq.info().frame_start, 11);
}

#[test]
fn writer_refuses_bad_frame_lists() {
    let scratch = Scratch::new("badlist");
    let mut source = memory_source();
    for frames in [&[][..], &[9], &[10, 15], &[11, 10], &[10, 10]] {
        let out = scratch.path().join("x");
        let e = write_sequence(&mut source, frames, &out, &WriteOptions::default()).unwrap_err();
        assert!(matches!(e, Error::Argument { .. }), "{e}");
        assert!(!out.exists());
    }
}

fn leftovers(parent: &Path) -> Vec<String> {
    fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".ecpf-tmp-") || n.contains(".ecpf-old-"))
        .collect()
}

#[test]
fn writer_leaves_nothing_behind_when_the_source_fails() {
    let scratch = Scratch::new("fail");
    let out = scratch.path().join("take");
    let mut source = memory_source();
    source.fail_at = Some(12);
    let e = write_sequence(
        &mut source,
        &[10, 11, 12, 13],
        &out,
        &WriteOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("12"), "{e}");
    assert!(!out.exists());
    assert!(leftovers(scratch.path()).is_empty());

    // With force over an existing take, a failure keeps the old take intact.
    let mut good = memory_source();
    write_sequence(&mut good, &[10, 11], &out, &WriteOptions::default()).unwrap();
    write_sequence(
        &mut source,
        &[10, 11, 12],
        &out,
        &WriteOptions {
            force: true,
            ..WriteOptions::default()
        },
    )
    .unwrap_err();
    assert_eq!(Sequence::open(&out).unwrap().info().frame_count, 2);
    assert!(leftovers(scratch.path()).is_empty());
}

#[test]
fn writer_replaces_only_a_folder_it_wrote_and_only_when_forced() {
    let scratch = Scratch::new("force");
    let out = scratch.path().join("take");
    fs::create_dir_all(&out).unwrap();
    fs::write(out.join("keep.txt"), "mine").unwrap();
    let mut source = memory_source();
    // A folder ecpf did not write is never replaced, even when forced.
    for force in [false, true] {
        let e = write_sequence(
            &mut source,
            &[10, 11],
            &out,
            &WriteOptions {
                force,
                ..WriteOptions::default()
            },
        )
        .unwrap_err();
        assert_has(&e.to_string(), &["take", "keep.txt", "did not write"]);
        assert_eq!(fs::read_to_string(out.join("keep.txt")).unwrap(), "mine");
        assert!(leftovers(scratch.path()).is_empty());
    }
    fs::remove_file(out.join("keep.txt")).unwrap();
    write_sequence(&mut source, &[10, 11], &out, &WriteOptions::default()).unwrap();
    assert!(out.join(".ecpf-output").is_file());
    // What ecpf wrote is replaced when forced, and only then.
    let e = write_sequence(&mut source, &[10, 11, 12], &out, &WriteOptions::default()).unwrap_err();
    assert_has(&e.to_string(), &["take", "--force"]);
    write_sequence(
        &mut source,
        &[10, 11, 12],
        &out,
        &WriteOptions {
            force: true,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    assert_eq!(Sequence::open(&out).unwrap().info().frame_count, 3);
    assert!(leftovers(scratch.path()).is_empty());

    // An existing empty folder is fine without force; a file is refused even with force.
    let empty = scratch.path().join("empty");
    fs::create_dir_all(&empty).unwrap();
    write_sequence(&mut source, &[10], &empty, &WriteOptions::default()).unwrap();
    let file = scratch.path().join("file");
    fs::write(&file, "x").unwrap();
    assert!(
        write_sequence(
            &mut source,
            &[10],
            &file,
            &WriteOptions {
                force: true,
                ..WriteOptions::default()
            }
        )
        .is_err()
    );
}

#[test]
fn a_sequence_rewritten_from_itself_is_identical() {
    let scratch = Scratch::new("self");
    let mut tiny = Sequence::open(&crate::data_path("sequences/tiny")).unwrap();
    let out = scratch.path().join("copy");
    write_sequence(&mut tiny, &[1, 2], &out, &WriteOptions::default()).unwrap();
    let mut copy = Sequence::open(&out).unwrap();
    assert_same_cameras(&tiny.info().cameras, &copy.info().cameras);
    assert_eq!(tiny.info().body, copy.info().body);
    for n in [1, 2] {
        let (a, b) = (tiny.frame(n).unwrap(), copy.frame(n).unwrap());
        for (va, vb) in a.views.iter().zip(&b.views) {
            assert_eq!(va.image, vb.image);
            assert_eq!(va.mask, vb.mask);
        }
        assert_eq!(tiny.ground_truth(n).unwrap(), copy.ground_truth(n).unwrap());
    }
}

// ---------------------------------------------------------------------------------------------
// Hand-written fixture and the real videos

#[test]
fn tiny_fixture_reads_as_written_by_hand() {
    let mut seq = Sequence::open(&crate::data_path("sequences/tiny")).unwrap();
    assert!(seq.warnings().is_empty());
    let info = seq.info().clone();
    assert_eq!(info.frame_count, 2, "counted on disk");
    assert_eq!(info.background_count, 1, "counted on disk for camera 0");
    assert!(info.has_masks && info.has_ground_truth);
    assert_eq!(info.body.lengths_m.thigh, 0.45);
    assert_eq!(
        info.body.lengths_m.calf,
        BodyShape::default().lengths_m.calf
    );
    assert_eq!(info.initial_pose.unwrap()[2], 0.95);
    assert_eq!(info.cameras[0].distortion(), &Distortion::default());
    assert_eq!(info.cameras[1].distortion().0[0], -0.1);

    let f = seq.frame(2).unwrap();
    let DynamicImage::ImageRgb8(img) = &f.views[0].image else {
        panic!("camera 0 is RGB")
    };
    assert_eq!(img.get_pixel(3, 4).0, [32, 80, 35]);
    let DynamicImage::ImageLuma8(img) = &f.views[1].image else {
        panic!("camera 1 is gray")
    };
    assert_eq!(img.get_pixel(3, 4).0, [3 * 8 + 4 + 100]);
    let mask = f.views[0].mask.as_ref().unwrap();
    assert_eq!(mask.get_pixel(4, 0).0, [255], "value 1 is foreground");
    assert_eq!(mask.get_pixel(3, 0).0, [0]);
    assert_eq!(f.views[1].mask.as_ref().unwrap().get_pixel(0, 6).0, [255]);
    assert_eq!(
        seq.background(1, 0)
            .unwrap()
            .as_luma8()
            .unwrap()
            .get_pixel(0, 0)
            .0,
        [42]
    );

    let gt = seq.ground_truth(1).unwrap().unwrap();
    assert_eq!(gt[Joint::Head.index()], Pt3::new(0.2, -2.25, 1.4));
    assert!(
        seq.ground_truth(2).unwrap().is_none(),
        "frame 2 has no mocap"
    );
    let table =
        read_ground_truth_csv(&crate::data_path("sequences/tiny/ground_truth.csv")).unwrap();
    assert_eq!(table.len(), 1);
}

#[test]
fn sports2d_walk_video_opens_and_reads() {
    let mut seq = Sequence::open(&crate::repo_data("real/sports2d-walk")).unwrap();
    assert!(seq.warnings().is_empty(), "{:?}", seq.warnings());
    let info = seq.info().clone();
    assert_eq!((info.frame_start, info.frame_count), (1, 117));
    assert!(!info.has_ground_truth && !info.has_masks);
    for n in [1, 60, 117] {
        let f = seq.frame(n).unwrap();
        let image = &f.views[0].image;
        assert!(matches!(image, DynamicImage::ImageRgb8(_)));
        assert_eq!((image.width(), image.height()), (884, 338));
        assert!(seq.ground_truth(n).unwrap().is_none());
    }
}

#[test]
fn parsec_bodytrack_opens_and_reads_with_masks() {
    let mut seq = Sequence::open(&crate::repo_data("real/parsec-bodytrack")).unwrap();
    assert!(seq.warnings().is_empty(), "{:?}", seq.warnings());
    let info = seq.info().clone();
    assert_eq!((info.frame_start, info.frame_count), (0, 2));
    assert_eq!(info.cameras.len(), 4);
    assert!(info.has_masks);
    assert!(!info.cameras[0].distortion().is_zero());
    for n in [0, 1] {
        let f = seq.frame(n).unwrap();
        assert_eq!(f.views.len(), 4);
        for v in &f.views {
            assert!(matches!(v.image, DynamicImage::ImageLuma8(_)));
            assert_eq!((v.image.width(), v.image.height()), (640, 480));
            let mask = v.mask.as_ref().unwrap();
            assert!(mask.pixels().all(|p| p.0[0] == 0 || p.0[0] == 255));
            let on = mask.pixels().filter(|p| p.0[0] == 255).count();
            assert!(on > 100 && on < 640 * 480 / 2, "{on}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The bad-input corpus: each names the file and the field or line.

#[test]
fn bad_missing_manifest() {
    let scratch = Scratch::new("nomanifest");
    let e = Sequence::open(scratch.path()).unwrap_err().to_string();
    assert_has(&e, &["sequence.json"]);
}

#[test]
fn bad_truncated_json() {
    let e = open_error(
        "truncated",
        |_| {},
        |dir| {
            let text = fs::read_to_string(dir.join("sequence.json")).unwrap();
            fs::write(dir.join("sequence.json"), &text[..text.len() / 2]).unwrap();
        },
    );
    assert_has(&e, &["sequence.json", "invalid JSON", "line ", "column "]);
}

#[test]
fn bad_not_json() {
    let e = open_error(
        "notjson",
        |_| {},
        |dir| fs::write(dir.join("sequence.json"), "format = ecpf\n").unwrap(),
    );
    assert_has(&e, &["sequence.json", "line 1, column ", "invalid JSON"]);
}

#[test]
fn bad_top_level_array() {
    let e = open_error("array", |v| *v = json!([1, 2]), |_| {});
    assert_has(&e, &["sequence.json", "JSON object"]);
}

#[test]
fn bad_format_version() {
    let e = open_error(
        "version",
        |v| v["format"] = json!("ecpf-sequence/2"),
        |_| {},
    );
    assert_has(
        &e,
        &[
            "sequence.json",
            "format",
            "ecpf-sequence/2",
            "ecpf-sequence/1",
        ],
    );
    let e = open_error(
        "noformat",
        |v| {
            v.as_object_mut().unwrap().remove("format");
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json", "format", "missing"]);
}

#[test]
fn bad_missing_required_field() {
    let e = open_error(
        "nofps",
        |v| {
            v.as_object_mut().unwrap().remove("fps");
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json", "missing field `fps`", "line "]);
    let e = open_error(
        "nofy",
        |v| {
            v["cameras"][0].as_object_mut().unwrap().remove("fy");
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0]:", "missing field `fy`"]);
}

#[test]
fn bad_negative_fps() {
    let e = open_error("fps", |v| v["fps"] = json!(-30.0), |_| {});
    assert_has(&e, &["sequence.json: fps:", "> 0", "-30"]);
}

#[test]
fn bad_huge_and_nan_numbers() {
    let e = open_error(
        "huge",
        |_| {},
        |dir| {
            let text = fs::read_to_string(dir.join("sequence.json")).unwrap();
            let text = text.replacen("\"fx\": 20.0", "\"fx\": 1e999", 1);
            fs::write(dir.join("sequence.json"), text).unwrap();
        },
    );
    assert_has(
        &e,
        &[
            "sequence.json",
            "number out of range",
            "cameras[0].fx",
            "line ",
        ],
    );
    let e = open_error(
        "nan",
        |_| {},
        |dir| {
            let text = fs::read_to_string(dir.join("sequence.json")).unwrap();
            let text = text.replacen("\"cx\": 7.5", "\"cx\": NaN", 1);
            fs::write(dir.join("sequence.json"), text).unwrap();
        },
    );
    assert_has(
        &e,
        &["sequence.json", "invalid JSON", "line ", "cameras[0].cx"],
    );
}

#[test]
fn bad_focal_length_on_the_second_camera() {
    let e = open_error(
        "fx",
        |v| {
            let mut c = camera_json("cam2", "cam1/%06d.png");
            c["fx"] = json!(-3);
            v["cameras"].as_array_mut().unwrap().push(c);
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[1].fx:", "-3", "> 0"]);
    let e = open_error("fy0", |v| v["cameras"][0]["fy"] = json!(0.0), |_| {});
    assert_has(&e, &["cameras[0].fy"]);
}

#[test]
fn bad_width_zero() {
    let e = open_error("width", |v| v["cameras"][0]["width"] = json!(0), |_| {});
    assert_has(&e, &["sequence.json: cameras[0].width:"]);
    let e = open_error(
        "widthneg",
        |v| v["cameras"][0]["width"] = json!(-16),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].width:", "-16", "line "]);
}

#[test]
fn bad_wrong_type() {
    let e = open_error("type", |v| v["cameras"][0]["cx"] = json!("7.5"), |_| {});
    assert_has(
        &e,
        &["sequence.json: cameras[0].cx:", "invalid type", "line "],
    );
    let e = open_error(
        "dist4",
        |v| v["cameras"][0]["distortion"] = json!([0.0, 0.0, 0.0, 0.0]),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].distortion:", "length"]);
}

#[test]
fn bad_not_a_rotation() {
    let e = open_error(
        "scaled",
        |v| v["cameras"][0]["rotation"] = json!([[1.1, 0, 0], [0, 0, -1], [0, 1, 0]]),
        |_| {},
    );
    assert_has(
        &e,
        &["sequence.json: cameras[0].rotation:", "not a rotation"],
    );
}

#[test]
fn bad_reflection_det_minus_one() {
    let e = open_error(
        "det",
        |v| v["cameras"][0]["rotation"] = json!([[-1, 0, 0], [0, 0, -1], [0, 1, 0]]),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].rotation:", "det"]);
}

#[test]
fn slightly_off_rotation_warns() {
    let scratch = Scratch::new("warn");
    let mut value = manifest(3);
    value["cameras"][0]["rotation"] = json!([[1.0, 0, 0], [0, 0, -1.0000001], [0, 1, 0]]);
    make(scratch.path(), &value, 3);
    let seq = Sequence::open(scratch.path()).unwrap();
    assert_eq!(seq.warnings().len(), 1);
    assert_has(
        &seq.warnings()[0],
        &["sequence.json", "cameras[0].rotation"],
    );
}

#[test]
fn bad_zero_cameras() {
    let e = open_error("nocams", |v| v["cameras"] = json!([]), |_| {});
    assert_has(&e, &["sequence.json: cameras:", "at least one"]);
}

#[test]
fn bad_unknown_field_typo() {
    let e = open_error(
        "typo",
        |v| {
            let c = v["cameras"][0].as_object_mut().unwrap();
            let fx = c.remove("fx").unwrap();
            c.insert("fxx".into(), fx);
        },
        |_| {},
    );
    assert_has(
        &e,
        &[
            "sequence.json: cameras[0].fxx:",
            "unknown field `fxx`",
            "line ",
        ],
    );
    let e = open_error("toptypo", |v| v["frame_cont"] = json!(3), |_| {});
    assert_has(&e, &["sequence.json: frame_cont:", "unknown field"]);
    let e = open_error("bodytypo", |v| v["body"] = json!({"lenghts_m": {}}), |_| {});
    assert_has(&e, &["sequence.json: body.lenghts_m:", "unknown field"]);
}

#[test]
fn bad_body_out_of_range() {
    let e = open_error(
        "body",
        |v| v["body"] = json!({"lengths_m": {"thigh": 4.3}}),
        |_| {},
    );
    assert_has(&e, &["sequence.json: body.lengths_m.thigh:", "4.3"]);
}

#[test]
fn bad_pattern_without_conversion() {
    let e = open_error(
        "pattern",
        |v| v["cameras"][0]["frames"] = json!("cam1/000001.png"),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].frames:", "%d"]);
    let e = open_error(
        "pattern2",
        |v| v["cameras"][0]["frames"] = json!("cam1/%6d.png"),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].frames:", "%0Nd"]);
    let e = open_error(
        "escape",
        |v| v["cameras"][0]["frames"] = json!("../cam1/%06d.png"),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].frames:", "relative", ".."]);
    let e = open_error(
        "absolute",
        |v| v["cameras"][0]["masks"] = json!("/tmp/%06d.png"),
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].masks:", "relative"]);
}

#[test]
fn bad_pattern_typo_reports_the_missing_first_frame() {
    let e = open_error(
        "typo-frames",
        |v| v["cameras"][0]["frames"] = json!("cam1/%05d.png"),
        |_| {},
    );
    assert_has(&e, &["cam1/00001.png"]);
}

#[test]
fn bad_frame_count_zero_or_beyond_the_disk() {
    let e = open_error("count0", |v| v["frame_count"] = json!(0), |_| {});
    assert_has(&e, &["sequence.json: frame_count:"]);
    let e = open_error("count5", |v| v["frame_count"] = json!(5), |_| {});
    assert_has(&e, &["cam1/000005.png"]);
}

#[test]
fn frame_count_omitted_counts_on_disk() {
    let scratch = Scratch::new("count");
    let mut value = manifest(3);
    value.as_object_mut().unwrap().remove("frame_count");
    make(scratch.path(), &value, 4);
    fs::remove_file(scratch.path().join("cam1/000004.png")).unwrap();
    rgb(5).save(scratch.path().join("cam1/000005.png")).unwrap();
    assert_eq!(
        Sequence::open(scratch.path()).unwrap().info().frame_count,
        3
    );
    let e = open_error(
        "count-none",
        |v| {
            v.as_object_mut().unwrap().remove("frame_count");
            v["frame_start"] = json!(7);
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[0].frames:", "000007.png"]);
}

#[test]
fn bad_missing_frame_in_the_middle() {
    let e = frame_error(
        "middle",
        |dir| fs::remove_file(dir.join("cam1/000002.png")).unwrap(),
        2,
    );
    assert_has(&e, &["cam1/000002.png"]);
}

#[test]
fn bad_truncated_png() {
    let e = frame_error(
        "png",
        |dir| {
            let p = dir.join("cam1/000002.png");
            let bytes = fs::read(&p).unwrap();
            fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        },
        2,
    );
    assert_has(&e, &["cam1/000002.png", "decode"]);
}

#[test]
fn bad_truncated_jpeg() {
    let scratch = Scratch::new("jpeg");
    let mut value = manifest(2);
    value["cameras"][0]["frames"] = json!("cam1/%06d.jpg");
    fs::create_dir_all(scratch.path().join("cam1")).unwrap();
    for n in 1..=2 {
        rgb(n)
            .save(scratch.path().join(format!("cam1/{n:06}.jpg")))
            .unwrap();
    }
    write_json(scratch.path(), &value);
    let p = scratch.path().join("cam1/000002.jpg");
    let bytes = fs::read(&p).unwrap();
    fs::write(&p, &bytes[..bytes.len() / 3]).unwrap();
    let mut seq = Sequence::open(scratch.path()).unwrap();
    assert!(matches!(
        seq.frame(1).unwrap().views[0].image,
        DynamicImage::ImageRgb8(_)
    ));
    let e = seq.frame(2).unwrap_err().to_string();
    assert_has(&e, &["cam1/000002.jpg", "decode"]);
}

#[test]
fn bad_zero_byte_file() {
    let e = frame_error(
        "empty",
        |dir| fs::write(dir.join("cam1/000002.png"), b"").unwrap(),
        2,
    );
    assert_has(&e, &["cam1/000002.png", "0 bytes"]);
    let e = open_error(
        "empty-first",
        |_| {},
        |dir| fs::write(dir.join("cam1/000001.png"), b"").unwrap(),
    );
    assert_has(&e, &["cam1/000001.png", "0 bytes"]);
}

#[test]
fn bad_not_an_image() {
    let e = frame_error(
        "text",
        |dir| fs::write(dir.join("cam1/000002.png"), b"hello, not a picture").unwrap(),
        2,
    );
    assert_has(&e, &["cam1/000002.png", "PNG or JPEG"]);
}

#[test]
fn bad_directory_where_a_frame_should_be() {
    let e = frame_error(
        "dir",
        |dir| {
            let p = dir.join("cam1/000002.png");
            fs::remove_file(&p).unwrap();
            fs::create_dir(&p).unwrap();
        },
        2,
    );
    assert_has(&e, &["cam1/000002.png", "folder"]);
}

#[test]
fn bad_frame_of_the_wrong_size() {
    let small = RgbImage::new(8, 6);
    let e = frame_error(
        "size",
        |dir| small.save(dir.join("cam1/000002.png")).unwrap(),
        2,
    );
    assert_has(&e, &["cam1/000002.png", "8×6", "16×12"]);
    let e = open_error(
        "size-first",
        |_| {},
        |dir| small.save(dir.join("cam1/000001.png")).unwrap(),
    );
    assert_has(&e, &["cam1/000001.png", "8×6", "16×12"]);
}

#[test]
fn sixteen_bit_png_is_converted_to_8_bit() {
    let scratch = Scratch::new("gray16");
    make(scratch.path(), &manifest(2), 2);
    fs::copy(
        crate::data_path("sequences/images/gray16-16x12.png"),
        scratch.path().join("cam1/000002.png"),
    )
    .unwrap();
    let mut seq = Sequence::open(scratch.path()).unwrap();
    let f = seq.frame(2).unwrap();
    let DynamicImage::ImageLuma8(img) = &f.views[0].image else {
        panic!("16-bit gray becomes 8-bit gray")
    };
    assert_eq!(img.get_pixel(5, 3).0, [80]);
}

#[test]
fn palette_png_is_expanded_to_rgb() {
    let scratch = Scratch::new("palette");
    make(scratch.path(), &manifest(2), 2);
    fs::copy(
        crate::data_path("sequences/images/palette-16x12.png"),
        scratch.path().join("cam1/000002.png"),
    )
    .unwrap();
    let mut seq = Sequence::open(scratch.path()).unwrap();
    let f = seq.frame(2).unwrap();
    let DynamicImage::ImageRgb8(img) = &f.views[0].image else {
        panic!("palette becomes RGB")
    };
    assert_eq!(img.get_pixel(0, 0).0, [255, 0, 0]);
    assert_eq!(img.get_pixel(1, 0).0, [0, 0, 255]);
}

#[test]
fn bad_masks_and_backgrounds() {
    let e = open_error(
        "nomask",
        |v| v["cameras"][0]["masks"] = json!("cam1_fg/%06d.png"),
        |_| {},
    );
    assert_has(&e, &["cam1_fg/000001.png"]);
    let e = open_error(
        "mixedmask",
        |v| {
            v["cameras"][0]["masks"] = json!("cam1/%06d.png");
            v["cameras"]
                .as_array_mut()
                .unwrap()
                .push(camera_json("cam2", "cam1/%06d.png"));
        },
        |_| {},
    );
    assert_has(&e, &["sequence.json: cameras[1].masks:", "every camera"]);
    let e = open_error(
        "nobg",
        |v| v["cameras"][0]["background"] = json!("cam1_bg/%06d.png"),
        |_| {},
    );
    assert_has(
        &e,
        &[
            "sequence.json: cameras[0].background:",
            "cam1_bg/000001.png",
        ],
    );
    let e = open_error(
        "bgcount",
        |v| {
            v["cameras"][0]["background"] = json!("cam1/%06d.png");
            v["cameras"][0]["background_count"] = json!(4);
        },
        |_| {},
    );
    assert_has(&e, &["cam1/000004.png"]);
}

#[test]
fn bad_initial_pose_of_24_values() {
    let e = open_error("pose", |v| v["initial_pose"] = json!(vec![0.0; 24]), |_| {});
    assert_has(&e, &["sequence.json: initial_pose:", "25", "24"]);
}

#[test]
fn bad_ground_truth_unknown_joint() {
    let csv = format!(
        "frame,joint,x,y,z\n{}",
        gt_rows(1).replacen("head", "neck", 1)
    );
    let e = gt_error("gt-joint", &csv);
    assert_has(&e, &["ground_truth.csv: line 4:", "unknown joint `neck`"]);
}

#[test]
fn bad_ground_truth_non_numeric() {
    let csv = format!(
        "frame,joint,x,y,z\n{}",
        gt_rows(1).replacen(",0.5,", ",abc,", 1)
    );
    let e = gt_error("gt-number", &csv);
    assert_has(&e, &["ground_truth.csv: line 2:", "`y`", "abc"]);
    let csv = format!(
        "frame,joint,x,y,z\n{}",
        gt_rows(1).replacen("1,", "one,", 1)
    );
    let e = gt_error("gt-frame", &csv);
    assert_has(&e, &["ground_truth.csv: line 2:", "`frame`"]);
    let csv = format!(
        "frame,joint,x,y,z\n{}",
        gt_rows(1).replacen(",0.5,", ",inf,", 1)
    );
    let e = gt_error("gt-inf", &csv);
    assert_has(&e, &["ground_truth.csv: line 2:", "finite"]);
}

#[test]
fn bad_ground_truth_wrong_column_count() {
    let csv = format!("frame,joint,x,y,z\n{}2,pelvis,0,0\n", gt_rows(1));
    let e = gt_error("gt-columns", &csv);
    assert_has(&e, &["ground_truth.csv: line 17:", "5"]);
}

#[test]
fn bad_ground_truth_duplicate_row() {
    let csv = format!("frame,joint,x,y,z\n{}1,pelvis,0,0,0\n", gt_rows(1));
    let e = gt_error("gt-dup", &csv);
    assert_has(&e, &["ground_truth.csv: line 17:", "duplicate", "line 2"]);
}

#[test]
fn bad_ground_truth_wrong_header() {
    let csv = format!("frame,joint,x,y\n{}", gt_rows(1));
    let e = gt_error("gt-header", &csv);
    assert_has(&e, &["ground_truth.csv: line 1:", "frame,joint,x,y,z"]);
    let e = gt_error("gt-emptyfile", "");
    assert_has(&e, &["ground_truth.csv: line 1:"]);
}

#[test]
fn bad_ground_truth_frame_missing_some_joints() {
    let rows: String = gt_rows(2)
        .lines()
        .take(13)
        .map(|l| format!("{l}\n"))
        .collect();
    let csv = format!("frame,joint,x,y,z\n{}{rows}", gt_rows(1));
    let e = gt_error("gt-partial", &csv);
    assert_has(
        &e,
        &["ground_truth.csv: line 17:", "frame 2", "r_knee, r_ankle"],
    );
}

#[test]
fn bad_ground_truth_outside_the_take_or_missing() {
    let e = gt_error("gt-range", &format!("frame,joint,x,y,z\n{}", gt_rows(9)));
    assert_has(&e, &["ground_truth.csv: frame 9:", "1..3"]);
    let e = open_error(
        "gt-missing",
        |v| v["ground_truth"] = json!("gt.csv"),
        |_| {},
    );
    assert_has(&e, &["gt.csv"]);
}

#[test]
fn ground_truth_with_crlf_and_gaps_reads() {
    let scratch = Scratch::new("gt-ok");
    let mut value = manifest(3);
    value["ground_truth"] = json!("ground_truth.csv");
    make(scratch.path(), &value, 3);
    let csv = format!("frame,joint,x,y,z\n{}\n{}", gt_rows(3), gt_rows(1)).replace('\n', "\r\n");
    fs::write(scratch.path().join("ground_truth.csv"), csv).unwrap();
    let mut seq = Sequence::open(scratch.path()).unwrap();
    assert!(seq.ground_truth(1).unwrap().is_some());
    assert!(seq.ground_truth(2).unwrap().is_none());
    let j = seq.ground_truth(3).unwrap().unwrap();
    assert_eq!(
        j[Joint::RAnkle.index()],
        Pt3::new(1.4000000000000001, 0.5, 1.0)
    );
    assert!(seq.ground_truth(4).is_err(), "outside the take");
}
