//! Exemplar sets: deterministic builds, training kept apart from evaluation, the selection,
//! files and a cache that can be trusted.

use std::path::PathBuf;
use std::sync::Arc;

use ecpf::exemplars::{
    BUILDER_VERSION, BuildParams, CANONICAL_DIGESTS, CMU_EVALUATION_FILE, CacheStatus,
    TrainingTake, build_exemplar_set, cache_file_name, cached_exemplar_set, cached_matcher,
    canonical_exemplars, fnv1a64, info_text, load_exemplar_set, load_provenance, save_exemplar_set,
    shapeme_index_file_name, sidecar_path,
};
use ecpf::gait::Motion;
use ecpf::synth::{self, EVALUATION_SEEDS};
use ecpf::training::{TrainingOptions, training_poses};
use ecpf::{Error, Silent};
use ecpf_core::{BodyModel, BodyState, dof};
use ecpf_vision::{ExemplarMatcher, ExemplarSet, MatchParams, ShapemeIndex};

use crate::{small_exemplar_params as small_params, small_exemplar_set as small_set};

/// A fresh, empty temporary folder for one test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ecpf-exemplars-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn building_twice_gives_identical_bytes() {
    let (set, provenance) = small_set();
    // Again, on one thread: the parallel description, selection and rendering do not change
    // the result.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (again, provenance_again) = pool
        .install(|| build_exemplar_set(&small_params(), &Silent))
        .unwrap();
    assert_eq!(set.to_bytes(), again.to_bytes());
    assert_eq!(provenance, &provenance_again);
    assert_eq!(provenance.kept + provenance.rejected, 24);
    // 2 takes and their mirror images × 6 poses × 8 headings × 1 elevation.
    assert_eq!(provenance.candidates, 192);
    // Views: the camera's elevation above the pelvis and its distance.
    for e in set.exemplars() {
        let elevation = e.view.elevation_rad.to_degrees();
        assert!((elevation - 10.0).abs() < 1.0, "{elevation} {}", e.source);
        assert!((e.view.distance_m - 5.5).abs() < 0.1, "{}", e.source);
        assert!(
            e.source.contains(" elevation 10° distance 5.5 m"),
            "{}",
            e.source
        );
    }
}

/// The canonical exemplars' bytes change only with [`BUILDER_VERSION`]: a change to the
/// rendering, the features or the import of the training data that changes them must bump the
/// version (so that caches are rebuilt) and add its digest to `CANONICAL_DIGESTS`.
#[test]
fn canonical_exemplars_change_only_with_the_builder_version() {
    let digest = fnv1a64(&canonical_exemplars().unwrap().to_bytes());
    let (version, pinned) = *CANONICAL_DIGESTS.last().unwrap();
    assert_eq!(
        version, BUILDER_VERSION,
        "the last row of CANONICAL_DIGESTS is not the builder's"
    );
    assert_eq!(
        pinned, digest,
        "the canonical exemplars' bytes changed (digest {digest:#018x}) but BUILDER_VERSION \
         is still {BUILDER_VERSION}: bump it and add a row to CANONICAL_DIGESTS"
    );
    for w in CANONICAL_DIGESTS.windows(2) {
        assert!(w[0].0 < w[1].0 && w[0].1 != w[1].1, "{w:?}");
    }
}

/// A pose with the root at the origin facing +y, as compared below.
fn canonical(state: &BodyState) -> BodyState {
    let mut s = *state;
    s[dof::ROOT_X] = 0.0;
    s[dof::ROOT_Y] = 0.0;
    s[dof::ROOT_YAW] = 0.0;
    s
}

/// Mean distance between the joints of two poses on `model`, both with the root at the origin
/// and the yaw removed (exemplars are moved and re-turned), mm.
fn pose_distance_mm(model: &BodyModel, a: &BodyState, b: &BodyState) -> f64 {
    let ja = model.forward_kinematics(&canonical(a)).joints_in_world;
    let jb = model.forward_kinematics(&canonical(b)).joints_in_world;
    1000.0 * ja.iter().zip(&jb).map(|(p, q)| (p - q).norm()).sum::<f64>() / ja.len() as f64
}

/// The rule: exemplars never come from the frames or ground truth of an evaluation take. No
/// training seed is an evaluation seed (a build with one is refused), CMU 131_03 is not
/// trained on, and no training pose of the default set is a frame of an evaluation walk: posed
/// on the evaluation subject with the root at the origin and the yaw removed, every training
/// pose differs from every evaluation frame by a mean joint distance of more than 1 mm. A
/// copied frame gives 0 mm (the positive control below); other seeds of the same gait model
/// come within a few mm at best (3.8 mm when this was written).
#[test]
fn training_is_kept_apart_from_evaluation() {
    let (set, _) = small_set();
    for e in set.exemplars() {
        for s in EVALUATION_SEEDS {
            assert!(!e.source.contains(&format!("seed {s} ")), "{}", e.source);
        }
    }
    let mut bad = small_params();
    bad.training.motions = vec![TrainingTake {
        motion: Motion::Walk,
        seed: EVALUATION_SEEDS[0],
    }];
    assert!(matches!(
        build_exemplar_set(&bad, &Silent),
        Err(Error::Argument {
            name: "training seed",
            ..
        })
    ));

    let (training, held) = training_poses(&TrainingOptions::default(), 200).unwrap();
    let poses = &training.poses;
    assert!(poses.len() >= 96, "{}", poses.len());
    let stem = CMU_EVALUATION_FILE.trim_end_matches(".bvh");
    for p in poses.iter().chain(&held.poses) {
        for s in EVALUATION_SEEDS {
            assert!(!p.label.contains(&format!("seed {s} ")), "{}", p.label);
        }
        assert!(!p.label.contains(stem), "{}", p.label);
    }
    // The held-out poses are other frames than the training poses.
    for h in &held.poses {
        assert!(poses.iter().all(|p| p.label != h.label), "{}", h.label);
    }
    let mut closest = (f64::INFINITY, String::new());
    for s in EVALUATION_SEEDS {
        let take = synth::builtin("walk", s).unwrap();
        let model = take.model();
        // Positive control: a pose copied from the evaluation take is caught.
        let copied = take.states()[take.states().len() / 3];
        let control = take
            .states()
            .iter()
            .map(|e| pose_distance_mm(model, &copied, e))
            .fold(f64::INFINITY, f64::min);
        assert!(control < 1e-6, "{control}");
        for p in poses {
            for e in take.states() {
                let d = pose_distance_mm(model, &p.state, e);
                if d < closest.0 {
                    closest = (d, format!("{} vs walk seed {s}", p.label));
                }
            }
        }
    }
    eprintln!(
        "closest training pose to an evaluation frame: {:.1} mm ({})",
        closest.0, closest.1
    );
    assert!(closest.0 > 1.0, "{closest:?}");
}

#[test]
fn the_selection_keeps_distinct_exemplars_and_more_cover_better() {
    let (set, provenance) = small_set();
    let ex = set.exemplars();
    for (i, a) in ex.iter().enumerate() {
        for b in &ex[i + 1..] {
            assert_ne!(a.source, b.source);
            assert_ne!(a.points, b.points, "{} and {}", a.source, b.source);
        }
    }
    // Every candidate lies within the covering radius, and a larger set covers better.
    assert!(provenance.mean_offset_mm <= provenance.max_offset_mm);
    let larger = build_exemplar_set(
        &BuildParams {
            target: 96,
            ..small_params()
        },
        &Silent,
    )
    .unwrap()
    .1;
    assert!(
        larger.mean_offset_mm < provenance.mean_offset_mm,
        "{} vs {}",
        larger.mean_offset_mm,
        provenance.mean_offset_mm
    );
    // Held-out poses (frames between the training ones, half-way between two headings) lie
    // near the set: a few centimetres of joint offset, not the tens a random pose would.
    assert_eq!(provenance.holdout, 6);
    let held = provenance.holdout_mean_offset_mm.unwrap();
    assert!(held > 0.0 && held < 150.0, "{held} mm");
}

#[test]
fn save_load_round_trip_and_refusals() {
    let (set, provenance) = small_set();
    let dir = temp_dir("files");
    let path = dir.join("set.ecpfx");
    save_exemplar_set(set, provenance, &path, false).unwrap();
    let loaded = load_exemplar_set(&path).unwrap();
    assert_eq!(loaded.to_bytes(), set.to_bytes());
    assert_eq!(load_provenance(&path).unwrap().as_ref(), Some(provenance));
    assert!(sidecar_path(&path).is_file());

    match save_exemplar_set(set, provenance, &path, false) {
        Err(Error::Io { path: p, source }) => {
            assert_eq!(p, path);
            assert_eq!(source.kind(), std::io::ErrorKind::AlreadyExists);
        }
        other => panic!("{other:?}"),
    }
    save_exemplar_set(set, provenance, &path, true).unwrap();
    // No temporary files are left behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    let bytes = set.to_bytes();
    let truncated = dir.join("truncated.ecpfx");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let message = load_exemplar_set(&truncated).unwrap_err().to_string();
    assert!(message.contains("truncated.ecpfx"), "{message}");
    let mut other_version = bytes.clone();
    other_version[8..12].copy_from_slice(&99u32.to_le_bytes());
    let wrong = dir.join("version.ecpfx");
    std::fs::write(&wrong, &other_version).unwrap();
    let message = load_exemplar_set(&wrong).unwrap_err().to_string();
    assert!(
        message.contains("version.ecpfx") && message.contains("99"),
        "{message}"
    );
    let missing = dir.join("missing.ecpfx");
    assert!(matches!(
        load_exemplar_set(&missing),
        Err(Error::Io { path, .. }) if path == missing
    ));
    assert_eq!(load_provenance(&missing).unwrap(), None);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A matcher's shapeme stage is learned once, saved beside the sets, and read back the same;
/// an index of another set or count is refused, and a corrupted file is replaced.
#[test]
fn the_shapeme_index_is_cached_and_gives_the_same_matcher() {
    let dir = temp_dir("shapemes");
    let set = Arc::new(small_set().0.clone());
    let params = MatchParams {
        prefilter: set.len() / 2,
        shapemes: 8,
        ..MatchParams::default()
    };
    let fresh = ExemplarMatcher::new(Arc::clone(&set), params).unwrap();
    let learned = fresh
        .shapeme_index()
        .expect("a prefilter under the set's size");
    assert_eq!(learned.codebook().len(), 8);
    assert_eq!(learned.histograms().len(), 8 * set.len());

    let first = cached_matcher(Arc::clone(&set), params, Some(&dir)).unwrap();
    let file = dir.join(shapeme_index_file_name(&set, 8));
    assert!(file.is_file(), "{}", file.display());
    assert_eq!(first.shapeme_index(), Some(learned));
    let bytes = std::fs::read(&file).unwrap();
    // A copy of the set read from its bytes has the same checksum, so it finds the file.
    let reloaded = Arc::new(ExemplarSet::from_bytes(&set.to_bytes()).unwrap());
    assert_eq!(reloaded.checksum(), set.checksum());
    let second = cached_matcher(Arc::clone(&reloaded), params, Some(&dir)).unwrap();
    assert_eq!(second.shapeme_index(), Some(learned));
    // Without a folder, it is learned.
    let uncached = cached_matcher(Arc::clone(&set), params, None).unwrap();
    assert_eq!(uncached.shapeme_index(), Some(learned));

    // Another set, another count: refused by the index, and another file name.
    let fewer = ExemplarSet::new(*set.params(), set.exemplars()[1..].to_vec()).unwrap();
    let message = ShapemeIndex::from_bytes(&bytes, &fewer)
        .unwrap_err()
        .to_string();
    assert!(message.contains("this exemplar set"), "{message}");
    assert_ne!(
        shapeme_index_file_name(&fewer, 8),
        shapeme_index_file_name(&set, 8)
    );
    let index = ShapemeIndex::from_bytes(&bytes, &set).unwrap();
    let other_count = MatchParams {
        shapemes: 9,
        ..params
    };
    let message = ExemplarMatcher::with_shapeme_index(Arc::clone(&set), other_count, index)
        .unwrap_err()
        .to_string();
    assert!(message.contains("shapeme count"), "{message}");
    assert_ne!(
        shapeme_index_file_name(&set, 9),
        shapeme_index_file_name(&set, 8)
    );

    // Truncated and corrupted bytes are refused; a corrupted file is learned again and replaced.
    for bad in [&bytes[..bytes.len() - 3], &bytes[..20]] {
        assert!(ShapemeIndex::from_bytes(bad, &set).is_err());
    }
    let mut flipped = bytes.clone();
    flipped[60] ^= 1;
    let message = ShapemeIndex::from_bytes(&flipped, &set)
        .unwrap_err()
        .to_string();
    assert!(message.contains("checksum"), "{message}");
    std::fs::write(&file, &flipped).unwrap();
    let third = cached_matcher(Arc::clone(&set), params, Some(&dir)).unwrap();
    assert_eq!(third.shapeme_index(), Some(learned));
    assert_eq!(std::fs::read(&file).unwrap(), bytes);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_cache_is_written_once_then_loaded_and_rebuilt_when_it_cannot_be_trusted() {
    let dir = temp_dir("cache");
    let params = small_params();
    let (first, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    let file = dir.join(cache_file_name(&params));
    assert_eq!(status, CacheStatus::Built(file.clone()));
    assert!(file.is_file() && sidecar_path(&file).is_file());
    let (second, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    assert_eq!(status, CacheStatus::Loaded(file.clone()));
    assert_eq!(first.to_bytes(), second.to_bytes());

    // Other parameters, another file; the file name carries the format version.
    let other = BuildParams {
        target: 23,
        ..params.clone()
    };
    let name = cache_file_name(&other);
    assert_ne!(name, cache_file_name(&params));
    assert!(name.contains("-v2-"), "{name}");
    let variant = |edit: fn(&mut TrainingOptions)| {
        let mut p = params.clone();
        edit(&mut p.training);
        cache_file_name(&p)
    };
    assert_ne!(variant(|t| t.mirror = false), cache_file_name(&params));
    assert_ne!(variant(|t| t.include_cmu = true), cache_file_name(&params));
    assert_ne!(variant(|t| t.sampled = 5), cache_file_name(&params));

    // A valid set under the name whose provenance names another key: rebuilt, with the reason.
    let (stranger, stranger_provenance) = build_exemplar_set(&other, &Silent).unwrap();
    save_exemplar_set(&stranger, &stranger_provenance, &file, true).unwrap();
    let (rebuilt, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    match &status {
        CacheStatus::Rebuilt { path, reason } => {
            assert_eq!(path, &file);
            assert!(reason.contains("key"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(rebuilt.to_bytes(), first.to_bytes());
    // A file whose bytes are not the ones its provenance names: rebuilt.
    let mut bytes = std::fs::read(&file).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&file, &bytes).unwrap();
    let (_, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    assert!(
        matches!(&status, CacheStatus::Rebuilt { reason, .. } if reason.contains("digest")),
        "{status:?}"
    );
    // A file without its sidecar, and garbage: rebuilt.
    std::fs::remove_file(sidecar_path(&file)).unwrap();
    let (_, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    assert!(matches!(status, CacheStatus::Rebuilt { .. }), "{status:?}");
    std::fs::write(&file, b"ECPFEXM\0garbage").unwrap();
    let (again, status) = cached_exemplar_set(&dir, &params, &Silent).unwrap();
    assert!(matches!(status, CacheStatus::Rebuilt { .. }), "{status:?}");
    assert_eq!(again.to_bytes(), first.to_bytes());

    // A cache that cannot be written: built in memory.
    let blocked = dir.join("not-a-folder");
    std::fs::write(&blocked, b"").unwrap();
    let (set, status) = cached_exemplar_set(&blocked.join("cache"), &params, &Silent).unwrap();
    assert!(
        matches!(status, CacheStatus::BuiltUncached(_)),
        "{status:?}"
    );
    assert_eq!(set.to_bytes(), first.to_bytes());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn info_text_summarises_the_set() {
    let (set, provenance) = small_set();
    let text = info_text(set, Some(provenance));
    for needle in [
        "exemplars: 24",
        "points per exemplar: min 100",
        "heading",
        "walk seed 101:",
        "walk seed 101 mirrored:",
        "provenance:",
        "\"candidates\": 192",
        "\"builder_version\"",
    ] {
        assert!(text.contains(needle), "{needle} missing from\n{text}");
    }
    assert!(!text.contains("warning"), "{text}");
    let bare = info_text(set, None);
    assert!(!bare.contains("provenance"), "{bare}");
}

/// The default set builds in seconds, keeps its 3 600 exemplars and covers held-out poses
/// of the training takes within a few centimetres.
#[test]
fn the_default_set_builds_in_seconds_with_3600_exemplars() {
    let start = std::time::Instant::now();
    let (set, provenance) = build_exemplar_set(&BuildParams::default(), &Silent).unwrap();
    eprintln!("built in {:.1?}", start.elapsed());
    eprintln!("{}", info_text(&set, Some(&provenance)));
    assert_eq!(set.len() + provenance.rejected, 3600);
    assert!(provenance.rejected < 36, "{}", provenance.rejected);
    let held = provenance.holdout_mean_offset_mm.unwrap();
    assert!(held < 60.0, "{held} mm");
}
