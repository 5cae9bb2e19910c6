//! Benchmarks of the filter machinery and the per-particle work: forward kinematics plus
//! projection, the §4.3 likelihood per particle, resampling, one PF step and one APF frame.
//!
//! Lives in ecpf-vision's bench targets so that ecpf-core's dev-dependencies stay small.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{BenchmarkId, Criterion, Throughput, black_box, criterion_group, criterion_main};
use ecpf_core::rng::stream_rng;
use ecpf_core::{
    AnnealedParticleFilter, AnnealingConfig, BodyModel, BodyState, Camera, FilterConfig,
    Intrinsics, Likelihood, ParticleFilter, Pt3, RandomWalk, Real, StateVector, dof,
    systematic_into,
};
use ecpf_vision::{
    DEFAULT_SEGMENT_COLORS, EdgeMap, EdgeMapParams, EdgeScratch, ImageLikelihood, LikelihoodParams,
    Rasterizer, RenderBuffers, ViewObservation, edge_map_into,
};
use image::{Rgb, RgbImage};
use rand::Rng;

fn pose() -> BodyState {
    let mut s = BodyState::zeros();
    s[dof::ROOT_Z] = 0.9;
    s[dof::ROOT_YAW] = 0.4;
    s[dof::L_HIP_FLEX] = 0.35;
    s[dof::R_HIP_FLEX] = -0.25;
    s[dof::R_KNEE_FLEX] = 0.6;
    s[dof::R_ELBOW_FLEX] = 0.8;
    s
}

/// Four cameras at 90° steps around the subject, 640×480, 4 m away.
fn rig(count: usize) -> Vec<Camera> {
    let k = Intrinsics {
        fx: 580.0,
        fy: 580.0,
        cx: 319.5,
        cy: 239.5,
    };
    (0..count)
        .map(|i| {
            let a = i as Real * std::f64::consts::FRAC_PI_2;
            let eye = Pt3::new(4.0 * a.sin(), -4.0 * a.cos(), 1.3);
            Camera::look_at(
                format!("cam{}", i + 1),
                640,
                480,
                k,
                eye,
                Pt3::new(0.0, 0.0, 0.9),
            )
            .unwrap()
        })
        .collect()
}

fn view(model: &BodyModel, camera: &Camera, state: &BodyState) -> ViewObservation {
    let (w, h) = (camera.width_px(), camera.height_px());
    let raster = Rasterizer::new(camera.clone());
    let mut buf = RenderBuffers::new(w, h);
    raster.render_body_into(model, state, &mut buf).unwrap();
    let bg = RgbImage::from_fn(w, h, |x, y| {
        let v = 100 + ((x * 7 + y * 13) % 41) as u8;
        Rgb([v, v, v])
    });
    let mut rgb = RgbImage::new(w, h);
    raster
        .shade_into(&buf, &bg, &DEFAULT_SEGMENT_COLORS, &mut rgb)
        .unwrap();
    let gray = image::DynamicImage::ImageRgb8(rgb).to_luma8();
    let mut edges = EdgeMap::new(w as usize, h as usize);
    edge_map_into(
        &gray,
        &EdgeMapParams::default(),
        &mut EdgeScratch::new(),
        &mut edges,
    )
    .unwrap();
    ViewObservation::new(edges, Some(buf.mask), 4).unwrap()
}

fn diffusion() -> StateVector<25> {
    StateVector::<25>::from_fn(|i, _| if i < 3 { 0.02 } else { 0.05 })
}

fn bench_kinematics(c: &mut Criterion) {
    let model = BodyModel::default();
    let cam = &rig(1)[0];
    let s = pose();
    let mut g = c.benchmark_group("kinematics");
    g.throughput(Throughput::Elements(1));
    g.bench_function("forward_kinematics", |b| {
        b.iter(|| model.forward_kinematics(black_box(&s)))
    });
    g.bench_function("fk_and_project_15_joints", |b| {
        b.iter(|| {
            let j = model.forward_kinematics(black_box(&s)).joints_in_world;
            j.map(|p| cam.project(&p))
        })
    });
    g.finish();
}

fn bench_resampling(c: &mut Criterion) {
    // Peer: the `particles` library (numba) systematic resampling of N = 1e5 in about 1.1 ms on
    // this machine class.
    let mut g = c.benchmark_group("systematic_resampling");
    for n in [1_000usize, 10_000, 100_000] {
        let mut rng = stream_rng(1, 0, 0);
        let mut w: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let total: f64 = w.iter().sum();
        w.iter_mut().for_each(|x| *x /= total);
        let mut out = vec![0usize; n];
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| systematic_into(black_box(&w), 0.5, &mut out).unwrap())
        });
    }
    g.finish();
}

fn bench_likelihood(c: &mut Criterion) {
    // Peer: PARSEC bodytrack, about 16 µs per 4-camera likelihood evaluation (C++, serial).
    let model = BodyModel::default();
    let truth = pose();
    let mut g = c.benchmark_group("likelihood_per_particle");
    for cameras in 1usize..=4 {
        let cams = rig(cameras);
        let views: Vec<_> = cams.iter().map(|c| view(&model, c, &truth)).collect();
        let lik = ImageLikelihood::new(model.clone(), cams, LikelihoodParams::default()).unwrap();
        let mut x = truth;
        x[0] += 0.03;
        g.throughput(Throughput::Elements(1));
        g.bench_with_input(BenchmarkId::new("cameras", cameras), &cameras, |b, _| {
            let mut scratch = Default::default();
            b.iter(|| lik.log_likelihood(black_box(&x), &views, &mut scratch))
        });
    }
    g.finish();
}

fn bench_filters(c: &mut Criterion) {
    let model = BodyModel::default();
    let truth = pose();
    let mut g = c.benchmark_group("filter_step");
    g.sample_size(10);
    {
        let cams = rig(1);
        let views: Vec<_> = cams.iter().map(|c| view(&model, c, &truth)).collect();
        let lik = ImageLikelihood::new(model.clone(), cams, LikelihoodParams::default()).unwrap();
        for n in [100usize, 500, 2000, 10_000] {
            let config = FilterConfig {
                particles: n,
                seed: 1,
                ..FilterConfig::default()
            };
            let mut pf =
                ParticleFilter::around(config, model.state_space().clone(), &truth, &diffusion())
                    .unwrap();
            let walk = RandomWalk { sigma: diffusion() };
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new("pf_1cam_particles", n), &n, |b, _| {
                b.iter(|| pf.step(&walk, &lik, &views[..]))
            });
        }
    }
    // Peer: PARSEC bodytrack, 4 cameras 640×480, 4000 particles × 5 layers: 360–370 ms per
    // frame on this machine class (target ≤ 37 ms). Also 1 to 3 cameras, for the scaling.
    for cameras in 1usize..=4 {
        let cams = rig(cameras);
        let views: Vec<_> = cams.iter().map(|c| view(&model, c, &truth)).collect();
        let lik = ImageLikelihood::new(model.clone(), cams, LikelihoodParams::default()).unwrap();
        let config = FilterConfig {
            particles: 4000,
            seed: 1,
            ..FilterConfig::default()
        };
        let mut apf = AnnealedParticleFilter::around(
            config,
            AnnealingConfig::default(),
            model.state_space().clone(),
            diffusion(),
            &truth,
            &diffusion(),
        )
        .unwrap();
        g.throughput(Throughput::Elements(4000 * 5));
        g.bench_function(BenchmarkId::new("apf_4000x5_cameras", cameras), |b| {
            b.iter(|| apf.step(&lik, &views[..]))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_kinematics,
    bench_resampling,
    bench_likelihood,
    bench_filters
);
criterion_main!(benches);
