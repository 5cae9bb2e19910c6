//! End-to-end costs on rendered walking frames: the per-frame exemplar estimate (features,
//! shapeme ranking, representative-shape-context pruning, Kuhn–Munkres matching, transfer,
//! lifting and IK) against exemplar sets of 100 to 5 000, and one full EC-PF step (edge map,
//! exemplar estimate, particles) for 100 to 10 000 particles and image sizes from 320×240 to
//! 1280×960; and a whole `ecpf run --input DIR --out OUT` pass over a folder take (decoding,
//! silhouettes from the background model, features, filter and the results files).
//!
//! Lives in ecpf-cli's bench targets because it needs the built-in exemplar set and takes.
//! Sets larger than the built-in 400 are the built-in exemplars repeated with their points
//! moved by up to ±1 px (a different copy each time): realistic descriptors for timing only.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ecpf::FrameSource;
use ecpf::run::{RunOptions, run_tracker};
use ecpf::sequence::{FrameFormat, Sequence, WriteOptions, write_sequence};
use ecpf_cli::output::{ResultsWriter, RunDescription};
use ecpf_core::rng::splitmix64;
use ecpf_core::{BodyModel, BodyState, Camera, FilterConfig, Intrinsics, Pt3, Real};
use ecpf_vision::{
    DEFAULT_SEGMENT_COLORS, Exemplar, ExemplarMatcher, ExemplarSet, FeatureParams, MatchParams,
    PoseEstimator, Rasterizer, RenderBuffers, Tracker, TrackerConfig, ViewInput, luma_into,
};
use image::{DynamicImage, GrayImage, Rgb, RgbImage};

/// Frames of the walk rendered by a `width × height` camera 4.5 m away (the focal length scaled
/// with the width), gray and silhouette.
fn frames(
    model: &BodyModel,
    (width, height): (u32, u32),
    count: usize,
) -> (Camera, Vec<(GrayImage, GrayImage)>) {
    let take = ecpf::synth::builtin("walk", 1).unwrap();
    let f = 580.0 * Real::from(width) / 640.0;
    let k = Intrinsics {
        fx: f,
        fy: f,
        cx: (Real::from(width) - 1.0) / 2.0,
        cy: (Real::from(height) - 1.0) / 2.0,
    };
    let states: Vec<BodyState> = take
        .states()
        .iter()
        .step_by(3)
        .take(count)
        .copied()
        .collect();
    let middle = states[states.len() / 2];
    let target = Pt3::new(middle[0], middle[1], 0.9);
    let camera = Camera::look_at(
        "bench",
        width,
        height,
        k,
        Pt3::new(target.x, target.y - 4.5, 1.3),
        target,
    )
    .unwrap();
    let raster = Rasterizer::new(camera.clone());
    let background = RgbImage::from_fn(width, height, |x, y| {
        let v = 90 + ((x * 7 + y * 13) % 53) as u8;
        Rgb([v, v, v])
    });
    let mut buffers = RenderBuffers::new(width, height);
    let out = states
        .iter()
        .map(|s| {
            raster.render_body_into(model, s, &mut buffers).unwrap();
            let mut rgb = RgbImage::new(width, height);
            raster
                .shade_into(&buffers, &background, &DEFAULT_SEGMENT_COLORS, &mut rgb)
                .unwrap();
            let mut gray = GrayImage::new(1, 1);
            luma_into(&DynamicImage::ImageRgb8(rgb), &mut gray);
            (gray, buffers.mask.clone())
        })
        .collect();
    (camera, out)
}

/// The built-in exemplars, repeated with jittered points up to `count`.
fn exemplar_set(base: &ExemplarSet, count: usize) -> ExemplarSet {
    let all = base.exemplars();
    let exemplars: Vec<Exemplar> = (0..count)
        .map(|i| {
            let mut e = all[i % all.len()].clone();
            let copy = (i / all.len()) as u64;
            if copy > 0 {
                for (j, p) in e.points.iter_mut().enumerate() {
                    let h = splitmix64(copy << 32 | j as u64);
                    p.x_px += ((h & 0xffff) as f32 / 65535.0 - 0.5) * 2.0;
                    p.y_px += (((h >> 16) & 0xffff) as f32 / 65535.0 - 0.5) * 2.0;
                }
            }
            e
        })
        .collect();
    ExemplarSet::new(*base.params(), exemplars).unwrap()
}

/// The default exemplar set, as `ecpf run` uses it (built in seconds).
fn default_set() -> ExemplarSet {
    ecpf::exemplars::build_exemplar_set(&ecpf::exemplars::BuildParams::default(), &ecpf::Silent)
        .unwrap()
        .0
}

fn bench_exemplar_estimate(c: &mut Criterion) {
    let base = default_set();
    let model = BodyModel::default();
    let (camera, frames) = frames(&model, (644, 484), 16);
    let mut g = c.benchmark_group("exemplar_estimate");
    g.sample_size(20);
    let run = |g: &mut criterion::BenchmarkGroup<'_, _>,
               id: BenchmarkId,
               set: ExemplarSet,
               params: MatchParams| {
        let matcher = ExemplarMatcher::new(set, params).unwrap();
        let mut estimator = PoseEstimator::new(matcher, model.clone(), FeatureParams::default());
        let fallback = BodyState::zeros();
        let mut k = 0;
        g.bench_function(id, |b| {
            b.iter(|| {
                let (gray, mask) = &frames[k % frames.len()];
                k += 1;
                black_box(
                    estimator
                        .estimate(gray, Some(mask), &camera, &fallback, Some(&fallback.into()))
                        .unwrap(),
                )
            })
        });
    };
    for count in [100usize, 400, 1000, 5000] {
        g.throughput(Throughput::Elements(count as u64));
        let set = exemplar_set(&base, count);
        run(
            &mut g,
            BenchmarkId::new("exemplars", count),
            set,
            MatchParams::default(),
        );
    }
    // The same without the shapeme stage: every exemplar ranked by representative shape
    // contexts.
    for count in [400usize, 5000] {
        g.throughput(Throughput::Elements(count as u64));
        let set = exemplar_set(&base, count);
        let exact = MatchParams {
            prefilter: 0,
            ..MatchParams::default()
        };
        run(
            &mut g,
            BenchmarkId::new("exemplars_no_shapemes", count),
            set,
            exact,
        );
    }
    g.finish();
}

fn bench_ecpf_step(c: &mut Criterion) {
    let base = default_set();
    let model = BodyModel::default();
    let mut g = c.benchmark_group("ecpf_step");
    g.sample_size(10);
    let run = |g: &mut criterion::BenchmarkGroup<'_, _>,
               id: BenchmarkId,
               size: (u32, u32),
               particles: usize| {
        let (camera, frames) = frames(&model, size, 16);
        let config = TrackerConfig {
            particles: FilterConfig {
                particles,
                ..TrackerConfig::default().particles
            },
            ..TrackerConfig::default()
        };
        let matcher = ExemplarMatcher::new(base.clone(), MatchParams::default()).unwrap();
        let mut tracker = Tracker::new(config, model.clone(), vec![camera], Some(matcher)).unwrap();
        let mut k = 0;
        g.bench_function(id, |b| {
            b.iter(|| {
                let (gray, mask) = &frames[k % frames.len()];
                k += 1;
                let views = [ViewInput {
                    gray,
                    mask: Some(mask),
                }];
                black_box(tracker.step(&views).unwrap())
            })
        });
    };
    for particles in [100usize, 500, 2000, 10_000] {
        g.throughput(Throughput::Elements(particles as u64));
        run(
            &mut g,
            BenchmarkId::new("particles", particles),
            (644, 484),
            particles,
        );
    }
    for (w, h) in [(320u32, 240u32), (1280, 960)] {
        g.throughput(Throughput::Elements(u64::from(w) * u64::from(h)));
        let id = BenchmarkId::new("image_500_particles", format!("{w}x{h}"));
        run(&mut g, id, (w, h), 500);
    }
    g.finish();
}

/// A whole `ecpf run --input DIR --out OUT` pass as the command runs it, with the default
/// settings and set: 30 frames of the built-in walk written as a folder of JPEG frames without
/// masks (so the silhouettes come from the background model learned on the take), decoded,
/// tracked by EC-PF on camera 0 and written by the results sink (CSV, BVH, summary, plot).
fn bench_folder_pass(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("ecpf-bench-pass-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let take_dir = dir.join("take");
    let mut take = ecpf::synth::builtin("walk", 1).unwrap().with_masks(false);
    let frames: Vec<i64> = (1..=30).collect();
    let options = WriteOptions {
        force: true,
        frame_format: FrameFormat::Jpeg { quality: 90 },
    };
    write_sequence(&mut take, &frames, &take_dir, &options).unwrap();
    let set = Arc::new(default_set());
    let mut g = c.benchmark_group("folder_pass");
    g.sample_size(10);
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("walk_30_jpeg_frames_no_masks", |b| {
        b.iter(|| {
            let mut source = Sequence::open(&take_dir).unwrap();
            let info = source.info().clone();
            let config = TrackerConfig::default();
            let matcher = ExemplarMatcher::new(Arc::clone(&set), MatchParams::default()).unwrap();
            let model = BodyModel::new(info.body).unwrap();
            let description = RunDescription {
                filter: "ecpf".into(),
                sequence: info.name.clone(),
                cameras: vec![0],
                particles: config.particles.particles,
                layers: 1,
                seed: config.particles.seed,
                init: "auto".into(),
                oracle: None,
                keypoints_file: None,
                body: "sequence".into(),
            };
            let cameras = vec![info.cameras[0].clone()];
            let mut tracker = Tracker::new(config, model.clone(), cameras, Some(matcher)).unwrap();
            let out = dir.join("out");
            let mut sink =
                ResultsWriter::create(&out, true, description, &info, model, false).unwrap();
            let summary = run_tracker(
                &mut source,
                &frames,
                &[0],
                &mut tracker,
                &mut sink,
                &RunOptions::default(),
            )
            .unwrap();
            black_box(summary.estimated)
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(
    benches,
    bench_exemplar_estimate,
    bench_ecpf_step,
    bench_folder_pass
);
criterion_main!(benches);
