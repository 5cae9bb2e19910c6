//! The manifest `sequence.json`: its fields, parsing with errors that name the field or the line,
//! and the checks `Sequence::open` makes before it reads a frame.

use std::fs;
use std::io::{self};
use std::path::{Component, Path};

use ecpf_core::{BodyShape, BodyState, Camera, CoreError, Distortion, Intrinsics, STATE_DIM};
use serde::{Deserialize, Serialize};

use super::folder::file_exists;
use super::json_path::json_path_at;
use super::{FORMAT, ROTATION_WARNING};
use crate::error::{Error, Result};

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
    pub(super) text: String,
    pub(super) prefix: String,
    pub(super) width: usize,
    pub(super) suffix: String,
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
pub(super) fn check_relative(text: &str) -> std::result::Result<(), String> {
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
pub(super) struct CameraFiles {
    pub(super) frames: FramePattern,
    pub(super) background: Option<FramePattern>,
    pub(super) masks: Option<FramePattern>,
}

/// What [`Manifest::check`] derives from a manifest: everything [`Sequence::open`](crate::sequence::Sequence::open) needs that
/// does not depend on the files on disk.
#[derive(Debug)]
pub(super) struct CheckedManifest {
    pub(super) cameras: Vec<Camera>,
    pub(super) files: Vec<CameraFiles>,
    pub(super) body: BodyShape,
    pub(super) body_given: bool,
    pub(super) initial_pose: Option<BodyState>,
    pub(super) has_masks: bool,
    pub(super) has_background: bool,
    pub(super) warnings: Vec<String>,
}

impl Manifest {
    /// Parses the text of a `sequence.json`: JSON syntax errors with their line and column,
    /// then the `format` version, then every field with its path (`cameras[1].fx`).
    /// `path_for_errors` names the file in every error. Checks only the JSON's shape; see
    /// [`Manifest::validate`] for the values. [`Sequence::open`](crate::sequence::Sequence::open) reads the manifest with this.
    pub fn parse_json(text: &str, path_for_errors: &Path) -> Result<Manifest> {
        parse_manifest(path_for_errors, text)
    }

    /// Checks every value that needs no file on disk, as [`Sequence::open`](crate::sequence::Sequence::open) does: `fps`,
    /// `frame_count`, each camera's calibration and patterns, the body, `initial_pose`, and
    /// that masks and backgrounds are given for every camera or none. Returns the warnings
    /// (e.g. a rotation re-orthonormalised); errors name `path_for_errors` and the field.
    pub fn validate(&self, path_for_errors: &Path) -> Result<Vec<String>> {
        Ok(self.check(path_for_errors)?.warnings)
    }

    pub(super) fn check(&self, manifest_path: &Path) -> Result<CheckedManifest> {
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

        let body_given = self.body.is_some();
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
            body_given,
            initial_pose,
            has_masks,
            has_background,
            warnings,
        })
    }
}

/// The field named by a core error (`fx`, `rotation`, `body.lengths_m.thigh`).
pub(super) fn core_field(e: &CoreError) -> String {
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
pub(super) fn must_exist(path: &Path, manifest: &Path, location: String, what: &str) -> Result<()> {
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

pub(super) fn read_text(path: &Path) -> Result<String> {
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
pub(super) fn parse_manifest(path: &Path, text: &str) -> Result<Manifest> {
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
pub(super) fn byte_offset(text: &str, line: usize, column: usize) -> usize {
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
}
