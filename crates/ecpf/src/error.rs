//! The one error type of the `ecpf` crate: reading and writing sequence folders, BVH files and
//! exemplar sets, synthesising takes, and running a tracker over them.

use std::path::PathBuf;

/// Everything that can go wrong reading, writing or synthesising a sequence. Each variant names
/// the file and, where there is one, the field or line, and says what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file is malformed: a field is missing, has the wrong type or an invalid value.
    #[error("{}: {location}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where in it: a field path (`cameras[0].fx`) or a line (`line 12`).
        location: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// An image could not be decoded, or has the wrong size or format.
    #[error("{}: {message}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A command-line or API argument is invalid (a frame range, a take name, a count).
    #[error("invalid {name} `{value}`: {expected}")]
    Argument {
        /// The argument, as the user wrote it (`--drop`, `--every`, `take`).
        name: &'static str,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// An error of the core (camera, body model) with the file and field it came from.
    #[error("{}: {location}: {source}", path.display())]
    Core {
        /// The file.
        path: PathBuf,
        /// The field.
        location: String,
        /// The core's error.
        source: ecpf_core::CoreError,
    },
    /// The work was stopped on request (Ctrl-C) before it was done; nothing was written.
    #[error("interrupted")]
    Interrupted,
    /// An error of the vision crate (rendering, edges).
    #[error(transparent)]
    Vision(ecpf_vision::VisionError),
}

impl From<ecpf_vision::VisionError> for Error {
    /// The vision crate's error; its stop request is this crate's [`Error::Interrupted`].
    fn from(e: ecpf_vision::VisionError) -> Self {
        match e {
            ecpf_vision::VisionError::Interrupted => Error::Interrupted,
            e => Error::Vision(e),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
