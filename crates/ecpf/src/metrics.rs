//! Error metrics in the HumanEva convention: per frame, the mean Euclidean distance over the 15
//! joints in millimetres and the mean 2D reprojection error in pixels per camera; per sequence,
//! mean, median, p90, max, the share of frames under 100 mm and the frames skipped for missing
//! ground truth.
//!
//! A monocular tracker's error has two parts that fail for different reasons, so each frame
//! also reports them apart: the posture ([`root_aligned_error_mm`], the error with the
//! pelvises made to coincide, the "root-relative" error of the monocular literature) and the
//! distance ([`pelvis_depth_error_mm`], the pelvis's signed error along the first camera's line
//! of sight, which one view sees only through the body's size and its feet on the floor).

use ecpf_core::{Camera, Real};
use serde::Serialize;

use crate::source::Joints;

/// Mean 3D distance between corresponding joints, mm (the HumanEva error of one frame).
pub fn joint_error_mm(estimate: &Joints, truth: &Joints) -> Real {
    ecpf_core::mean_joint_error_mm(estimate, truth)
}

/// Mean 3D distance between corresponding joints after moving the estimate so its pelvis is
/// the truth's, mm: the error of the posture alone, wherever the body is
/// ([`ecpf_core::root_aligned_joint_error_mm`]).
pub fn root_aligned_error_mm(estimate: &Joints, truth: &Joints) -> Real {
    ecpf_core::root_aligned_joint_error_mm(estimate, truth)
}

/// Signed error of the estimated pelvis along `camera`'s line of sight through the true
/// pelvis, mm: positive when the estimate is too far. `None` when the true pelvis is at the
/// camera centre.
pub fn pelvis_depth_error_mm(camera: &Camera, estimate: &Joints, truth: &Joints) -> Option<Real> {
    let ray = (truth[0] - camera.center_in_world()).try_normalize(1e-9)?;
    Some(1000.0 * (estimate[0] - truth[0]).dot(&ray))
}

/// Mean 2D distance between the projections of corresponding joints in `camera`, px, over the
/// joints where both project (in front of the camera). `None` when none does.
pub fn reprojection_error_px(camera: &Camera, estimate: &Joints, truth: &Joints) -> Option<Real> {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (a, b) in estimate.iter().zip(truth) {
        if let (Some(pa), Some(pb)) = (camera.project(a), camera.project(b)) {
            sum += (pa - pb).norm();
            count += 1;
        }
    }
    (count > 0).then(|| sum / count as Real)
}

/// How far a joint may move from one frame's estimate to the next without a re-initialisation
/// before the track counts as having jumped, m per frame interval of the take (15 m/s at
/// 30 Hz: no body part moves so fast).
pub const JUMP_LIMIT_M: Real = 0.5;

/// Whether some joint moved more than [`JUMP_LIMIT_M`] per frame interval between two
/// estimates `frames_apart` frames of the take apart (1 for consecutive frames; more across
/// dropped or skipped frames).
pub fn track_jumped(previous: &Joints, current: &Joints, frames_apart: i64) -> bool {
    let limit_m = JUMP_LIMIT_M * frames_apart.max(1) as Real;
    previous
        .iter()
        .zip(current)
        .any(|(a, b)| (a - b).norm() > limit_m)
}

/// The errors of one frame, aligned with the tracker's output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameError {
    /// The source's frame number.
    pub frame: i64,
    /// Mean 3D joint error, mm; `None` where the frame has no ground truth.
    pub error_mm: Option<Real>,
    /// Mean 3D joint error with the pelvises made to coincide, mm ([`root_aligned_error_mm`]).
    pub root_aligned_error_mm: Option<Real>,
    /// Signed pelvis error along the first camera's line of sight, mm
    /// ([`pelvis_depth_error_mm`]).
    pub pelvis_depth_error_mm: Option<Real>,
    /// Mean 2D reprojection error per camera, px; `None` per camera where it cannot be
    /// computed, empty where the frame has no ground truth.
    pub reprojection_px: Vec<Option<Real>>,
}

impl FrameError {
    /// The errors of `estimate` against `truth` (if any) in every camera (the first camera's
    /// line of sight for the pelvis depth).
    pub fn new(frame: i64, estimate: &Joints, truth: Option<&Joints>, cameras: &[Camera]) -> Self {
        match truth {
            Some(t) => Self {
                frame,
                error_mm: Some(joint_error_mm(estimate, t)),
                root_aligned_error_mm: Some(root_aligned_error_mm(estimate, t)),
                pelvis_depth_error_mm: cameras
                    .first()
                    .and_then(|c| pelvis_depth_error_mm(c, estimate, t)),
                reprojection_px: cameras
                    .iter()
                    .map(|c| reprojection_error_px(c, estimate, t))
                    .collect(),
            },
            None => Self::without_figures(frame),
        }
    }

    /// A frame with no error figures: no ground truth, or no estimate to score.
    pub fn without_figures(frame: i64) -> Self {
        Self {
            frame,
            error_mm: None,
            root_aligned_error_mm: None,
            pelvis_depth_error_mm: None,
            reprojection_px: Vec::new(),
        }
    }
}

/// Per-sequence statistics of the 3D error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorSummary {
    /// Frames tracked.
    pub frames: usize,
    /// Frames with ground truth (those the statistics cover).
    pub evaluated: usize,
    /// Frames without ground truth, left out of every figure.
    pub skipped: usize,
    /// Mean error, mm (`None` when nothing was evaluated, as for the other figures).
    pub mean_mm: Option<Real>,
    /// Median error, mm.
    pub median_mm: Option<Real>,
    /// 90th percentile, mm.
    pub p90_mm: Option<Real>,
    /// Largest error, mm.
    pub max_mm: Option<Real>,
    /// Share of evaluated frames with an error under 100 mm, in [0, 1].
    pub share_under_100mm: Option<Real>,
    /// Mean root-aligned (posture) error, mm.
    pub root_aligned_mean_mm: Option<Real>,
    /// Mean absolute pelvis error along the first camera's line of sight, mm.
    pub pelvis_depth_mean_abs_mm: Option<Real>,
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values by linear interpolation between closest ranks
/// (the default of NumPy's `percentile`).
pub fn quantile_sorted(sorted: &[Real], q: Real) -> Option<Real> {
    if sorted.is_empty() {
        return None;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as Real;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as Real;
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * frac)
}

impl ErrorSummary {
    /// Summarises a per-frame series.
    pub fn from_frames(frames: &[FrameError]) -> Self {
        let mut values: Vec<Real> = frames
            .iter()
            .filter_map(|f| f.error_mm)
            .filter(|v| v.is_finite())
            .collect();
        values.sort_by(Real::total_cmp);
        let evaluated = values.len();
        let mean = (evaluated > 0).then(|| values.iter().sum::<Real>() / evaluated as Real);
        let under = values.iter().filter(|&&v| v < 100.0).count();
        let mean_of = |part: fn(&FrameError) -> Option<Real>| {
            let v: Vec<Real> = frames
                .iter()
                .filter_map(part)
                .filter(|v| v.is_finite())
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<Real>() / v.len() as Real)
        };
        Self {
            frames: frames.len(),
            evaluated,
            skipped: frames.len() - evaluated,
            mean_mm: mean,
            median_mm: quantile_sorted(&values, 0.5),
            p90_mm: quantile_sorted(&values, 0.9),
            max_mm: values.last().copied(),
            share_under_100mm: (evaluated > 0).then(|| under as Real / evaluated as Real),
            root_aligned_mean_mm: mean_of(|f| f.root_aligned_error_mm),
            pelvis_depth_mean_abs_mm: mean_of(|f| f.pelvis_depth_error_mm.map(Real::abs)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::{JOINT_COUNT, Pt3};

    #[test]
    fn a_jump_is_one_joint_moving_more_than_the_limit() {
        let before: Joints = [Pt3::new(1.0, 2.0, 0.5); JOINT_COUNT];
        let mut after = before;
        after[3].x += 0.9 * JUMP_LIMIT_M;
        assert!(!track_jumped(&before, &after, 1));
        after[14].z += 1.1 * JUMP_LIMIT_M;
        assert!(track_jumped(&before, &after, 1));
        // Across dropped frames the limit grows with the frames between.
        assert!(!track_jumped(&before, &after, 2));
        after[14].z += 1.0 * JUMP_LIMIT_M;
        assert!(track_jumped(&before, &after, 2));
    }
}
