//! Integration tests of `ecpf-vision`, one topic module per capability.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod assignment;
mod background;
mod edges;
mod estimate;
mod golden;
mod likelihood;
mod raster;
mod shape_context;
mod shortlist;
mod tps;

/// Absolute path of a file under the repository's `tests/data/`.
pub fn data_path(relative: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(relative)
}
