//! `ecpf compare`: EC-PF, PF and APF under the paper's conditions (normal, drop, every K), as
//! one table.

use std::path::Path;
use std::process::ExitCode;

use super::args::CompareArgs;
use super::failure::{BadInput, bad, flag_terms, is_interrupted, output_error, run_error};
use super::interrupt::stop_flag;
use super::setup::{Setup, check_apart, load_exemplars, take_inputs};
use anyhow::bail;
use ecpf::frames::{FrameSelection, parse_range};
use ecpf::run::{NullSink, RunOptions, run_tracker};
use ecpf_cli::plot::{Series, write_error_plot};
use ecpf_vision::FilterKind;

/// One condition of the paper's experiments.
pub(super) struct Condition {
    pub(super) name: &'static str,
    pub(super) selection: FrameSelection,
}

pub(super) fn compare_command(args: &CompareArgs) -> anyhow::Result<ExitCode> {
    let stop = stop_flag();
    let mut setup = Setup::open(&args.take)?;
    let info = setup.info.clone();
    if args.evaluations == 0 || args.layers == 0 {
        bail!(BadInput(anyhow::anyhow!(
            "--evaluations and --layers must be at least 1"
        )));
    }
    if args.evaluations < args.layers {
        bail!(BadInput(anyhow::anyhow!(
            "--evaluations {} is below --layers {}: the APF needs a particle per layer",
            args.evaluations,
            args.layers
        )));
    }
    if args.every == 0 {
        bail!(BadInput(anyhow::anyhow!("--every 0: K must be at least 1")));
    }
    let smoothing_sigma_s = args.smoothing.sigma_s()?;
    let frames_range = args
        .frames
        .as_deref()
        .map(|t| parse_range("--frames", t))
        .transpose()
        .map_err(bad)?;
    let drop = parse_range("--drop", &args.drop).map_err(bad)?;
    let conditions = [
        Condition {
            name: "normal",
            selection: FrameSelection {
                frames: frames_range,
                ..FrameSelection::default()
            },
        },
        Condition {
            name: "drop",
            selection: FrameSelection {
                frames: frames_range,
                drop: vec![drop],
                every: None,
            },
        },
        Condition {
            name: "every",
            selection: FrameSelection {
                frames: frames_range,
                drop: Vec::new(),
                every: Some(args.every),
            },
        },
    ];
    let mut selections = Vec::new();
    for c in &conditions {
        selections.push(
            c.selection
                .apply(info.frame_start, info.frame_count)
                .map_err(|e| bad(flag_terms(e)))?,
        );
    }
    if let Some(dir) = &args.out {
        check_apart(("--out", dir), &take_inputs(&args.take))?;
        ecpf::atomic::check_target_dir(dir, args.force).map_err(output_error)?;
        ecpf::atomic::check_writable(dir).map_err(output_error)?;
    }
    let all: Vec<usize> = (0..info.cameras.len()).collect();
    let mut runs: Vec<(FilterKind, Vec<usize>)> = vec![
        (FilterKind::Ecpf, vec![0]),
        (FilterKind::Pf, vec![0]),
        (FilterKind::Apf, vec![0]),
    ];
    if info.cameras.len() > 1 && !args.no_multi_camera {
        runs.push((FilterKind::Apf, all));
    }
    let exemplars = if runs.iter().any(|(f, _)| setup.needs_exemplars(*f)) {
        match load_exemplars(args.take.exemplars.as_deref(), false) {
            Ok(set) => Some(set),
            Err(e) if is_interrupted(&e) => {
                eprintln!("interrupted; nothing written");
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
    let mut rows = Vec::new();
    for (filter, cameras) in &runs {
        let mut config = setup.config.tracker.clone();
        config.filter = *filter;
        if *filter == FilterKind::Apf {
            config.annealing.layers = args.layers;
            config.particles.particles = args.evaluations / args.layers;
        } else {
            config.particles.particles = args.evaluations;
        }
        let label = format!(
            "{} ({} cam{})",
            filter.name(),
            cameras.len(),
            if cameras.len() == 1 { "" } else { "s" }
        );
        for (condition, frames) in conditions.iter().zip(&selections) {
            // The baselines get no exemplars unless they need them to start: they are never
            // re-initialised from the exemplar estimate.
            let matcher = matcher.as_ref().filter(|_| setup.needs_exemplars(*filter));
            let mut tracker = setup.tracker(&config, cameras, matcher)?;
            let started = std::time::Instant::now();
            let options = RunOptions {
                init: setup.init,
                smoothing_sigma_s,
                stop: Some(stop),
                silhouettes: setup.config.silhouettes,
                oracle: None,
                keypoints: None,
            };
            let summary = run_tracker(
                setup.source.as_mut(),
                frames,
                cameras,
                &mut tracker,
                &mut NullSink,
                &options,
            )
            .map_err(run_error)?;
            if summary.interrupted {
                eprintln!("interrupted; nothing written");
                return Ok(ExitCode::from(130));
            }
            let row = CompareRow {
                filter: filter.name().to_string(),
                cameras: cameras.clone(),
                label: label.clone(),
                condition: condition.name.to_string(),
                particles: config.particles.particles,
                layers: if *filter == FilterKind::Apf {
                    args.layers
                } else {
                    1
                },
                frames: summary.frames,
                smoothing_sigma_s: None,
                mean_error_mm: summary.error.mean_mm,
                max_error_mm: summary.error.max_mm,
                likelihood_evaluations_per_frame: summary.evaluations_per_frame,
                fps: summary.frames as f64 / started.elapsed().as_secs_f64().max(1e-9),
                per_frame: summary
                    .per_frame
                    .iter()
                    .map(|f| (f.frame, f.error_mm))
                    .collect(),
            };
            let smoothed = summary.smoothed.as_ref().map(|s| CompareRow {
                label: format!("{label}, smoothed {} s", s.sigma_s),
                smoothing_sigma_s: Some(s.sigma_s),
                mean_error_mm: s.error.mean_mm,
                max_error_mm: s.error.max_mm,
                per_frame: s.per_frame.iter().map(|f| (f.frame, f.error_mm)).collect(),
                filter: row.filter.clone(),
                cameras: row.cameras.clone(),
                condition: row.condition.clone(),
                ..row
            });
            for row in std::iter::once(row).chain(smoothed) {
                if !args.json {
                    eprintln!(
                        "{:<16} {:<7} mean {:>6} mm, max {:>6} mm",
                        row.label,
                        condition.name,
                        fmt_mm(row.mean_error_mm),
                        fmt_mm(row.max_error_mm)
                    );
                }
                rows.push(row);
            }
        }
    }
    let table = compare_table(&rows, args);
    if args.json {
        println!("{}", serde_json::to_string(&compare_json(&rows))?);
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.out {
        write_compare(dir, args, &info.name, &rows, &table)?;
        if !args.json {
            println!("written to {}", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One filter under one condition.
pub(super) struct CompareRow {
    pub(super) filter: String,
    pub(super) cameras: Vec<usize>,
    pub(super) label: String,
    pub(super) condition: String,
    pub(super) particles: usize,
    pub(super) layers: usize,
    pub(super) frames: usize,
    /// The offline smoothing's standard deviation, s, for a smoothed row.
    pub(super) smoothing_sigma_s: Option<f64>,
    pub(super) mean_error_mm: Option<f64>,
    pub(super) max_error_mm: Option<f64>,
    pub(super) likelihood_evaluations_per_frame: f64,
    pub(super) fps: f64,
    pub(super) per_frame: Vec<(i64, Option<f64>)>,
}

pub(super) fn fmt_mm(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.0}"))
}

pub(super) fn compare_json(rows: &[CompareRow]) -> serde_json::Value {
    serde_json::Value::Array(
        rows.iter()
            .map(|r| {
                serde_json::json!({
                    "filter": r.filter,
                    "cameras": r.cameras,
                    "condition": r.condition,
                    "particles": r.particles,
                    "layers": r.layers,
                    "frames": r.frames,
                    "smoothing_sigma_s": r.smoothing_sigma_s,
                    "mean_error_mm": r.mean_error_mm,
                    "max_error_mm": r.max_error_mm,
                    "likelihood_evaluations_per_frame": r.likelihood_evaluations_per_frame,
                    "fps": r.fps
                })
            })
            .collect(),
    )
}

/// The paper-style table: a row per filter, mean / max error per condition.
pub(super) fn compare_table(rows: &[CompareRow], args: &CompareArgs) -> String {
    let mut labels: Vec<&str> = Vec::new();
    for r in rows {
        if !labels.contains(&r.label.as_str()) {
            labels.push(&r.label);
        }
    }
    let mut t = format!(
        "| filter | normal: mean / max (mm) | drop {}: mean / max (mm) | every {}: mean / max (mm) | evaluations per frame |\n| --- | --- | --- | --- | --- |\n",
        args.drop, args.every
    );
    for label in labels {
        let cell = |c: &str| {
            rows.iter()
                .find(|r| r.label == label && r.condition == c)
                .map_or_else(String::new, |r| {
                    format!("{} / {}", fmt_mm(r.mean_error_mm), fmt_mm(r.max_error_mm))
                })
        };
        let evals = rows
            .iter()
            .find(|r| r.label == label)
            .map_or(0.0, |r| r.likelihood_evaluations_per_frame);
        t.push_str(&format!(
            "| {label} | {} | {} | {} | {evals:.0} |\n",
            cell("normal"),
            cell("drop"),
            cell("every")
        ));
    }
    t
}

pub(super) fn write_compare(
    dir: &Path,
    args: &CompareArgs,
    sequence: &str,
    rows: &[CompareRow],
    table: &str,
) -> anyhow::Result<()> {
    let staging = ecpf::atomic::stage_dir(dir, args.force, "compare").map_err(output_error)?;
    let tmp = staging.path();
    ecpf::atomic::write_file(&tmp.join("table.md"), table.as_bytes())?;
    let json = serde_json::to_string_pretty(&compare_json(rows))? + "\n";
    ecpf::atomic::write_file(&tmp.join("table.json"), json.as_bytes())?;
    let mut csv = String::from("filter,cameras,smoothing_sigma_s,condition,frame,error_mm\n");
    for r in rows {
        let cameras: Vec<String> = r.cameras.iter().map(|c| c.to_string()).collect();
        let smoothing = r
            .smoothing_sigma_s
            .map_or_else(String::new, |s| s.to_string());
        for (frame, error) in &r.per_frame {
            let error = error.map_or_else(String::new, |e| e.to_string());
            csv.push_str(&format!(
                "{},{},{smoothing},{},{frame},{error}\n",
                r.filter,
                cameras.join(" "),
                r.condition
            ));
        }
    }
    ecpf::atomic::write_file(&tmp.join("errors.csv"), csv.as_bytes())?;
    for condition in ["normal", "drop", "every"] {
        let series: Vec<Series> = rows
            .iter()
            .filter(|r| r.condition == condition)
            .map(|r| Series {
                label: r.label.clone(),
                points: r.per_frame.clone(),
            })
            .collect();
        let title = match condition {
            "drop" => format!("{sequence}, frames {} dropped", args.drop),
            "every" => format!("{sequence}, every {}th frame", args.every),
            _ => format!("{sequence}, all frames"),
        };
        write_error_plot(&tmp.join(format!("error-{condition}.png")), &title, &series)?;
    }
    staging.commit_dir(args.force).map_err(output_error)
}
