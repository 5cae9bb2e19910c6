//! EC-PF on a sequence folder, from an application of your own: the default exemplar set and
//! its matcher's shapeme index (built once into a cache folder, then loaded), every frame of camera 0, the joints of each
//! frame printed in world coordinates and the mean error when the take has ground truth.
//!
//! `cargo run --release -p ecpf --example track_folder -- PATH/TO/SEQUENCE [CACHE_DIR]`
//! (see `docs/SEQUENCE_FORMAT.md`; `ecpf synth --seq walk --out walk` writes one).

use std::path::PathBuf;
use std::sync::Arc;

use ecpf::exemplars::{BuildParams, cached_exemplar_set, cached_matcher};
use ecpf::run::{FrameRecord, FrameSink, InitMode, RunOptions, run_tracker};
use ecpf::sequence::Sequence;
use ecpf::{FrameSource, Silent};
use ecpf_core::{BodyModel, Joint};
use ecpf_vision::{MatchParams, Tracker, TrackerConfig};

/// Prints the pelvis and the head of each estimate, in metres in the world frame.
struct PrintJoints(BodyModel);

impl FrameSink for PrintJoints {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        if let Some(state) = &record.result.estimate {
            let joints_in_world = self.0.forward_kinematics(state).joints_in_world;
            let pelvis = joints_in_world[Joint::Pelvis.index()];
            let head = joints_in_world[Joint::Head.index()];
            println!(
                "frame {}: pelvis ({:.2}, {:.2}, {:.2}) m, head ({:.2}, {:.2}, {:.2}) m",
                record.number, pelvis.x, pelvis.y, pelvis.z, head.x, head.y, head.z
            );
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let dir = PathBuf::from(
        args.next()
            .ok_or("usage: track_folder SEQUENCE [CACHE_DIR]")?,
    );
    let cache_dir = args
        .next()
        .map_or_else(|| PathBuf::from("ecpf-cache"), PathBuf::from);

    let mut take = Sequence::open(&dir)?;
    let info = take.info().clone();
    let (set, status) = cached_exemplar_set(&cache_dir, &BuildParams::default(), &Silent)?;
    eprintln!("exemplars: {status:?}");

    let config = TrackerConfig::default(); // EC-PF, 200 particles
    let matcher = cached_matcher(Arc::new(set), MatchParams::default(), Some(&cache_dir))?;
    let model = BodyModel::new(info.body)?;
    let mut tracker = Tracker::new(
        config,
        model.clone(),
        vec![info.cameras[0].clone()],
        Some(matcher),
    )?;

    let frames: Vec<i64> = info.frame_numbers().collect();
    let options = RunOptions {
        init: InitMode::Auto,
        ..RunOptions::default()
    };
    let summary = run_tracker(
        &mut take,
        &frames,
        &[0],
        &mut tracker,
        &mut PrintJoints(model),
        &options,
    )?;
    match summary.error.mean_mm {
        Some(mean_mm) => eprintln!(
            "{} frames, mean joint error {mean_mm:.1} mm",
            summary.frames
        ),
        None => eprintln!(
            "{} frames, not scored (the take has no ground truth)",
            summary.frames
        ),
    }
    Ok(())
}
