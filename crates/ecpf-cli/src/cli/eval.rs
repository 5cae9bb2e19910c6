//! `ecpf eval`: the evaluation suite (`ecpf::eval`): every take written once as a folder, every
//! condition run on it, one table.

use std::process::ExitCode;

use anyhow::bail;
use ecpf::eval::{Condition, materialize, run_take, suite_conditions, suite_table, suite_takes};
use ecpf_cli::config::ConfigFile;
use ecpf_vision::FilterKind;

use super::args::EvalArgs;
use super::failure::{BadInput, bad, output_error};
use super::interrupt::stop_flag;
use super::setup::{check_apart, default_cache_dir, load_exemplars, parse_filter};

pub(super) fn eval_command(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let stop = stop_flag();
    let config = match &args.config {
        Some(path) => ConfigFile::load(path).map_err(bad)?,
        None => ConfigFile::default(),
    };
    let mut takes = suite_takes();
    if let Some(names) = &args.takes {
        let wanted: Vec<&str> = names.split(',').map(str::trim).collect();
        if let Some(unknown) = wanted.iter().find(|w| !takes.iter().any(|t| t.name == **w)) {
            let known: Vec<&str> = takes.iter().map(|t| t.name).collect();
            bail!(BadInput(anyhow::anyhow!(
                "--takes: no take `{unknown}` in the suite (it has {})",
                known.join(", ")
            )));
        }
        takes.retain(|t| wanted.contains(&t.name));
    }
    let conditions: Vec<Condition> = if args.quick {
        vec![Condition {
            filter: FilterKind::Ecpf,
            init_gt: true,
            body_given: true,
        }]
    } else {
        suite_conditions()
    };
    let conditions: Vec<Condition> = match &args.filters {
        Some(names) => {
            let wanted: Vec<FilterKind> = names.iter().map(|n| parse_filter(n)).collect();
            let kept: Vec<Condition> = conditions
                .into_iter()
                .filter(|c| wanted.contains(&c.filter))
                .collect();
            if kept.is_empty() {
                bail!(BadInput(anyhow::anyhow!(
                    "--filters {}: none of these filters runs with --quick (only ecpf does)",
                    names.join(",")
                )));
            }
            kept
        }
        None => conditions,
    };
    let work = match &args.work {
        Some(dir) => dir.clone(),
        None => default_cache_dir()
            .map(|d| d.join("eval"))
            .ok_or_else(|| bad(anyhow::anyhow!("no cache folder: give --work DIR")))?,
    };
    if let Some(dir) = &args.out {
        let mut inputs = vec![("--work", work.clone())];
        if let Some(file) = &args.exemplars {
            inputs.push(("--exemplars", file.clone()));
        }
        check_apart(("--out", dir), &inputs)?;
        ecpf::atomic::check_target_dir(dir, args.force).map_err(output_error)?;
    }
    let exemplars = load_exemplars(args.exemplars.as_deref(), false)?;
    let matcher =
        ecpf::exemplars::cached_matcher(exemplars, config.matching, default_cache_dir().as_deref())
            .map_err(bad)?;
    let mut rows = Vec::new();
    for spec in &takes {
        eprintln!("take `{}`: {} at {} Hz", spec.name, spec.file, spec.fps);
        let folder = materialize(spec, &work).map_err(output_error)?;
        for condition in &conditions {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                eprintln!("interrupted; nothing written");
                return Ok(ExitCode::from(130));
            }
            let row = run_take(
                &folder,
                condition,
                &matcher,
                &config.tracker,
                &config.silhouettes,
                stop,
            )?;
            eprintln!(
                "  {:<5} init {:<4} body {:<11} mean {:>5} mm",
                condition.filter.name(),
                if condition.init_gt { "gt" } else { "auto" },
                if condition.body_given {
                    "given"
                } else {
                    "from frames"
                },
                row.mean_mm
                    .map_or_else(|| "–".to_string(), |v| format!("{v:.0}"))
            );
            rows.push(row);
        }
    }
    let table = suite_table(&rows);
    if args.json {
        println!("{}", serde_json::to_string(&rows)?);
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.out {
        let staging = ecpf::atomic::stage_dir(dir, args.force, "eval").map_err(output_error)?;
        ecpf::atomic::write_file(&staging.path().join("table.md"), table.as_bytes())
            .map_err(output_error)?;
        let json = serde_json::to_string_pretty(&rows)? + "\n";
        ecpf::atomic::write_file(&staging.path().join("table.json"), json.as_bytes())
            .map_err(output_error)?;
        staging.commit_dir(args.force).map_err(output_error)?;
    }
    Ok(ExitCode::SUCCESS)
}
