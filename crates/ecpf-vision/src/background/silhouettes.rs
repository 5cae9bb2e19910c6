//! A camera's silhouettes, frame by frame: [`Silhouettes`] learns the background once, then
//! classifies each frame and cleans the mask.

use image::{DynamicImage, GrayImage};

use super::cleanup::{CleanupParams, CleanupScratch, clean_mask_into};
use super::model::{BackgroundFrame, BackgroundModel, BackgroundParams};
use crate::Result;

/// Everything that decides a take's silhouettes when it has no masks.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SilhouetteParams {
    /// The background model.
    pub background: BackgroundParams,
    /// The clean-up of each frame's raw foreground.
    pub cleanup: CleanupParams,
    /// Frames of the take itself, spread evenly over the frames tracked, that the background is
    /// learned from when the take has no empty-scene frames (a person who moves is background
    /// in most of them).
    pub self_learning_frames: usize,
}

impl Default for SilhouetteParams {
    fn default() -> Self {
        Self {
            background: BackgroundParams::default(),
            cleanup: CleanupParams::default(),
            self_learning_frames: 60,
        }
    }
}

impl SilhouetteParams {
    /// Checks the settings: the background model's and the clean-up's, at least one frame to
    /// learn from.
    pub fn validate(&self) -> Result<()> {
        self.background.validate()?;
        self.cleanup.validate()?;
        if self.self_learning_frames == 0 {
            return Err(crate::VisionError::InvalidParameter {
                name: "self_learning_frames",
                value: "0".to_string(),
                expected: "at least 1 frame",
            });
        }
        Ok(())
    }
}

/// One camera's silhouettes: its background model, learned once, and the clean-up of each
/// frame's raw foreground.
#[derive(Debug, Clone)]
pub struct Silhouettes {
    model: BackgroundModel,
    cleanup: CleanupParams,
    scratch: CleanupScratch,
    raw: GrayImage,
}

impl Silhouettes {
    /// Learns the background of a `width × height` camera from `frames` (empty-scene frames,
    /// or frames of the take in which the person moves), all of the same size and colour type.
    pub fn learn(
        width: u32,
        height: u32,
        frames: &[DynamicImage],
        params: &SilhouetteParams,
    ) -> Result<Self> {
        params.validate()?;
        let channels = frames
            .first()
            .map_or(1, |i| i.color().channel_count() as usize);
        let mut model = BackgroundModel::new(width, height, channels, params.background)?;
        let views: Vec<BackgroundFrame<'_>> = frames
            .iter()
            .map(BackgroundFrame::from_image)
            .collect::<Result<_>>()?;
        model.learn_from_frames(views)?;
        Ok(Self {
            model,
            cleanup: params.cleanup,
            scratch: CleanupScratch::new(),
            raw: GrayImage::new(width, height),
        })
    }

    /// The silhouette of `image` (255 person, 0 background) into `out`, resized to the
    /// camera's size if it is not.
    pub fn mask_into(&mut self, image: &DynamicImage, out: &mut GrayImage) -> Result<()> {
        let size = (self.model.width(), self.model.height());
        if self.raw.dimensions() != size {
            self.raw = GrayImage::new(size.0, size.1);
        }
        if out.dimensions() != size {
            *out = GrayImage::new(size.0, size.1);
        }
        self.model
            .classify_into(BackgroundFrame::from_image(image)?, &mut self.raw)?;
        clean_mask_into(&self.raw, &self.cleanup, &mut self.scratch, out)
    }
}
