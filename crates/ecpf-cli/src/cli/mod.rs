//! The `ecpf` command line: parsing (`args`), the commands (`run`, `compare`, `synth`,
//! `exemplars`, `edges`), what they share (`setup`, `progress`, `interrupt`) and how errors
//! become exit codes (`failure`).
//!
//! Exit codes: 0 on success, 2 on bad input (arguments, files), 1 on other failures, 130 when
//! interrupted.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use args::{CompareArgs, EdgesArgs, EvalArgs, ExemplarsCommand, RunArgs, SynthArgs};
use compare::compare_command;
use edges::edges_command;
use eval::eval_command;
use exemplars::{config_command, exemplars_command};
use failure::BadInput;
use run::run_command;
use synth::synth_command;

mod args;
mod compare;
mod edges;
mod eval;
mod exemplars;
mod failure;
mod interrupt;
mod progress;
mod run;
mod setup;
mod synth;

#[derive(Parser, Debug)]
#[command(
    name = "ecpf",
    version,
    about = "3D human motion tracking with the exemplar-based conditional particle filter"
)]
struct Cli {
    #[command(subcommand)]
    pub(super) command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Track a person through a built-in take or a sequence folder and report the error.
    Run(RunArgs),
    /// Run EC-PF, PF and APF under the paper's conditions (normal, drop, every 4) and print
    /// the table of errors.
    Compare(CompareArgs),
    /// Print every tuning parameter with its default value, as TOML for `run --config`.
    Config,
    /// Build or inspect exemplar sets.
    #[command(subcommand)]
    Exemplars(ExemplarsCommand),
    /// Render a built-in synthetic take or a BVH motion into a sequence folder.
    Synth(SynthArgs),
    /// Write the Canny-like edge map of an image (to tune thresholds on your footage).
    Edges(EdgesArgs),
    /// Run EC-PF, PF and APF on the evaluation suite (held-out motion capture rendered by a
    /// renderer that is not the tracker's, without masks) and print the table.
    Eval(EvalArgs),
}

/// The error and its causes on one line, leaving out causes whose text the line already holds
/// (library errors print their source in their own message).
fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Parses the command line, runs the command and turns its outcome into the exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(args) => run_command(args),
        Command::Compare(args) => compare_command(args),
        Command::Config => config_command(),
        Command::Exemplars(command) => exemplars_command(command),
        Command::Synth(args) => synth_command(args).map(|()| ExitCode::SUCCESS),
        Command::Edges(args) => edges_command(args).map(|()| ExitCode::SUCCESS),
        Command::Eval(args) => eval_command(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            if e.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
