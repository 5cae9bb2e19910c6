//! Reading frame, background and mask images: PNG or JPEG by content, sizes checked, converted
//! to 8-bit gray or RGB, masks to 0/255, truncated JPEGs refused.

use std::fs;
use std::io::{self};
use std::path::Path;

use ecpf_core::Camera;
use image::{DynamicImage, GrayImage, ImageBuffer, ImageFormat, ImageReader, Pixel, Primitive};

use super::folder::file_exists;
use crate::error::{Error, Result};

pub(super) fn image_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        message: format!("cannot decode the image: {e}"),
    }
}

/// The bytes of an image file the manifest names (a non-empty regular file).
pub(super) fn read_image_file(path: &Path) -> Result<Vec<u8>> {
    file_exists(path)?;
    fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(super) fn reader<'a>(
    bytes: &'a [u8],
    path: &Path,
) -> Result<ImageReader<io::Cursor<&'a [u8]>>> {
    let reader = ImageReader::new(io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    match reader.format() {
        Some(ImageFormat::Png | ImageFormat::Jpeg) => Ok(reader),
        _ => Err(Error::Image {
            path: path.to_path_buf(),
            message: "is not a PNG or JPEG image".into(),
        }),
    }
}

/// Reads only the header of an image: its size.
pub(super) fn probe(path: &Path) -> Result<(u32, u32)> {
    probe_image(&read_image_file(path)?, path)
}

/// The size (width, height, px) of a PNG or JPEG image from its header alone, as
/// [`Sequence::open`](crate::sequence::Sequence::open) checks the first frame of each camera. `path_for_errors` names the file
/// in every error.
pub fn probe_image(bytes: &[u8], path_for_errors: &Path) -> Result<(u32, u32)> {
    reader(bytes, path_for_errors)?
        .into_dimensions()
        .map_err(|e| image_error(path_for_errors, e))
}

pub(super) fn decode(bytes: &[u8], path: &Path) -> Result<DynamicImage> {
    let reader = reader(bytes, path)?;
    if reader.format() == Some(ImageFormat::Jpeg) {
        // The JPEG decoder fills a truncated file's missing rows with gray instead of failing.
        check_jpeg_complete(bytes).map_err(|m| image_error(path, m))?;
    }
    reader.decode().map_err(|e| image_error(path, e))
}

/// Walks the marker segments of a JPEG file (skipping each segment by its length, and the
/// entropy-coded data after each start-of-scan) and checks that the file reaches its
/// end-of-image marker. Bytes after that marker are allowed.
pub(super) fn check_jpeg_complete(bytes: &[u8]) -> std::result::Result<(), String> {
    let truncated = |at: usize| {
        format!("the JPEG data ends at byte {at} before its end-of-image marker (truncated file?)")
    };
    let len = bytes.len();
    let mut i = 2; // after the start-of-image marker, which the format guess has checked
    loop {
        // The next marker: 0xFF (any number of fill bytes) and a code.
        while i < len && bytes[i] != 0xFF {
            i += 1;
        }
        while i < len && bytes[i] == 0xFF {
            i += 1;
        }
        let Some(&code) = bytes.get(i) else {
            return Err(truncated(len));
        };
        i += 1;
        match code {
            0xD9 => return Ok(()),
            // Standalone markers: start of image, TEM, restart markers.
            0xD8 | 0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let Some(length) = bytes.get(i..i + 2) else {
            return Err(truncated(len));
        };
        let length = usize::from(u16::from_be_bytes([length[0], length[1]]));
        if length < 2 {
            return Err(format!(
                "the JPEG segment at byte {} has an impossible length {length}",
                i - 2
            ));
        }
        i += length;
        if i > len {
            return Err(truncated(len));
        }
        if code == 0xDA {
            // Entropy-coded data: 0xFF is followed by a stuffed 0x00, a restart marker, or
            // starts the next marker.
            loop {
                match (bytes.get(i), bytes.get(i + 1)) {
                    (None, _) | (Some(0xFF), None) => return Err(truncated(len)),
                    (Some(0xFF), Some(0x00 | 0xD0..=0xD7)) => i += 2,
                    (Some(0xFF), Some(_)) => break,
                    (Some(_), _) => i += 1,
                }
            }
        }
    }
}

/// Reads a frame as 8-bit gray or RGB (see the module documentation for the conversions).
/// Reads an image file of camera `index` and checks its size from the header, before it is
/// decoded, so a file whose header claims a huge image costs no more than the camera's size.
pub(super) fn read_sized_image(path: &Path, camera: &Camera, index: usize) -> Result<Vec<u8>> {
    let bytes = read_image_file(path)?;
    let (w, h) = probe_image(&bytes, path)?;
    check_size(path, camera, index, w, h)?;
    Ok(bytes)
}

/// Decodes a frame or background image (PNG or JPEG, recognised by content) as 8-bit gray or
/// RGB, with the conversions of the [module documentation](crate::sequence); this is what
/// [`FrameSource::frame`](crate::FrameSource::frame) of a [`Sequence`](crate::sequence::Sequence) does with each file. `path_for_errors` names the
/// file in every error.
pub fn decode_frame(bytes: &[u8], path_for_errors: &Path) -> Result<DynamicImage> {
    let path = path_for_errors;
    Ok(match decode(bytes, path)? {
        img @ (DynamicImage::ImageLuma8(_) | DynamicImage::ImageRgb8(_)) => img,
        img @ (DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)) => DynamicImage::ImageLuma8(img.to_luma8()),
        img @ (DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_)) => DynamicImage::ImageRgb8(img.to_rgb8()),
        other => {
            return Err(Error::Image {
                path: path.to_path_buf(),
                message: format!(
                    "has an unsupported pixel type {:?}; expected 8- or 16-bit gray or RGB",
                    other.color()
                ),
            });
        }
    })
}

/// Foreground (255) where any of the first `colour` channels is above zero.
pub(super) fn threshold<P: Pixel>(
    img: &ImageBuffer<P, Vec<P::Subpixel>>,
    colour: usize,
) -> GrayImage
where
    P::Subpixel: Primitive,
{
    let zero = <P::Subpixel as Primitive>::DEFAULT_MIN_VALUE;
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let channels = img.get_pixel(x, y).channels();
        let on = channels.iter().take(colour).any(|&v| v > zero);
        image::Luma([if on { 255 } else { 0 }])
    })
}

/// Decodes a foreground mask (PNG or JPEG): 255 where any colour channel is above 0 at the
/// file's own bit depth (alpha ignored), else 0; this is what [`FrameSource::frame`](crate::FrameSource::frame) of a
/// [`Sequence`](crate::sequence::Sequence) does with each mask file. `path_for_errors` names the file in every error.
pub fn decode_mask(bytes: &[u8], path_for_errors: &Path) -> Result<GrayImage> {
    let path = path_for_errors;
    Ok(match decode(bytes, path)? {
        DynamicImage::ImageLuma8(m) => threshold(&m, 1),
        DynamicImage::ImageLumaA8(m) => threshold(&m, 1),
        DynamicImage::ImageRgb8(m) => threshold(&m, 3),
        DynamicImage::ImageRgba8(m) => threshold(&m, 3),
        DynamicImage::ImageLuma16(m) => threshold(&m, 1),
        DynamicImage::ImageLumaA16(m) => threshold(&m, 1),
        DynamicImage::ImageRgb16(m) => threshold(&m, 3),
        DynamicImage::ImageRgba16(m) => threshold(&m, 3),
        other => {
            return Err(Error::Image {
                path: path.to_path_buf(),
                message: format!(
                    "has an unsupported pixel type {:?} for a mask; expected gray or RGB",
                    other.color()
                ),
            });
        }
    })
}

pub(super) fn check_size(
    path: &Path,
    camera: &Camera,
    index: usize,
    width: u32,
    height: u32,
) -> Result<()> {
    if (width, height) == (camera.width_px(), camera.height_px()) {
        Ok(())
    } else {
        Err(Error::Image {
            path: path.to_path_buf(),
            message: format!(
                "is {width}×{height} px, but sequence.json gives cameras[{index}] \
                 (`{}`) {}×{} px (width × height)",
                camera.name(),
                camera.width_px(),
                camera.height_px()
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_jpegs_are_refused() {
        let image = image::RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, ((x ^ y) * 3) as u8])
        });
        let mut bytes = io::Cursor::new(Vec::new());
        image.write_to(&mut bytes, ImageFormat::Jpeg).unwrap();
        let bytes = bytes.into_inner();
        assert_eq!(check_jpeg_complete(&bytes), Ok(()));
        let mut trailing = bytes.clone();
        trailing.extend_from_slice(b"trailer");
        assert_eq!(check_jpeg_complete(&trailing), Ok(()));
        for keep in 3..bytes.len() - 1 {
            let message = check_jpeg_complete(&bytes[..keep]).unwrap_err();
            assert!(message.contains("truncated"), "{keep}: {message}");
        }
        let path = Path::new("cam1/000003.jpg");
        let half = decode(&bytes[..bytes.len() / 2], path)
            .unwrap_err()
            .to_string();
        assert!(
            half.contains("cam1/000003.jpg") && half.contains("truncated"),
            "{half}"
        );
        assert!(decode(&bytes, path).is_ok());
    }
}
