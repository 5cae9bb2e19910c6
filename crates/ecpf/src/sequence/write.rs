//! Writing any [`FrameSource`] as a sequence folder, atomically: frames, backgrounds, masks,
//! ground truth and the manifest, in a staging folder renamed into place when complete.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use ecpf_core::{Camera, Joint};
use image::{DynamicImage, GrayImage, ImageFormat};

use super::manifest::{CameraManifest, FramePattern, Manifest};
use super::{FORMAT, GROUND_TRUTH_FILE, GROUND_TRUTH_HEADER, MANIFEST_FILE};
use crate::atomic::stage_dir;
use crate::error::{Error, Result};
use crate::source::{FrameSource, Joints, SequenceInfo};

/// Options of [`write_sequence`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Replace an existing non-empty folder (only once the new one is complete).
    pub force: bool,
    /// How frames and background frames are stored (masks are always PNG).
    pub frame_format: FrameFormat,
}

/// The file format of written frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FrameFormat {
    /// Lossless PNG, `%06d.png`.
    #[default]
    Png,
    /// JPEG of this quality (1–100), `%06d.jpg`: what a camera or a video's frames give.
    Jpeg {
        /// The encoder's quality.
        quality: u8,
    },
}

impl FrameFormat {
    fn extension(self) -> &'static str {
        match self {
            FrameFormat::Png => "png",
            FrameFormat::Jpeg { .. } => "jpg",
        }
    }
}

/// Writes `image` to `path` in `format`.
fn write_image(path: &Path, image: &DynamicImage, format: FrameFormat) -> Result<()> {
    let FrameFormat::Jpeg { quality } = format else {
        return write_png(path, image);
    };
    let file = fs::File::create(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut w = BufWriter::new(file);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut w, quality.clamp(1, 100))
        .encode_image(image)
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            message: format!("cannot encode the JPEG: {e}"),
        })?;
    w.flush().map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes frames `frames` of `source` as a sequence folder `dir`.
///
/// `frames` must be non-empty, strictly increasing source frame numbers of the take. The
/// format numbers frames contiguously, so the written take numbers them `frames[0]`,
/// `frames[0] + 1`, …: a contiguous selection keeps the source's numbers, a sparse one (after
/// `--drop` or `--every`) is renumbered consecutively from its first frame. `fps` is the
/// source's divided by the step when the selection is evenly spaced (`--every 4` of 60 Hz is
/// written as 15 Hz), else the source's. `initial_pose` is kept only when the selection starts
/// at the source's first frame. Ground truth is written for the frames that have it.
///
/// Layout: `cam<i>/%06d.png` (gray or RGB as the source gives), `cam<i>_bg/%06d.png` (numbered
/// from 1) when the source has background frames, `cam<i>_fg/%06d.png` (0/255) when it has
/// masks, `ground_truth.csv` (shortest round-trip floats, so values read back bit-identical)
/// and a pretty `sequence.json` with the cameras' exact calibration and the body.
///
/// Everything is written into a staging folder beside `dir` ([`crate::atomic`]) that is renamed
/// into place only when complete, and removed on error. The folder carries ecpf's output marker.
/// An existing `dir` is refused unless it is empty, or `options.force` is set and ecpf wrote it;
/// it is replaced only after the new folder is complete.
pub fn write_sequence(
    source: &mut dyn FrameSource,
    frames: &[i64],
    dir: &Path,
    options: &WriteOptions,
) -> Result<()> {
    let info = source.info().clone();
    check_selection(&info, frames)?;
    let staging = stage_dir(dir, options.force, "synth")?;
    write_into(source, &info, frames, staging.path(), options.frame_format)?;
    staging.commit_dir(options.force)
}

pub(super) fn check_selection(info: &SequenceInfo, frames: &[i64]) -> Result<()> {
    let first = info.frame_start;
    let last = info.frame_start + info.frame_count as i64 - 1;
    let argument = |value: String, expected: String| Error::Argument {
        name: "frames",
        value,
        expected,
    };
    if frames.is_empty() || info.frame_count == 0 {
        return Err(argument("[]".into(), "at least one frame to write".into()));
    }
    if let Some(&n) = frames.iter().find(|&&n| n < first || n > last) {
        return Err(argument(
            n.to_string(),
            format!("a frame of the take `{}`: {first}..{last}", info.name),
        ));
    }
    if let Some(w) = frames.windows(2).find(|w| w[1] <= w[0]) {
        return Err(argument(
            format!("{} after {}", w[1], w[0]),
            "strictly increasing frame numbers".into(),
        ));
    }
    Ok(())
}

pub(super) fn write_png(path: &Path, image: &DynamicImage) -> Result<()> {
    let file = fs::File::create(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut w = BufWriter::new(file);
    image
        .write_to(&mut w, ImageFormat::Png)
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            message: format!("cannot encode the PNG: {e}"),
        })?;
    w.flush().map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The image as 8-bit gray or RGB, the two pixel types the format stores.
pub(super) fn storable(image: DynamicImage) -> DynamicImage {
    match image {
        img @ (DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_)) => img,
        img @ (DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)) => DynamicImage::ImageLuma8(img.to_luma8()),
        img => DynamicImage::ImageRgb8(img.to_rgb8()),
    }
}

pub(super) fn mkdir(path: &Path) -> Result<()> {
    fs::create_dir_all(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(super) fn write_into(
    source: &mut dyn FrameSource,
    info: &SequenceInfo,
    frames: &[i64],
    tmp: &Path,
    format: FrameFormat,
) -> Result<()> {
    let ext = format.extension();
    let pattern = |folder: &str| format!("{folder}/%06d.{ext}");
    let mask_pattern = |folder: &str| format!("{folder}/%06d.png");
    let names: Vec<String> = (1..=info.cameras.len())
        .map(|i| format!("cam{i}"))
        .collect();
    let frame_pattern = FramePattern {
        text: format!("%06d.{ext}"),
        prefix: String::new(),
        width: 6,
        suffix: format!(".{ext}"),
    };
    let mask_file = FramePattern {
        text: "%06d.png".to_string(),
        prefix: String::new(),
        width: 6,
        suffix: ".png".to_string(),
    };
    let size_check = |path: &Path, camera: &Camera, what: &str, w: u32, h: u32| {
        if (w, h) == (camera.width_px(), camera.height_px()) {
            Ok(())
        } else {
            Err(Error::Image {
                path: path.to_path_buf(),
                message: format!(
                    "the source gave a {what} of {w}×{h} px for camera `{}`, which is {}×{} px",
                    camera.name(),
                    camera.width_px(),
                    camera.height_px()
                ),
            })
        }
    };

    for (c, name) in names.iter().enumerate() {
        mkdir(&tmp.join(name))?;
        if info.has_masks {
            mkdir(&tmp.join(format!("{name}_fg")))?;
        }
        if info.background_count > 0 {
            let folder = tmp.join(format!("{name}_bg"));
            mkdir(&folder)?;
            for index in 0..info.background_count {
                let path = folder.join(frame_pattern.format(index as i64 + 1));
                let image = storable(source.background(c, index)?);
                size_check(
                    &path,
                    &info.cameras[c],
                    "background frame",
                    image.width(),
                    image.height(),
                )?;
                write_image(&path, &image, format)?;
            }
        }
    }

    let first = frames[0];
    let mut truth: Vec<(i64, Joints)> = Vec::new();
    for (k, &number) in frames.iter().enumerate() {
        let written = first + k as i64;
        let frame = source.frame(number)?;
        if frame.views.len() != info.cameras.len() {
            return Err(Error::Invalid {
                path: tmp.to_path_buf(),
                location: format!("frame {number}"),
                message: format!(
                    "the source gave {} views for {} cameras",
                    frame.views.len(),
                    info.cameras.len()
                ),
            });
        }
        for (c, view) in frame.views.into_iter().enumerate() {
            let camera = &info.cameras[c];
            let path = tmp.join(&names[c]).join(frame_pattern.format(written));
            let image = storable(view.image);
            size_check(&path, camera, "frame", image.width(), image.height())?;
            write_image(&path, &image, format)?;
            if info.has_masks {
                let path = tmp
                    .join(format!("{}_fg", names[c]))
                    .join(mask_file.format(written));
                let Some(mask) = view.mask else {
                    return Err(Error::Invalid {
                        path,
                        location: format!("frame {number}, camera {c}"),
                        message: "the source has masks but gave none for this view".into(),
                    });
                };
                size_check(&path, camera, "mask", mask.width(), mask.height())?;
                let mask = GrayImage::from_fn(mask.width(), mask.height(), |x, y| {
                    image::Luma([if mask.get_pixel(x, y)[0] > 0 { 255 } else { 0 }])
                });
                write_png(&path, &DynamicImage::ImageLuma8(mask))?;
            }
        }
        if info.has_ground_truth
            && let Some(joints) = source.ground_truth(number)?
        {
            truth.push((written, joints));
        }
    }

    if info.has_ground_truth {
        let path = tmp.join(GROUND_TRUTH_FILE);
        let file = fs::File::create(&path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        let mut w = BufWriter::new(file);
        let mut write = || -> io::Result<()> {
            writeln!(w, "{GROUND_TRUTH_HEADER}")?;
            for (n, joints) in &truth {
                for (joint, p) in Joint::ALL.iter().zip(joints) {
                    writeln!(w, "{n},{},{:?},{:?},{:?}", joint.name(), p.x, p.y, p.z)?;
                }
            }
            w.flush()
        };
        write().map_err(|source| Error::Io { path, source })?;
    }

    let step = frames.get(1).map(|&f| f - first);
    let even = step.is_some_and(|s| frames.windows(2).all(|w| w[1] - w[0] == s));
    let fps = match step {
        Some(s) if even && s > 1 => info.fps / s as f64,
        _ => info.fps,
    };
    let cameras = info
        .cameras
        .iter()
        .zip(&names)
        .map(|(camera, name)| {
            let r = camera.camera_from_world().rotation.to_rotation_matrix();
            let m = r.matrix();
            let t = camera.camera_from_world().translation.vector;
            let k = camera.intrinsics();
            CameraManifest {
                name: camera.name().to_string(),
                width: camera.width_px(),
                height: camera.height_px(),
                fx: k.fx,
                fy: k.fy,
                cx: k.cx,
                cy: k.cy,
                distortion: camera.distortion().0,
                rotation: [
                    [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                    [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                    [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
                ],
                translation: [t.x, t.y, t.z],
                frames: pattern(name),
                background: (info.background_count > 0).then(|| pattern(&format!("{name}_bg"))),
                background_count: (info.background_count > 0)
                    .then_some(info.background_count as u64),
                masks: info.has_masks.then(|| mask_pattern(&format!("{name}_fg"))),
            }
        })
        .collect();
    let manifest = Manifest {
        format: FORMAT.to_string(),
        name: info.name.clone(),
        fps,
        frame_start: first,
        frame_count: Some(frames.len() as u64),
        cameras,
        ground_truth: info.has_ground_truth.then(|| GROUND_TRUTH_FILE.to_string()),
        body: info.body_given.then_some(info.body),
        initial_pose: info
            .initial_pose
            .filter(|_| first == info.frame_start)
            .map(|s| s.iter().copied().collect()),
    };
    let path = tmp.join(MANIFEST_FILE);
    let mut json = serde_json::to_string_pretty(&manifest).map_err(|e| Error::Invalid {
        path: path.clone(),
        location: "manifest".into(),
        message: format!("cannot serialise: {e}"),
    })?;
    json.push('\n');
    fs::write(&path, json).map_err(|source| Error::Io { path, source })
}
