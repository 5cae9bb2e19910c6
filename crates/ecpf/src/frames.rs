//! The paper's frame manipulations: select a range, delete frames, keep every K-th.
//!
//! They apply in that order, the same way to built-in takes and to sequence folders, and frame
//! numbers stay the source's. Ranges are written `A..B` and include both ends.
//!
//! The experiment of §5.1.1 of the paper, "the first 200 frames with frames 154–178 deleted",
//! is `--frames 1..200 --drop 154..178` on a take numbered from 1:
//!
//! ```
//! use ecpf::frames::{FrameSelection, parse_range};
//!
//! let selection = FrameSelection {
//!     frames: Some(parse_range("--frames", "1..200")?),
//!     drop: vec![parse_range("--drop", "154..178")?],
//!     every: None,
//! };
//! let kept = selection.apply(1, 400)?;
//! assert_eq!(kept.len(), 200 - 25);
//! assert_eq!(kept[152..154], [153, 179]);
//! # Ok::<(), ecpf::Error>(())
//! ```
//!
//! `--every 4` turns a 60 Hz take into 15 Hz by keeping frames 1, 5, 9, … of a take numbered
//! from 1.

use crate::error::{Error, Result};

/// Which source frames to use: `--frames`, then `--drop`, then `--every`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FrameSelection {
    /// `--frames A..B`: keep only source frames A to B (inclusive); `None` keeps the take.
    pub frames: Option<(i64, i64)>,
    /// `--drop A..B` (repeatable): delete source frames A to B (inclusive).
    pub drop: Vec<(i64, i64)>,
    /// `--every K`: of the frames left, keep the first and every K-th after it.
    pub every: Option<u32>,
}

const RANGE_EXPECTED: &str = "a range `A..B` of frame numbers, inclusive at both ends, A ≤ B";

/// Parses `A..B` (both ends inclusive, `A ≤ B`, integers, possibly negative). `arg_name` is the
/// flag the text came from (`--drop`) and is named in the error.
pub fn parse_range(arg_name: &'static str, text: &str) -> Result<(i64, i64)> {
    let error = |expected: String| Error::Argument {
        name: arg_name,
        value: text.to_string(),
        expected,
    };
    let (a, b) = text
        .trim()
        .split_once("..")
        .ok_or_else(|| error(RANGE_EXPECTED.to_string()))?;
    let (Ok(a), Ok(b)) = (a.trim().parse::<i64>(), b.trim().parse::<i64>()) else {
        return Err(error(RANGE_EXPECTED.to_string()));
    };
    if a > b {
        return Err(error(format!("{RANGE_EXPECTED} (got A = {a} > B = {b})")));
    }
    Ok((a, b))
}

impl FrameSelection {
    /// The source frame numbers kept, in increasing order, for a take of `frame_count` frames
    /// numbered from `frame_start`. Errors (naming the field: `selection.frames`,
    /// `selection.drop`, `selection.every`) when a range is reversed or lies outside the take,
    /// when `every` is 0, or when nothing remains.
    pub fn apply(&self, frame_start: i64, frame_count: usize) -> Result<Vec<i64>> {
        let last = i64::try_from(frame_count)
            .ok()
            .and_then(|n| n.checked_sub(1))
            .and_then(|n| frame_start.checked_add(n))
            .ok_or_else(|| Error::Argument {
                name: "take",
                value: format!("{frame_count} frames from {frame_start}"),
                expected: "a take with at least one frame".to_string(),
            })?;
        let inside = |name: &'static str, (a, b): (i64, i64)| -> Result<()> {
            let value = format!("{a}..{b}");
            if a > b {
                return Err(Error::Argument {
                    name,
                    value,
                    expected: RANGE_EXPECTED.to_string(),
                });
            }
            if a < frame_start || b > last {
                return Err(Error::Argument {
                    name,
                    value,
                    expected: format!("a range inside the take's frames {frame_start}..{last}"),
                });
            }
            Ok(())
        };

        let (lo, hi) = match self.frames {
            Some(range) => {
                inside("selection.frames", range)?;
                range
            }
            None => (frame_start, last),
        };
        for &range in &self.drop {
            inside("selection.drop", range)?;
        }
        let kept: Vec<i64> = (lo..=hi)
            .filter(|n| !self.drop.iter().any(|&(a, b)| (a..=b).contains(n)))
            .collect();
        if kept.is_empty() {
            let value = self
                .drop
                .iter()
                .map(|(a, b)| format!("{a}..{b}"))
                .collect::<Vec<_>>()
                .join(" ");
            return Err(Error::Argument {
                name: "selection.drop",
                value,
                expected: format!("to leave at least one of the frames {lo}..{hi}"),
            });
        }
        match self.every {
            None | Some(1) => Ok(kept),
            Some(0) => Err(Error::Argument {
                name: "selection.every",
                value: "0".to_string(),
                expected: "a step K ≥ 1 (keep every K-th frame)".to_string(),
            }),
            Some(k) => Ok(kept.into_iter().step_by(k as usize).collect()),
        }
    }
}
