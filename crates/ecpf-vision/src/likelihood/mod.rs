//! The image likelihood of §4.3: edge and silhouette sum-squared differences (eqs. 14–16).
//!
//! For a body state, each cylinder is projected into each camera:
//! - points sampled every `edge_step_px` along its two occluding contours are looked up in the
//!   smoothed edge map `p_e` (bilinear): `SSD_e = mean (1 − p_e)²` (eq. 14);
//! - points sampled on a grid of `silhouette_step_px` inside its projection (on the cylinder's
//!   axial plane facing the camera) are looked up in the foreground mask (nearest pixel):
//!   `SSD_s = mean (1 − p_s)²` (eq. 15);
//! - optionally, `uncovered_weight` times the share of foreground sample pixels that no
//!   projected segment covers, so that a model that shrinks into the silhouette is not favoured.
//!
//! Only the ends of each contour line and the corners of each axial plane are projected; the
//! samples are spaced evenly between them in the undistorted image (then distorted when the
//! lens is), in `f32`. The spacing follows the segment's length in pixels at its nearer end. A
//! segment with a contour end or corner at or behind the camera plane counts all its samples
//! as misses. Points that fall outside the image read `p = 0`, so a body that leaves the image
//! is penalised rather than ignored. Self-occlusion is not modelled by default (as in the paper
//! and in PARSEC's bodytrack; see `occlusion.rs`).
//!
//! `log w = −scale · Σ_cameras (SSD_e + SSD_s [+ uncovered]) [− Σ_cameras extent] [− body
//! priors]` (eq. 16 with a temperature; the extent term and the body priors are the optional
//! terms listed below); the APF anneals it further with its own β.
//!
//! # Layout
//!
//! This module holds the likelihood itself ([`ImageLikelihood`], its [`LikelihoodTerms`]) and the
//! sampling of the image terms; each optional term is described, with its default, where it
//! lives:
//!
//! - `params.rs`: [`LikelihoodParams`], every setting, and [`LikelihoodParams::paper`];
//! - `priors.rs`: the body priors: floor contact and stance ([`GroundParams`]), hanging upper
//!   arms ([`PostureParams`]), facing the travel ([`HeadingParams`]) and natural joint angles
//!   ([`JointPriorParams`]);
//! - `extent.rs`: the silhouette-extent term ([`ExtentParams`], [`SilhouetteExtent`]);
//! - `occlusion.rs`: self-occlusion, edge samples that another cylinder hides
//!   ([`LikelihoodParams::self_occlusion`]);
//! - `observation.rs`: one camera's observation of a frame ([`ViewObservation`]);
//! - `pinhole.rs`: a camera's projection in `f32`, for the sampling loops.

mod extent;
mod observation;
mod occlusion;
mod params;
mod pinhole;
mod priors;

pub use extent::{ExtentParams, PixelExtent, SilhouetteExtent};
pub use observation::ViewObservation;
pub use params::LikelihoodParams;
pub use priors::{GroundParams, HeadingParams, JointPriorParams, PostureParams};

use ecpf_core::{BodyModel, BodyState, Camera, Joint, JointAnglePrior, Likelihood, Real, Vec3};
use image::GrayImage;

use crate::error::{Result, VisionError};
use crate::raster::{Cylinder, body_cylinders, contour_lines};
use crate::simd::avx2_dispatch;
use extent::extend_by_caps;
use observation::{GRID_LANES, SampleGrid};
use occlusion::{Occluder, hidden};
use pinhole::Pinhole;

/// The terms of the likelihood for one state, summed over cameras (for inspection and tests).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LikelihoodTerms {
    /// `Σ SSD_e` over cameras.
    pub edge: Real,
    /// `Σ SSD_s` over cameras.
    pub silhouette: Real,
    /// `Σ` uncovered share over cameras.
    pub uncovered: Real,
    /// The silhouette-extent penalty summed over cameras, weighted (0 when
    /// [`ExtentParams::weight`] is 0).
    pub extent: Real,
    /// The floor-contact penalty, weighted (0 when [`GroundParams::weight`] is 0).
    pub ground: Real,
    /// The stance-leg penalty, weighted (0 when [`GroundParams::weight`] is 0).
    pub stance: Real,
    /// The hanging-arm penalty, weighted (0 when [`PostureParams::weight`] is 0).
    pub posture: Real,
    /// The facing-the-travel penalty, weighted (0 when [`HeadingParams::weight`] is 0 or no
    /// travel is set).
    pub heading: Real,
    /// The joint-angle penalty, weighted (0 when [`JointPriorParams::weight`] is 0 or no
    /// prior is set).
    pub joint: Real,
}

impl LikelihoodTerms {
    /// The body terms (floor, stance, arms, heading) summed, already weighted.
    fn body_sum(&self) -> Real {
        self.ground + self.stance + self.posture + self.heading + self.joint
    }

    /// Eq. (16)'s part: `−scale · (w_e SSD_e + w_s SSD_s + w_u uncovered)` with `params`'
    /// scale and weights; how well the images fit, on the scale of
    /// [`crate::TrackerConfig::lost_log_likelihood`].
    pub fn ssd_log_likelihood(&self, params: &LikelihoodParams) -> Real {
        -params.scale
            * (params.edge_weight * self.edge
                + params.silhouette_weight * self.silhouette
                + params.uncovered_weight * self.uncovered)
    }

    /// What the log-likelihood subtracts besides [`LikelihoodTerms::ssd_log_likelihood`]: the
    /// silhouette-extent term and the body priors.
    pub fn penalty_besides_ssd(&self) -> Real {
        self.extent + self.body_sum()
    }

    /// The log-likelihood these terms give with `params`' scale and weights:
    /// [`LikelihoodTerms::ssd_log_likelihood`] less [`LikelihoodTerms::penalty_besides_ssd`].
    pub fn log_likelihood(&self, params: &LikelihoodParams) -> Real {
        self.ssd_log_likelihood(params) - self.penalty_besides_ssd()
    }

    /// [`LikelihoodTerms::log_likelihood`] without the floor, stance and hanging-arm priors:
    /// how the [`crate::Tracker`] judges the exemplar estimator's candidate readings of a
    /// frame when [`crate::TrackerConfig::candidate_floor_priors`] is off. The readings'
    /// distance and feet already come from the floor cue, and the floor, stance and
    /// hanging-arm terms prefer a walker's reading to a hop's, a jump's or a climb's; the
    /// heading and joint-angle priors stay, since they tell front from back and one limb
    /// branch from another.
    pub fn reading_log_likelihood(&self, params: &LikelihoodParams) -> Real {
        self.ssd_log_likelihood(params) - self.extent - self.heading - self.joint
    }
}
/// The §4.3 likelihood over one or more calibrated cameras. It implements
/// [`ecpf_core::Likelihood`] with the observation `[ViewObservation]`, one per camera in the
/// same order.
#[derive(Debug, Clone)]
pub struct ImageLikelihood {
    model: BodyModel,
    cameras: Vec<Camera>,
    params: LikelihoodParams,
    /// The model's standing ankle height, m (the floor prior's `h₀`).
    standing_ankle_m: Real,
    /// The pelvis's height above the ankles in the rest pose, m (the stance term's `e₀`).
    standing_leg_m: Real,
    /// The unit direction of the body's travel on the floor this frame (the heading prior's).
    travel_on_ground: Option<ecpf_core::Vec2>,
    /// The learned joint-angle Gaussian (the joint prior's).
    joint_prior: Option<JointAnglePrior>,
}
/// A projected cylinder in one camera, for the uncovered-foreground test: a 2D capsule, px.
#[derive(Debug, Clone, Copy, Default)]
struct Capsule {
    a: [f32; 2],
    b: [f32; 2],
    radius_px: f32,
}

impl Capsule {
    /// Marks in `covered` the foreground cells of `grid` inside the capsule, scanning only
    /// the cells of its bounding box ([`cover_capsule`]: with AVX2 where the CPU has it).
    fn cover(&self, grid: &SampleGrid, covered: &mut [bool]) {
        cover_capsule(self, grid, covered);
    }
}

/// [`Capsule::cover`]'s work. Branch-free over a row's cells (`covered |= foreground && inside`,
/// the same cells as testing only the uncovered foreground ones), so that it vectorises.
#[inline(always)]
fn cover_kernel(capsule: &Capsule, grid: &SampleGrid, covered: &mut [bool]) {
    let step = grid.step as f32;
    let r = capsule.radius_px;
    let (c0, c1, r0, r1) = grid.bounds;
    let lo = |v: f32, min: usize| ((v / step).ceil().max(0.0) as usize).max(min);
    let hi = |v: f32, max: usize| {
        if v < 0.0 {
            None
        } else {
            Some(((v / step).floor() as usize).min(max))
        }
    };
    let (a, b) = (capsule.a, capsule.b);
    let (Some(j1), Some(i1)) = (hi(a[0].max(b[0]) + r, c1), hi(a[1].max(b[1]) + r, r1)) else {
        return;
    };
    let j0 = lo(a[0].min(b[0]) - r, c0);
    let i0 = lo(a[1].min(b[1]) - r, r0);
    if j0 > j1 {
        return;
    }
    let ab = [b[0] - a[0], b[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let inv_len2 = if len2 > 0.0 { 1.0 / len2 } else { 0.0 };
    let r2 = r * r;
    // Whole lane groups from the one holding `j0`: cells past the box are outside the capsule
    // (the rows are padded to whole groups, so a group never runs into the next row).
    let lanes: [f32; GRID_LANES] = std::array::from_fn(|k| k as f32);
    let g0 = j0 - j0 % GRID_LANES;
    for i in i0..=i1 {
        let y = i as f32 * step - a[1];
        let row = i * grid.cols;
        for g in (g0..=j1).step_by(GRID_LANES) {
            let cells = row + g..row + g + GRID_LANES;
            let (Some(foreground), Some(covered)) =
                (grid.foreground.get(cells.clone()), covered.get_mut(cells))
            else {
                return;
            };
            let g = g as f32;
            for ((c, &f), &k) in covered.iter_mut().zip(foreground).zip(&lanes) {
                let x = (g + k) * step - a[0];
                let t = ((x * ab[0] + y * ab[1]) * inv_len2).clamp(0.0, 1.0);
                let (dx, dy) = (x - ab[0] * t, y - ab[1] * t);
                *c |= f & (dx * dx + dy * dy <= r2);
            }
        }
    }
}

avx2_dispatch! {
    /// [`cover_kernel`], with AVX2 where the CPU has it.
    fn cover_capsule(capsule: &Capsule, grid: &SampleGrid, covered: &mut [bool]) = cover_kernel;
}
/// Reusable buffers of one likelihood evaluation: the uncovered term's coverage grid and one
/// camera's edge and silhouette samples (normalised image coordinates, then pixels).
#[derive(Debug, Clone, Default)]
pub struct LikelihoodScratch {
    covered: Vec<bool>,
    edge_samples: Vec<[f32; 2]>,
    silhouette_samples: Vec<[f32; 2]>,
}

avx2_dispatch! {
    /// Moves `points` from normalised image coordinates to pixels through `pinhole`
    /// ([`Pinhole::pixel`] of each), with AVX2 where the CPU has it.
    fn pixels(pinhole: &Pinhole, points: &mut [[f32; 2]]) = Pinhole::pixels_kernel;
}
impl ImageLikelihood {
    /// A likelihood for `cameras` (at least one) with `params`.
    pub fn new(model: BodyModel, cameras: Vec<Camera>, params: LikelihoodParams) -> Result<Self> {
        params.validate()?;
        if cameras.is_empty() {
            return Err(VisionError::Empty { what: "cameras" });
        }
        let mut likelihood = Self {
            standing_ankle_m: 0.0,
            standing_leg_m: 0.0,
            model,
            cameras,
            params,
            travel_on_ground: None,
            joint_prior: None,
        };
        likelihood.set_model(likelihood.model.clone());
        Ok(likelihood)
    }

    /// Replaces the body model (a stature read from the frames), with the floor prior's
    /// standing heights.
    pub fn set_model(&mut self, model: BodyModel) {
        let rest = model.rest_joints();
        let lowest_ankle = rest[Joint::LAnkle.index()]
            .z
            .min(rest[Joint::RAnkle.index()].z);
        self.standing_ankle_m = model.shape().ankle_height_m();
        self.standing_leg_m = rest[Joint::Pelvis.index()].z - lowest_ankle;
        self.model = model;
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

    /// Sets the direction the body has been travelling on the floor (world x, y), which the
    /// heading prior compares the facing with, for the frames to come; `None` (the default)
    /// leaves the prior out. A direction that is not a finite, non-zero vector counts as
    /// `None`; any other is normalised.
    pub fn set_travel_on_ground(&mut self, travel: Option<ecpf_core::Vec2>) {
        self.travel_on_ground = travel
            .filter(|t| t.iter().all(|v| v.is_finite()))
            .and_then(|t| t.try_normalize(1e-9));
    }

    /// Sets the joint-angle Gaussian that the joint prior measures poses against
    /// ([`JointPriorParams`]); `None` (the default) leaves the prior out.
    pub fn set_joint_prior(&mut self, prior: Option<JointAnglePrior>) {
        self.joint_prior = prior;
    }

    /// The joint-angle Gaussian set by [`ImageLikelihood::set_joint_prior`].
    pub fn joint_prior(&self) -> Option<&JointAnglePrior> {
        self.joint_prior.as_ref()
    }

    /// The direction of travel set by [`ImageLikelihood::set_travel_on_ground`].
    pub fn travel_on_ground(&self) -> Option<ecpf_core::Vec2> {
        self.travel_on_ground
    }

    /// The three terms for `state` on `views` (one per camera; extra views are ignored,
    /// missing ones skip their camera).
    pub fn terms(&self, state: &BodyState, views: &[ViewObservation]) -> LikelihoodTerms {
        self.terms_with(state, views, &mut LikelihoodScratch::default())
    }

    /// [`ImageLikelihood::terms`] with reusable buffers.
    pub fn terms_with(
        &self,
        state: &BodyState,
        views: &[ViewObservation],
        scratch: &mut LikelihoodScratch,
    ) -> LikelihoodTerms {
        let cylinders = body_cylinders(&self.model, state);
        let mut terms = self.body_terms(state, &cylinders);
        for (camera, view) in self.cameras.iter().zip(views) {
            let t = self.camera_terms(camera, &cylinders, view, scratch);
            terms.edge += t.edge;
            terms.silhouette += t.silhouette;
            terms.uncovered += t.uncovered;
            terms.extent += t.extent;
        }
        terms
    }

    /// The terms about the body alone, not the images (the floor, stance, arm and heading priors),
    /// weighted and summed: what [`Likelihood::log_likelihood`] subtracts besides the image
    /// terms. The tracker leaves it out when it judges whether the images still fit.
    pub fn body_penalty(&self, state: &BodyState) -> Real {
        self.body_terms(state, &body_cylinders(&self.model, state))
            .body_sum()
    }

    /// What [`Likelihood::log_likelihood`] subtracts from `state`'s weight on `views` besides
    /// eq. (16)'s scaled SSDs (edge, silhouette, uncovered): the body priors and the
    /// silhouette-extent term. The tracker leaves it out when it judges whether the images
    /// still fit, so that its threshold ([`crate::TrackerConfig::lost_log_likelihood`]) reads
    /// on the SSDs' scale whichever optional terms are on. With the extent term on it projects
    /// the body into every view (one evaluation's work); with it off only the body priors.
    pub fn penalty_besides_ssd(&self, state: &BodyState, views: &[ViewObservation]) -> Real {
        if self.params.extent.weight == 0.0 {
            return self.body_penalty(state);
        }
        self.terms(state, views).penalty_besides_ssd()
    }

    fn camera_terms(
        &self,
        camera: &Camera,
        cylinders: &[Cylinder],
        view: &ViewObservation,
        scratch: &mut LikelihoodScratch,
    ) -> LikelihoodTerms {
        let p = &self.params;
        let center = camera.center_in_world();
        let f = camera.intrinsics().fx.max(camera.intrinsics().fy);
        let pinhole = Pinhole::of(camera);
        let mut sums = SampleSums::default();
        let mut capsules = [Capsule::default(); ecpf_core::SEGMENT_COUNT];
        let mut capsule_count = 0;
        let mask = view.foreground.as_ref();
        let observed_extent = view.extent.as_ref().filter(|_| p.extent.weight > 0.0);
        let mut model_extent = PixelExtent::EMPTY;
        let uncovered_term =
            mask.is_some() && p.uncovered_weight > 0.0 && !view.grid.cells.is_empty();
        scratch.edge_samples.clear();
        scratch.silhouette_samples.clear();
        let mut occluders = [Occluder::default(); ecpf_core::SEGMENT_COUNT];
        if p.self_occlusion {
            for (o, cylinder) in occluders.iter_mut().zip(cylinders) {
                *o = Occluder::of(camera, cylinder);
            }
        }
        for (index, cylinder) in cylinders.iter().enumerate() {
            let Some(lines) = contour_lines(cylinder, &center) else {
                continue;
            };
            let a_cam = camera.to_camera(&cylinder.start_in_world);
            let b_cam = camera.to_camera(&cylinder.end_in_world);
            let depth = a_cam.z.min(b_cam.z);
            if depth <= 1e-3 {
                // Behind or at the camera: every sample is unobservable.
                sums.edge_n += 2;
                sums.sil_n += 1;
                continue;
            }
            let length_px = f * cylinder.length_m() / depth;
            let n_edge =
                ((length_px / p.edge_step_px).ceil() as usize).clamp(2, p.max_samples_per_segment);
            let radius_px = f * cylinder.radius_m / depth;
            let across: Vec3 =
                camera.camera_from_world().rotation * (lines.across * cylinder.radius_m);
            let (n_along, n_across) = if mask.is_some() {
                (
                    ((length_px / p.silhouette_step_px).ceil() as usize)
                        .clamp(1, p.max_samples_per_segment),
                    ((2.0 * radius_px / p.silhouette_step_px).ceil() as usize).clamp(1, 8),
                )
            } else {
                (0, 0)
            };
            // Samples are spaced evenly in the undistorted image: along each projected contour
            // line, and on a grid over the projected axial plane facing the camera (corners
            // at the axis ends ± the width direction).
            let ends = [
                camera.to_camera(&lines.first.0),
                camera.to_camera(&lines.first.1),
                camera.to_camera(&lines.second.0),
                camera.to_camera(&lines.second.1),
                a_cam - across,
                a_cam + across,
                b_cam - across,
                b_cam + across,
            ];
            if let (true, Some(a_px), Some(b_px)) = (
                uncovered_term,
                camera.project_camera_point(&a_cam),
                camera.project_camera_point(&b_cam),
            ) && capsule_count < capsules.len()
            {
                capsules[capsule_count] = Capsule {
                    a: [a_px.x as f32, a_px.y as f32],
                    b: [b_px.x as f32, b_px.y as f32],
                    radius_px: radius_px as f32,
                };
                capsule_count += 1;
            }
            // The contour lines' depths, for the self-occlusion test.
            let line_depths = [
                [ends[0].z as f32, ends[1].z as f32],
                [ends[2].z as f32, ends[3].z as f32],
            ];
            let Some(ends) = pinhole.normalise_all(&ends) else {
                // A contour end or plane corner at or behind the camera plane while the axis
                // is in front (a segment reaching past the camera): all of its samples count
                // as misses.
                sums.edge_n += 2 * n_edge;
                sums.sil_n += n_along * n_across;
                continue;
            };
            if observed_extent.is_some() {
                extend_by_caps(
                    &mut model_extent,
                    &pinhole,
                    &a_cam,
                    &b_cam,
                    cylinder.radius_m,
                );
            }
            let lines = [(ends[0], ends[1]), (ends[2], ends[3])];
            for ((a, b), z) in lines.into_iter().zip(line_depths) {
                let step = [(b[0] - a[0]) / n_edge as f32, (b[1] - a[1]) / n_edge as f32];
                let z_step = (z[1] - z[0]) / n_edge as f32;
                for k in 0..n_edge {
                    let t = k as f32 + 0.5;
                    let u = [a[0] + step[0] * t, a[1] + step[1] * t];
                    if p.self_occlusion && hidden(&occluders, index, u, z[0] + z_step * t) {
                        continue;
                    }
                    scratch.edge_samples.push(u);
                }
            }
            if mask.is_some() {
                let [a0, a1, b0, b1] = [ends[4], ends[5], ends[6], ends[7]];
                for i in 0..n_along {
                    let s = (i as f32 + 0.5) / n_along as f32;
                    let lo = [a0[0] + (b0[0] - a0[0]) * s, a0[1] + (b0[1] - a0[1]) * s];
                    let hi = [a1[0] + (b1[0] - a1[0]) * s, a1[1] + (b1[1] - a1[1]) * s];
                    for j in 0..n_across {
                        let c = (j as f32 + 0.5) / n_across as f32;
                        scratch
                            .silhouette_samples
                            .push([lo[0] + (hi[0] - lo[0]) * c, lo[1] + (hi[1] - lo[1]) * c]);
                    }
                }
                sums.sil_n += n_along * n_across;
            }
        }
        // The lookups, once every cylinder's samples are placed: the projection to pixels
        // runs over whole buffers (vectorised), and the sums are taken in the same order as
        // sample by sample.
        pixels(&pinhole, &mut scratch.edge_samples);
        sums.edge_n += scratch.edge_samples.len();
        for &[x, y] in &scratch.edge_samples {
            let miss = 1.0 - view.edges.sample(x, y);
            sums.edge += miss * miss;
        }
        pixels(&pinhole, &mut scratch.silhouette_samples);
        if let Some(mask) = mask {
            for &[x, y] in &scratch.silhouette_samples {
                sums.sil_miss += u32::from(!mask_is_set(mask, x, y));
            }
        }
        let mut terms = LikelihoodTerms {
            extent: observed_extent.map_or(0.0, |observed| {
                if model_extent.top.is_finite() {
                    p.extent
                        .penalty(&pinhole.undistorted_to_pixels(model_extent), observed)
                } else {
                    // Nothing of the body projects: every side misses by the most charged.
                    p.extent.weight * 2.0 * p.extent.max_z * p.extent.max_z
                }
            }),
            edge: if sums.edge_n > 0 {
                Real::from(sums.edge) / sums.edge_n as Real
            } else {
                1.0
            },
            ..LikelihoodTerms::default()
        };
        if mask.is_some() {
            // A silhouette sample is 0 or 1, so (1 − p_s)² is 1 exactly on a miss.
            terms.silhouette = if sums.sil_n > 0 {
                Real::from(sums.sil_miss) / sums.sil_n as Real
            } else {
                1.0
            };
            if uncovered_term {
                let grid = &view.grid;
                scratch.covered.clear();
                scratch.covered.resize(grid.foreground.len(), false);
                for c in &capsules[..capsule_count] {
                    c.cover(grid, &mut scratch.covered);
                }
                let uncovered = grid
                    .cells
                    .iter()
                    .filter(|&&cell| !scratch.covered[cell as usize])
                    .count();
                terms.uncovered = uncovered as Real / view.grid.cells.len() as Real;
            }
        }
        terms
    }
}
/// Running sums of one camera's samples.
#[derive(Debug, Default)]
struct SampleSums {
    edge: f32,
    edge_n: usize,
    sil_miss: u32,
    sil_n: usize,
}
/// Whether the mask is set at the pixel nearest to `(x, y)` (pixel centres at integers, so the
/// image spans `[-0.5, size - 0.5)`); false outside the image and for NaN.
#[inline]
fn mask_is_set(mask: &GrayImage, x: f32, y: f32) -> bool {
    let (xr, yr) = (x + 0.5, y + 0.5);
    if !(xr >= 0.0 && yr >= 0.0 && xr < mask.width() as f32 && yr < mask.height() as f32) {
        return false;
    }
    // In range, so the truncations through `u32` are the floors (and cheaper than `as usize`).
    let i = yr as u32 as usize * mask.width() as usize + xr as u32 as usize;
    mask.as_raw().get(i).is_some_and(|&v| v > 0)
}

impl Likelihood<{ ecpf_core::STATE_DIM }> for ImageLikelihood {
    type Observation = [ViewObservation];
    type Scratch = LikelihoodScratch;

    fn log_likelihood(
        &self,
        state: &BodyState,
        views: &[ViewObservation],
        scratch: &mut LikelihoodScratch,
    ) -> Real {
        self.terms_with(state, views, scratch)
            .log_likelihood(&self.params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma};

    #[test]
    fn a_reading_is_judged_without_the_floor_stance_and_arm_priors() {
        let params = LikelihoodParams::default();
        let terms = LikelihoodTerms {
            edge: 0.2,
            silhouette: 0.1,
            uncovered: 0.3,
            extent: 0.5,
            ground: 1.0,
            stance: 2.0,
            posture: 4.0,
            heading: 8.0,
            joint: 16.0,
        };
        let ssd = terms.ssd_log_likelihood(&params);
        assert!((terms.log_likelihood(&params) - (ssd - 31.5)).abs() < 1e-9);
        assert!((terms.reading_log_likelihood(&params) - (ssd - 24.5)).abs() < 1e-9);
    }

    /// The point-to-segment distance test of every foreground cell, done plainly in `f64`.
    fn covered_plainly(c: &Capsule, grid: &SampleGrid, cell: usize) -> bool {
        let step = f64::from(grid.step);
        let (x, y) = (
            (cell % grid.cols) as f64 * step,
            (cell / grid.cols) as f64 * step,
        );
        let (ax, ay) = (f64::from(c.a[0]), f64::from(c.a[1]));
        let (bx, by) = (f64::from(c.b[0]), f64::from(c.b[1]));
        let (abx, aby) = (bx - ax, by - ay);
        let len2 = abx * abx + aby * aby;
        let t = if len2 > 0.0 {
            (((x - ax) * abx + (y - ay) * aby) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (dx, dy) = (x - ax - abx * t, y - ay - aby * t);
        (dx * dx + dy * dy).sqrt() <= f64::from(c.radius_px)
    }

    /// Capsules of every slant, partly outside the image and degenerate (a = b), mark the
    /// foreground cells within their radius and no others: the branch-free, vectorised scan
    /// agrees with a plain test of each cell, away from the rounding of cells on the rim.
    #[test]
    fn a_capsule_covers_the_foreground_cells_within_its_radius() {
        let (w, h) = (97u32, 71u32);
        let mut mask = GrayImage::new(w, h);
        for (x, y, p) in mask.enumerate_pixels_mut() {
            if (x * 7 + y * 3) % 5 != 0 && x > 4 {
                *p = Luma([255]);
            }
        }
        let edges = crate::EdgeMap::new(w as usize, h as usize);
        let view = ViewObservation::new(edges, Some(mask), 4).unwrap();
        let grid = &view.grid;
        let capsules = [
            Capsule {
                a: [10.0, 10.0],
                b: [80.0, 60.0],
                radius_px: 6.5,
            },
            Capsule {
                a: [50.0, -20.0],
                b: [50.0, 40.0],
                radius_px: 9.0,
            },
            Capsule {
                a: [-30.0, 35.0],
                b: [120.0, 30.0],
                radius_px: 3.2,
            },
            Capsule {
                a: [40.0, 40.0],
                b: [40.0, 40.0],
                radius_px: 11.0,
            },
            Capsule {
                a: [90.0, 5.0],
                b: [20.0, 66.0],
                radius_px: 0.5,
            },
        ];
        let mut covered = vec![false; grid.foreground.len()];
        for c in &capsules {
            c.cover(grid, &mut covered);
        }
        let mut inside = 0;
        for (cell, (&got, &foreground)) in covered.iter().zip(&grid.foreground).enumerate() {
            let plain = foreground && capsules.iter().any(|c| covered_plainly(c, grid, cell));
            // Cells within 1e-3 px of a rim may round either way; there are none here.
            assert_eq!(got, plain, "cell {cell}");
            inside += usize::from(plain);
        }
        assert!(inside > 50, "{inside} cells covered");
    }
}
