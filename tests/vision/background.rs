//! Background subtraction: Gaussian-mixture model, classification, clean-up, precomputed masks.

use ecpf_vision::{
    BackgroundFrame, BackgroundModel, BackgroundParams, CleanupParams, CleanupScratch, VisionError,
    clean_mask_into, mask_foreground_fraction, mask_from_precomputed_into,
};
use image::{DynamicImage, GrayImage, Luma, RgbImage};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

const W: u32 = 160;
const H: u32 = 120;
const NOISE_SIGMA: f32 = 3.0;

/// Standard normal sample (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f32 = rng.random::<f32>().max(1e-7);
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
}

fn noisy(v: f32, rng: &mut ChaCha8Rng) -> u8 {
    (v + NOISE_SIGMA * normal(rng)).round().clamp(0.0, 255.0) as u8
}

/// A static textured scene: independent per-pixel (and per-channel) levels in 40..=200.
fn texture(channels: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..(W * H) as usize * channels)
        .map(|_| rng.random_range(40..=200) as f32)
        .collect()
}

/// A noisy frame of the scene, with an optional `person` rectangle `(x, y, w, h, level)`.
fn render(
    scene: &[f32],
    channels: usize,
    person: Option<(u32, u32, u32, u32, f32)>,
    rng: &mut ChaCha8Rng,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(scene.len());
    for y in 0..H {
        for x in 0..W {
            let inside = person
                .map(|(px, py, pw, ph, _)| x >= px && x < px + pw && y >= py && y < py + ph)
                .unwrap_or(false);
            for c in 0..channels {
                let base = if inside {
                    person.map(|p| p.4).unwrap_or(0.0)
                } else {
                    scene[(y * W + x) as usize * channels + c]
                };
                out.push(noisy(base, rng));
            }
        }
    }
    out
}

fn frame(data: &[u8], channels: usize) -> BackgroundFrame<'_> {
    BackgroundFrame::new(data, W, H, channels).unwrap()
}

fn precision_recall(mask: &GrayImage, rect: (u32, u32, u32, u32)) -> (f64, f64) {
    let (rx, ry, rw, rh) = rect;
    let (mut tp, mut fp) = (0usize, 0usize);
    for (x, y, p) in mask.enumerate_pixels() {
        if p[0] > 0 {
            if x >= rx && x < rx + rw && y >= ry && y < ry + rh {
                tp += 1;
            } else {
                fp += 1;
            }
        }
    }
    let area = (rw * rh) as f64;
    let precision = if tp + fp == 0 {
        0.0
    } else {
        tp as f64 / (tp + fp) as f64
    };
    (precision, tp as f64 / area)
}

fn synthetic_case(channels: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let scene = texture(channels, &mut rng);
    let mut model = BackgroundModel::new(W, H, channels, BackgroundParams::default()).unwrap();
    let frames: Vec<Vec<u8>> = (0..30)
        .map(|_| render(&scene, channels, None, &mut rng))
        .collect();
    let used = model
        .learn_from_frames(frames.iter().map(|f| frame(f, channels)))
        .unwrap();
    assert_eq!(used, 30);
    assert_eq!(model.frames_seen(), 30);

    let mut raw = GrayImage::new(W, H);
    let mut clean = GrayImage::new(W, H);
    let mut scratch = CleanupScratch::new();
    let cleanup = CleanupParams::default();

    // A pure background frame.
    let bg = render(&scene, channels, None, &mut rng);
    model.classify_into(frame(&bg, channels), &mut raw).unwrap();
    clean_mask_into(&raw, &cleanup, &mut scratch, &mut clean).unwrap();
    let (raw_fg, clean_fg) = (
        mask_foreground_fraction(&raw),
        mask_foreground_fraction(&clean),
    );
    println!("C={channels}: background frame: raw fg {raw_fg:.4}, cleaned fg {clean_fg:.4}");
    // The raw per-pixel test at P_fg = 0.5 has a Gaussian tail (~2.7 σ for gray); clean-up
    // removes the isolated false positives.
    assert!(raw_fg < 0.01, "raw foreground on background {raw_fg}");
    assert!(
        clean_fg < 0.005,
        "cleaned foreground on background {clean_fg}"
    );

    // A moving bright then dark "person"; classify and keep learning at α (streaming use).
    for t in 0..8u32 {
        let level = if t % 2 == 0 { 240.0 } else { 12.0 };
        let rect = (10 + 16 * t, 30 + 3 * t, 22, 50);
        let img = render(
            &scene,
            channels,
            Some((rect.0, rect.1, rect.2, rect.3, level)),
            &mut rng,
        );
        model
            .classify_and_update_into(frame(&img, channels), &mut raw)
            .unwrap();
        clean_mask_into(&raw, &cleanup, &mut scratch, &mut clean).unwrap();
        let (p, r) = precision_recall(&clean, rect);
        let (pr, rr) = precision_recall(&raw, rect);
        println!(
            "C={channels} t={t} level={level}: raw P {pr:.4} R {rr:.4}; cleaned P {p:.4} R {r:.4}"
        );
        assert!(p >= 0.95 && r >= 0.95, "t={t}: precision {p}, recall {r}");
    }
}

#[test]
fn synthetic_gray_rectangle_person() {
    synthetic_case(1, 11);
}

#[test]
fn synthetic_rgb_rectangle_person() {
    synthetic_case(3, 12);
}

/// A region flickering between two levels is background for K = 3 (the point of a mixture),
/// and mostly foreground for a single Gaussian.
#[test]
fn bimodal_flicker_is_background_with_mixture() {
    let region = |x: u32, y: u32| (40..100).contains(&x) && (30..90).contains(&y);
    let run = |k: usize| -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let scene = texture(1, &mut rng);
        let params = BackgroundParams {
            components: k,
            ..BackgroundParams::default()
        };
        let mut model = BackgroundModel::new(W, H, 1, params).unwrap();
        let make = |rng: &mut ChaCha8Rng| -> Vec<u8> {
            let high = rng.random::<bool>();
            let mut f = render(&scene, 1, None, rng);
            for y in 0..H {
                for x in 0..W {
                    if region(x, y) {
                        let v = if high { 180.0 } else { 60.0 };
                        f[(y * W + x) as usize] = noisy(v, rng);
                    }
                }
            }
            f
        };
        let frames: Vec<Vec<u8>> = (0..60).map(|_| make(&mut rng)).collect();
        model
            .learn_from_frames(frames.iter().map(|f| frame(f, 1)))
            .unwrap();
        assert_eq!(model.background_components(70, 60).unwrap(), k.min(2));
        let mut mask = GrayImage::new(W, H);
        let mut clean = GrayImage::new(W, H);
        let mut scratch = CleanupScratch::new();
        let (mut fg, mut fg_clean, mut n) = (0usize, 0usize, 0usize);
        for _ in 0..10 {
            let f = make(&mut rng);
            model.classify_into(frame(&f, 1), &mut mask).unwrap();
            clean_mask_into(&mask, &CleanupParams::default(), &mut scratch, &mut clean).unwrap();
            for ((x, y, p), q) in mask.enumerate_pixels().zip(clean.iter()) {
                if region(x, y) {
                    n += 1;
                    fg += usize::from(p[0] > 0);
                    fg_clean += usize::from(*q > 0);
                }
            }
        }
        (fg as f64 / n as f64, fg_clean as f64 / n as f64)
    };
    let ((fg3, clean3), (fg1, clean1)) = (run(3), run(1));
    println!(
        "flicker region foreground: K=3 raw {fg3:.4} cleaned {clean3:.4}; \
         K=1 raw {fg1:.4} cleaned {clean1:.4}"
    );
    // Each mode has weight ~0.5, so p(x|bg) is halved and the raw tail is ~2.4 σ (~1.7 %).
    assert!(fg3 < 0.03, "K=3 flicker foreground {fg3}");
    assert!(
        clean3 < 0.005,
        "K=3 flicker foreground after clean-up {clean3}"
    );
    assert!(
        fg1 > 0.3 && clean1 > 0.3,
        "K=1 flicker foreground {fg1}, {clean1}"
    );
}

#[test]
fn classify_and_update_matches_classify_then_update() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let scene = texture(3, &mut rng);
    let params = BackgroundParams::default();
    let mut a = BackgroundModel::new(W, H, 3, params).unwrap();
    let frames: Vec<Vec<u8>> = (0..5).map(|_| render(&scene, 3, None, &mut rng)).collect();
    a.learn_from_frames(frames.iter().map(|f| frame(f, 3)))
        .unwrap();
    let mut b = a.clone();
    let img = render(&scene, 3, Some((30, 30, 20, 40, 250.0)), &mut rng);
    let (mut ma, mut mb) = (GrayImage::new(W, H), GrayImage::new(W, H));
    a.classify_into(frame(&img, 3), &mut ma).unwrap();
    a.update(frame(&img, 3)).unwrap();
    b.classify_and_update_into(frame(&img, 3), &mut mb).unwrap();
    assert_eq!(ma, mb);
    let next = render(&scene, 3, None, &mut rng);
    a.classify_into(frame(&next, 3), &mut ma).unwrap();
    b.classify_into(frame(&next, 3), &mut mb).unwrap();
    assert_eq!(ma, mb);
}

#[test]
fn untrained_model_is_all_foreground_and_reset_forgets() {
    let mut model = BackgroundModel::new(8, 4, 1, BackgroundParams::default()).unwrap();
    let data = [100u8; 32];
    let f = BackgroundFrame::new(&data, 8, 4, 1).unwrap();
    let mut mask = GrayImage::new(8, 4);
    model.classify_into(f, &mut mask).unwrap();
    assert!(mask.iter().all(|p| *p == 255));
    model.learn_from_frames([f, f, f]).unwrap();
    model.classify_into(f, &mut mask).unwrap();
    assert!(mask.iter().all(|p| *p == 0));
    model.reset();
    assert_eq!(model.frames_seen(), 0);
    model.classify_into(f, &mut mask).unwrap();
    assert!(mask.iter().all(|p| *p == 255));
}

#[test]
fn cleanup_removes_speckle_joins_and_fills() {
    let mut mask = GrayImage::new(80, 60);
    // A 20x30 block with a 4x4 hole, a 1-pixel gap splitting it, and isolated speckle.
    for y in 10..40 {
        for x in 20..40 {
            mask.put_pixel(x, y, Luma([255]));
        }
    }
    for y in 20..24 {
        for x in 28..32 {
            mask.put_pixel(x, y, Luma([0]));
        }
    }
    for x in 20..40 {
        mask.put_pixel(x, 30, Luma([0]));
    }
    for (x, y) in [(5, 5), (70, 50), (60, 10), (61, 10)] {
        mask.put_pixel(x, y, Luma([7]));
    }
    // A separate 6x6 blob below the area threshold.
    for y in 45..51 {
        for x in 60..66 {
            mask.put_pixel(x, y, Luma([255]));
        }
    }
    let mut out = GrayImage::new(80, 60);
    let mut scratch = CleanupScratch::new();
    let params = CleanupParams {
        open_radius_px: 1,
        close_radius_px: 1,
        min_component_area_px: 50,
        max_gap_to_largest: 0.0,
        fill_holes: true,
    };
    clean_mask_into(&mask, &params, &mut scratch, &mut out).unwrap();
    assert!(out.iter().all(|p| *p == 0 || *p == 255));
    assert_eq!(out.get_pixel(5, 5)[0], 0, "speckle");
    assert_eq!(out.get_pixel(60, 10)[0], 0, "speckle pair");
    assert_eq!(out.get_pixel(62, 47)[0], 0, "small blob");
    assert_eq!(out.get_pixel(30, 30)[0], 255, "gap closed");
    assert_eq!(out.get_pixel(29, 21)[0], 255, "hole filled");
    assert_eq!(out.get_pixel(30, 12)[0], 255, "body kept");
    assert_eq!(out.get_pixel(10, 50)[0], 0);
    let fg = out.iter().filter(|p| **p > 0).count();
    assert!((560..=610).contains(&fg), "foreground pixels {fg}");

    // Without filling the hole stays, and a big-enough blob survives.
    let params = CleanupParams {
        fill_holes: false,
        min_component_area_px: 20,
        ..params
    };
    clean_mask_into(&mask, &params, &mut scratch, &mut out).unwrap();
    assert_eq!(out.get_pixel(29, 21)[0], 0, "hole kept");
    assert_eq!(out.get_pixel(62, 47)[0], 255, "blob of 36 px kept");

    // All steps off: a plain binarisation.
    let off = CleanupParams {
        open_radius_px: 0,
        close_radius_px: 0,
        min_component_area_px: 0,
        max_gap_to_largest: 0.0,
        fill_holes: false,
    };
    clean_mask_into(&mask, &off, &mut scratch, &mut out).unwrap();
    assert_eq!(out.get_pixel(5, 5)[0], 255);
}

#[test]
fn components_far_from_the_largest_are_dropped_and_near_ones_kept() {
    // A body 20 x 160 px, a foot split off 7 px under it (beyond what the closing bridges),
    // and a lighting blob 31 px to its side (bigger than the minimum area): the default gap
    // (5 % of the body's height, 8 px) keeps the foot and drops the blob; a gap of 0 keeps
    // both.
    let mut mask = GrayImage::new(120, 190);
    let mut fill = |x0: u32, y0: u32, x1: u32, y1: u32| {
        for y in y0..y1 {
            for x in x0..x1 {
                mask.put_pixel(x, y, Luma([255]));
            }
        }
    };
    fill(20, 10, 40, 170); // body
    fill(22, 176, 34, 184); // foot
    fill(70, 60, 95, 100); // blob
    let mut out = GrayImage::new(120, 190);
    let mut scratch = CleanupScratch::new();
    let params = CleanupParams {
        min_component_area_px: 20,
        ..CleanupParams::default()
    };
    assert_eq!(params.max_gap_to_largest, 0.05);
    clean_mask_into(&mask, &params, &mut scratch, &mut out).unwrap();
    assert_eq!(out.get_pixel(30, 50)[0], 255, "body");
    assert_eq!(out.get_pixel(28, 180)[0], 255, "foot 7 px away");
    assert_eq!(out.get_pixel(80, 80)[0], 0, "blob 31 px away");
    let keep_all = CleanupParams {
        max_gap_to_largest: 0.0,
        ..params
    };
    clean_mask_into(&mask, &keep_all, &mut scratch, &mut out).unwrap();
    assert_eq!(out.get_pixel(80, 80)[0], 255, "gap 0 keeps every component");
    // A gap of 0.2 (32 px) reaches the blob: it is kept whole.
    let wide = CleanupParams {
        max_gap_to_largest: 0.2,
        ..params
    };
    clean_mask_into(&mask, &wide, &mut scratch, &mut out).unwrap();
    assert_eq!(
        out.get_pixel(93, 98)[0],
        255,
        "blob within 32 px, kept whole"
    );
    for bad in [-0.1, f32::NAN, f32::INFINITY] {
        let bad = CleanupParams {
            max_gap_to_largest: bad,
            ..params
        };
        let err = clean_mask_into(&mask, &bad, &mut scratch, &mut out).unwrap_err();
        assert!(err.to_string().contains("max_gap_to_largest"), "{err}");
    }
}

/// A real take shipped under the repository's `data/real/`; it must be there.
fn real_folder(name: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/real")
        .join(name);
    assert!(
        dir.is_dir(),
        "{} is missing from the repository",
        dir.display()
    );
    Some(dir)
}

struct Blob {
    area: usize,
    min: (u32, u32),
    max: (u32, u32),
    centroid: (f64, f64),
}

/// The largest 8-connected foreground component.
fn largest_component(mask: &GrayImage) -> Option<Blob> {
    use imageproc::region_labelling::{Connectivity, connected_components};
    let labels = connected_components(mask, Connectivity::Eight, Luma([0u8]));
    let n = labels.iter().copied().max().unwrap_or(0) as usize;
    if n == 0 {
        return None;
    }
    let mut areas = vec![0usize; n + 1];
    for l in labels.iter() {
        areas[*l as usize] += 1;
    }
    let best = (1..=n).max_by_key(|&l| areas[l])? as u32;
    let mut blob = Blob {
        area: 0,
        min: (u32::MAX, u32::MAX),
        max: (0, 0),
        centroid: (0.0, 0.0),
    };
    for (x, y, l) in labels.enumerate_pixels() {
        if l[0] == best {
            blob.area += 1;
            blob.min = (blob.min.0.min(x), blob.min.1.min(y));
            blob.max = (blob.max.0.max(x), blob.max.1.max(y));
            blob.centroid.0 += f64::from(x);
            blob.centroid.1 += f64::from(y);
        }
    }
    blob.centroid.0 /= blob.area as f64;
    blob.centroid.1 /= blob.area as f64;
    Some(blob)
}

/// sports2d-walk: no background frames, so the model is learned from the sequence itself: one
/// pass of `learn_from_frames` over all 117 frames (warm-up rate 1/(t+1), then α = 0.01). The
/// walker covers any one pixel for a small fraction of the frames, so her component stays
/// below T and she is foreground in every frame.
#[test]
fn real_video_sports2d_walk() {
    let Some(dir) = real_folder("sports2d-walk") else {
        return;
    };
    let frames: Vec<RgbImage> = (1..=117)
        .map(|i| {
            image::open(dir.join(format!("cam1/{i:06}.jpg")))
                .unwrap()
                .to_rgb8()
        })
        .collect();
    let (w, h) = frames[0].dimensions();
    assert_eq!((w, h), (884, 338));
    let mut model = BackgroundModel::new(w, h, 3, BackgroundParams::default()).unwrap();
    model
        .learn_from_frames(frames.iter().map(BackgroundFrame::from_rgb))
        .unwrap();

    let out_dir = std::path::Path::new("/tmp/ecpf-bg");
    std::fs::create_dir_all(out_dir).unwrap();
    let mut raw = GrayImage::new(w, h);
    let mut clean = GrayImage::new(w, h);
    let mut scratch = CleanupScratch::new();
    let cleanup = CleanupParams::default();
    let mut centroids = Vec::new();
    for idx in [30usize, 60, 90] {
        let f = &frames[idx - 1];
        model
            .classify_into(BackgroundFrame::from_rgb(f), &mut raw)
            .unwrap();
        clean_mask_into(&raw, &cleanup, &mut scratch, &mut clean).unwrap();
        let raw_fg = mask_foreground_fraction(&raw);
        let fg = mask_foreground_fraction(&clean);
        let fg_px = clean.iter().filter(|p| **p > 0).count();
        let blob = largest_component(&clean).expect("a foreground component");
        let (bw, bh) = (blob.max.0 - blob.min.0 + 1, blob.max.1 - blob.min.1 + 1);
        println!(
            "frame {idx}: raw fg {raw_fg:.4}, cleaned fg {fg:.4} ({fg_px} px); largest {} px \
             ({:.2} of fg), bbox x {}..{} y {}..{} ({bw}x{bh}), centroid ({:.1}, {:.1})",
            blob.area,
            blob.area as f64 / fg_px as f64,
            blob.min.0,
            blob.max.0,
            blob.min.1,
            blob.max.1,
            blob.centroid.0,
            blob.centroid.1
        );
        raw.save(out_dir.join(format!("raw_{idx:03}.png"))).unwrap();
        clean
            .save(out_dir.join(format!("mask_{idx:03}.png")))
            .unwrap();
        // The frame with the silhouette tinted red, for a visual check.
        let mut overlay = f.clone();
        for (p, m) in overlay.pixels_mut().zip(clean.iter()) {
            if *m > 0 {
                p[0] = p[0] / 2 + 128;
                p[1] /= 2;
                p[2] /= 2;
            }
        }
        overlay
            .save(out_dir.join(format!("overlay_{idx:03}.png")))
            .unwrap();

        assert!(
            (0.005..=0.25).contains(&fg),
            "frame {idx}: fg fraction {fg}"
        );
        assert!(
            blob.area as f64 >= 0.7 * fg_px as f64,
            "frame {idx}: largest component {} of {fg_px}",
            blob.area
        );
        assert!(bh > bw, "frame {idx}: bbox {bw}x{bh} not taller than wide");
        assert!(
            (0.35 * h as f64..=0.98 * h as f64).contains(&(bh as f64)),
            "frame {idx}: bbox height {bh} of {h}"
        );
        centroids.push(blob.centroid);
    }
    // She walks across: x moves the same way by a clear step each time; y stays put.
    let dx1 = centroids[1].0 - centroids[0].0;
    let dx2 = centroids[2].0 - centroids[1].0;
    println!("centroid steps: dx {dx1:.1}, {dx2:.1}");
    assert!(dx1.abs() > 30.0 && dx2.abs() > 30.0, "steps {dx1}, {dx2}");
    assert!(
        dx1.signum() == dx2.signum(),
        "direction changed: {dx1}, {dx2}"
    );
    assert!(
        (dx1.abs() / dx2.abs() - 1.0).abs() < 0.6,
        "uneven steps {dx1}, {dx2}"
    );
    for c in &centroids {
        assert!(
            (c.1 - centroids[0].1).abs() < 0.15 * h as f64,
            "centroid y drifts: {centroids:?}",
            centroids = centroids.iter().map(|c| c.1).collect::<Vec<_>>()
        );
    }
}

#[test]
fn precomputed_parsec_mask() {
    let Some(dir) = real_folder("parsec-bodytrack") else {
        return;
    };
    for cam in 1..=4 {
        let src = image::open(dir.join(format!("cam{cam}_fg/000000.png")))
            .unwrap()
            .to_luma8();
        let mut out = GrayImage::new(src.width(), src.height());
        mask_from_precomputed_into(&src, &mut out).unwrap();
        let fg = mask_foreground_fraction(&out);
        let distinct: std::collections::BTreeSet<u8> = src.iter().copied().collect();
        println!(
            "parsec cam{cam}: {}x{}, source values {:?}, fg fraction {fg:.4}",
            src.width(),
            src.height(),
            distinct.iter().take(6).collect::<Vec<_>>()
        );
        assert!(out.iter().all(|p| *p == 0 || *p == 255));
        assert!((0.005..=0.4).contains(&fg), "cam{cam}: fg fraction {fg}");
        assert_eq!(
            out.iter().filter(|p| **p > 0).count(),
            src.iter().filter(|p| **p > 0).count()
        );
    }
}

#[test]
fn errors_not_panics() {
    let p = BackgroundParams::default();
    let bad = |e: ecpf_vision::Result<BackgroundModel>| {
        assert!(
            matches!(e, Err(VisionError::InvalidParameter { .. })),
            "{e:?}"
        )
    };
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams { components: 0, ..p },
    ));
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams { components: 6, ..p },
    ));
    for t in [0.0, -0.1, 1.5, f32::NAN] {
        bad(BackgroundModel::new(
            4,
            4,
            1,
            BackgroundParams {
                background_ratio: t,
                ..p
            },
        ));
    }
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams {
            learning_rate: f32::NAN,
            ..p
        },
    ));
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams {
            match_sigmas: f32::INFINITY,
            ..p
        },
    ));
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams {
            min_variance: 0.0,
            ..p
        },
    ));
    bad(BackgroundModel::new(
        4,
        4,
        1,
        BackgroundParams {
            foreground_prior: 1.0,
            ..p
        },
    ));
    bad(BackgroundModel::new(4, 4, 2, p));
    bad(BackgroundModel::new(0, 4, 1, p));

    let mut model = BackgroundModel::new(4, 4, 3, p).unwrap();
    let gray = [0u8; 16];
    let rgb_small = [0u8; 27];
    let rgb = [0u8; 48];
    let mut mask = GrayImage::new(4, 4);
    // Wrong channel count.
    let g = BackgroundFrame::new(&gray, 4, 4, 1).unwrap();
    assert!(matches!(
        model.update(g),
        Err(VisionError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        model.classify_into(g, &mut mask),
        Err(VisionError::DimensionMismatch { .. })
    ));
    // Wrong size.
    let s = BackgroundFrame::new(&rgb_small, 3, 3, 3).unwrap();
    assert!(matches!(
        model.classify_and_update_into(s, &mut mask),
        Err(VisionError::DimensionMismatch { .. })
    ));
    let f = BackgroundFrame::new(&rgb, 4, 4, 3).unwrap();
    let mut small_mask = GrayImage::new(3, 4);
    assert!(matches!(
        model.classify_into(f, &mut small_mask),
        Err(VisionError::DimensionMismatch { .. })
    ));
    assert!(model.update_with_rate(f, 0.0).is_err());
    assert!(model.update_with_rate(f, f32::NAN).is_err());
    assert!(model.learn_from_frames([f, s]).is_err());
    assert_eq!(
        model.frames_seen(),
        1,
        "the frame before the bad one is learned"
    );
    assert!(BackgroundFrame::new(&rgb, 4, 4, 1).is_err());
    assert!(BackgroundFrame::new(&rgb, 4, 4, 4).is_err());
    let rgba = DynamicImage::new_rgba8(4, 4);
    assert!(BackgroundFrame::from_image(&rgba).is_err());
    let luma = DynamicImage::new_luma8(4, 4);
    assert_eq!(BackgroundFrame::from_image(&luma).unwrap().channels(), 1);

    let mut out = GrayImage::new(5, 4);
    let mut scratch = CleanupScratch::new();
    assert!(clean_mask_into(&mask, &CleanupParams::default(), &mut scratch, &mut out).is_err());
    let mut ok = GrayImage::new(4, 4);
    let huge = CleanupParams {
        open_radius_px: 300,
        ..CleanupParams::default()
    };
    assert!(clean_mask_into(&mask, &huge, &mut scratch, &mut ok).is_err());
    assert!(mask_from_precomputed_into(&mask, &mut out).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Arbitrary frames never panic and always give a 0/255 mask; a frame just learned many
    /// times is background.
    #[test]
    fn arbitrary_frames_give_binary_masks(
        w in 1u32..12, h in 1u32..9, rgb in any::<bool>(), k in 1usize..=5,
        seed in any::<u64>(), updates in 1usize..6,
    ) {
        let c = if rgb { 3 } else { 1 };
        let params = BackgroundParams { components: k, ..BackgroundParams::default() };
        let mut model = BackgroundModel::new(w, h, c, params).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = (w * h) as usize * c;
        let mut mask = GrayImage::new(w, h);
        for _ in 0..updates {
            let data: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            let f = BackgroundFrame::new(&data, w, h, c).unwrap();
            model.classify_and_update_with_rate_into(f, model.warmup_rate(), &mut mask).unwrap();
            prop_assert!(mask.iter().all(|p| *p == 0 || *p == 255));
        }
        let data: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let f = BackgroundFrame::new(&data, w, h, c).unwrap();
        for _ in 0..200 {
            model.update_with_rate(f, 0.2).unwrap();
        }
        model.classify_into(f, &mut mask).unwrap();
        prop_assert!(mask.iter().all(|p| *p == 0));
        let mut clean = GrayImage::new(w, h);
        let mut scratch = CleanupScratch::new();
        clean_mask_into(&mask, &CleanupParams::default(), &mut scratch, &mut clean).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The cross-iteration morphology equals imageproc's L1 distance-transform morphology.
    #[test]
    fn morphology_matches_imageproc_l1(
        w in 1u32..24, h in 1u32..24, r in 0u32..4, density in 0.05f64..0.95, seed in any::<u64>(),
    ) {
        use imageproc::distance_transform::Norm;
        prop_assume!(r < w + h);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mask = GrayImage::from_fn(w, h, |_, _| {
            Luma([if rng.random_bool(density) { 255 } else { 0 }])
        });
        let mut out = GrayImage::new(w, h);
        let mut scratch = CleanupScratch::new();
        let only = |open, close| CleanupParams {
            open_radius_px: open,
            close_radius_px: close,
            min_component_area_px: 0,
            max_gap_to_largest: 0.0,
            fill_holes: false,
        };
        clean_mask_into(&mask, &only(r, 0), &mut scratch, &mut out).unwrap();
        prop_assert_eq!(&out, &imageproc::morphology::open(&mask, Norm::L1, r as u8));
        clean_mask_into(&mask, &only(0, r), &mut scratch, &mut out).unwrap();
        prop_assert_eq!(&out, &imageproc::morphology::close(&mask, Norm::L1, r as u8));
    }
}

/// The shadow test (MOG2's): with `shadow_brightness` below 1, a learned colour darkened with its
/// chromaticity kept is background, a darkening beyond `τ` and another colour stay foreground;
/// with the default (off) the shadow is foreground like any change.
#[test]
fn shadows_are_background_only_when_the_test_is_on() {
    let scene = [120u8, 160, 100];
    let frames: Vec<Vec<u8>> = (0..30)
        .map(|i| {
            let noise = [0i16, 2, -2, 1, -1][i % 5];
            std::iter::repeat_n(scene, 4)
                .flatten()
                .map(|v| (i16::from(v) + noise) as u8)
                .collect()
        })
        .collect();
    let classify = |shadow_brightness: f32| -> Vec<u8> {
        let params = BackgroundParams {
            shadow_brightness,
            ..BackgroundParams::default()
        };
        let mut model = BackgroundModel::new(2, 2, 3, params).unwrap();
        model
            .learn_from_frames(
                frames
                    .iter()
                    .map(|f| BackgroundFrame::new(f, 2, 2, 3).unwrap()),
            )
            .unwrap();
        let shade = |a: f32| scene.map(|v| (f32::from(v) * a).round() as u8);
        // Pixels: the scene, its shadow at 0.6, a deep shadow at 0.3, a blue shirt.
        let test: Vec<u8> = [scene, shade(0.6), shade(0.3), [40, 50, 140]]
            .into_iter()
            .flatten()
            .collect();
        let mut mask = GrayImage::new(2, 2);
        model
            .classify_into(BackgroundFrame::new(&test, 2, 2, 3).unwrap(), &mut mask)
            .unwrap();
        mask.into_raw()
    };
    assert_eq!(classify(0.5), vec![0, 0, 255, 255]);
    assert_eq!(classify(1.0), vec![0, 255, 255, 255]);
    assert_eq!(BackgroundParams::default().shadow_brightness, 1.0);
    assert!(
        BackgroundParams {
            shadow_brightness: 0.0,
            ..BackgroundParams::default()
        }
        .validate()
        .is_err()
    );
}
