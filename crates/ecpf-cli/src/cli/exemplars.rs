//! `ecpf config` and `ecpf exemplars`: the tuning file's defaults, building and describing
//! exemplar sets.

use std::process::ExitCode;

use super::args::ExemplarsCommand;
use super::failure::{bad, output_error};
use super::interrupt::stop_flag;
use super::progress::WorkProgress;
use ecpf::Error;
use ecpf_cli::config::ConfigFile;

pub(super) fn config_command() -> anyhow::Result<ExitCode> {
    print!("{}", ConfigFile::default_toml());
    Ok(ExitCode::SUCCESS)
}

pub(super) fn exemplars_command(command: &ExemplarsCommand) -> anyhow::Result<ExitCode> {
    use ecpf::exemplars::{
        build_exemplar_set, info_text, load_exemplar_set, load_provenance, save_exemplar_set,
    };
    match command {
        ExemplarsCommand::Build(build) => {
            let params = build.params();
            let (out, force) = (&build.out, &build.force);
            ecpf::atomic::check_target_file(out, *force).map_err(output_error)?;
            ecpf::atomic::check_writable(out).map_err(output_error)?;
            let reporter = WorkProgress::new(stop_flag(), false);
            let started = std::time::Instant::now();
            let (set, provenance) = match build_exemplar_set(&params, &reporter) {
                Ok(built) => built,
                Err(Error::Interrupted) => {
                    reporter.done();
                    eprintln!("interrupted; nothing written");
                    return Ok(ExitCode::from(130));
                }
                Err(e) => return Err(bad(e)),
            };
            reporter.done();
            eprintln!(
                "built {} exemplars from {} candidates in {:.1} s",
                set.len(),
                provenance.candidates,
                started.elapsed().as_secs_f64()
            );
            save_exemplar_set(&set, &provenance, out, *force).map_err(|e| match &e {
                Error::Io { source, .. } if source.kind() != std::io::ErrorKind::AlreadyExists => {
                    anyhow::Error::new(e)
                }
                _ => bad(e),
            })?;
            println!("wrote {} exemplars to {}", set.len(), out.display());
        }
        ExemplarsCommand::Info { file } => {
            let set = load_exemplar_set(file).map_err(bad)?;
            let provenance = load_provenance(file).map_err(bad)?;
            print!("{}", info_text(&set, provenance.as_ref()));
        }
    }
    Ok(ExitCode::SUCCESS)
}
