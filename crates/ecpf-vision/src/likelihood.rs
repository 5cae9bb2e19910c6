//! The image likelihood of §4.3: edge and silhouette sum-squared differences (eqs. 14–16).
//!
//! For a body state, each cylinder is projected into each camera:
//! - points sampled every `edge_step_px` along its two occluding contours are looked up in the
//!   smoothed edge map `p_e`: `SSD_e = mean (1 − p_e)²` (eq. 14);
//! - points sampled on a grid of `silhouette_step_px` inside its projection (on the cylinder's
//!   axial plane facing the camera) are looked up in the foreground mask:
//!   `SSD_s = mean (1 − p_s)²` (eq. 15);
//! - optionally, `uncovered_weight` times the share of foreground sample pixels that no
//!   projected segment covers, so that a model that shrinks into the silhouette is not favoured.
//!
//! `log w = −scale · Σ_cameras (SSD_e + SSD_s [+ uncovered])` (eq. 16 with a temperature); the
//! APF anneals it further with its own β. Points that fall outside the image read `p = 0`, so a
//! body that leaves the image is penalised rather than ignored. Self-occlusion is not modelled
//! (as in the paper and in PARSEC's bodytrack).

use ecpf_core::{BodyModel, BodyState, Camera, Likelihood, Pt2, Real, Vec3};
use image::GrayImage;

use crate::edges::EdgeMap;
use crate::error::{Result, VisionError};
use crate::raster::{Cylinder, body_cylinders, contour_lines};

/// Settings of the §4.3 likelihood.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LikelihoodParams {
    /// Spacing of edge samples along each contour, px (bodytrack: 5).
    pub edge_step_px: Real,
    /// Spacing of the silhouette sample grid inside each cylinder, px (bodytrack: 10).
    pub silhouette_step_px: Real,
    /// Weight of the edge term.
    pub edge_weight: Real,
    /// Weight of the silhouette term.
    pub silhouette_weight: Real,
    /// Weight of the uncovered-foreground term (0 turns it off, as in the paper).
    pub uncovered_weight: Real,
    /// Multiplies the summed SSDs: `log w = −scale · Σ`. 1 is eq. (16) as printed.
    pub scale: Real,
    /// Upper bound on samples per segment and term, so near or huge cylinders stay cheap.
    pub max_samples_per_segment: usize,
}

impl Default for LikelihoodParams {
    fn default() -> Self {
        Self {
            edge_step_px: 5.0,
            silhouette_step_px: 8.0,
            edge_weight: 1.0,
            silhouette_weight: 1.0,
            uncovered_weight: 0.0,
            scale: 1.0,
            max_samples_per_segment: 64,
        }
    }
}

impl LikelihoodParams {
    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("edge_step_px", self.edge_step_px),
            ("silhouette_step_px", self.silhouette_step_px),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v >= 0.5) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: v.to_string(),
                    expected: "a finite spacing of at least 0.5 px",
                });
            }
        }
        let non_negative = [
            ("edge_weight", self.edge_weight),
            ("silhouette_weight", self.silhouette_weight),
            ("uncovered_weight", self.uncovered_weight),
            ("scale", self.scale),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: v.to_string(),
                    expected: "a finite, non-negative number",
                });
            }
        }
        if self.max_samples_per_segment < 2 {
            return Err(VisionError::InvalidParameter {
                name: "max_samples_per_segment",
                value: self.max_samples_per_segment.to_string(),
                expected: "at least 2",
            });
        }
        Ok(())
    }
}

/// One camera's observation of a frame.
#[derive(Debug, Clone)]
pub struct ViewObservation {
    /// The smoothed edge map `p_e`.
    pub edges: EdgeMap,
    /// The foreground mask (0 = background, > 0 = person), or `None` when the frame has no
    /// silhouette (the silhouette and uncovered terms are then skipped for this camera).
    pub foreground: Option<GrayImage>,
    /// Foreground pixels sampled on a regular grid, for the uncovered term (see
    /// [`ViewObservation::new`]).
    pub foreground_samples: Vec<Pt2>,
}

impl ViewObservation {
    /// An observation from an edge map and an optional mask of the same size. Foreground
    /// samples for the uncovered term are taken on a grid of `sample_step_px`.
    pub fn new(edges: EdgeMap, foreground: Option<GrayImage>, sample_step_px: u32) -> Result<Self> {
        let mut samples = Vec::new();
        if let Some(mask) = &foreground {
            if (mask.width() as usize, mask.height() as usize) != (edges.width(), edges.height()) {
                return Err(VisionError::DimensionMismatch {
                    what: "foreground mask",
                    expected: format!("{}x{} (the edge map)", edges.width(), edges.height()),
                    got: format!("{}x{}", mask.width(), mask.height()),
                });
            }
            let step = sample_step_px.max(1);
            for y in (0..mask.height()).step_by(step as usize) {
                for x in (0..mask.width()).step_by(step as usize) {
                    if mask.get_pixel(x, y)[0] > 0 {
                        samples.push(Pt2::new(x as Real, y as Real));
                    }
                }
            }
        }
        Ok(Self {
            edges,
            foreground,
            foreground_samples: samples,
        })
    }
}

/// The terms of the likelihood for one state, summed over cameras (for inspection and tests).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LikelihoodTerms {
    /// `Σ SSD_e` over cameras.
    pub edge: Real,
    /// `Σ SSD_s` over cameras.
    pub silhouette: Real,
    /// `Σ` uncovered share over cameras.
    pub uncovered: Real,
}

/// The §4.3 likelihood over one or more calibrated cameras. It implements
/// [`ecpf_core::Likelihood`] with the observation `[ViewObservation]`, one per camera in the
/// same order.
#[derive(Debug, Clone)]
pub struct ImageLikelihood {
    model: BodyModel,
    cameras: Vec<Camera>,
    params: LikelihoodParams,
}

/// A projected cylinder in one camera, for the uncovered-foreground test: a 2D capsule.
#[derive(Debug, Clone, Copy, Default)]
struct Capsule {
    a: Pt2,
    b: Pt2,
    radius_px: Real,
}

impl Capsule {
    #[inline]
    fn contains(&self, p: &Pt2) -> bool {
        let ab = self.b - self.a;
        let ap = p - self.a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            (ap.dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (ap - ab * t).norm_squared() <= self.radius_px * self.radius_px
    }
}

impl ImageLikelihood {
    /// A likelihood for `cameras` (at least one) with `params`.
    pub fn new(model: BodyModel, cameras: Vec<Camera>, params: LikelihoodParams) -> Result<Self> {
        params.validate()?;
        if cameras.is_empty() {
            return Err(VisionError::Empty { what: "cameras" });
        }
        Ok(Self {
            model,
            cameras,
            params,
        })
    }

    /// The cameras.
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// The settings.
    pub fn params(&self) -> &LikelihoodParams {
        &self.params
    }

    /// The body model.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// The three terms for `state` on `views` (one per camera; extra views are ignored,
    /// missing ones skip their camera).
    pub fn terms(&self, state: &BodyState, views: &[ViewObservation]) -> LikelihoodTerms {
        let cylinders = body_cylinders(&self.model, state);
        let mut terms = LikelihoodTerms::default();
        for (camera, view) in self.cameras.iter().zip(views) {
            let t = self.camera_terms(camera, &cylinders, view);
            terms.edge += t.edge;
            terms.silhouette += t.silhouette;
            terms.uncovered += t.uncovered;
        }
        terms
    }

    fn camera_terms(
        &self,
        camera: &Camera,
        cylinders: &[Cylinder],
        view: &ViewObservation,
    ) -> LikelihoodTerms {
        let p = &self.params;
        let center = camera.center_in_world();
        let f = camera.intrinsics().fx.max(camera.intrinsics().fy);
        let (mut edge_sum, mut edge_n) = (0.0, 0usize);
        let (mut sil_sum, mut sil_n) = (0.0, 0usize);
        let mut capsules = [Capsule::default(); ecpf_core::SEGMENT_COUNT];
        let mut capsule_count = 0;
        let mask = view.foreground.as_ref();
        for cylinder in cylinders {
            let Some(lines) = contour_lines(cylinder, &center) else {
                continue;
            };
            let a_cam = camera.to_camera(&cylinder.start_in_world);
            let b_cam = camera.to_camera(&cylinder.end_in_world);
            let depth = a_cam.z.min(b_cam.z);
            if depth <= 1e-3 {
                // Behind or at the camera: every sample is unobservable.
                edge_n += 2;
                sil_n += 1;
                continue;
            }
            let length_px = f * cylinder.length_m() / depth;
            let n_edge =
                ((length_px / p.edge_step_px).ceil() as usize).clamp(2, p.max_samples_per_segment);
            // The camera transform is affine, so points interpolated between camera-frame
            // endpoints are the camera-frame images of the interpolated world points.
            for (a, b) in [lines.first, lines.second] {
                let a = camera.to_camera(&a);
                let ab = camera.to_camera(&b) - a;
                for k in 0..n_edge {
                    let s = (k as Real + 0.5) / n_edge as Real;
                    let value = camera
                        .project_camera_point(&(a + ab * s))
                        .map_or(0.0, |px| {
                            view.edges.sample(px.x as f32, px.y as f32) as Real
                        });
                    let miss = 1.0 - value;
                    edge_sum += miss * miss;
                    edge_n += 1;
                }
            }
            let radius_px = f * cylinder.radius_m / depth;
            if let (Some(a_px), Some(b_px)) = (
                camera.project_camera_point(&a_cam),
                camera.project_camera_point(&b_cam),
            ) && capsule_count < capsules.len()
            {
                capsules[capsule_count] = Capsule {
                    a: a_px,
                    b: b_px,
                    radius_px,
                };
                capsule_count += 1;
            }
            if let Some(mask) = mask {
                // A grid on the axial plane facing the camera: along the axis and across it.
                let n_along = ((length_px / p.silhouette_step_px).ceil() as usize)
                    .clamp(1, p.max_samples_per_segment);
                let n_across =
                    ((2.0 * radius_px / p.silhouette_step_px).ceil() as usize).clamp(1, 8);
                let across: Vec3 =
                    camera.camera_from_world().rotation * (lines.across * cylinder.radius_m);
                let axis = b_cam - a_cam;
                for i in 0..n_along {
                    let s = (i as Real + 0.5) / n_along as Real;
                    let on_axis = a_cam + axis * s;
                    for j in 0..n_across {
                        let c = (j as Real + 0.5) / n_across as Real * 2.0 - 1.0;
                        let inside = camera
                            .project_camera_point(&(on_axis + across * c))
                            .map_or(0.0, |px| mask_value(mask, &px));
                        let miss = 1.0 - inside;
                        sil_sum += miss * miss;
                        sil_n += 1;
                    }
                }
            }
        }
        let mut terms = LikelihoodTerms {
            edge: if edge_n > 0 {
                edge_sum / edge_n as Real
            } else {
                1.0
            },
            silhouette: 0.0,
            uncovered: 0.0,
        };
        if mask.is_some() {
            terms.silhouette = if sil_n > 0 {
                sil_sum / sil_n as Real
            } else {
                1.0
            };
            if p.uncovered_weight > 0.0 && !view.foreground_samples.is_empty() {
                let covered_caps = &capsules[..capsule_count];
                let uncovered = view
                    .foreground_samples
                    .iter()
                    .filter(|q| !covered_caps.iter().any(|c| c.contains(q)))
                    .count();
                terms.uncovered = uncovered as Real / view.foreground_samples.len() as Real;
            }
        }
        terms
    }
}

/// 1 where the mask is set at the nearest pixel, 0 elsewhere (and outside the image).
#[inline]
fn mask_value(mask: &GrayImage, px: &Pt2) -> Real {
    let x = px.x.round();
    let y = px.y.round();
    if x < 0.0 || y < 0.0 || x >= mask.width() as Real || y >= mask.height() as Real {
        return 0.0;
    }
    if mask.get_pixel(x as u32, y as u32)[0] > 0 {
        1.0
    } else {
        0.0
    }
}

impl Likelihood<{ ecpf_core::STATE_DIM }> for ImageLikelihood {
    type Observation = [ViewObservation];
    type Scratch = ();

    fn log_likelihood(&self, state: &BodyState, views: &[ViewObservation], _: &mut ()) -> Real {
        let t = self.terms(state, views);
        let p = &self.params;
        -p.scale
            * (p.edge_weight * t.edge
                + p.silhouette_weight * t.silhouette
                + p.uncovered_weight * t.uncovered)
    }
}
