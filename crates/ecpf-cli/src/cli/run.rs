//! `ecpf run`: one filter over a take, with its outputs (results folder, MCAP, Rerun) and the
//! report.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;

use super::args::RunArgs;
use super::failure::{BadInput, bad, flag_terms, is_interrupted, output_error, run_error};
use super::interrupt::stop_flag;
use super::progress::RunProgress;
use super::setup::{Setup, check_apart, load_exemplars, parse_cameras, parse_filter, take_inputs};
use anyhow::bail;
use ecpf::run::{FrameRecord, FrameSink, RunOptions, RunSummary, SinkSet, run_tracker};
use ecpf_cli::mcap_log::McapWriter;
use ecpf_cli::output::{
    ErrorFigures, ResultsWriter, RunDescription, RunReport, Timing, report_json,
};
use ecpf_core::BodyModel;
use ecpf_vision::FilterKind;

/// Checks before the run that every output can be written, so a bad path fails at once.
pub(super) fn check_outputs(args: &RunArgs) -> anyhow::Result<()> {
    let inputs = take_inputs(&args.take);
    for (flag, path) in [
        ("--out", &args.out),
        ("--mcap", &args.mcap),
        ("--rrd", &args.rrd),
    ] {
        if let Some(path) = path {
            check_apart((flag, path), &inputs)?;
        }
    }
    if let Some(dir) = &args.out {
        ecpf::atomic::check_target_dir(dir, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(dir).map_err(output_error)?;
    }
    for file in [&args.mcap, &args.rrd].into_iter().flatten() {
        ecpf::atomic::check_target_file(file, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(file).map_err(output_error)?;
    }
    let paths: Vec<&PathBuf> = [&args.out, &args.mcap, &args.rrd]
        .into_iter()
        .flatten()
        .collect();
    for (i, a) in paths.iter().enumerate() {
        if paths[..i].contains(a) {
            bail!(BadInput(anyhow::anyhow!(
                "{} is given for two outputs",
                a.display()
            )));
        }
    }
    Ok(())
}

#[cfg(feature = "rerun")]
pub(super) fn rerun_sink(
    args: &RunArgs,
    info: &ecpf::SequenceInfo,
    cameras: &[usize],
) -> anyhow::Result<Vec<Box<dyn FrameSink>>> {
    use ecpf_cli::rerun_log::{RerunLogger, RerunTarget};
    let mut targets = Vec::new();
    if let Some(path) = &args.rrd {
        targets.push(RerunTarget::File(path.clone()));
    }
    if args.spawn {
        targets.push(RerunTarget::Spawn);
    }
    if let Some(url) = &args.connect {
        targets.push(RerunTarget::Connect(url.clone()));
    }
    let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
    for target in &targets {
        sinks.push(Box::new(
            RerunLogger::create(target, args.force, info, cameras).map_err(output_error)?,
        ));
    }
    Ok(sinks)
}

#[cfg(not(feature = "rerun"))]
pub(super) fn rerun_sink(
    args: &RunArgs,
    _info: &ecpf::SequenceInfo,
    _cameras: &[usize],
) -> anyhow::Result<Vec<Box<dyn FrameSink>>> {
    if args.rrd.is_some() || args.spawn || args.connect.is_some() {
        bail!(BadInput(anyhow::anyhow!(
            "--rrd, --spawn and --connect need the `rerun` feature of ecpf-cli (on by default)"
        )));
    }
    Ok(Vec::new())
}

pub(super) fn run_command(args: &RunArgs) -> anyhow::Result<ExitCode> {
    // In place before any output exists.
    let stop = stop_flag();
    let mut setup = Setup::open(&args.take)?;
    let mut tracker_config = setup.config.tracker.clone();
    if let Some(filter) = &args.filter {
        tracker_config.filter = parse_filter(filter);
    }
    if let Some(n) = args.particles {
        tracker_config.particles.particles = n;
    }
    if let Some(n) = args.layers {
        tracker_config.annealing.layers = n;
    }
    if tracker_config.particles.particles == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--particles 0: at least 1 particle is needed"
        )));
    }
    if tracker_config.annealing.layers == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--layers 0: at least 1 layer is needed"
        )));
    }
    let smoothing_sigma_s = args.smoothing.sigma_s()?;
    let oracle = args
        .oracle
        .as_deref()
        .map(|value| {
            let parts = ecpf::run::parse_oracle(value).ok_or_else(|| {
                BadInput(anyhow::anyhow!(
                    "--oracle {value}: expected all, or a comma-separated list of depth, position, orientation, joints and candidate"
                ))
            })?;
            if tracker_config.filter != FilterKind::Ecpf {
                bail!(BadInput(anyhow::anyhow!(
                    "--oracle {value}: replaces parts of EC-PF's exemplar estimate, so it needs --filter ecpf (not {})",
                    tracker_config.filter.name()
                )));
            }
            if !setup.info.has_ground_truth {
                bail!(BadInput(anyhow::anyhow!(
                    "--oracle {value}: the take `{}` has no ground truth to take the exemplar estimate from",
                    setup.info.name
                )));
            }
            Ok(parts)
        })
        .transpose()?;
    let keypoints = args
        .keypoints
        .as_deref()
        .map(|path| {
            if !(0.0..=1.0).contains(&args.keypoint_visibility) {
                bail!(BadInput(anyhow::anyhow!(
                    "--keypoint-visibility {}: expected a value in [0, 1]",
                    args.keypoint_visibility
                )));
            }
            ecpf::keypoints::read_keypoints_csv(path).map_err(bad)
        })
        .transpose()?;
    let info = setup.info.clone();
    let frames = args
        .selection
        .selection()
        .map_err(bad)?
        .apply(info.frame_start, info.frame_count)
        .map_err(|e| bad(flag_terms(e)))?;
    let cameras = parse_cameras(&args.cameras, info.cameras.len())?;
    check_outputs(args)?;
    let filter = tracker_config.filter;
    let description = RunDescription {
        filter: filter.name().to_string(),
        sequence: info.name.clone(),
        cameras: cameras.clone(),
        particles: tracker_config.particles.particles,
        layers: if filter == FilterKind::Apf {
            tracker_config.annealing.layers
        } else {
            1
        },
        seed: tracker_config.particles.seed,
        init: args.take.init.clone(),
        oracle: oracle.as_ref().map(ecpf::run::oracle_name),
        keypoints_file: args.keypoints.as_ref().map(|p| p.display().to_string()),
        body: if info.body_given {
            "sequence"
        } else if filter == FilterKind::Ecpf {
            "frames"
        } else {
            "table2"
        }
        .to_string(),
    };
    // The outputs exist from here on; whatever stops the run (Ctrl-C included) finishes them
    // with the frames done, none if it stops while the exemplars load.
    let mut sinks = SinkSet::new();
    let terminal = std::io::stderr().is_terminal();
    if !args.quiet {
        sinks.push(Box::new(RunProgress::new(frames.len(), terminal)));
    }
    if let Some(path) = &args.mcap {
        sinks.push(Box::new(
            McapWriter::create(path, args.force, &info, &cameras).map_err(output_error)?,
        ));
    }
    for sink in rerun_sink(args, &info, &cameras)? {
        sinks.push(sink);
    }
    // The results folder goes last: it is told the timing once the others are done.
    let mut results = match &args.out {
        Some(dir) => Some(
            ResultsWriter::create(
                dir,
                args.force,
                description.clone(),
                &info,
                BodyModel::new(info.body).map_err(bad)?,
                args.overlay,
            )
            .map_err(output_error)?,
        ),
        None => None,
    };
    let mut both = OutputsThenResults {
        sinks: &mut sinks,
        results: results.as_mut(),
        start: std::time::Instant::now(),
        quiet: args.quiet,
    };
    let exemplars = if setup.needs_exemplars(filter) {
        match load_exemplars(args.take.exemplars.as_deref(), args.quiet) {
            Ok(set) => Some(set),
            Err(e) if is_interrupted(&e) => {
                eprintln!(
                    "interrupted while the exemplar set was loading; the outputs hold no frame"
                );
                both.finish(&RunSummary::interrupted_before_start())
                    .map_err(output_error)?;
                return Ok(ExitCode::from(130));
            }
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let matcher = exemplars
        .as_ref()
        .map(|set| setup.matcher(set))
        .transpose()?;
    let mut tracker = setup.tracker(&tracker_config, &cameras, matcher.as_ref())?;
    // The speed is the run's, without the exemplar set's loading.
    let start = std::time::Instant::now();
    both.start = start;
    let summary = {
        let options = RunOptions {
            init: setup.init,
            smoothing_sigma_s,
            stop: Some(stop),
            silhouettes: setup.config.silhouettes,
            oracle,
            keypoints: keypoints.as_ref().map(|k| ecpf::run::KeypointReference {
                keypoints: k,
                min_visibility: args.keypoint_visibility,
            }),
        };
        run_tracker(
            setup.source.as_mut(),
            &frames,
            &cameras,
            &mut tracker,
            &mut both,
            &options,
        )
        .map_err(run_error)?
    };
    let timing = Timing::new(&summary, start.elapsed().as_secs_f64());
    let report = RunReport::new(&description, &summary);
    if args.json {
        println!("{}", report_json(&report, &timing));
    } else {
        print_report(&report, &timing, info.cameras.len());
        if let Some(r) = &results {
            println!("results written to {}", r.dest().display());
        }
    }
    Ok(if summary.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// The run's sinks, then the results folder, which gets the timing before it finishes.
pub(super) struct OutputsThenResults<'a> {
    pub(super) sinks: &'a mut SinkSet,
    pub(super) results: Option<&'a mut ResultsWriter>,
    pub(super) start: std::time::Instant,
    /// No line on stderr.
    pub(super) quiet: bool,
}

impl FrameSink for OutputsThenResults<'_> {
    fn frame(&mut self, record: &FrameRecord<'_>) -> ecpf::Result<()> {
        self.sinks.frame(record)?;
        if let Some(r) = self.results.as_mut() {
            r.frame(record)?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &RunSummary) -> ecpf::Result<()> {
        if !self.quiet && (self.results.is_some() || self.sinks.len() > 1) {
            eprintln!("writing the outputs");
        }
        let first = self.sinks.finish(summary);
        if let Some(r) = self.results.as_mut() {
            r.set_timing(Timing::new(summary, self.start.elapsed().as_secs_f64()));
            r.finish(summary)?;
        }
        first
    }
}

pub(super) fn print_report(report: &RunReport, timing: &Timing, take_cameras: usize) {
    let mm = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.0} mm"));
    let n = report.run.cameras.len();
    println!(
        "{} on `{}` ({n} of {take_cameras} camera{}): {} frames, {} with an estimate{}",
        report.run.filter,
        report.run.sequence,
        if take_cameras == 1 { "" } else { "s" },
        report.frames,
        report.estimated_frames,
        if report.interrupted {
            " (interrupted)"
        } else {
            ""
        }
    );
    let ess = report
        .mean_effective_sample_size
        .map_or_else(|| "n/a".to_string(), |v| format!("{v:.1}"));
    println!(
        "particles: {}{}, {:.0} likelihood evaluations a frame, effective sample size {ess} on average",
        report.run.particles,
        if report.run.layers > 1 {
            format!(" × {} layers", report.run.layers)
        } else {
            String::new()
        },
        report.likelihood_evaluations_per_frame,
    );
    if let Some(oracle) = &report.run.oracle {
        println!(
            "oracle: the exemplar estimate's {oracle} from the ground truth (a diagnosis: these figures are ceilings, not results)"
        );
    }
    if report.error.mean_error_mm.is_none() && report.skipped_frames == report.frames {
        println!("error: not scored, the take has no ground truth");
    } else {
        println!(
            "error: mean {}, median {}, max {} ({} frames without ground truth)",
            mm(report.error.mean_error_mm),
            mm(report.error.median_error_mm),
            mm(report.error.max_error_mm),
            report.skipped_frames
        );
    }
    let parts = |e: &ErrorFigures| {
        println!(
            "  posture (pelvises aligned): mean {}; pelvis along camera 0's line of sight: mean {} off",
            mm(e.root_aligned_mean_error_mm),
            mm(e.pelvis_depth_mean_abs_error_mm),
        );
    };
    if report.error.mean_error_mm.is_some() {
        parts(&report.error);
    }
    if let Some(s) = &report.smoothed {
        if s.error.mean_error_mm.is_some() {
            println!(
                "smoothed offline (σ {} s): mean {}, median {}, max {}",
                s.sigma_s,
                mm(s.error.mean_error_mm),
                mm(s.error.median_error_mm),
                mm(s.error.max_error_mm),
            );
            parts(&s.error);
        } else {
            println!(
                "smoothed offline (σ {} s): no ground truth to score it",
                s.sigma_s
            );
        }
    }
    if let (Some(k), Some(file)) = (&report.keypoints, &report.run.keypoints_file) {
        let px = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.1} px"));
        println!(
            "2D joints against {file}: median {}, p90 {}, mean {} ({} joints in {} frames; {} frames of the file not scored)",
            px(k.median_px),
            px(k.p90_px),
            px(k.mean_px),
            k.joints_scored,
            k.frames_scored,
            k.frames_missed
        );
    }
    if let (Some(stature_m), "frames") = (report.stature_m, report.run.body.as_str()) {
        println!(
            "body: Table 2's proportions at a stature of {stature_m:.2} m, read from the frames (the take gives no `body`)"
        );
    }
    let plural = |n: usize| if n == 1 { "" } else { "s" };
    let (inits, jumps) = (report.initialized_frames.len(), report.jump_frames.len());
    println!(
        "continuity: {inits} (re-)initialisation{}, {jumps} jump{} of a joint by more than {} m a frame",
        plural(inits),
        plural(jumps),
        ecpf::metrics::JUMP_LIMIT_M,
    );
    if !report.unobserved_frames.is_empty() {
        let frames = &report.unobserved_frames;
        let list: Vec<String> = frames.iter().take(8).map(|n| n.to_string()).collect();
        println!(
            "no usable observation in {} frame{}: {}{}",
            frames.len(),
            plural(frames.len()),
            list.join(", "),
            if frames.len() > 8 { ", ..." } else { "" }
        );
    }
    println!(
        "speed: {:.1} frames/s ({:.1} s; the tracker alone {:.1} frames/s)",
        timing.fps, timing.wall_s, timing.tracking_fps
    );
}
