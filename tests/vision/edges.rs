//! Edges: agreement with OpenCV (`cv2.GaussianBlur`, `cv2.Canny`), golden-file regression of our
//! own outputs, properties of the detector and of the edge map `p_e`, and error handling.
//!
//! Golden files of our outputs live in `tests/data/golden/ecpf/`; `REGENERATE=1 cargo test ...`
//! rewrites them instead of comparing.

use ecpf_vision::{
    CannyParams, EdgeMap, EdgeMapParams, EdgeScratch, VisionError, canny, canny_into,
    edge_map_into, edge_points_into, gaussian_blur_into,
};
use image::{GrayImage, Luma};

use crate::golden::{check_gray, load_gray};
use proptest::prelude::*;

fn count_edges(img: &GrayImage) -> usize {
    img.as_raw().iter().filter(|&&v| v > 0).count()
}

/// True if any pixel of `img` in the 3x3 neighbourhood of `(x, y)` is set.
fn near(img: &GrayImage, x: u32, y: u32) -> bool {
    let (w, h) = img.dimensions();
    for yy in y.saturating_sub(1)..=(y + 1).min(h - 1) {
        for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
            if img.get_pixel(xx, yy)[0] > 0 {
                return true;
            }
        }
    }
    false
}

#[derive(Debug, Clone, Copy)]
struct Prf {
    precision: f64,
    recall: f64,
    f1: f64,
}

/// Precision/recall/F1 of `pred` against `truth`: exact pixel equality (`tol_1px = false`) or
/// with a 1-pixel tolerance (a predicted edge is matched if a true edge lies in its 3x3
/// neighbourhood, and a true edge is recalled if a predicted one lies in its 3x3 neighbourhood).
fn prf(pred: &GrayImage, truth: &GrayImage, tol_1px: bool) -> Prf {
    assert_eq!(pred.dimensions(), truth.dimensions());
    let (mut n_pred, mut n_truth, mut hit_pred, mut hit_truth) = (0usize, 0usize, 0usize, 0usize);
    for (x, y, p) in pred.enumerate_pixels() {
        let t = truth.get_pixel(x, y)[0] > 0;
        let p = p[0] > 0;
        if p {
            n_pred += 1;
            if if tol_1px { near(truth, x, y) } else { t } {
                hit_pred += 1;
            }
        }
        if t {
            n_truth += 1;
            if if tol_1px { near(pred, x, y) } else { p } {
                hit_truth += 1;
            }
        }
    }
    let precision = hit_pred as f64 / n_pred.max(1) as f64;
    let recall = hit_truth as f64 / n_truth.max(1) as f64;
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Prf {
        precision,
        recall,
        f1,
    }
}

fn border_count(img: &GrayImage) -> usize {
    let (w, h) = img.dimensions();
    img.enumerate_pixels()
        .filter(|(x, y, p)| p[0] > 0 && (*x == 0 || *y == 0 || *x + 1 == w || *y + 1 == h))
        .count()
}

fn check_opencv_canny(l2: bool, golden: &str) {
    let blurred = load_gray("golden/canny/blur_u8.png");
    let truth = load_gray(golden);
    let params = CannyParams {
        low: 50.0,
        high: 150.0,
        l2,
        sigma: 0.0,
        ksize: 0,
    };
    let ours = canny(&blurred, &params).unwrap();
    let exact = prf(&ours, &truth, false);
    let tol = prf(&ours, &truth, true);
    let differing = ours
        .as_raw()
        .iter()
        .zip(truth.as_raw())
        .filter(|(a, b)| a != b)
        .count();
    eprintln!(
        "canny {} vs OpenCV ({golden}): ours {} px, OpenCV {} px ({} on the frame), {} px differ; \
         exact P {:.4} R {:.4} F1 {:.4}; 1-px P {:.4} R {:.4} F1 {:.4}",
        if l2 { "L2" } else { "L1" },
        count_edges(&ours),
        count_edges(&truth),
        border_count(&truth),
        differing,
        exact.precision,
        exact.recall,
        exact.f1,
        tol.precision,
        tol.recall,
        tol.f1
    );
    assert!(tol.f1 >= 0.99, "1-px F1 {:.4} < 0.99", tol.f1);
    assert!(exact.f1 >= 0.95, "exact F1 {:.4} < 0.95", exact.f1);
}

#[test]
fn canny_l1_agrees_with_opencv() {
    check_opencv_canny(false, "golden/canny/canny_l1.png");
}

#[test]
fn canny_l2_agrees_with_opencv() {
    check_opencv_canny(true, "golden/canny/canny_l2.png");
}

#[test]
fn full_pipeline_agrees_with_opencv() {
    // Our blur + Canny on the raw frame against OpenCV's blur + Canny.
    let image = load_gray("golden/canny/image.png");
    for (l2, golden) in [
        (false, "golden/canny/canny_l1.png"),
        (true, "golden/canny/canny_l2.png"),
    ] {
        let truth = load_gray(golden);
        let params = CannyParams {
            low: 50.0,
            high: 150.0,
            l2,
            sigma: 1.4,
            ksize: 5,
        };
        let ours = canny(&image, &params).unwrap();
        let exact = prf(&ours, &truth, false);
        let tol = prf(&ours, &truth, true);
        eprintln!(
            "blur 1.4 + canny {} on image.png vs OpenCV: exact F1 {:.4}, 1-px F1 {:.4}",
            if l2 { "L2" } else { "L1" },
            exact.f1,
            tol.f1
        );
        assert!(exact.f1 >= 0.95 && tol.f1 >= 0.99);
    }
}

#[test]
fn gaussian_blur_agrees_with_opencv() {
    let image = load_gray("golden/canny/image.png");
    let truth = load_gray("golden/canny/blur_u8.png");
    let mut scratch = EdgeScratch::new();
    let mut ours = GrayImage::new(image.width(), image.height());
    gaussian_blur_into(&image, 1.4, 5, &mut scratch, &mut ours).unwrap();
    let mut hist = [0usize; 3];
    let mut max = 0u8;
    for (&a, &b) in ours.as_raw().iter().zip(truth.as_raw()) {
        let d = a.abs_diff(b);
        max = max.max(d);
        hist[usize::from(d.min(2))] += 1;
    }
    eprintln!(
        "GaussianBlur 5x5 sigma 1.4 vs OpenCV: {} px equal, {} off by 1, {} off by more; max |diff| {max}",
        hist[0], hist[1], hist[2]
    );
    assert!(max <= 1, "max abs diff {max} > 1");
}

#[test]
fn golden_canny_edges() {
    // Integer pipeline: exact agreement expected; allow 0.01 % of the pixels for safety.
    let image = load_gray("golden/canny/image.png");
    let params = CannyParams::default();
    let ours = canny(&image, &params).unwrap();
    let max_bad = (image.width() * image.height()) as usize / 10_000;
    check_gray(&ours, "golden/ecpf/edges_l1.png", 0, max_bad);
    let l2 = canny(&image, &CannyParams { l2: true, ..params }).unwrap();
    check_gray(&l2, "golden/ecpf/edges_l2.png", 0, max_bad);
}

#[test]
fn golden_edge_map() {
    // f32 blur: allow 1 grey level of rounding difference (other CPUs, FMA).
    let image = load_gray("golden/canny/image.png");
    let mut scratch = EdgeScratch::new();
    let mut map = EdgeMap::default();
    edge_map_into(&image, &EdgeMapParams::bodytrack(), &mut scratch, &mut map).unwrap();
    check_gray(&map.to_luma8(), "golden/ecpf/pe_map.png", 1, 0);
}

/// `w x h` image with `f(x, y)`.
fn synth(w: u32, h: u32, f: impl Fn(u32, u32) -> u8) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| Luma([f(x, y)]))
}

#[test]
fn edge_map_is_one_on_a_line_and_decays() {
    // Profile 0 | 40 | 80: Sobel |gx| = 160, 320, 160 at x = 31, 32, 33; threshold 200 keeps
    // exactly the one-pixel column x = 32.
    let img = synth(64, 48, |x, _| match x {
        0..=31 => 0,
        32 => 40,
        _ => 80,
    });
    let params = EdgeMapParams {
        threshold: 200.0,
        blur_sigma_px: 1.0,
        pre_blur_sigma: 0.0,
    };
    let mut scratch = EdgeScratch::new();
    let mut map = EdgeMap::default();
    edge_map_into(&img, &params, &mut scratch, &mut map).unwrap();
    let expected = [
        (32u32, 1.0f32),
        (31, (-0.5f32).exp()),
        (33, (-0.5f32).exp()),
        (30, (-2.0f32).exp()),
        (29, (-4.5f32).exp()),
        (28, 0.0),
        (36, 0.0),
    ];
    // Exactly 1 on the line; the neighbours follow the Gaussian up to the Q15 rounding of the
    // kernel taps.
    for y in 5..43 {
        for &(x, v) in &expected {
            let got = map.get(x as usize, y);
            let tol = if x == 32 { 1e-6 } else { 1e-4 };
            assert!((got - v).abs() < tol, "p_e({x},{y}) = {got}, expected {v}");
        }
    }
    // The same profile along y: a horizontal line also reads exactly 1.
    let img_t = synth(48, 64, |_, y| match y {
        0..=31 => 0,
        32 => 40,
        _ => 80,
    });
    let mut map_t = EdgeMap::default();
    edge_map_into(&img_t, &params, &mut scratch, &mut map_t).unwrap();
    for x in 5..43 {
        assert!((map_t.get(x, 32) - 1.0).abs() < 1e-6);
        assert!((map_t.get(x, 30) - (-2.0f32).exp()).abs() < 1e-4);
    }
    // Bilinear sampling between the line and its neighbour.
    let s = map.sample(31.5, 20.25);
    let mid = 0.5 * (1.0 + (-0.5f32).exp());
    assert!((s - mid).abs() < 1e-4, "sample {s} vs {mid}");
    assert_eq!(map.sample(-1.0, 20.0), 0.0);
    assert_eq!(map.sample(64.0, 20.0), 0.0);
    assert_eq!(map.sample(f32::NAN, 20.0), 0.0);
    assert!((map.sample(32.0, 47.0) - map.get(32, 47)).abs() < 1e-6);

    // A step edge with the default (pre-blurred) settings: 1 at the step, decaying away.
    let step = synth(64, 48, |x, _| if x < 32 { 60 } else { 160 });
    edge_map_into(&step, &EdgeMapParams::bodytrack(), &mut scratch, &mut map).unwrap();
    let row: Vec<f32> = (0..64).map(|x| map.get(x, 24)).collect();
    assert!(row[31] > 0.999 && row[32] > 0.999, "{:?}", &row[26..38]);
    for x in 24..31 {
        assert!(
            row[x] <= row[x + 1],
            "not monotone left of the edge: {:?}",
            &row[24..32]
        );
    }
    for x in 32..40 {
        assert!(
            row[x + 1] <= row[x],
            "not monotone right of the edge: {:?}",
            &row[32..41]
        );
    }
    assert!(row[22] < 0.01 && row[41] < 0.01);
}

#[test]
fn edge_points_follow_the_gradient() {
    let img = synth(40, 30, |x, _| if x < 20 { 30 } else { 200 });
    let params = CannyParams {
        sigma: 0.0,
        ..CannyParams::default()
    };
    let mut scratch = EdgeScratch::new();
    let mut edges = GrayImage::new(40, 30);
    canny_into(&img, &params, &mut scratch, &mut edges).unwrap();
    assert_eq!(scratch.gradient_at(19, 10), Some((4 * 170, 0)));
    assert_eq!(scratch.gradient_x().len(), 40 * 30);
    let mut pts = Vec::new();
    edge_points_into(&edges, &scratch, None, &mut pts).unwrap();
    assert_eq!(pts.len(), count_edges(&edges));
    assert_eq!(pts.len(), 28, "one column of edges, frame rows excluded");
    for p in &pts {
        assert_eq!(p.x_px, 19.0);
        assert!(p.tangent_x.abs() < 1e-6 && (p.tangent_y.abs() - 1.0).abs() < 1e-6);
    }
    let roi = synth(40, 30, |_, y| if y < 10 { 255 } else { 0 });
    edge_points_into(&edges, &scratch, Some(&roi), &mut pts).unwrap();
    assert_eq!(pts.len(), 9);
    let small = GrayImage::new(10, 10);
    assert!(matches!(
        edge_points_into(&small, &scratch, None, &mut pts),
        Err(VisionError::DimensionMismatch { .. })
    ));
    assert!(edge_points_into(&edges, &scratch, Some(&small), &mut pts).is_err());
}

#[test]
fn invalid_inputs_are_errors() {
    let img = synth(16, 12, |x, y| ((x * 13 + y * 7) % 256) as u8);
    let mut scratch = EdgeScratch::new();
    let mut dst = GrayImage::new(16, 12);
    let ok = CannyParams::default();
    let mut wrong = GrayImage::new(15, 12);
    assert!(matches!(
        canny_into(&img, &ok, &mut scratch, &mut wrong),
        Err(VisionError::DimensionMismatch { .. })
    ));
    for bad in [
        CannyParams { low: 200.0, ..ok },
        CannyParams { low: -1.0, ..ok },
        CannyParams {
            low: f32::NAN,
            ..ok
        },
        CannyParams {
            high: f32::NAN,
            ..ok
        },
        CannyParams {
            high: f32::INFINITY,
            ..ok
        },
        CannyParams {
            sigma: f32::NAN,
            ..ok
        },
        CannyParams { sigma: -1.0, ..ok },
        CannyParams {
            sigma: 1000.0,
            ..ok
        },
        CannyParams { ksize: 4, ..ok },
        CannyParams { ksize: 1001, ..ok },
    ] {
        assert!(
            matches!(
                canny_into(&img, &bad, &mut scratch, &mut dst),
                Err(VisionError::InvalidParameter { .. })
            ),
            "{bad:?}"
        );
    }
    let empty = GrayImage::new(0, 0);
    assert!(matches!(canny(&empty, &ok), Err(VisionError::Empty { .. })));
    assert!(gaussian_blur_into(&img, f32::NAN, 5, &mut scratch, &mut dst).is_err());
    assert!(gaussian_blur_into(&img, 1.0, 6, &mut scratch, &mut dst).is_err());
    assert!(gaussian_blur_into(&img, 1.0, 0, &mut scratch, &mut wrong).is_err());
    let mut map = EdgeMap::default();
    let okm = EdgeMapParams::bodytrack();
    for bad in [
        EdgeMapParams {
            threshold: f32::NAN,
            ..okm
        },
        EdgeMapParams {
            threshold: -3.0,
            ..okm
        },
        EdgeMapParams {
            blur_sigma_px: f32::INFINITY,
            ..okm
        },
        EdgeMapParams {
            pre_blur_sigma: -0.5,
            ..okm
        },
    ] {
        assert!(
            edge_map_into(&img, &bad, &mut scratch, &mut map).is_err(),
            "{bad:?}"
        );
    }
    assert!(edge_map_into(&empty, &okm, &mut scratch, &mut map).is_err());
    // Tiny images work (everything is frame).
    for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3)] {
        let t = synth(w, h, |x, y| ((x * 97 + y * 31) % 256) as u8);
        let e = canny(&t, &ok).unwrap();
        assert_eq!(count_edges(&e), 0);
        edge_map_into(&t, &okm, &mut scratch, &mut map).unwrap();
        assert_eq!(map.values().len(), (w * h) as usize);
    }
}

#[test]
fn scratch_reuse_across_sizes_is_consistent() {
    let a = load_gray("golden/canny/image.png");
    let b = image::imageops::crop_imm(&a, 100, 50, 200, 150).to_image();
    let params = CannyParams::default();
    let mut scratch = EdgeScratch::new();
    let mut out_a = GrayImage::new(a.width(), a.height());
    let mut out_b = GrayImage::new(b.width(), b.height());
    canny_into(&a, &params, &mut scratch, &mut out_a).unwrap();
    canny_into(&b, &params, &mut scratch, &mut out_b).unwrap();
    assert_eq!(out_b, canny(&b, &params).unwrap());
    canny_into(&a, &params, &mut scratch, &mut out_a).unwrap();
    assert_eq!(out_a, canny(&a, &params).unwrap());
    // The edge map leaves Canny's gradients alone.
    let gx = scratch.gradient_x().to_vec();
    let mut map = EdgeMap::default();
    edge_map_into(&b, &EdgeMapParams::bodytrack(), &mut scratch, &mut map).unwrap();
    assert_eq!(scratch.gradient_x(), &gx[..]);
}

fn arb_image() -> impl Strategy<Value = GrayImage> {
    (3u32..40, 3u32..40, any::<u64>(), 0u8..3).prop_map(|(w, h, seed, kind)| {
        // Noise, blocks or a smooth pattern, all from a cheap deterministic hash.
        synth(w, h, |x, y| {
            let v = ((u64::from(x) * 0x9E37_79B9) ^ (u64::from(y) * 0x85EB_CA6B) ^ seed)
                .wrapping_mul(0x2545_F491_4F6C_DD1D);
            match kind {
                0 => (v >> 56) as u8,
                1 => {
                    if ((x / 4) + (y / 3) + (seed as u32 & 7)).is_multiple_of(2) {
                        40
                    } else {
                        200
                    }
                }
                _ => {
                    ((f64::from(x) * 0.7 + f64::from(y) * 0.3 + (seed % 10) as f64).sin() * 120.0
                        + 128.0) as u8
                }
            }
        })
    })
}

fn subset(a: &GrayImage, b: &GrayImage) -> bool {
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .all(|(&x, &y)| x == 0 || y > 0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn canny_output_is_binary_with_empty_frame(
        img in arb_image(),
        low in 0.0f32..300.0,
        extra in 0.0f32..300.0,
        l2 in any::<bool>(),
        sigma in prop::sample::select(vec![0.0f32, 0.8, 1.4]),
    ) {
        let e = canny(&img, &CannyParams { low, high: low + extra, l2, sigma, ksize: 0 }).unwrap();
        prop_assert!(e.as_raw().iter().all(|&v| v == 0 || v == 255));
        prop_assert_eq!(border_count(&e), 0);
    }

    #[test]
    fn canny_thresholds_are_monotone(
        img in arb_image(),
        a in 0.0f32..200.0,
        b in 0.0f32..200.0,
        high in 200.0f32..400.0,
        l2 in any::<bool>(),
    ) {
        let (lo, hi) = (a.min(b), a.max(b));
        let p = CannyParams { low: lo, high, l2, sigma: 0.0, ksize: 0 };
        let loose = canny(&img, &p).unwrap();
        // Raising `low` never adds edges.
        let tight = canny(&img, &CannyParams { low: hi, ..p }).unwrap();
        prop_assert!(subset(&tight, &loose));
        // Raising `high` never adds edges either.
        let tighter = canny(&img, &CannyParams { high: high + 50.0, ..p }).unwrap();
        prop_assert!(subset(&tighter, &loose));
    }

    #[test]
    fn edge_map_is_in_unit_interval(
        img in arb_image(),
        threshold in 0.0f32..200.0,
        blur_sigma_px in 0.0f32..3.0,
        pre_blur_sigma in prop::sample::select(vec![0.0f32, 1.0]),
        sx in -2.0f32..42.0,
        sy in -2.0f32..42.0,
    ) {
        let mut scratch = EdgeScratch::new();
        let mut map = EdgeMap::default();
        let params = EdgeMapParams { threshold, blur_sigma_px, pre_blur_sigma };
        edge_map_into(&img, &params, &mut scratch, &mut map).unwrap();
        prop_assert_eq!(map.values().len(), (img.width() * img.height()) as usize);
        prop_assert!(map.values().iter().all(|&v| (0.0..=1.0).contains(&v)));
        let s = map.sample(sx, sy);
        prop_assert!((0.0..=1.0).contains(&s));
        let (xi, yi) = (sx.round().max(0.0) as usize, sy.round().max(0.0) as usize);
        prop_assert_eq!(map.sample(xi as f32, yi as f32), map.get(xi, yi));
    }
}
