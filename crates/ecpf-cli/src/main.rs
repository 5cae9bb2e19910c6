//! `ecpf`: track full 3D body motion from calibrated cameras with EC-PF (see the `cli` module).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
