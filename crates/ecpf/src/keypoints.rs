//! Scoring a run against 2D keypoints: for footage without 3D ground truth, the joints of
//! another method (a learned 2D detector, hand labels) in camera 0's pixels.
//!
//! The file is a CSV with the header `frame,joint,x_px,y_px` and an optional fifth column
//! `visibility` (in [0, 1]); `frame` is the frame number as in the sequence's patterns, `joint`
//! one of the format's 15 joint names (`l_wrist`, ...: the person's own left), `x_px y_px` the
//! pixel of the stored frame (origin at the top-left corner, `x` to the right). Joints and
//! frames may be missing; only those the file gives are scored. Rows whose visibility is below
//! the scorer's threshold are left out.
//!
//! [`KeypointScorer`] projects each estimate's joints with the tracker's camera 0 and compares
//! them with the file's; [`KeypointScorer::summary`] gives the median, p90 and mean pixel
//! distance over every scored joint of every frame. The run loop scores a run when
//! [`crate::run::RunOptions::keypoints`] is set (`ecpf run --keypoints FILE`), and the scorer is
//! also a [`FrameSink`] for a loop of your own.
//!
//! ```
//! use std::path::Path;
//! let text = "frame,joint,x_px,y_px,visibility\n1,l_wrist,320.5,200,0.9\n1,r_ankle,300,410,0.2\n";
//! let keypoints = ecpf::keypoints::parse_keypoints_csv(text, Path::new("ref.csv"))?;
//! assert_eq!(keypoints.frames(), 1);
//! assert!(ecpf::keypoints::parse_keypoints_csv("frame,joint,x_px,y_px\n1,wrist,1,2\n", Path::new("ref.csv")).is_err());
//! # Ok::<(), ecpf::Error>(())
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use ecpf_core::{Camera, JOINT_COUNT, Joint, Pt2, Real};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::metrics::quantile_sorted;
use crate::run::{FrameRecord, FrameSink};
use crate::source::Joints;

/// One joint's reference pixel and how visible the reference method says it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Pixel of the stored frame, px.
    pub px: Pt2,
    /// Visibility in [0, 1] (1 when the file has no such column).
    pub visibility: Real,
}

/// The reference keypoints of a take: per frame number, each joint's keypoint if given.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Keypoints {
    frames: BTreeMap<i64, [Option<Keypoint>; JOINT_COUNT]>,
}

impl Keypoints {
    /// The number of frames with at least one keypoint.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// The keypoints of frame `number`, by [`Joint::index`].
    pub fn frame(&self, number: i64) -> Option<&[Option<Keypoint>; JOINT_COUNT]> {
        self.frames.get(&number)
    }
}

/// Reads a keypoint CSV (see the module docs); errors name the file, the line and the field.
pub fn read_keypoints_csv(path: &Path) -> Result<Keypoints> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_keypoints_csv(&text, path)
}

/// Parses a keypoint CSV's text; `path_for_errors` names the file in every error.
pub fn parse_keypoints_csv(text: &str, path_for_errors: &Path) -> Result<Keypoints> {
    let bad = |line: usize, message: String| Error::Invalid {
        path: path_for_errors.to_path_buf(),
        location: format!("line {line}"),
        message,
    };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let (_, header) = lines.next().ok_or_else(|| {
        bad(
            1,
            "empty file (expected the header frame,joint,x_px,y_px)".into(),
        )
    })?;
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let with_visibility = match columns.as_slice() {
        ["frame", "joint", "x_px", "y_px"] => false,
        ["frame", "joint", "x_px", "y_px", "visibility"] => true,
        _ => {
            return Err(bad(
                1,
                format!("header `{header}`: expected frame,joint,x_px,y_px[,visibility]"),
            ));
        }
    };
    let mut keypoints = Keypoints::default();
    for (number, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != columns.len() {
            return Err(bad(
                number,
                format!("{} fields, expected {}", fields.len(), columns.len()),
            ));
        }
        let frame: i64 = fields[0]
            .parse()
            .map_err(|_| bad(number, format!("frame `{}` is not an integer", fields[0])))?;
        let joint = Joint::ALL
            .into_iter()
            .find(|j| j.name() == fields[1])
            .ok_or_else(|| bad(number, format!("joint `{}` is not a joint name", fields[1])))?;
        let value = |k: usize, name: &str| -> Result<Real> {
            fields[k]
                .parse::<Real>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad(
                        number,
                        format!("{name} `{}` is not a finite number", fields[k]),
                    )
                })
        };
        let px = Pt2::new(value(2, "x_px")?, value(3, "y_px")?);
        let visibility = if with_visibility {
            let v = value(4, "visibility")?;
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(number, format!("visibility {v} is outside [0, 1]")));
            }
            v
        } else {
            1.0
        };
        let slot = &mut keypoints.frames.entry(frame).or_insert([None; JOINT_COUNT])[joint.index()];
        if slot.is_some() {
            return Err(bad(
                number,
                format!("frame {frame} gives joint `{}` twice", joint.name()),
            ));
        }
        *slot = Some(Keypoint { px, visibility });
    }
    Ok(keypoints)
}

/// The 2D distances of a run's joints to the reference keypoints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KeypointSummary {
    /// Frames with an estimate and at least one scored keypoint.
    pub frames_scored: usize,
    /// Joints scored, over all frames.
    pub joints_scored: usize,
    /// Frames of the reference the run gave no estimate for (or did not track).
    pub frames_missed: usize,
    /// Median distance, px (`None` when nothing was scored, as for the others).
    pub median_px: Option<Real>,
    /// 90th percentile, px.
    pub p90_px: Option<Real>,
    /// Mean distance, px.
    pub mean_px: Option<Real>,
}

/// Scores estimates against reference keypoints (module docs): a [`FrameSink`], and what
/// [`crate::run::RunOptions::keypoints`] runs inside the loop.
#[derive(Debug, Clone)]
pub struct KeypointScorer {
    reference: Keypoints,
    min_visibility: Real,
    distances_px: Vec<Real>,
    frames_scored: usize,
}

impl KeypointScorer {
    /// Scores against `reference`, leaving out keypoints less visible than `min_visibility`.
    pub fn new(reference: Keypoints, min_visibility: Real) -> Self {
        Self {
            reference,
            min_visibility,
            distances_px: Vec::new(),
            frames_scored: 0,
        }
    }

    /// Scores the estimate `joints_in_world` of frame `number` seen by `camera`.
    pub fn score(&mut self, number: i64, joints_in_world: &Joints, camera: &Camera) {
        let Some(reference) = self.reference.frame(number) else {
            return;
        };
        let before = self.distances_px.len();
        for (keypoint, joint) in reference.iter().zip(joints_in_world) {
            if let (Some(k), Some(p)) = (keypoint, camera.project(joint))
                && k.visibility >= self.min_visibility
            {
                self.distances_px.push((p - k.px).norm());
            }
        }
        if self.distances_px.len() > before {
            self.frames_scored += 1;
        }
    }

    /// The figures so far.
    pub fn summary(&self) -> KeypointSummary {
        let mut sorted = self.distances_px.clone();
        sorted.sort_by(Real::total_cmp);
        let n = sorted.len();
        KeypointSummary {
            frames_scored: self.frames_scored,
            joints_scored: n,
            frames_missed: self.reference.frames().saturating_sub(self.frames_scored),
            median_px: quantile_sorted(&sorted, 0.5),
            p90_px: quantile_sorted(&sorted, 0.9),
            mean_px: (n > 0).then(|| sorted.iter().sum::<Real>() / n as Real),
        }
    }
}

impl FrameSink for KeypointScorer {
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<()> {
        if let (Some(joints), Some(camera)) = (&record.result.joints_in_world, record.rig.first()) {
            self.score(record.number, joints, camera);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::{Intrinsics, Pt3};

    fn camera() -> Camera {
        let k = Intrinsics {
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
        };
        Camera::look_at(
            "cam",
            640,
            480,
            k,
            Pt3::new(0.0, -5.0, 1.0),
            Pt3::new(0.0, 0.0, 1.0),
        )
        .unwrap()
    }

    fn error_text(text: &str) -> String {
        parse_keypoints_csv(text, Path::new("ref.csv"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn errors_name_the_file_and_the_line() {
        let e = error_text("frame,joint,x_px,y_px\n1,l_wrist,1,2\n2,l_wrist,x,2\n");
        assert!(
            e.contains("ref.csv") && e.contains("line 3") && e.contains("x_px"),
            "{e}"
        );
        let e = error_text("frame,joint,x,y\n");
        assert!(e.contains("line 1") && e.contains("header"), "{e}");
        let e = error_text("frame,joint,x_px,y_px\n1,l_wrist,1,2\n1,l_wrist,3,4\n");
        assert!(e.contains("line 3") && e.contains("twice"), "{e}");
        let e = error_text("frame,joint,x_px,y_px,visibility\n1,l_wrist,1,2,1.5\n");
        assert!(e.contains("line 2") && e.contains("visibility"), "{e}");
        let e = error_text("frame,joint,x_px,y_px\n1,l_wrist,1\n");
        assert!(e.contains("line 2") && e.contains("fields"), "{e}");
        let e = error_text("frame,joint,x_px,y_px\n1,l_wrist,inf,2\n");
        assert!(e.contains("finite"), "{e}");
        assert!(error_text("").contains("empty"));
    }

    #[test]
    fn scores_distances_in_camera_pixels_and_leaves_out_the_invisible() {
        let camera = camera();
        let joints: Joints = std::array::from_fn(|i| Pt3::new(0.1 * i as Real - 0.7, 0.0, 1.0));
        let wrist = camera.project(&joints[Joint::LWrist.index()]).unwrap();
        let ankle = camera.project(&joints[Joint::RAnkle.index()]).unwrap();
        let text = format!(
            "frame,joint,x_px,y_px,visibility\n\
             5,l_wrist,{},{},1\n\
             5,r_ankle,{},{},0.9\n\
             5,head,0,0,0.1\n\
             6,l_wrist,0,0,1\n",
            wrist.x + 3.0,
            wrist.y + 4.0,
            ankle.x,
            ankle.y,
        );
        let reference = parse_keypoints_csv(&text, Path::new("ref.csv")).unwrap();
        let mut scorer = KeypointScorer::new(reference, 0.5);
        scorer.score(5, &joints, &camera);
        scorer.score(7, &joints, &camera);
        let s = scorer.summary();
        assert_eq!(
            (s.frames_scored, s.joints_scored, s.frames_missed),
            (1, 2, 1)
        );
        assert!((s.mean_px.unwrap() - 2.5).abs() < 1e-9, "{s:?}");
        assert!(s.p90_px.unwrap() > 4.0 && s.p90_px.unwrap() <= 5.0 + 1e-9);
        let empty = KeypointScorer::new(Keypoints::default(), 0.5).summary();
        assert_eq!((empty.median_px, empty.joints_scored), (None, 0));
    }
}
