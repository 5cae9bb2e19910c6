//! 8-bit gray frames from decoded images ([`luma_into`]): what every edge routine reads.

use image::GrayImage;

use crate::simd::avx2_dispatch;

/// The 8-bit gray image of `image` into `out` (resized to it). 8-bit gray is copied; 8-bit RGB
/// gets the Rec. 709 luma `round((2126 R + 7152 G + 722 B) / 10000)` in one integer pass,
/// several times faster than the `image` crate's colour-managed `to_luma8` and within one gray
/// level of it; every other layout goes through `to_luma8`. No allocation once `out` has the
/// size, for gray and RGB input.
pub fn luma_into(image: &image::DynamicImage, out: &mut GrayImage) {
    match image {
        image::DynamicImage::ImageLuma8(gray) => out.clone_from(gray),
        image::DynamicImage::ImageRgb8(rgb) => {
            if out.dimensions() != rgb.dimensions() {
                *out = GrayImage::new(rgb.width(), rgb.height());
            }
            rgb_luma(rgb.as_raw(), out);
        }
        other => *out = other.to_luma8(),
    }
}

/// The Rec. 709 luma of interleaved 8-bit RGB `rgb` into `out`, one pixel per byte.
#[inline(always)]
fn rgb_luma_kernel(rgb: &[u8], out: &mut [u8]) {
    for (o, px) in out.iter_mut().zip(rgb.chunks_exact(3)) {
        let l = 2126 * u32::from(px[0]) + 7152 * u32::from(px[1]) + 722 * u32::from(px[2]);
        *o = ((l + 5_000) / 10_000) as u8;
    }
}

avx2_dispatch! {
    /// [`rgb_luma_kernel`], with AVX2 where the CPU has it (the baseline target has no
    /// vector multiply of 32-bit integers, so there the loop stays scalar).
    fn rgb_luma(rgb: &[u8], out: &mut [u8]) = rgb_luma_kernel;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luma_matches_the_image_crate() {
        let mut rgb = image::RgbImage::new(37, 11);
        for (i, v) in rgb.iter_mut().enumerate() {
            *v = (ecpf_core::rng::splitmix64(i as u64) >> 56) as u8;
        }
        rgb.put_pixel(0, 0, image::Rgb([255, 255, 255]));
        let dynamic = image::DynamicImage::ImageRgb8(rgb);
        let mut out = GrayImage::new(1, 1);
        luma_into(&dynamic, &mut out);
        let reference = dynamic.to_luma8();
        assert_eq!(out.dimensions(), reference.dimensions());
        for (a, b) in out.iter().zip(reference.iter()) {
            assert!(a.abs_diff(*b) <= 1, "{a} vs {b}");
        }
        assert_eq!(out.get_pixel(0, 0)[0], 255);
        let gray = image::DynamicImage::ImageLuma8(out.clone());
        let mut again = GrayImage::new(2, 2);
        luma_into(&gray, &mut again);
        assert_eq!(again, out);
        let rgba = image::DynamicImage::ImageRgba8(dynamic.to_rgba8());
        luma_into(&rgba, &mut again);
        assert_eq!(again, rgba.to_luma8());
    }
}
