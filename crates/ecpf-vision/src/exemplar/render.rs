//! Rendering one exemplar: a known pose seen by a known camera, described by the same feature
//! pipeline as the frames.
//!
//! Only the window of the image that holds the body is rendered (its projected cylinders plus
//! a margin wider than the edge detector's and the silhouette band's reach), through the
//! camera of that window ([`ecpf_core::Camera::cropped`]); the points are then moved back to
//! the full image. Over the plain background the window shows everything the full image would,
//! so the exemplar is the full render's at a fraction of the cost (a unit test checks that they
//! agree).

use ecpf_core::lift::depth_orders;
use ecpf_core::{BodyModel, BodyState, Camera, JOINT_COUNT, Pt2, Real};
use image::{Rgb, RgbImage};

use super::set::{Exemplar, ExemplarView};
use crate::error::{Result, VisionError};
use crate::estimate::{FeatureParams, FeatureScratch, ShapeFeatures, shape_features_into};
use crate::raster::{DEFAULT_SEGMENT_COLORS, Rasterizer, RenderBuffers, body_cylinders};

/// Grey level of the plain background exemplars are rendered over.
pub const EXEMPLAR_BACKGROUND: u8 = 128;

/// Pixels kept around the body's projected cylinders beyond the silhouette band, so that the
/// blur, gradient and non-maximum suppression of the edge detector see only background at
/// the window's border.
const WINDOW_MARGIN_PX: Real = 16.0;

/// The window of `camera`'s image that holds `model` in `state`: the projected cylinders'
/// bounding box grown by their radii and `margin_px`, clipped to the image, as `(x0, y0, w,
/// h)`; `None` when a joint is behind the camera or the window is empty.
fn body_window(
    camera: &Camera,
    model: &BodyModel,
    state: &BodyState,
    margin_px: Real,
) -> Option<(u32, u32, u32, u32)> {
    let k = camera.intrinsics();
    let focal = k.fx.max(k.fy);
    let (mut x0, mut y0, mut x1, mut y1) = (
        Real::INFINITY,
        Real::INFINITY,
        Real::NEG_INFINITY,
        Real::NEG_INFINITY,
    );
    for c in body_cylinders(model, state) {
        for end in [c.start_in_world, c.end_in_world] {
            let depth = camera.to_camera(&end).z;
            let p = camera.project(&end)?;
            if depth <= 0.0 {
                return None;
            }
            let reach = focal * c.radius_m / depth + margin_px;
            x0 = x0.min(p.x - reach);
            y0 = y0.min(p.y - reach);
            x1 = x1.max(p.x + reach);
            y1 = y1.max(p.y + reach);
        }
    }
    let (w, h) = (
        Real::from(camera.width_px()),
        Real::from(camera.height_px()),
    );
    let (x0, y0) = (x0.floor().max(0.0), y0.floor().max(0.0));
    let (x1, y1) = (x1.ceil().min(w), y1.ceil().min(h));
    if !(x1 > x0 && y1 > y0) {
        return None;
    }
    Some((x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32))
}

/// Renders an exemplar of `model` in `state` seen by `raster`'s camera: the shaded body over
/// a plain background, its shape features through [`shape_features_into`] with the rendered
/// mask, the projected joints, the depth labels and the view. `None` when the body is not in
/// view or shows no edges.
pub fn render_exemplar(
    raster: &Rasterizer,
    model: &BodyModel,
    state: &BodyState,
    features: &FeatureParams,
    source: String,
) -> Result<Option<Exemplar>> {
    render_exemplar_with(raster.camera(), model, state, features, source)
}

/// [`render_exemplar`] for a camera, rendering only the window that holds the body (see the
/// [module docs](self)).
pub fn render_exemplar_with(
    camera: &Camera,
    model: &BodyModel,
    state: &BodyState,
    features: &FeatureParams,
    source: String,
) -> Result<Option<Exemplar>> {
    let margin = WINDOW_MARGIN_PX + Real::from(features.roi_dilate_px);
    let Some((x0, y0, w, h)) = body_window(camera, model, state, margin) else {
        return Ok(None);
    };
    let window = camera.cropped(x0, y0, w, h).map_err(VisionError::Core)?;
    let raster = Rasterizer::new(window);
    let mut buffers = RenderBuffers::new(w, h);
    raster.render_body_into(model, state, &mut buffers)?;
    if buffers.area_px() == 0 {
        return Ok(None);
    }
    let grey = EXEMPLAR_BACKGROUND;
    let background = RgbImage::from_pixel(w, h, Rgb([grey, grey, grey]));
    let mut rgb = RgbImage::new(w, h);
    raster.shade_into(&buffers, &background, &DEFAULT_SEGMENT_COLORS, &mut rgb)?;
    let gray = image::DynamicImage::ImageRgb8(rgb).to_luma8();
    let mut scratch = FeatureScratch::default();
    let mut shape = ShapeFeatures::default();
    match shape_features_into(
        &gray,
        Some(&buffers.mask),
        features,
        &mut scratch,
        &mut shape,
    ) {
        Ok(()) => {}
        Err(VisionError::Empty { .. }) => return Ok(None),
        Err(e) => return Err(e),
    }
    let (dx, dy) = (x0 as f32, y0 as f32);
    for p in &mut shape.points {
        p.x_px += dx;
        p.y_px += dy;
    }
    describe(camera, model, state, shape.points, source)
}

/// The exemplar of `points` (in `camera`'s image) showing `model` in `state`: the projected
/// joints, the depth labels, the view and the pelvis's orientation and ray.
fn describe(
    camera: &Camera,
    model: &BodyModel,
    state: &BodyState,
    points: Vec<crate::points::EdgePoint>,
    source: String,
) -> Result<Option<Exemplar>> {
    let skeleton = model.forward_kinematics(state);
    let joints = skeleton.joints_in_world;
    let mut joints_px = [Pt2::origin(); JOINT_COUNT];
    for (px, j) in joints_px.iter_mut().zip(&joints) {
        match camera.project(j) {
            Some(p) => *px = p,
            None => return Ok(None),
        }
    }
    let in_camera = joints.map(|j| camera.to_camera(&j));
    let pelvis = in_camera[0];
    let k = camera.intrinsics();
    // Heading relative to the camera: the body's forward axis in camera coordinates.
    let forward_in_world = skeleton.world_from_segment[0].rotation * ecpf_core::Vec3::y();
    let forward = camera.camera_from_world().rotation * forward_in_world;
    let camera_from_pelvis =
        camera.camera_from_world().rotation * skeleton.world_from_segment[0].rotation;
    let q = camera_from_pelvis.into_inner();
    let ray = pelvis.coords / pelvis.coords.norm();
    let view = ExemplarView {
        heading_rad: forward.x.atan2(forward.z),
        elevation_rad: {
            let to_camera = camera.center_in_world() - joints[0];
            to_camera.z.atan2(to_camera.x.hypot(to_camera.y))
        },
        distance_m: pelvis.coords.norm(),
        focal_px: 0.5 * (k.fx + k.fy),
        stature_m: model.shape().stature_m(),
    };
    Ok(Some(Exemplar {
        points,
        joints_px,
        depth: depth_orders(&in_camera),
        view,
        pose: *state,
        pelvis_in_camera: [q.w, q.i, q.j, q.k],
        pelvis_ray_in_camera: [ray.x, ray.y, ray.z],
        source,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::{Intrinsics, Pt3, dof};

    /// The render of the whole image, as exemplars were rendered before windows.
    fn full_render(
        camera: &Camera,
        model: &BodyModel,
        state: &BodyState,
        features: &FeatureParams,
    ) -> Option<Exemplar> {
        let (w, h) = (camera.width_px(), camera.height_px());
        let raster = Rasterizer::new(camera.clone());
        let mut buffers = RenderBuffers::new(w, h);
        raster.render_body_into(model, state, &mut buffers).unwrap();
        let grey = EXEMPLAR_BACKGROUND;
        let background = RgbImage::from_pixel(w, h, Rgb([grey, grey, grey]));
        let mut rgb = RgbImage::new(w, h);
        raster
            .shade_into(&buffers, &background, &DEFAULT_SEGMENT_COLORS, &mut rgb)
            .unwrap();
        let gray = image::DynamicImage::ImageRgb8(rgb).to_luma8();
        let mut shape = ShapeFeatures::default();
        shape_features_into(
            &gray,
            Some(&buffers.mask),
            features,
            &mut FeatureScratch::default(),
            &mut shape,
        )
        .unwrap();
        describe(camera, model, state, shape.points, String::new()).unwrap()
    }

    #[test]
    fn the_window_render_is_the_full_render() {
        let model = BodyModel::default();
        let features = FeatureParams::default();
        let k = Intrinsics {
            fx: 760.0,
            fy: 760.0,
            cx: 322.0,
            cy: 242.0,
        };
        for (distance, yaw, elbow) in [(5.5, 0.3, 0.4), (3.0, 2.0, 1.2), (8.0, -1.0, 0.0)] {
            let mut state = BodyState::zeros();
            let l = &model.shape().lengths_m;
            state[dof::ROOT_Z] = l.calf + l.thigh + model.shape().ankle_height_m();
            state[dof::ROOT_YAW] = yaw;
            state[dof::L_ELBOW_FLEX] = elbow;
            state[dof::R_SHOULDER_FLEX] = -0.6;
            let target = Pt3::new(0.0, 0.0, state[dof::ROOT_Z]);
            let eye = Pt3::new(0.0, -distance, state[dof::ROOT_Z] + 0.8);
            let camera = Camera::look_at("test", 644, 484, k, eye, target).unwrap();
            let full = full_render(&camera, &model, &state, &features).unwrap();
            let window = render_exemplar_with(&camera, &model, &state, &features, String::new())
                .unwrap()
                .unwrap();
            assert_eq!(window, full, "distance {distance} m, yaw {yaw}");
        }
    }
}
