//! [`ViewObservation`]: one camera's observation of a frame as the likelihood reads it, the edge
//! map `p_e` and the optional foreground mask, with the mask's samples for the uncovered term
//! and its extent for the extent term, taken once per frame.

use ecpf_core::{Pt2, Real};
use image::GrayImage;

use super::SilhouetteExtent;
use crate::edges::EdgeMap;
use crate::error::{Result, VisionError};

/// One camera's observation of a frame.
#[derive(Debug, Clone)]
pub struct ViewObservation {
    /// The smoothed edge map `p_e`.
    pub edges: EdgeMap,
    /// The foreground mask (0 = background, > 0 = person), or `None` when the frame has no
    /// silhouette (the silhouette and uncovered terms are then skipped for this camera). The
    /// uncovered term's samples are taken from it by [`ViewObservation::new`]: build a new
    /// observation for another mask.
    pub foreground: Option<GrayImage>,
    /// Foreground pixels sampled on a regular grid, for the uncovered term.
    pub(super) grid: SampleGrid,
    /// The foreground's extent, for the extent term.
    pub(super) extent: Option<SilhouetteExtent>,
}

/// How many cells the uncovered term's capsule scan tests at once; [`SampleGrid`]'s rows are
/// padded to a multiple of it.
pub(super) const GRID_LANES: usize = 8;

/// Foreground samples on the grid `(j · step, i · step)`: which cells are foreground (rows of
/// `cols` cells, padded with background to a multiple of [`GRID_LANES`]), their bounding box
/// in cells, and their indices.
#[derive(Debug, Clone, Default)]
pub(super) struct SampleGrid {
    pub(super) step: u32,
    pub(super) cols: usize,
    pub(super) rows: usize,
    pub(super) foreground: Vec<bool>,
    /// Inclusive cell bounds `[col0, col1] × [row0, row1]` of the foreground cells.
    pub(super) bounds: (usize, usize, usize, usize),
    pub(super) cells: Vec<u32>,
}

impl ViewObservation {
    /// An observation from an edge map and an optional mask of the same size. Foreground
    /// samples for the uncovered term are taken on a grid of `sample_step_px`.
    pub fn new(edges: EdgeMap, foreground: Option<GrayImage>, sample_step_px: u32) -> Result<Self> {
        let mut grid = SampleGrid::default();
        if let Some(mask) = &foreground {
            if (mask.width() as usize, mask.height() as usize) != (edges.width(), edges.height()) {
                return Err(VisionError::DimensionMismatch {
                    what: "foreground mask",
                    expected: format!("{}x{} (the edge map)", edges.width(), edges.height()),
                    got: format!("{}x{}", mask.width(), mask.height()),
                });
            }
            let step = sample_step_px.max(1);
            grid.step = step;
            // Rows padded to whole lane groups of the capsule scan (the padding is background).
            grid.cols = (mask.width().div_ceil(step) as usize).next_multiple_of(GRID_LANES);
            grid.rows = mask.height().div_ceil(step) as usize;
            grid.foreground = vec![false; grid.cols * grid.rows];
            let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
            for (i, y) in (0..mask.height()).step_by(step as usize).enumerate() {
                for (j, x) in (0..mask.width()).step_by(step as usize).enumerate() {
                    if mask.get_pixel(x, y)[0] > 0 {
                        let cell = i * grid.cols + j;
                        grid.foreground[cell] = true;
                        grid.cells.push(cell as u32);
                        (c0, c1, r0, r1) = (c0.min(j), c1.max(j), r0.min(i), r1.max(i));
                    }
                }
            }
            grid.bounds = (c0, c1, r0, r1);
        }
        let extent = foreground.as_ref().and_then(SilhouetteExtent::of);
        Ok(Self {
            edges,
            foreground,
            grid,
            extent,
        })
    }

    /// The extent of the foreground, `None` without a mask or with an empty one.
    pub fn silhouette_extent(&self) -> Option<&SilhouetteExtent> {
        self.extent.as_ref()
    }

    /// The foreground pixels sampled for the uncovered term, in row order.
    pub fn foreground_samples(&self) -> impl Iterator<Item = Pt2> + '_ {
        let (step, cols) = (self.grid.step as usize, self.grid.cols.max(1));
        self.grid.cells.iter().map(move |&cell| {
            let cell = cell as usize;
            Pt2::new(
                ((cell % cols) * step) as Real,
                ((cell / cols) * step) as Real,
            )
        })
    }
}
