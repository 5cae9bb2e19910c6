//! The one error type of `ecpf-vision`.

use thiserror::Error;

/// Everything that can go wrong in `ecpf-vision`. Variants carry the context a user needs to
/// find the cause: which buffer, which parameter, what was expected and what was got.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum VisionError {
    /// Two buffers or an image and a parameter disagree in size.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// The buffer or quantity that has the wrong size.
        what: &'static str,
        /// The size that was expected, in words.
        expected: String,
        /// The size that was found.
        got: String,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// The parameter's name, as in the API or the config file.
        name: &'static str,
        /// The value that was given, formatted.
        value: String,
        /// The valid range, in words.
        expected: &'static str,
    },
    /// An input held NaN or an infinite value where a finite number is required.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// The input that holds it.
        what: &'static str,
        /// The flat index of the first offending value.
        index: usize,
    },
    /// An input that must not be empty is empty.
    #[error("{what} is empty")]
    Empty {
        /// The input that is empty.
        what: &'static str,
    },
    /// A serialised file (e.g. an exemplar set) is truncated or corrupted.
    #[error("{what} is corrupted at byte {offset}: expected {expected}")]
    Corrupt {
        /// The kind of file.
        what: &'static str,
        /// Byte offset where reading failed.
        offset: usize,
        /// What was expected there.
        expected: &'static str,
    },
    /// Long work was stopped on request (a [`crate::Progress`] said so) before it was done.
    #[error("interrupted")]
    Interrupted,
    /// An error from `ecpf-core` (camera, body model).
    #[error(transparent)]
    Core(#[from] ecpf_core::CoreError),
}

/// `Result` with [`VisionError`].
pub type Result<T, E = VisionError> = std::result::Result<T, E>;
