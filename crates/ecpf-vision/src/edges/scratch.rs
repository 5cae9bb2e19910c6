//! [`EdgeScratch`]: the caller-owned buffers that every routine of the edge module works in, so
//! that nothing allocates after the first frame of a size. It also keeps the Sobel gradients of
//! the last Canny run, from which the edge points take their tangents.

/// Reusable buffers of [`canny_into`], [`gaussian_blur_into`] and [`edge_map_into`].
///
/// Create one per thread (or per camera) and pass it to every call: buffers grow on the first
/// frame of a size and are reused afterwards. After [`canny_into`] the scratch keeps the Sobel
/// gradients of the image it processed (after the pre-smoothing), for [`edge_points_into`] and
/// [`EdgeScratch::gradient_at`]. [`edge_map_into`] uses separate buffers and leaves those
/// gradients untouched.
///
/// [`canny_into`]: crate::canny_into
/// [`edge_map_into`]: crate::edge_map_into
/// [`edge_points_into`]: crate::edge_points_into
/// [`gaussian_blur_into`]: crate::gaussian_blur_into
#[derive(Debug, Clone, Default)]
pub struct EdgeScratch {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) kernel_q8: Vec<u16>,
    pub(super) smoothed: Vec<u8>,
    pub(super) tmp16: Vec<u16>,
    pub(super) gx: Vec<i16>,
    pub(super) gy: Vec<i16>,
    pub(super) mag: Vec<i32>,
    pub(super) map: Vec<u8>,
    pub(super) stack: Vec<usize>,
    pub(super) seeds: Vec<Vec<usize>>,
    pub(super) em_src: Vec<u8>,
    pub(super) em_mask: Vec<u8>,
    pub(super) em_tmp: Vec<f32>,
    pub(super) em_kernel: Vec<u16>,
    pub(super) em_kernel_h: Vec<f32>,
    pub(super) em_zero: Vec<u8>,
}

impl EdgeScratch {
    /// An empty scratch; buffers are sized by the first call.
    pub fn new() -> Self {
        Self::default()
    }

    /// Width in pixels of the image whose gradients are held (0 before the first Canny run).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels of the image whose gradients are held (0 before the first Canny run).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Horizontal Sobel derivatives of the last [`canny_into`] input (after smoothing),
    /// row-major `width * height`, grey levels · 4 per pixel (x to the right).
    ///
    /// [`canny_into`]: crate::canny_into
    pub fn gradient_x(&self) -> &[i16] {
        &self.gx
    }

    /// Vertical Sobel derivatives (y down) of the last [`canny_into`] input, as
    /// [`EdgeScratch::gradient_x`].
    ///
    /// [`canny_into`]: crate::canny_into
    pub fn gradient_y(&self) -> &[i16] {
        &self.gy
    }

    /// `(gx, gy)` at pixel `(x, y)` from the last [`canny_into`], `None` outside the image.
    ///
    /// [`canny_into`]: crate::canny_into
    pub fn gradient_at(&self, x: usize, y: usize) -> Option<(i16, i16)> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y * self.width + x;
        Some((*self.gx.get(i)?, *self.gy.get(i)?))
    }
}
