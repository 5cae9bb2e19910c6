//! Exemplar sets: deterministic builds, training kept apart from evaluation, k-medoids pruning,
//! files and the cache.

use std::path::PathBuf;

use ecpf::Error;
use ecpf::exemplars::{
    BuildParams, CMU_EVALUATION_FILE, CacheStatus, TrainingTake, anchored_shape_distance,
    build_exemplar_set, cache_file_name, cached_exemplar_set_in, cached_exemplar_set_with_status,
    info_text, load_exemplar_set, load_provenance, save_exemplar_set, sidecar_path, training_poses,
};
use ecpf::gait::Motion;
use ecpf::synth::{self, EVALUATION_SEEDS};
use ecpf_core::{BodyModel, BodyState, dof};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;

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
    // Again, on one thread: the parallel render and distance matrix do not change the result.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (again, provenance_again) = pool
        .install(|| build_exemplar_set(&small_params()))
        .unwrap();
    assert_eq!(set.to_bytes(), again.to_bytes());
    assert_eq!(provenance, &provenance_again);
    assert_eq!(provenance.kept, 24);
    assert_eq!(provenance.candidates + provenance.rejected, 192);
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
    let bad = BuildParams {
        motions: vec![TrainingTake {
            motion: Motion::Walk,
            seed: EVALUATION_SEEDS[0],
        }],
        ..small_params()
    };
    assert!(matches!(
        build_exemplar_set(&bad),
        Err(Error::Argument {
            name: "training seed",
            ..
        })
    ));

    let poses = training_poses(&BuildParams::default()).unwrap();
    assert!(poses.len() >= 96, "{}", poses.len());
    let stem = CMU_EVALUATION_FILE.trim_end_matches(".bvh");
    for p in &poses {
        assert!(
            p.seed.is_none_or(|s| !EVALUATION_SEEDS.contains(&s)),
            "{}",
            p.take
        );
        assert!(!p.take.contains(stem), "{}", p.take);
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
        for p in &poses {
            for e in take.states() {
                let d = pose_distance_mm(model, &p.state, e);
                if d < closest.0 {
                    closest = (d, format!("{} frame {} vs walk seed {s}", p.take, p.frame));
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
fn k_medoids_keeps_target_distinct_exemplars_that_cover_the_candidates() {
    let (set, provenance) = small_set();
    assert_eq!(set.len(), 24);
    let ex = set.exemplars();
    for (i, a) in ex.iter().enumerate() {
        for b in &ex[i + 1..] {
            assert_ne!(a.source, b.source);
            assert_ne!(a.points, b.points, "{} and {}", a.source, b.source);
        }
    }
    let km = &provenance.kmedoids;
    assert!(km.mean_distance <= km.initial_mean_distance, "{km:?}");
    assert!(km.passes >= 1);

    // The medoids cover the candidates better than random subsets of the same size.
    let all = build_exemplar_set(&BuildParams {
        target: 1000,
        holdout: 0,
        ..small_params()
    })
    .unwrap()
    .0;
    let candidates = all.exemplars();
    assert_eq!(candidates.len(), 192);
    let objective = |kept: &[&ecpf_vision::Exemplar]| {
        candidates
            .iter()
            .map(|c| {
                kept.iter()
                    .map(|k| anchored_shape_distance(&c.points, &k.points))
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / candidates.len() as f64
    };
    let medoids: Vec<_> = ex.iter().collect();
    let ours = objective(&medoids);
    assert!((ours - km.mean_distance).abs() < 1e-6, "{ours} vs {km:?}");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..5 {
        let subset: Vec<_> = sample(&mut rng, candidates.len(), 24)
            .into_iter()
            .map(|i| &candidates[i])
            .collect();
        let random = objective(&subset);
        assert!(ours < random, "medoids {ours} vs random {random}");
    }

    // Held-out renders are nearly as close to a medoid as to the nearest candidate, and much
    // closer than to a typical exemplar.
    let c = provenance.coverage.as_ref().unwrap();
    assert_eq!(c.holdout, 6);
    for s in [&c.anchored, &c.shortlist] {
        assert!(s.mean_to_candidate <= s.mean_to_medoid + 1e-12, "{s:?}");
        assert!(s.mean_to_medoid < 2.5 * s.mean_to_candidate, "{s:?}");
        assert!(s.mean_to_medoid < 0.75 * s.typical, "{s:?}");
    }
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

#[test]
fn the_cache_is_written_once_then_loaded() {
    let dir = temp_dir("cache");
    let params = small_params();
    let (first, status) =
        cached_exemplar_set_with_status(&dir, &params, &ecpf::progress::Silent).unwrap();
    let file = dir.join(cache_file_name(&params).unwrap());
    assert_eq!(status, CacheStatus::Built(file.clone()));
    assert!(file.is_file() && sidecar_path(&file).is_file());
    let (second, status) =
        cached_exemplar_set_with_status(&dir, &params, &ecpf::progress::Silent).unwrap();
    assert_eq!(status, CacheStatus::Loaded(file.clone()));
    assert_eq!(first.to_bytes(), second.to_bytes());
    assert_eq!(
        cached_exemplar_set_in(&dir, &params).unwrap().to_bytes(),
        first.to_bytes()
    );

    // Other parameters, another file; the file name carries the format version.
    let other = BuildParams {
        target: 23,
        ..params.clone()
    };
    let name = cache_file_name(&other).unwrap();
    assert_ne!(name, cache_file_name(&params).unwrap());
    assert!(name.contains("-v1-"), "{name}");
    let unmirrored = BuildParams {
        mirror: false,
        ..params.clone()
    };
    assert_ne!(
        cache_file_name(&unmirrored).unwrap(),
        cache_file_name(&params).unwrap()
    );

    // A corrupted cache file is rebuilt.
    std::fs::write(&file, b"ECPFEXM\0garbage").unwrap();
    let (rebuilt, status) =
        cached_exemplar_set_with_status(&dir, &params, &ecpf::progress::Silent).unwrap();
    assert_eq!(status, CacheStatus::Built(file.clone()));
    assert_eq!(rebuilt.to_bytes(), first.to_bytes());

    // A cache that cannot be written: built in memory.
    let blocked = dir.join("not-a-folder");
    std::fs::write(&blocked, b"").unwrap();
    let (set, status) =
        cached_exemplar_set_with_status(&blocked.join("cache"), &params, &ecpf::progress::Silent)
            .unwrap();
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
    ] {
        assert!(text.contains(needle), "{needle} missing from\n{text}");
    }
    assert!(!text.contains("warning"), "{text}");
    let bare = info_text(set, None);
    assert!(!bare.contains("provenance"), "{bare}");
}

/// The default set (about 7 minutes in release): 3 600 medoids of every heading, with coverage.
/// Run with `--ignored`; prints the build time and the provenance.
#[test]
#[ignore = "builds the default set (about 7 minutes in release)"]
fn the_default_set_builds_with_3600_exemplars() {
    let start = std::time::Instant::now();
    let (set, provenance) = build_exemplar_set(&BuildParams::default()).unwrap();
    eprintln!("built in {:.1?}", start.elapsed());
    eprintln!("{}", info_text(&set, Some(&provenance)));
    assert_eq!(set.len(), 3600);
    let c = provenance.coverage.as_ref().unwrap();
    assert!(
        c.anchored.mean_to_medoid < 0.75 * c.anchored.typical,
        "{c:?}"
    );
}
