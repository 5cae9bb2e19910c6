//! Reading and writing sequence folders: the ecpf sequence format, version 1
//! (`SEQUENCE_FORMAT.md`).
//!
//! [`Sequence::open`] parses and validates the whole manifest up front, so a typo is reported
//! at once as one message naming the file and the field (`DIR/sequence.json: cameras[1].fx:
//! ...`) or the line and column of a JSON syntax error. Frames then stream lazily: each
//! [`FrameSource::frame`](crate::FrameSource::frame) call reads that frame's images (and masks) from disk and nothing is
//! cached. [`write_sequence`] writes any [`FrameSource`](crate::FrameSource) as a folder, atomically.
//!
//! Where the format is silent, this implementation decides as follows.
//!
//! - **Patterns** (`frames`, `background`, `masks`) hold exactly one frame-number conversion,
//!   `%d` or `%0Nd` (zero padded to `N` characters, e.g. `%06d`), as printf formats it; `%%` is a
//!   literal `%`. Patterns and `ground_truth` are paths relative to the folder: absolute paths
//!   and `..` components are refused, so a sequence never reads outside its folder (symbolic
//!   links inside it are followed).
//! - **`frame_count`** omitted: frames are counted from `frame_start` until the first number
//!   that is missing for any camera. Given: the first and the last frame of every camera (and
//!   mask) must exist at open time; a frame missing in between is reported when it is read.
//!   The first frame's size is checked at open time from its header.
//! - **Background frames** are numbered from 1 (as ffmpeg numbers them), whatever
//!   `frame_start` is. `background_count` may be omitted: the frames are then counted on disk.
//!   Either every camera has `background` or none, with the same count; likewise `masks`.
//! - **Images**: PNG or JPEG (recognised by content). 8-bit gray and RGB are returned as
//!   stored; an alpha channel is dropped (RGBA becomes RGB, gray+alpha becomes gray); 16-bit
//!   PNGs are converted to 8 bits (rounded, `v16 / 257`); palette PNGs are expanded to RGB.
//!   A mask pixel is foreground when any colour channel is above 0 at the file's own bit depth
//!   (alpha ignored); masks are returned as 0/255.
//! - **Ground truth** is loaded into memory at open time (15 rows per frame; a 10,000-frame
//!   take is 150,000 rows, a few MB) so every error in it is reported at once. The header must
//!   be `frame,joint,x,y,z` exactly; CRLF line ends, a UTF-8 byte-order mark, blank lines and
//!   spaces around fields are accepted. A frame listed must have all 15 joints, once each, and
//!   must be one of the take's frames; frames left out have no ground truth (`Ok(None)`).
//! - **Rotations** off by more than 1e-9 (and at most 1e-6) are re-orthonormalised and
//!   reported through [`Sequence::warnings`]; the library prints nothing.

/// The value of the manifest's `format` field that this version reads and writes.
pub const FORMAT: &str = "ecpf-sequence/1";

/// File name of the manifest inside a sequence folder.
pub const MANIFEST_FILE: &str = "sequence.json";

/// File name [`write_sequence`] gives the ground truth.
pub const GROUND_TRUTH_FILE: &str = "ground_truth.csv";

/// The exact first line of a ground-truth CSV.
pub const GROUND_TRUTH_HEADER: &str = "frame,joint,x,y,z";

/// Rotations whose `max |RᵀR − I|` exceeds this are re-orthonormalised with a warning.
pub const ROTATION_WARNING: f64 = 1e-9;

mod folder;
mod ground_truth;
mod images;
mod json_path;
mod manifest;
mod write;

pub use folder::Sequence;
pub use ground_truth::{parse_ground_truth_csv, read_ground_truth_csv};
pub use images::{decode_frame, decode_mask, probe_image};
pub use manifest::{CameraManifest, FramePattern, Manifest};
pub use write::{FrameFormat, WriteOptions, write_sequence};
