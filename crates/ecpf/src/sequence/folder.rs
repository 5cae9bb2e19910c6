//! A sequence folder opened for reading ([`Sequence`]): the checked manifest, the ground truth,
//! and frames streamed from disk on demand.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use image::DynamicImage;

use super::MANIFEST_FILE;
use super::ground_truth::read_ground_truth_csv;
use super::images::{check_size, decode_frame, decode_mask, probe, read_sized_image};
use super::manifest::{
    CameraFiles, CheckedManifest, Manifest, check_relative, must_exist, read_text,
};
use crate::error::{Error, Result};
use crate::source::{Frame, FrameSource, Joints, SequenceInfo, View, pick_views};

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
            body_given,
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
            body_given,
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
        let all: Vec<usize> = (0..self.files.len()).collect();
        self.frame_of_cameras(number, &all)
    }

    fn frame_of_cameras(&mut self, number: i64, cameras: &[usize]) -> Result<Frame> {
        self.check_number(number)?;
        let mut views: Vec<Option<View>> = vec![None; self.files.len()];
        for (i, (f, camera)) in self.files.iter().zip(&self.info.cameras).enumerate() {
            if !cameras.contains(&i) {
                continue;
            }
            let path = self.dir.join(f.frames.format(number));
            let image = decode_frame(&read_sized_image(&path, camera, i)?, &path)?;
            let mask = match &f.masks {
                None => None,
                Some(m) => {
                    let path = self.dir.join(m.format(number));
                    Some(decode_mask(&read_sized_image(&path, camera, i)?, &path)?)
                }
            };
            views[i] = Some(View { image, mask });
        }
        let views = pick_views(views, cameras)?;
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

/// Checks that `path` is a non-empty regular file.
pub(super) fn file_exists(path: &Path) -> Result<()> {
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
