//! Reading and writing sequence folders: the ecpf sequence format, version 1
//! (`SEQUENCE_FORMAT.md`).
//!
//! [`Sequence::open`] parses and validates the whole manifest up front, so a typo is reported
//! at once as one message naming the file and the field (`DIR/sequence.json: cameras[1].fx:
//! ...`) or the line and column of a JSON syntax error. Frames then stream lazily: each
//! [`FrameSource::frame`] call reads that frame's images (and masks) from disk and nothing is
//! cached. [`write_sequence`] writes any [`FrameSource`] as a folder, atomically.
//!
//! Where the format is silent, this implementation decides as follows.
//!
//! - **Patterns** (`frames`, `background`, `masks`) hold exactly one frame-number conversion,
//!   `%d` or `%0Nd` (zero padded to `N` characters, e.g. `%06d`), as printf formats it; `%%` is a
//!   literal `%`. Patterns and `ground_truth` are paths relative to the folder: absolute paths
//!   and `..` components are refused, so a sequence never reads outside its folder (symbolic
//!   links inside it are followed).
//! - **`frame_count`** omitted: frames are counted from `frame_start` until the first number
//!   that is missing for any camera. Given: the first and the last frame of every camera (and
//!   mask) must exist at open time; a frame missing in between is reported when it is read.
//!   The first frame's size is checked at open time from its header.
//! - **Background frames** are numbered from 1 (as ffmpeg numbers them), whatever
//!   `frame_start` is. `background_count` may be omitted: the frames are then counted on disk.
//!   Either every camera has `background` or none, with the same count; likewise `masks`.
//! - **Images**: PNG or JPEG (recognised by content). 8-bit gray and RGB are returned as
//!   stored; an alpha channel is dropped (RGBA becomes RGB, gray+alpha becomes gray); 16-bit
//!   PNGs are converted to 8 bits (rounded, `v16 / 257`); palette PNGs are expanded to RGB.
//!   A mask pixel is foreground when any colour channel is above 0 at the file's own bit depth
//!   (alpha ignored); masks are returned as 0/255.
//! - **Ground truth** is loaded into memory at open time (15 rows per frame; a 10,000-frame
//!   take is 150,000 rows, a few MB) so every error in it is reported at once. The header must
//!   be `frame,joint,x,y,z` exactly; CRLF line ends, a UTF-8 byte-order mark, blank lines and
//!   spaces around fields are accepted. A frame listed must have all 15 joints, once each, and
//!   must be one of the take's frames; frames left out have no ground truth (`Ok(None)`).
//! - **Rotations** off by more than 1e-9 (and at most 1e-6) are re-orthonormalised and
//!   reported through [`Sequence::warnings`]; the library prints nothing.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Component, Path, PathBuf};

use ecpf_core::{
    BodyShape, BodyState, Camera, CoreError, Distortion, Intrinsics, JOINT_COUNT, Joint, Pt3,
    STATE_DIM,
};
use image::{DynamicImage, GrayImage, ImageBuffer, ImageFormat, ImageReader, Pixel, Primitive};
use serde::{Deserialize, Serialize};

use crate::atomic::stage_dir;
use crate::error::{Error, Result};
use crate::source::{Frame, FrameSource, Joints, SequenceInfo, View};

/// The value of the manifest's `format` field that this version reads and writes.
pub const FORMAT: &str = "ecpf-sequence/1";

/// File name of the manifest inside a sequence folder.
pub const MANIFEST_FILE: &str = "sequence.json";

/// File name [`write_sequence`] gives the ground truth.
pub const GROUND_TRUTH_FILE: &str = "ground_truth.csv";

/// The exact first line of a ground-truth CSV.
pub const GROUND_TRUTH_HEADER: &str = "frame,joint,x,y,z";

/// Rotations whose `max |RᵀR − I|` exceeds this are re-orthonormalised with a warning.
pub const ROTATION_WARNING: f64 = 1e-9;

/// The manifest `sequence.json`, field for field. Unknown fields are refused, so a typo is an
/// error rather than a silently ignored setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Must be [`FORMAT`].
    pub format: String,
    /// The take's name.
    pub name: String,
    /// Capture rate of the frames as stored, Hz.
    pub fps: f64,
    /// Number of the first frame, substituted into the patterns.
    pub frame_start: i64,
    /// Number of frames; `None` counts them on disk until the first missing number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_count: Option<u64>,
    /// One or more cameras; camera 0 is the monocular camera.
    pub cameras: Vec<CameraManifest>,
    /// Path of the ground-truth CSV, relative to the folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<String>,
    /// The subject's measurements; missing fields take the defaults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyShape>,
    /// The 25-value state at the first frame; `None` (`null`) initialises automatically.
    #[serde(default)]
    pub initial_pose: Option<Vec<f64>>,
}

/// One camera of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraManifest {
    /// The camera's name.
    pub name: String,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// OpenCV `[k1, k2, p1, p2, k3]`; all zero when omitted.
    #[serde(default)]
    pub distortion: [f64; 5],
    /// World-to-camera rotation `R` (rows), `X_cam = R · X_world + t`.
    pub rotation: [[f64; 3]; 3],
    /// World-to-camera translation `t`, m.
    pub translation: [f64; 3],
    /// Frame pattern, e.g. `cam1/%06d.png`.
    pub frames: String,
    /// Pattern of the empty-scene background frames, numbered from 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<String>,
    /// Number of background frames; counted on disk when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_count: Option<u64>,
    /// Pattern of the foreground masks, numbered like the frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masks: Option<String>,
}

/// A printf-style file pattern with exactly one frame-number conversion (`%d` or `%0Nd`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePattern {
    text: String,
    prefix: String,
    width: usize,
    suffix: String,
}

impl FramePattern {
    /// Parses a pattern. It must contain exactly one `%d` or `%0Nd` (`N` ≤ 20), may contain
    /// `%%` for a literal `%`, and must be a relative path without `..` components. The error
    /// says what is wrong, in words.
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        if text.is_empty() {
            return Err("is empty; expected a pattern such as `cam1/%06d.png`".to_string());
        }
        check_relative(text)?;
        let mut prefix = String::new();
        let mut suffix = String::new();
        let mut width = None;
        let mut chars = text.chars().peekable();
        while let Some(c) = chars.next() {
            let out = if width.is_some() {
                &mut suffix
            } else {
                &mut prefix
            };
            if c != '%' {
                out.push(c);
                continue;
            }
            match chars.next() {
                Some('%') => out.push('%'),
                Some('d') | Some('0') if width.is_some() => {
                    return Err(format!(
                        "`{text}` has more than one frame-number conversion; expected exactly \
                         one `%d` or `%0Nd`"
                    ));
                }
                Some('d') => width = Some(0),
                Some('0') => {
                    let mut digits = String::new();
                    while let Some(&d) = chars.peek() {
                        if !d.is_ascii_digit() {
                            break;
                        }
                        digits.push(d);
                        chars.next();
                    }
                    let n = digits
                        .parse::<usize>()
                        .ok()
                        .filter(|n| (1..=20).contains(n));
                    match (n, chars.next()) {
                        (Some(n), Some('d')) => width = Some(n),
                        _ => {
                            return Err(format!(
                                "`{text}` has an unsupported conversion `%0{digits}…`; expected \
                                 `%d` or `%0Nd` with 1 ≤ N ≤ 20, e.g. `%06d`"
                            ));
                        }
                    }
                }
                other => {
                    let shown: String = other.map(String::from).unwrap_or_default();
                    return Err(format!(
                        "`{text}` has an unsupported conversion `%{shown}`; expected `%d` or \
                         `%0Nd` (e.g. `%06d`), and `%%` for a literal `%`"
                    ));
                }
            }
        }
        match width {
            Some(width) => Ok(Self {
                text: text.to_string(),
                prefix,
                width,
                suffix,
            }),
            None => Err(format!(
                "`{text}` has no frame-number conversion; expected exactly one `%d` or `%0Nd`, \
                 e.g. `cam1/%06d.png`"
            )),
        }
    }

    /// The pattern as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The relative path of frame `number`, formatted as printf would (`%06d` of −5 is
    /// `-00005`).
    pub fn format(&self, number: i64) -> String {
        format!(
            "{}{:0width$}{}",
            self.prefix,
            number,
            self.suffix,
            width = self.width
        )
    }
}

/// Refuses absolute paths and `..` components.
fn check_relative(text: &str) -> std::result::Result<(), String> {
    let escapes = Path::new(text).components().any(|c| {
        matches!(
            c,
            Component::ParentDir | Component::RootDir | Component::Prefix(_)
        )
    });
    if escapes {
        Err(format!(
            "`{text}` must be a path relative to the sequence folder, without `..` components"
        ))
    } else {
        Ok(())
    }
}

/// The files of one camera.
#[derive(Debug, Clone)]
struct CameraFiles {
    frames: FramePattern,
    background: Option<FramePattern>,
    masks: Option<FramePattern>,
}

/// What [`Manifest::check`] derives from a manifest: everything [`Sequence::open`] needs that
/// does not depend on the files on disk.
#[derive(Debug)]
struct CheckedManifest {
    cameras: Vec<Camera>,
    files: Vec<CameraFiles>,
    body: BodyShape,
    initial_pose: Option<BodyState>,
    has_masks: bool,
    has_background: bool,
    warnings: Vec<String>,
}

impl Manifest {
    /// Parses the text of a `sequence.json`: JSON syntax errors with their line and column,
    /// then the `format` version, then every field with its path (`cameras[1].fx`).
    /// `path_for_errors` names the file in every error. Checks only the JSON's shape; see
    /// [`Manifest::validate`] for the values. [`Sequence::open`] reads the manifest with this.
    pub fn parse_json(text: &str, path_for_errors: &Path) -> Result<Manifest> {
        parse_manifest(path_for_errors, text)
    }

    /// Checks every value that needs no file on disk, as [`Sequence::open`] does: `fps`,
    /// `frame_count`, each camera's calibration and patterns, the body, `initial_pose`, and
    /// that masks and backgrounds are given for every camera or none. Returns the warnings
    /// (e.g. a rotation re-orthonormalised); errors name `path_for_errors` and the field.
    pub fn validate(&self, path_for_errors: &Path) -> Result<Vec<String>> {
        Ok(self.check(path_for_errors)?.warnings)
    }

    fn check(&self, manifest_path: &Path) -> Result<CheckedManifest> {
        let mut warnings = Vec::new();
        let invalid = |location: String, message: String| Error::Invalid {
            path: manifest_path.to_path_buf(),
            location,
            message,
        };

        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(invalid(
                "fps".into(),
                format!("must be a finite number > 0 Hz, got {}", self.fps),
            ));
        }
        if self.frame_count == Some(0) {
            return Err(invalid(
                "frame_count".into(),
                "must be at least 1 (or omitted, to count the frames on disk)".into(),
            ));
        }
        if self.cameras.is_empty() {
            return Err(invalid(
                "cameras".into(),
                "must list at least one camera".into(),
            ));
        }

        let mut cameras = Vec::with_capacity(self.cameras.len());
        let mut files = Vec::with_capacity(self.cameras.len());
        for (i, c) in self.cameras.iter().enumerate() {
            let camera = Camera::new(
                c.name.clone(),
                c.width,
                c.height,
                Intrinsics {
                    fx: c.fx,
                    fy: c.fy,
                    cx: c.cx,
                    cy: c.cy,
                },
                Distortion(c.distortion),
                c.rotation,
                c.translation,
            )
            .map_err(|source| Error::Core {
                path: manifest_path.to_path_buf(),
                location: format!("cameras[{i}].{}", core_field(&source)),
                source,
            })?;
            if camera.rotation_error() > ROTATION_WARNING {
                warnings.push(format!(
                    "{}: cameras[{i}].rotation: not orthonormal to {ROTATION_WARNING:.0e} \
                     (max |RᵀR − I| = {:.3e}); re-orthonormalised",
                    manifest_path.display(),
                    camera.rotation_error()
                ));
            }
            cameras.push(camera);
            let pattern = |field: &str, text: &str| {
                FramePattern::parse(text).map_err(|m| invalid(format!("cameras[{i}].{field}"), m))
            };
            files.push(CameraFiles {
                frames: pattern("frames", &c.frames)?,
                background: c
                    .background
                    .as_deref()
                    .map(|t| pattern("background", t))
                    .transpose()?,
                masks: c
                    .masks
                    .as_deref()
                    .map(|t| pattern("masks", t))
                    .transpose()?,
            });
        }

        let body = self.body.unwrap_or_default();
        body.validate().map_err(|source| Error::Core {
            path: manifest_path.to_path_buf(),
            location: core_field(&source),
            source,
        })?;

        let initial_pose = match &self.initial_pose {
            None => None,
            Some(values) => {
                if values.len() != STATE_DIM {
                    return Err(invalid(
                        "initial_pose".into(),
                        format!(
                            "must hold exactly {STATE_DIM} numbers (the state layout of \
                             ecpf-core) or be null, got {}",
                            values.len()
                        ),
                    ));
                }
                if let Some(k) = values.iter().position(|v| !v.is_finite()) {
                    return Err(invalid(
                        format!("initial_pose[{k}]"),
                        format!("must be finite, got {}", values[k]),
                    ));
                }
                Some(BodyState::from_column_slice(values))
            }
        };

        // Masks and backgrounds: all cameras or none.
        let has_masks = files[0].masks.is_some();
        let has_background = files[0].background.is_some();
        for (i, f) in files.iter().enumerate() {
            if f.masks.is_some() != has_masks {
                return Err(invalid(
                    format!("cameras[{i}].masks"),
                    "either every camera has `masks` or none has".into(),
                ));
            }
            if f.background.is_some() != has_background {
                return Err(invalid(
                    format!("cameras[{i}].background"),
                    "either every camera has `background` or none has".into(),
                ));
            }
            if f.background.is_none() && self.cameras[i].background_count.is_some() {
                return Err(invalid(
                    format!("cameras[{i}].background_count"),
                    "is given without `background`".into(),
                ));
            }
        }

        Ok(CheckedManifest {
            cameras,
            files,
            body,
            initial_pose,
            has_masks,
            has_background,
            warnings,
        })
    }
}

/// A sequence folder opened for reading. Implements [`FrameSource`]; frames are read from disk
/// on demand and nothing is cached.
#[derive(Debug)]
pub struct Sequence {
    dir: PathBuf,
    manifest: Manifest,
    info: SequenceInfo,
    files: Vec<CameraFiles>,
    ground_truth: BTreeMap<i64, Joints>,
    warnings: Vec<String>,
}

impl Sequence {
    /// Opens the sequence in folder `dir`: reads `sequence.json`, validates every field,
    /// checks that the first (and last) frame of every camera exists with the right size, that
    /// declared background frames and masks exist, and loads the ground truth. Errors name the
    /// file and the field or line.
    pub fn open(dir: &Path) -> Result<Sequence> {
        let manifest_path = dir.join(MANIFEST_FILE);
        let text = read_text(&manifest_path)?;
        let manifest = Manifest::parse_json(&text, &manifest_path)?;
        let CheckedManifest {
            cameras,
            files,
            body,
            initial_pose,
            has_masks,
            has_background,
            warnings,
        } = manifest.check(&manifest_path)?;
        let invalid = |location: String, message: String| Error::Invalid {
            path: manifest_path.clone(),
            location,
            message,
        };

        // Frames: the first (and last) must exist for every camera.
        let frame_start = manifest.frame_start;
        let frame_count = match manifest.frame_count {
            Some(n) => {
                let n = usize::try_from(n)
                    .map_err(|_| invalid("frame_count".into(), format!("{n} is too large")))?;
                let last_offset = i64::try_from(n - 1).ok();
                if last_offset
                    .and_then(|o| frame_start.checked_add(o))
                    .is_none()
                {
                    return Err(invalid(
                        "frame_count".into(),
                        format!("frame_start + frame_count overflows ({frame_start} + {n})"),
                    ));
                }
                n
            }
            None => {
                let mut n = 0usize;
                while let Some(number) = frame_start.checked_add(n as i64) {
                    let present = files.iter().all(|f| {
                        dir.join(f.frames.format(number)).is_file()
                            && f.masks
                                .as_ref()
                                .is_none_or(|m| dir.join(m.format(number)).is_file())
                    });
                    if !present {
                        break;
                    }
                    n += 1;
                }
                n
            }
        };
        let last = frame_start + frame_count.saturating_sub(1) as i64;
        for (i, (f, camera)) in files.iter().zip(&cameras).enumerate() {
            let first_path = dir.join(f.frames.format(frame_start));
            let first = format!("its first frame (frame_start = {frame_start})");
            must_exist(
                &first_path,
                &manifest_path,
                format!("cameras[{i}].frames"),
                &first,
            )?;
            if let Some(m) = &f.masks {
                let p = dir.join(m.format(frame_start));
                must_exist(&p, &manifest_path, format!("cameras[{i}].masks"), &first)?;
            }
            if frame_count == 0 {
                continue;
            }
            let (w, h) = probe(&first_path)?;
            check_size(&first_path, camera, i, w, h)?;
            let what = format!("the last frame {last} of cameras[{i}]");
            let p = dir.join(f.frames.format(last));
            must_exist(&p, &manifest_path, "frame_count".into(), &what)?;
            if let Some(m) = &f.masks {
                let what = format!("the last mask {last} of cameras[{i}]");
                let p = dir.join(m.format(last));
                must_exist(&p, &manifest_path, "frame_count".into(), &what)?;
            }
        }

        // Background frames, numbered from 1.
        let mut background_count = 0usize;
        if has_background {
            let mut counts = Vec::with_capacity(files.len());
            for (i, f) in files.iter().enumerate() {
                let Some(bg) = &f.background else { continue };
                let n = match manifest.cameras[i].background_count {
                    Some(0) => {
                        return Err(invalid(
                            format!("cameras[{i}].background_count"),
                            "must be at least 1 (or omitted, to count the frames on disk)".into(),
                        ));
                    }
                    Some(n) => {
                        let n = usize::try_from(n).map_err(|_| {
                            invalid(
                                format!("cameras[{i}].background_count"),
                                format!("{n} is too large"),
                            )
                        })?;
                        must_exist(
                            &dir.join(bg.format(n as i64)),
                            &manifest_path,
                            format!("cameras[{i}].background_count"),
                            &format!("background frame {n}"),
                        )?;
                        n
                    }
                    None => {
                        let mut n = 0usize;
                        while dir.join(bg.format(n as i64 + 1)).is_file() {
                            n += 1;
                        }
                        n
                    }
                };
                let first = dir.join(bg.format(1));
                must_exist(
                    &first,
                    &manifest_path,
                    format!("cameras[{i}].background"),
                    "its first frame (background frames are numbered from 1)",
                )?;
                let (w, h) = probe(&first)?;
                check_size(&first, &cameras[i], i, w, h)?;
                counts.push((i, n));
            }
            background_count = counts[0].1;
            if let Some(&(i, n)) = counts.iter().find(|(_, n)| *n != background_count) {
                return Err(invalid(
                    format!("cameras[{i}].background_count"),
                    format!(
                        "camera {i} has {n} background frames but camera 0 has \
                         {background_count}; every camera needs the same number"
                    ),
                ));
            }
        }

        if frame_count == 0 {
            return Err(invalid(
                "frame_count".into(),
                format!("no frames found on disk from frame {frame_start}"),
            ));
        }

        let ground_truth = match &manifest.ground_truth {
            None => BTreeMap::new(),
            Some(rel) => {
                check_relative(rel).map_err(|m| invalid("ground_truth".into(), m))?;
                let path = dir.join(rel);
                must_exist(&path, &manifest_path, "ground_truth".into(), "the file")?;
                let table = read_ground_truth_csv(&path)?;
                if let Some((&n, _)) = table.iter().find(|(n, _)| **n < frame_start || **n > last) {
                    return Err(Error::Invalid {
                        path,
                        location: format!("frame {n}"),
                        message: format!(
                            "is not one of the take's frames {frame_start}..{last} \
                             (frame_start .. frame_start + frame_count − 1)"
                        ),
                    });
                }
                table
            }
        };

        let info = SequenceInfo {
            name: manifest.name.clone(),
            fps: manifest.fps,
            frame_start,
            frame_count,
            cameras,
            body,
            initial_pose,
            background_count,
            has_masks,
            has_ground_truth: manifest.ground_truth.is_some(),
        };
        Ok(Sequence {
            dir: dir.to_path_buf(),
            manifest,
            info,
            files,
            ground_truth,
            warnings,
        })
    }

    /// The folder the sequence was opened from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The manifest as read.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Warnings found while opening (e.g. a rotation re-orthonormalised), one message each,
    /// naming the file and the field. The library never prints them.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Path of frame `number` of camera `camera`, or `None` when either is out of range.
    pub fn frame_path(&self, camera: usize, number: i64) -> Option<PathBuf> {
        let f = self.files.get(camera)?;
        self.contains(number)
            .then(|| self.dir.join(f.frames.format(number)))
    }

    fn contains(&self, number: i64) -> bool {
        let offset = i128::from(number) - i128::from(self.info.frame_start);
        (0..self.info.frame_count as i128).contains(&offset)
    }

    fn check_number(&self, number: i64) -> Result<()> {
        if self.contains(number) {
            Ok(())
        } else {
            Err(Error::Argument {
                name: "frame",
                value: number.to_string(),
                expected: format!(
                    "a frame number of `{}`: {}..{}",
                    self.dir.display(),
                    self.info.frame_start,
                    self.info.frame_start + self.info.frame_count as i64 - 1
                ),
            })
        }
    }
}

impl FrameSource for Sequence {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn frame(&mut self, number: i64) -> Result<Frame> {
        self.check_number(number)?;
        let mut views = Vec::with_capacity(self.files.len());
        for (i, (f, camera)) in self.files.iter().zip(&self.info.cameras).enumerate() {
            let path = self.dir.join(f.frames.format(number));
            let image = decode_frame(&read_sized_image(&path, camera, i)?, &path)?;
            let mask = match &f.masks {
                None => None,
                Some(m) => {
                    let path = self.dir.join(m.format(number));
                    Some(decode_mask(&read_sized_image(&path, camera, i)?, &path)?)
                }
            };
            views.push(View { image, mask });
        }
        Ok(Frame { number, views })
    }

    fn background(&mut self, camera: usize, index: usize) -> Result<DynamicImage> {
        let cameras = self.info.cameras.len();
        let count = self.info.background_count;
        let Some(bg) = self.files.get(camera).and_then(|f| f.background.as_ref()) else {
            return Err(Error::Argument {
                name: "camera",
                value: camera.to_string(),
                expected: if camera < cameras {
                    format!(
                        "a camera with background frames; `{}` has none",
                        self.dir.display()
                    )
                } else {
                    format!("a camera index below {cameras}")
                },
            });
        };
        if index >= count {
            return Err(Error::Argument {
                name: "background index",
                value: index.to_string(),
                expected: format!("an index below background_count = {count}"),
            });
        }
        let path = self.dir.join(bg.format(index as i64 + 1));
        let bytes = read_sized_image(&path, &self.info.cameras[camera], camera)?;
        decode_frame(&bytes, &path)
    }

    fn ground_truth(&mut self, number: i64) -> Result<Option<Joints>> {
        self.check_number(number)?;
        Ok(self.ground_truth.get(&number).copied())
    }
}

/// The field named by a core error (`fx`, `rotation`, `body.lengths_m.thigh`).
fn core_field(e: &CoreError) -> String {
    match e {
        CoreError::NonFinite { field, .. }
        | CoreError::OutOfRange { field, .. }
        | CoreError::NotARotation { field, .. } => field.clone(),
        CoreError::InvalidSetting { name, .. } => (*name).to_string(),
        CoreError::LengthMismatch { what, .. } => (*what).to_string(),
        _ => String::new(),
    }
}

/// Checks that a file the manifest names exists: a missing one is reported against the
/// manifest's field, anything else (a folder, an empty file) against the file.
fn must_exist(path: &Path, manifest: &Path, location: String, what: &str) -> Result<()> {
    let is_image = location != "ground_truth";
    match fs::metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Err(Error::Invalid {
            path: manifest.to_path_buf(),
            location,
            message: format!(
                "{what}, `{}`, does not exist{}",
                path.display(),
                if is_image {
                    " (check the pattern and the numbering)"
                } else {
                    ""
                }
            ),
        }),
        _ if is_image => file_exists(path),
        _ => Ok(()),
    }
}

fn read_text(path: &Path) -> Result<String> {
    match fs::read_to_string(path) {
        Ok(t) => Ok(t),
        Err(e) if e.kind() == io::ErrorKind::InvalidData => Err(Error::Invalid {
            path: path.to_path_buf(),
            location: "file".into(),
            message: "is not UTF-8 text".into(),
        }),
        Err(source) => Err(Error::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// Parses the manifest text: JSON syntax errors with their line and column, then the format
/// version, then every field with its path.
fn parse_manifest(path: &Path, text: &str) -> Result<Manifest> {
    let json_error = |e: serde_json::Error| {
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let mut message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
        if message == "number out of range" {
            message.push_str(": every number must be a finite 64-bit float");
        }
        let at = format!("line {}, column {}", e.line(), e.column());
        let field = json_path_at(text, byte_offset(text, e.line(), e.column()));
        match e.classify() {
            serde_json::error::Category::Data if !field.is_empty() => Error::Invalid {
                path: path.to_path_buf(),
                location: field,
                message: format!("{message} ({at})"),
            },
            serde_json::error::Category::Data => Error::Invalid {
                path: path.to_path_buf(),
                location: at,
                message,
            },
            _ => Error::Invalid {
                path: path.to_path_buf(),
                location: at,
                message: if field.is_empty() {
                    format!("invalid JSON: {message}")
                } else {
                    format!("invalid JSON: {message} (in `{field}`)")
                },
            },
        }
    };
    let value: serde_json::Value = serde_json::from_str(text).map_err(json_error)?;
    let Some(object) = value.as_object() else {
        return Err(Error::Invalid {
            path: path.to_path_buf(),
            location: "top level".into(),
            message: "must be a JSON object `{ \"format\": \"ecpf-sequence/1\", ... }`".into(),
        });
    };
    match object.get("format") {
        Some(serde_json::Value::String(f)) if f == FORMAT => {}
        Some(serde_json::Value::String(f)) => {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                location: "format".into(),
                message: format!("unsupported format `{f}`; this version of ecpf reads `{FORMAT}`"),
            });
        }
        Some(other) => {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                location: "format".into(),
                message: format!("must be the string `{FORMAT}`, got `{other}`"),
            });
        }
        None => {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                location: "format".into(),
                message: format!("missing field `format`; expected `\"format\": \"{FORMAT}\"`"),
            });
        }
    }
    serde_json::from_str(text).map_err(json_error)
}

/// Byte offset of the last character serde_json consumed, from its 1-based line and column.
fn byte_offset(text: &str, line: usize, column: usize) -> usize {
    let mut line_start = 0;
    let mut current = 1;
    for (i, b) in text.bytes().enumerate() {
        if current >= line {
            break;
        }
        if b == b'\n' {
            current += 1;
            line_start = i + 1;
        }
    }
    (line_start + column).saturating_sub(1)
}

/// The field path (`cameras[1].fx`) of the innermost JSON value or key at byte `offset`;
/// empty at the top level. Tolerates malformed JSON (it stops where the text does) and
/// stops descending at [`MAX_PATH_DEPTH`], so no nesting can exhaust the stack.
fn json_path_at(text: &str, offset: usize) -> String {
    let mut scan = PathScan {
        bytes: text.as_bytes(),
        text,
        pos: 0,
        target: offset,
        best: None,
    };
    scan.value("", 0);
    let path = scan.best.map(|(_, p)| p).unwrap_or_default();
    shortened(&path, 60)
}

/// `text` cut to about `max` characters by leaving out its middle (`cameras[0][0]…[0][0]`).
fn shortened(text: &str, max: usize) -> String {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= max {
        return text.to_string();
    }
    let head: String = chars[..max / 2].iter().collect();
    let tail: String = chars[chars.len() - max / 2..].iter().collect();
    format!("{head}…{tail}")
}

/// Nesting depth below which [`json_path_at`] reports paths: serde_json refuses deeper JSON
/// (its recursion limit is 128), so no manifest it accepts is deeper.
const MAX_PATH_DEPTH: usize = 128;

struct PathScan<'a> {
    bytes: &'a [u8],
    text: &'a str,
    pos: usize,
    target: usize,
    best: Option<(usize, String)>,
}

impl PathScan<'_> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    fn ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    fn note(&mut self, start: usize, end: usize, depth: usize, path: &str) {
        let deeper = self.best.as_ref().is_none_or(|(d, _)| depth > *d);
        if start <= self.target && self.target < end && deeper && !path.is_empty() {
            self.best = Some((depth, path.to_string()));
        }
    }

    fn value(&mut self, path: &str, depth: usize) -> bool {
        self.ws();
        if depth > MAX_PATH_DEPTH {
            return false;
        }
        let start = self.pos;
        let ok = match self.peek() {
            Some(b'{') => self.object(path, depth),
            Some(b'[') => self.array(path, depth),
            Some(b'"') => self.string(),
            Some(_) => self.scalar(),
            None => false,
        };
        let end = if ok { self.pos } else { self.bytes.len() + 1 };
        self.note(start, end, depth, path);
        ok
    }

    fn string(&mut self) -> bool {
        self.pos += 1;
        while let Some(b) = self.peek() {
            self.pos += if b == b'\\' { 2 } else { 1 };
            if b == b'"' {
                return true;
            }
        }
        false
    }

    fn scalar(&mut self) -> bool {
        let start = self.pos;
        while let Some(b) = self.peek() {
            if matches!(b, b',' | b'}' | b']' | b':' | b' ' | b'\t' | b'\n' | b'\r') {
                break;
            }
            self.pos += 1;
        }
        self.pos > start
    }

    fn object(&mut self, path: &str, depth: usize) -> bool {
        self.pos += 1;
        self.ws();
        if self.peek() == Some(b'}') {
            self.pos += 1;
            return true;
        }
        loop {
            self.ws();
            if self.peek() != Some(b'"') {
                return false;
            }
            let key_start = self.pos;
            if !self.string() {
                return false;
            }
            let key = self
                .text
                .get(key_start + 1..self.pos - 1)
                .unwrap_or_default();
            let child = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            self.note(key_start, self.pos, depth + 1, &child);
            self.ws();
            if self.peek() != Some(b':') {
                return false;
            }
            self.pos += 1;
            if !self.value(&child, depth + 1) {
                return false;
            }
            self.ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b'}') => {
                    self.pos += 1;
                    return true;
                }
                _ => return false,
            }
        }
    }

    fn array(&mut self, path: &str, depth: usize) -> bool {
        self.pos += 1;
        self.ws();
        if self.peek() == Some(b']') {
            self.pos += 1;
            return true;
        }
        let mut index = 0usize;
        loop {
            if !self.value(&format!("{path}[{index}]"), depth + 1) {
                return false;
            }
            index += 1;
            self.ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b']') => {
                    self.pos += 1;
                    return true;
                }
                _ => return false,
            }
        }
    }
}

/// Checks that `path` is a non-empty regular file.
fn file_exists(path: &Path) -> Result<()> {
    let meta = fs::metadata(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if !meta.is_file() {
        return Err(Error::Image {
            path: path.to_path_buf(),
            message: if meta.is_dir() {
                "is a folder, expected an image file".into()
            } else {
                "is not a regular file, expected an image file".into()
            },
        });
    }
    if meta.len() == 0 {
        return Err(Error::Image {
            path: path.to_path_buf(),
            message: "is empty (0 bytes), expected a PNG or JPEG image".into(),
        });
    }
    Ok(())
}

fn image_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        message: format!("cannot decode the image: {e}"),
    }
}

/// The bytes of an image file the manifest names (a non-empty regular file).
fn read_image_file(path: &Path) -> Result<Vec<u8>> {
    file_exists(path)?;
    fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn reader<'a>(bytes: &'a [u8], path: &Path) -> Result<ImageReader<io::Cursor<&'a [u8]>>> {
    let reader = ImageReader::new(io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    match reader.format() {
        Some(ImageFormat::Png | ImageFormat::Jpeg) => Ok(reader),
        _ => Err(Error::Image {
            path: path.to_path_buf(),
            message: "is not a PNG or JPEG image".into(),
        }),
    }
}

/// Reads only the header of an image: its size.
fn probe(path: &Path) -> Result<(u32, u32)> {
    probe_image(&read_image_file(path)?, path)
}

/// The size (width, height, px) of a PNG or JPEG image from its header alone, as
/// [`Sequence::open`] checks the first frame of each camera. `path_for_errors` names the file
/// in every error.
pub fn probe_image(bytes: &[u8], path_for_errors: &Path) -> Result<(u32, u32)> {
    reader(bytes, path_for_errors)?
        .into_dimensions()
        .map_err(|e| image_error(path_for_errors, e))
}

fn decode(bytes: &[u8], path: &Path) -> Result<DynamicImage> {
    let reader = reader(bytes, path)?;
    if reader.format() == Some(ImageFormat::Jpeg) {
        // The JPEG decoder fills a truncated file's missing rows with gray instead of failing.
        check_jpeg_complete(bytes).map_err(|m| image_error(path, m))?;
    }
    reader.decode().map_err(|e| image_error(path, e))
}

/// Walks the marker segments of a JPEG file (skipping each segment by its length, and the
/// entropy-coded data after each start-of-scan) and checks that the file reaches its
/// end-of-image marker. Bytes after that marker are allowed.
fn check_jpeg_complete(bytes: &[u8]) -> std::result::Result<(), String> {
    let truncated = |at: usize| {
        format!("the JPEG data ends at byte {at} before its end-of-image marker (truncated file?)")
    };
    let len = bytes.len();
    let mut i = 2; // after the start-of-image marker, which the format guess has checked
    loop {
        // The next marker: 0xFF (any number of fill bytes) and a code.
        while i < len && bytes[i] != 0xFF {
            i += 1;
        }
        while i < len && bytes[i] == 0xFF {
            i += 1;
        }
        let Some(&code) = bytes.get(i) else {
            return Err(truncated(len));
        };
        i += 1;
        match code {
            0xD9 => return Ok(()),
            // Standalone markers: start of image, TEM, restart markers.
            0xD8 | 0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let Some(length) = bytes.get(i..i + 2) else {
            return Err(truncated(len));
        };
        let length = usize::from(u16::from_be_bytes([length[0], length[1]]));
        if length < 2 {
            return Err(format!(
                "the JPEG segment at byte {} has an impossible length {length}",
                i - 2
            ));
        }
        i += length;
        if i > len {
            return Err(truncated(len));
        }
        if code == 0xDA {
            // Entropy-coded data: 0xFF is followed by a stuffed 0x00, a restart marker, or
            // starts the next marker.
            loop {
                match (bytes.get(i), bytes.get(i + 1)) {
                    (None, _) | (Some(0xFF), None) => return Err(truncated(len)),
                    (Some(0xFF), Some(0x00 | 0xD0..=0xD7)) => i += 2,
                    (Some(0xFF), Some(_)) => break,
                    (Some(_), _) => i += 1,
                }
            }
        }
    }
}

/// Reads a frame as 8-bit gray or RGB (see the module documentation for the conversions).
/// Reads an image file of camera `index` and checks its size from the header, before it is
/// decoded, so a file whose header claims a huge image costs no more than the camera's size.
fn read_sized_image(path: &Path, camera: &Camera, index: usize) -> Result<Vec<u8>> {
    let bytes = read_image_file(path)?;
    let (w, h) = probe_image(&bytes, path)?;
    check_size(path, camera, index, w, h)?;
    Ok(bytes)
}

/// Decodes a frame or background image (PNG or JPEG, recognised by content) as 8-bit gray or
/// RGB, with the conversions of the [module documentation](self); this is what
/// [`FrameSource::frame`] of a [`Sequence`] does with each file. `path_for_errors` names the
/// file in every error.
pub fn decode_frame(bytes: &[u8], path_for_errors: &Path) -> Result<DynamicImage> {
    let path = path_for_errors;
    Ok(match decode(bytes, path)? {
        img @ (DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_)) => img,
        img @ (DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)) => DynamicImage::ImageLuma8(img.to_luma8()),
        img @ (DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_)) => DynamicImage::ImageRgb8(img.to_rgb8()),
        other => {
            return Err(Error::Image {
                path: path.to_path_buf(),
                message: format!(
                    "has an unsupported pixel type {:?}; expected 8- or 16-bit gray or RGB",
                    other.color()
                ),
            });
        }
    })
}

/// Foreground (255) where any of the first `colour` channels is above zero.
fn threshold<P: Pixel>(img: &ImageBuffer<P, Vec<P::Subpixel>>, colour: usize) -> GrayImage
where
    P::Subpixel: Primitive,
{
    let zero = <P::Subpixel as Primitive>::DEFAULT_MIN_VALUE;
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let channels = img.get_pixel(x, y).channels();
        let on = channels.iter().take(colour).any(|&v| v > zero);
        image::Luma([if on { 255 } else { 0 }])
    })
}

/// Decodes a foreground mask (PNG or JPEG): 255 where any colour channel is above 0 at the
/// file's own bit depth (alpha ignored), else 0; this is what [`FrameSource::frame`] of a
/// [`Sequence`] does with each mask file. `path_for_errors` names the file in every error.
pub fn decode_mask(bytes: &[u8], path_for_errors: &Path) -> Result<GrayImage> {
    let path = path_for_errors;
    Ok(match decode(bytes, path)? {
        DynamicImage::ImageLuma8(m) => threshold(&m, 1),
        DynamicImage::ImageLumaA8(m) => threshold(&m, 1),
        DynamicImage::ImageRgb8(m) => threshold(&m, 3),
        DynamicImage::ImageRgba8(m) => threshold(&m, 3),
        DynamicImage::ImageLuma16(m) => threshold(&m, 1),
        DynamicImage::ImageLumaA16(m) => threshold(&m, 1),
        DynamicImage::ImageRgb16(m) => threshold(&m, 3),
        DynamicImage::ImageRgba16(m) => threshold(&m, 3),
        other => {
            return Err(Error::Image {
                path: path.to_path_buf(),
                message: format!(
                    "has an unsupported pixel type {:?} for a mask; expected gray or RGB",
                    other.color()
                ),
            });
        }
    })
}

fn check_size(path: &Path, camera: &Camera, index: usize, width: u32, height: u32) -> Result<()> {
    if (width, height) == (camera.width_px(), camera.height_px()) {
        Ok(())
    } else {
        Err(Error::Image {
            path: path.to_path_buf(),
            message: format!(
                "is {width}×{height} px, but sequence.json gives cameras[{index}] \
                 (`{}`) {}×{} px (width × height)",
                camera.name(),
                camera.width_px(),
                camera.height_px()
            ),
        })
    }
}

/// Reads a ground-truth CSV (`frame,joint,x,y,z`, metres) into a map from frame number to
/// the 15 joints in format order. Every frame listed must have all 15 joints exactly once.
/// Errors name the file and the line. The file is read line by line, so only the table itself
/// (about 500 bytes per frame while it is checked) is held, never the whole text.
pub fn read_ground_truth_csv(path: &Path) -> Result<BTreeMap<i64, Joints>> {
    use std::io::BufRead;
    let file = fs::File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut table = GroundTruthTable::new(path);
    for (i, line) in io::BufReader::new(file).lines().enumerate() {
        match line {
            Ok(l) => table.row(i + 1, &l)?,
            Err(e) if e.kind() == io::ErrorKind::InvalidData => {
                return Err(Error::Invalid {
                    path: path.to_path_buf(),
                    location: format!("line {}", i + 1),
                    message: "is not UTF-8 text".into(),
                });
            }
            Err(source) => {
                return Err(Error::Io {
                    path: path.to_path_buf(),
                    source,
                });
            }
        }
    }
    table.finish()
}

/// Parses the text of a ground-truth CSV as [`read_ground_truth_csv`] does; `path_for_errors`
/// names the file in every error.
pub fn parse_ground_truth_csv(text: &str, path_for_errors: &Path) -> Result<BTreeMap<i64, Joints>> {
    let mut table = GroundTruthTable::new(path_for_errors);
    for (i, line) in text.lines().enumerate() {
        table.row(i + 1, line)?;
    }
    table.finish()
}

/// A ground-truth CSV being read row by row: per frame, its first line, the line of each
/// joint given so far (0 = not yet) and the joints.
struct GroundTruthTable<'a> {
    path: &'a Path,
    header_seen: bool,
    frames: BTreeMap<i64, (usize, [usize; JOINT_COUNT], Joints)>,
}

impl<'a> GroundTruthTable<'a> {
    fn new(path: &'a Path) -> Self {
        Self {
            path,
            header_seen: false,
            frames: BTreeMap::new(),
        }
    }

    fn at(&self, line: usize, message: String) -> Error {
        Error::Invalid {
            path: self.path.to_path_buf(),
            location: format!("line {line}"),
            message,
        }
    }

    /// Reads line number `line` (from 1).
    fn row(&mut self, line: usize, text: &str) -> Result<()> {
        if !self.header_seen {
            let header = text.strip_prefix('\u{feff}').unwrap_or(text);
            if header.trim_end_matches('\r') != GROUND_TRUTH_HEADER {
                return Err(self.at(
                    1,
                    format!("header is `{header}`, expected `{GROUND_TRUTH_HEADER}`"),
                ));
            }
            self.header_seen = true;
            return Ok(());
        }
        let row = text.trim_end_matches('\r');
        if row.trim().is_empty() {
            return Ok(());
        }
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != 5 {
            return Err(self.at(
                line,
                format!(
                    "expected 5 comma-separated fields `{GROUND_TRUTH_HEADER}`, got {}",
                    fields.len()
                ),
            ));
        }
        let frame: i64 = fields[0].parse().map_err(|_| {
            self.at(
                line,
                format!(
                    "`frame` must be an integer frame number, got `{}`",
                    fields[0]
                ),
            )
        })?;
        let joint = Joint::from_name(fields[1]).ok_or_else(|| {
            let names: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
            self.at(
                line,
                format!(
                    "unknown joint `{}`; expected one of {}",
                    fields[1],
                    names.join(", ")
                ),
            )
        })?;
        let mut xyz = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let text = fields[2 + k];
            let v: f64 = text.parse().map_err(|_| {
                self.at(
                    line,
                    format!("`{name}` must be a number in metres, got `{text}`"),
                )
            })?;
            if !v.is_finite() {
                return Err(self.at(line, format!("`{name}` must be finite, got `{text}`")));
            }
            xyz[k] = v;
        }
        let entry = self.frames.entry(frame).or_insert((
            line,
            [0; JOINT_COUNT],
            [Pt3::origin(); JOINT_COUNT],
        ));
        let first = entry.1[joint.index()];
        if first > 0 {
            return Err(self.at(
                line,
                format!(
                    "duplicate row for frame {frame}, joint `{}` (first given on line {first})",
                    joint.name()
                ),
            ));
        }
        entry.1[joint.index()] = line;
        entry.2[joint.index()] = Pt3::new(xyz[0], xyz[1], xyz[2]);
        Ok(())
    }

    /// The table, once every frame is checked to have all its joints.
    fn finish(self) -> Result<BTreeMap<i64, Joints>> {
        if !self.header_seen {
            return Err(self.at(
                1,
                format!("the file is empty; expected the header `{GROUND_TRUTH_HEADER}`"),
            ));
        }
        for (frame, (line, lines, _)) in &self.frames {
            let missing: Vec<&str> = Joint::ALL
                .iter()
                .filter(|j| lines[j.index()] == 0)
                .map(|j| j.name())
                .collect();
            if !missing.is_empty() {
                return Err(self.at(
                    *line,
                    format!(
                        "frame {frame} has {} of the {JOINT_COUNT} joints; missing: {} (leave a \
                         frame out entirely when its motion capture is invalid)",
                        JOINT_COUNT - missing.len(),
                        missing.join(", ")
                    ),
                ));
            }
        }
        Ok(self
            .frames
            .into_iter()
            .map(|(frame, (_, _, joints))| (frame, joints))
            .collect())
    }
}

/// Options of [`write_sequence`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Replace an existing non-empty folder (only once the new one is complete).
    pub force: bool,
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
    write_into(source, &info, frames, staging.path())?;
    staging.commit_dir(options.force)
}

fn check_selection(info: &SequenceInfo, frames: &[i64]) -> Result<()> {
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

fn write_png(path: &Path, image: &DynamicImage) -> Result<()> {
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
fn storable(image: DynamicImage) -> DynamicImage {
    match image {
        img @ (DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_)) => img,
        img @ (DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)) => DynamicImage::ImageLuma8(img.to_luma8()),
        img => DynamicImage::ImageRgb8(img.to_rgb8()),
    }
}

fn mkdir(path: &Path) -> Result<()> {
    fs::create_dir_all(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_into(
    source: &mut dyn FrameSource,
    info: &SequenceInfo,
    frames: &[i64],
    tmp: &Path,
) -> Result<()> {
    let pattern = |folder: &str| format!("{folder}/%06d.png");
    let names: Vec<String> = (1..=info.cameras.len())
        .map(|i| format!("cam{i}"))
        .collect();
    let frame_pattern = FramePattern {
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
                write_png(&path, &image)?;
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
            write_png(&path, &image)?;
            if info.has_masks {
                let path = tmp
                    .join(format!("{}_fg", names[c]))
                    .join(frame_pattern.format(written));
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
                masks: info.has_masks.then(|| pattern(&format!("{name}_fg"))),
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
        body: Some(info.body),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_format_like_printf() {
        let p = FramePattern::parse("cam1/%06d.png").unwrap();
        assert_eq!(p.format(7), "cam1/000007.png");
        assert_eq!(p.format(-5), "cam1/-00005.png");
        assert_eq!(p.format(1234567), "cam1/1234567.png");
        let p = FramePattern::parse("a%%b/%d.jpg").unwrap();
        assert_eq!(p.format(12), "a%b/12.jpg");
        for bad in [
            "cam1/000001.png",
            "%d/%d.png",
            "%6d.png",
            "%s.png",
            "%0d.png",
            "/abs/%d.png",
            "../x/%d.png",
            "",
            "x%",
        ] {
            assert!(FramePattern::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn json_paths_point_at_fields() {
        let text = "{\"a\": 1, \"cameras\": [{\"fx\": 2}, {\"fx\": \"q\"}]}";
        let at = text.find("\"q\"").unwrap() + 2;
        assert_eq!(json_path_at(text, at), "cameras[1].fx");
        assert_eq!(json_path_at(text, 2), "a");
    }

    #[test]
    fn truncated_jpegs_are_refused() {
        let image = image::RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, ((x ^ y) * 3) as u8])
        });
        let mut bytes = io::Cursor::new(Vec::new());
        image.write_to(&mut bytes, ImageFormat::Jpeg).unwrap();
        let bytes = bytes.into_inner();
        assert_eq!(check_jpeg_complete(&bytes), Ok(()));
        let mut trailing = bytes.clone();
        trailing.extend_from_slice(b"trailer");
        assert_eq!(check_jpeg_complete(&trailing), Ok(()));
        for keep in 3..bytes.len() - 1 {
            let message = check_jpeg_complete(&bytes[..keep]).unwrap_err();
            assert!(message.contains("truncated"), "{keep}: {message}");
        }
        let path = Path::new("cam1/000003.jpg");
        let half = decode(&bytes[..bytes.len() / 2], path)
            .unwrap_err()
            .to_string();
        assert!(
            half.contains("cam1/000003.jpg") && half.contains("truncated"),
            "{half}"
        );
        assert!(decode(&bytes, path).is_ok());
    }
}
