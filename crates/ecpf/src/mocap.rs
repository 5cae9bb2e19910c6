//! The motion capture compiled into the library (`data/mocap/cmu/`, CMU's terms in
//! `data/mocap/cmu/LICENSE.txt`), and which frames of it are for training and which for
//! evaluation. No frame is in both: a file is either kept apart whole ([`MocapFile::training`]
//! empty) or split into a training part and an evaluation part with a gap of half a second
//! between them.

use std::ops::Range;

/// One BVH file of `data/mocap/cmu/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MocapFile {
    /// The file name.
    pub name: &'static str,
    /// What it shows.
    pub motion: &'static str,
    /// Whether it is everyday locomotion (walking), which the training weighs apart from
    /// other motion ([`crate::training::TrainingOptions::other_share`]).
    pub locomotion: bool,
    /// The file's text.
    pub text: &'static str,
    /// Frames (0-based, at the file's 120 Hz) the exemplars may be trained on.
    pub training: Range<usize>,
    /// Frames kept for evaluation; never trained on.
    pub evaluation: Range<usize>,
}

/// Every motion capture file, with its training and evaluation frames. Frame 0 of the 01_nn
/// files is a T-pose added by the conversion and is in neither.
pub const CMU: [MocapFile; 5] = [
    MocapFile {
        name: "131_01.bvh",
        locomotion: true,
        motion: "start, walk, stop",
        text: include_str!("../../../data/mocap/cmu/131_01.bvh"),
        training: 0..994,
        evaluation: 0..0,
    },
    MocapFile {
        name: "131_02.bvh",
        locomotion: true,
        motion: "start, slow walk, stop",
        text: include_str!("../../../data/mocap/cmu/131_02.bvh"),
        training: 0..1247,
        evaluation: 0..0,
    },
    MocapFile {
        name: "131_03.bvh",
        locomotion: false,
        motion: "start, hop with a spin, stop",
        text: include_str!("../../../data/mocap/cmu/131_03.bvh"),
        training: 0..0,
        evaluation: 0..1102,
    },
    MocapFile {
        name: "01_01.bvh",
        locomotion: false,
        motion: "forward jumps with turns",
        text: include_str!("../../../data/mocap/cmu/01_01.bvh"),
        training: 1..2000,
        evaluation: 2060..2752,
    },
    MocapFile {
        name: "01_03.bvh",
        locomotion: false,
        motion: "climbing, feet lifted, hands overhead",
        text: include_str!("../../../data/mocap/cmu/01_03.bvh"),
        training: 1..3320,
        evaluation: 3380..4511,
    },
];

/// The file called `name`.
pub fn file(name: &str) -> Option<&'static MocapFile> {
    CMU.iter().find(|f| f.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_and_evaluation_frames_never_meet() {
        for f in &CMU {
            let frames = f.text.lines().find_map(|l| l.strip_prefix("Frames:"));
            let count: usize = frames.unwrap().trim().parse().unwrap();
            assert!(
                f.training.end <= count && f.evaluation.end <= count,
                "{}",
                f.name
            );
            let apart = f.training.is_empty()
                || f.evaluation.is_empty()
                || f.training.end + 60 <= f.evaluation.start
                || f.evaluation.end + 60 <= f.training.start;
            assert!(apart, "{}: {:?} and {:?}", f.name, f.training, f.evaluation);
        }
        assert!(file("131_03.bvh").unwrap().training.is_empty());
    }
}
