//! What an error means for the exit code: bad input (exit 2) or a failure (exit 1), and the
//! library's errors named by the flags that caused them.

use super::error_chain;
use ecpf::Error;

/// An error caused by the user's input: exit code 2.
#[derive(Debug)]
pub(super) struct BadInput(pub(super) anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&error_chain(&self.0))
    }
}

impl std::error::Error for BadInput {}

pub(super) fn bad(e: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.into()))
}
/// Whether `e` is the library's [`Error::Interrupted`] (a stop request, Ctrl-C).
pub(super) fn is_interrupted(e: &anyhow::Error) -> bool {
    e.chain()
        .any(|c| matches!(c.downcast_ref::<Error>(), Some(Error::Interrupted)))
}

/// Output errors: an output that exists, or a bad output path, is the user's input; a failure
/// to write (disk full) is not.
pub(super) fn output_error(e: Error) -> anyhow::Error {
    match &e {
        Error::Io { source, .. }
            if !matches!(
                source.kind(),
                std::io::ErrorKind::AlreadyExists
                    | std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidInput
                    | std::io::ErrorKind::NotADirectory
                    | std::io::ErrorKind::IsADirectory
                    | std::io::ErrorKind::ReadOnlyFilesystem
            ) =>
        {
            anyhow::Error::new(e)
        }
        _ => bad(e),
    }
}
/// The library's error with what it names in its own terms (`selection.drop`, `init`) named
/// by the flag that set it (`--drop`, `--init gt`).
pub(super) fn flag_terms(e: Error) -> Error {
    match e {
        Error::Argument {
            name,
            value,
            expected,
        } => {
            let (name, value) = match name {
                "selection.frames" => ("--frames", value),
                "selection.drop" => ("--drop", value),
                "selection.every" => ("--every", value),
                "init" => ("--init", "gt".to_string()),
                "oracle" => ("--oracle", value),
                other => (other, value),
            };
            Error::Argument {
                name,
                value,
                expected,
            }
        }
        other => other,
    }
}

/// A run's error: reading the take's files is the input's fault (exit 2), writing outputs is
/// judged as [`output_error`].
pub(super) fn run_error(e: Error) -> anyhow::Error {
    let e = flag_terms(e);
    match &e {
        Error::Io { path, .. } if !path.exists() || path.is_dir() => bad(e),
        Error::Io { .. } => output_error(e),
        _ => bad(e),
    }
}
