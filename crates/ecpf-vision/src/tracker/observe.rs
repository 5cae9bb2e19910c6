//! The likelihood's observations of a frame: each camera's edge map `p_e` and silhouette samples,
//! computed into the previous frame's buffers.

use super::config::TrackerConfig;
use super::frame::ViewInput;
use crate::edges::{EdgeMap, EdgeScratch, edge_map_into};
use crate::error::{Result, VisionError};
use crate::likelihood::ViewObservation;

/// The observations of every camera's view into `out`: edge maps and silhouette samples.
pub(super) fn observe_into(
    out: &mut Vec<ViewObservation>,
    scratch: &mut EdgeScratch,
    config: &TrackerConfig,
    cameras: usize,
    views: &[ViewInput<'_>],
) -> Result<()> {
    if views.len() < cameras {
        return Err(VisionError::DimensionMismatch {
            what: "frame views",
            expected: format!("{cameras} (one per camera)"),
            got: views.len().to_string(),
        });
    }
    // The previous frame's maps are reused as buffers.
    let mut old: Vec<ViewObservation> = std::mem::take(out);
    old.reverse();
    for view in views.iter().take(cameras) {
        let (mut edges, mut mask) = match old.pop() {
            Some(o) => (o.edges, o.foreground),
            None => (EdgeMap::new(0, 0), None),
        };
        edge_map_into(view.gray, &config.edge_map, scratch, &mut edges)?;
        let mask = match (view.mask, mask.take()) {
            (Some(m), Some(mut buf))
                if buf.dimensions() == m.dimensions() && buf.len() == m.len() =>
            {
                buf.copy_from_slice(m);
                Some(buf)
            }
            (Some(m), _) => Some(m.clone()),
            (None, _) => None,
        };
        out.push(ViewObservation::new(
            edges,
            mask,
            config.foreground_sample_step_px,
        )?);
    }
    Ok(())
}
