//! The paper's frame manipulations: `--frames`, `--drop`, `--every`.

use ecpf::Error;
use ecpf::frames::{FrameSelection, parse_range};
use proptest::prelude::*;

fn message(e: Error) -> String {
    e.to_string()
}

#[test]
fn parse_range_accepts_inclusive_ranges() {
    assert_eq!(parse_range("--drop", "154..178").unwrap(), (154, 178));
    assert_eq!(parse_range("--frames", " 5..5 ").unwrap(), (5, 5));
    assert_eq!(parse_range("--frames", "-3..2").unwrap(), (-3, 2));
}

#[test]
fn reversed_range_names_the_flag() {
    let m = message(parse_range("--drop", "178..154").unwrap_err());
    assert!(m.contains("--drop") && m.contains("178..154"), "{m}");
}

#[test]
fn malformed_ranges_are_refused() {
    for text in [
        "a..b", "154", "154..", "..178", "1..=5", "1...5", "", "1.5..3",
    ] {
        let e = parse_range("--frames", text).unwrap_err();
        assert!(
            matches!(
                e,
                Error::Argument {
                    name: "--frames",
                    ..
                }
            ),
            "{text}: {e}"
        );
        assert!(e.to_string().contains("A..B"), "{e}");
    }
}

#[test]
fn every_zero_is_an_error() {
    let s = FrameSelection {
        every: Some(0),
        ..FrameSelection::default()
    };
    let m = message(s.apply(1, 10).unwrap_err());
    assert!(m.contains("selection.every"), "{m}");
}

#[test]
fn range_beyond_the_take_names_the_takes_range() {
    let s = FrameSelection {
        frames: Some((1, 500)),
        ..FrameSelection::default()
    };
    let m = message(s.apply(1, 400).unwrap_err());
    assert!(
        m.contains("selection.frames") && m.contains("1..400"),
        "{m}"
    );

    let s = FrameSelection {
        drop: vec![(0, 3)],
        ..FrameSelection::default()
    };
    let m = message(s.apply(1, 400).unwrap_err());
    assert!(m.contains("selection.drop") && m.contains("1..400"), "{m}");
}

#[test]
fn dropping_everything_is_an_error() {
    let s = FrameSelection {
        frames: Some((10, 20)),
        drop: vec![(5, 25)],
        every: None,
    };
    let m = message(s.apply(1, 100).unwrap_err());
    assert!(m.contains("selection.drop"), "{m}");
}

#[test]
fn empty_take_is_an_error() {
    assert!(FrameSelection::default().apply(1, 0).is_err());
}

#[test]
fn no_options_keep_the_whole_take() {
    let kept = FrameSelection::default().apply(0, 5).unwrap();
    assert_eq!(kept, vec![0, 1, 2, 3, 4]);
}

#[test]
fn paper_5_1_1_first_200_frames_with_154_to_178_deleted() {
    let s = FrameSelection {
        frames: Some(parse_range("--frames", "1..200").unwrap()),
        drop: vec![parse_range("--drop", "154..178").unwrap()],
        every: None,
    };
    let kept = s.apply(1, 400).unwrap();
    assert_eq!(kept.len(), 175);
    let expected: Vec<i64> = (1..=153).chain(179..=200).collect();
    assert_eq!(kept, expected);
}

#[test]
fn every_4_turns_60_hz_into_15_hz() {
    let s = FrameSelection {
        every: Some(4),
        ..FrameSelection::default()
    };
    let kept = s.apply(1, 400).unwrap();
    assert_eq!(kept.len(), 100);
    assert_eq!(kept[..4], [1, 5, 9, 13]);
    assert_eq!(*kept.last().unwrap(), 397);
}

#[test]
fn every_applies_after_drop() {
    let s = FrameSelection {
        frames: Some((1, 10)),
        drop: vec![(2, 3)],
        every: Some(2),
    };
    // Remaining 1, 4, 5, 6, 7, 8, 9, 10 → every 2nd from the first.
    assert_eq!(s.apply(1, 20).unwrap(), vec![1, 5, 7, 9]);
}

proptest! {
    #[test]
    fn apply_is_increasing_and_a_subset_of_the_take(
        start in -50i64..50,
        count in 1usize..300,
        range in proptest::option::of((0i64..320, 0i64..320)),
        drops in proptest::collection::vec((0i64..320, 0i64..40), 0..4),
        every in proptest::option::of(0u32..7),
    ) {
        let lo = start - 10;
        let selection = FrameSelection {
            frames: range.map(|(a, b)| (lo + a.min(b), lo + a.max(b))),
            drop: drops.iter().map(|&(a, len)| (lo + a, lo + a + len)).collect(),
            every,
        };
        match selection.apply(start, count) {
            Ok(kept) => {
                prop_assert!(!kept.is_empty());
                prop_assert!(kept.windows(2).all(|w| w[0] < w[1]));
                let last = start + count as i64 - 1;
                prop_assert!(kept.iter().all(|&n| n >= start && n <= last));
                for &(a, b) in &selection.drop {
                    prop_assert!(kept.iter().all(|&n| n < a || n > b));
                }
                if let Some((a, b)) = selection.frames {
                    prop_assert!(kept.iter().all(|&n| n >= a && n <= b));
                }
            }
            Err(e) => prop_assert!(matches!(e, Error::Argument { .. }), "{}", e),
        }
    }
}
