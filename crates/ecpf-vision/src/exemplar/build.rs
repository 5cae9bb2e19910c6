//! Building an exemplar set from training poses (§4.2 step 1; §5.1: "a set of 400 exemplars
//! was pruned to a shortlist of representative shape contexts").
//!
//! # Candidates
//!
//! Every training pose ([`TrainingPoses`]) is turned to [`ViewGrid::headings`] evenly spaced
//! headings relative to the camera and seen from every elevation and distance of the grid: a
//! *candidate* is a pose in a view. A candidate is described without rendering it, by its
//! [view descriptor](view_descriptor): its 15 joints relative to the pelvis as the camera sees
//! them, in metres in the image plane at the pelvis's depth (the projection times the pelvis's
//! depth), and their depth offsets weighted by [`SelectionParams::depth_weight`], all scaled
//! to a subject of [`REFERENCE_STATURE_M`]. Two candidates that project alike are near each
//! other; the depth term keeps apart the ones a single view confuses only through depth. The
//! Euclidean distance between descriptors over √15 is the root-mean-square joint offset, in
//! metres for a person of the reference stature.
//!
//! # Selection
//!
//! [`select_views`] keeps [`SelectionParams::target`] candidates by k-medoids within each heading
//! of the grid; the method is described in the sibling `select.rs`.
//!
//! # Rendering
//!
//! Only the kept candidates are rendered ([`render_exemplar_with`]): each pose placed at the
//! origin, turned to its heading, seen by a camera at its elevation and distance looking at
//! its pelvis. A render whose joints leave the image (with a [`JOINT_MARGIN_PX`] margin) or
//! that shows too few edges is dropped ([`BuildReport::rejected`]).

use ecpf_core::{BodyModel, BodyState, Camera, Intrinsics, JOINT_COUNT, PI, Pt3, Real, dof};

use super::render::render_exemplar_with;
use super::select::{Selection, SelectionParams, select_views, squared_distance};
use super::set::{Exemplar, ExemplarSet};
use crate::error::{Result, VisionError};
use crate::estimate::FeatureParams;
use crate::progress::{Progress, check_cancelled};

/// Stature the view descriptors are scaled to, m.
pub const REFERENCE_STATURE_M: Real = 1.75;

/// Floats per view descriptor: 15 joints × (image x, image y, weighted depth).
pub const VIEW_DESCRIPTOR_LEN: usize = 3 * JOINT_COUNT;

/// Margin inside the image that every joint of a rendered exemplar must keep, px.
pub const JOINT_MARGIN_PX: Real = 4.0;

/// Most candidates a build accepts (the descriptors take 180 bytes each).
pub const MAX_CANDIDATES: usize = 20_000_000;

/// The poses a set is built from: bodies (their measurements) and poses of them.
#[derive(Debug, Clone, Default)]
pub struct TrainingPoses {
    /// The bodies.
    pub bodies: Vec<BodyModel>,
    /// The poses, each of one body.
    pub poses: Vec<TrainingPose>,
}

/// One training pose.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingPose {
    /// Index of its body in [`TrainingPoses::bodies`].
    pub body: usize,
    /// The pose; its position on the floor and its heading are replaced by the views'.
    pub state: BodyState,
    /// Where it came from, e.g. `walk seed 101 frame 37`.
    pub label: String,
    /// How much it counts in the choice of views (relative to the others; 1 for all poses
    /// alike): the selection puts exemplars where weighted poses are dense.
    pub weight: Real,
}

/// The views every training pose is seen from.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewGrid {
    /// Headings of the subject relative to the camera, evenly spaced over the full turn.
    pub headings: usize,
    /// Camera elevations above the pelvis, degrees (positive looks down).
    pub elevations_deg: Vec<Real>,
    /// Camera distances from the pelvis, m.
    pub distances_m: Vec<Real>,
    /// Focal length, px.
    pub focal_px: Real,
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
}

impl ViewGrid {
    /// Checks the grid: 1–3600 headings, at least one elevation in [−60°, 80°] and one
    /// distance in [1, 100] m, a positive focal length and image size.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: String, expected: &'static str| {
            Err(VisionError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if !(1..=3600).contains(&self.headings) {
            return bad("headings", self.headings.to_string(), "1 to 3600");
        }
        let in_range = |v: &[Real], lo: Real, hi: Real| {
            !v.is_empty() && v.iter().all(|x| x.is_finite() && (lo..=hi).contains(x))
        };
        if !in_range(&self.elevations_deg, -60.0, 80.0) {
            return bad(
                "elevations",
                format!("{:?}", self.elevations_deg),
                "at least one elevation, each in [-60, 80] degrees",
            );
        }
        if !in_range(&self.distances_m, 1.0, 100.0) {
            return bad(
                "distances",
                format!("{:?}", self.distances_m),
                "at least one distance, each in [1, 100] m",
            );
        }
        if !(self.focal_px.is_finite() && self.focal_px > 0.0)
            || self.width_px == 0
            || self.height_px == 0
        {
            return bad(
                "camera",
                format!("{} px, {}x{}", self.focal_px, self.width_px, self.height_px),
                "a positive focal length and image size",
            );
        }
        Ok(())
    }

    /// Views per pose.
    pub fn views_per_pose(&self) -> usize {
        self.headings * self.elevations_deg.len() * self.distances_m.len()
    }

    /// The heading of index `h`, rad.
    pub fn heading_rad(&self, h: usize) -> Real {
        2.0 * PI * h as Real / self.headings as Real
    }

    /// The camera at elevation `e` and distance `d` (indices) looking at a pelvis `pelvis_z_m`
    /// above the origin, from −y (the rest pose faces away from it).
    pub fn camera(&self, e: usize, d: usize, pelvis_z_m: Real) -> Result<Camera> {
        let intrinsics = Intrinsics {
            fx: self.focal_px,
            fy: self.focal_px,
            cx: 0.5 * Real::from(self.width_px),
            cy: 0.5 * Real::from(self.height_px),
        };
        let el = self.elevations_deg[e].to_radians();
        let dist = self.distances_m[d];
        let target = Pt3::new(0.0, 0.0, pelvis_z_m);
        let eye = Pt3::new(0.0, -dist * el.cos(), pelvis_z_m + dist * el.sin());
        Camera::look_at(
            "exemplar",
            self.width_px,
            self.height_px,
            intrinsics,
            eye,
            target,
        )
        .map_err(VisionError::Core)
    }
}

/// One candidate: a training pose in a view of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Candidate {
    /// Index into [`TrainingPoses::poses`].
    pub pose: usize,
    /// Heading index.
    pub heading: usize,
    /// Elevation index.
    pub elevation: usize,
    /// Distance index.
    pub distance: usize,
}

/// `state` at the origin (its pelvis height kept) with root yaw `yaw_rad`.
pub fn placed(state: &BodyState, yaw_rad: Real) -> BodyState {
    let mut s = *state;
    s[dof::ROOT_X] = 0.0;
    s[dof::ROOT_Y] = 0.0;
    s[dof::ROOT_YAW] = yaw_rad;
    s
}

/// The view descriptor of `model` in `state` seen by `camera` (see the [module docs](self))
/// into `out`; `false` when a joint is behind the camera.
pub fn view_descriptor(
    model: &BodyModel,
    state: &BodyState,
    camera: &Camera,
    depth_weight: Real,
    out: &mut [f32],
) -> bool {
    let joints = model.forward_kinematics(state).joints_in_world;
    let pelvis = camera.to_camera(&joints[0]);
    if pelvis.z <= 0.0 {
        return false;
    }
    let scale = REFERENCE_STATURE_M / model.shape().stature_m();
    let (u0, v0) = (pelvis.x / pelvis.z, pelvis.y / pelvis.z);
    for (j, o) in joints.iter().zip(out.chunks_exact_mut(3)) {
        let p = camera.to_camera(j);
        if p.z <= 0.0 {
            return false;
        }
        o[0] = ((p.x / p.z - u0) * pelvis.z * scale) as f32;
        o[1] = ((p.y / p.z - v0) * pelvis.z * scale) as f32;
        o[2] = ((p.z - pelvis.z) * depth_weight * scale) as f32;
    }
    true
}

/// What a build did.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildReport {
    /// Training poses.
    pub poses: usize,
    /// Candidates (poses × views).
    pub candidates: usize,
    /// The selection.
    pub selection: Selection,
    /// Kept candidates whose render was dropped (joints out of the image, too few edges).
    pub rejected: usize,
    /// Exemplars in the set.
    pub kept: usize,
    /// Coverage of held-out views, when some were given.
    pub coverage: Option<HeldOutCoverage>,
}

/// How near held-out views lie to the set.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOutCoverage {
    /// Held-out views measured.
    pub views: usize,
    /// Mean root-mean-square joint offset to the nearest exemplar, m (reference stature).
    pub mean_offset_m: Real,
    /// Its 90th percentile, m.
    pub p90_offset_m: Real,
}

/// The descriptors of every candidate of `poses` in `grid`, in candidate order (pose, heading,
/// elevation, distance), and the candidates; a candidate with a joint behind its camera gets
/// infinite distances (it is never chosen first and is far from everything).
fn describe_all(
    training: &TrainingPoses,
    grid: &ViewGrid,
    depth_weight: Real,
    progress: &dyn Progress,
) -> Result<(Vec<f32>, Vec<Candidate>)> {
    let per_pose = grid.views_per_pose();
    let n = training.poses.len() * per_pose;
    if n > MAX_CANDIDATES {
        return Err(VisionError::InvalidParameter {
            name: "candidates",
            value: n.to_string(),
            expected: "at most 20 000 000 poses × views",
        });
    }
    let one_pose = |p: usize, out: &mut [f32]| -> Result<()> {
        let pose = &training.poses[p];
        let model = training
            .bodies
            .get(pose.body)
            .ok_or(VisionError::InvalidParameter {
                name: "training pose body",
                value: pose.body.to_string(),
                expected: "an index into the bodies",
            })?;
        let z = pose.state[dof::ROOT_Z];
        let mut slot = 0;
        for h in 0..grid.headings {
            let state = placed(&pose.state, grid.heading_rad(h));
            for e in 0..grid.elevations_deg.len() {
                for d in 0..grid.distances_m.len() {
                    let camera = grid.camera(e, d, z)?;
                    let o = &mut out[slot * VIEW_DESCRIPTOR_LEN..(slot + 1) * VIEW_DESCRIPTOR_LEN];
                    if !view_descriptor(model, &state, &camera, depth_weight, o) {
                        o.fill(1e6);
                    }
                    slot += 1;
                }
            }
        }
        progress.advance(1);
        Ok(())
    };
    let mut descriptors = vec![0.0f32; n * VIEW_DESCRIPTOR_LEN];
    let stride = per_pose * VIEW_DESCRIPTOR_LEN;
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        descriptors
            .par_chunks_mut(stride)
            .enumerate()
            .try_for_each(|(p, out)| {
                check_cancelled(progress)?;
                one_pose(p, out)
            })?;
    }
    #[cfg(not(feature = "rayon"))]
    for (p, out) in descriptors.chunks_mut(stride).enumerate() {
        check_cancelled(progress)?;
        one_pose(p, out)?;
    }
    let mut candidates = Vec::with_capacity(n);
    for pose in 0..training.poses.len() {
        for heading in 0..grid.headings {
            for elevation in 0..grid.elevations_deg.len() {
                for distance in 0..grid.distances_m.len() {
                    candidates.push(Candidate {
                        pose,
                        heading,
                        elevation,
                        distance,
                    });
                }
            }
        }
    }
    Ok((descriptors, candidates))
}

/// Renders candidate `c`; `None` when dropped.
fn render_candidate(
    c: &Candidate,
    training: &TrainingPoses,
    grid: &ViewGrid,
    features: &FeatureParams,
) -> Result<Option<Exemplar>> {
    let pose = &training.poses[c.pose];
    let model = &training.bodies[pose.body];
    let state = placed(&pose.state, grid.heading_rad(c.heading));
    let camera = grid.camera(c.elevation, c.distance, pose.state[dof::ROOT_Z])?;
    let Some(mut e) = render_exemplar_with(&camera, model, &state, features, String::new())? else {
        return Ok(None);
    };
    let (w, h) = (Real::from(grid.width_px), Real::from(grid.height_px));
    let m = JOINT_MARGIN_PX;
    let inside = e
        .joints_px
        .iter()
        .all(|p| p.x >= m && p.y >= m && p.x <= w - 1.0 - m && p.y <= h - 1.0 - m);
    if !inside || e.points.len() < 3 {
        return Ok(None);
    }
    e.source = format!(
        "{} heading {}° elevation {}° distance {} m",
        pose.label,
        (e.view.heading_rad.to_degrees().round() as i64).rem_euclid(360),
        grid.elevations_deg[c.elevation],
        grid.distances_m[c.distance],
    );
    Ok(Some(e))
}

/// Builds the exemplar set of `training` seen in `grid` (see the [module docs](self)):
/// describes every candidate, keeps `params.target` of them, renders those. With `held_out`
/// poses, each is seen in one view of the grid (its heading, elevation and distance taken in
/// turn) and its offset to the nearest exemplar measured. Deterministic, with or without
/// rayon. `progress` hears of each stage and may stop the build
/// ([`VisionError::Interrupted`]).
pub fn build_exemplar_set(
    training: &TrainingPoses,
    held_out: &TrainingPoses,
    grid: &ViewGrid,
    params: &SelectionParams,
    features: &FeatureParams,
    progress: &dyn Progress,
) -> Result<(ExemplarSet, BuildReport)> {
    grid.validate()?;
    if training.poses.is_empty() {
        return Err(VisionError::Empty {
            what: "training poses",
        });
    }
    if !(params.depth_weight.is_finite() && params.depth_weight >= 0.0) {
        return Err(VisionError::InvalidParameter {
            name: "depth_weight",
            value: params.depth_weight.to_string(),
            expected: "a finite weight >= 0",
        });
    }
    progress.stage(
        &format!(
            "describing {} poses in {} views each",
            training.poses.len(),
            grid.views_per_pose()
        ),
        training.poses.len(),
    );
    let (descriptors, candidates) = describe_all(training, grid, params.depth_weight, progress)?;
    let target = params.target.min(candidates.len());
    progress.stage(
        &format!("choosing {target} of {} views", candidates.len()),
        grid.headings,
    );
    let strata: Vec<usize> = candidates.iter().map(|c| c.heading).collect();
    let weights: Vec<f32> = candidates
        .iter()
        .map(|c| training.poses[c.pose].weight as f32)
        .collect();
    let selection = select_views(&descriptors, &strata, &weights, params, progress)?;
    let chosen: Vec<Candidate> = selection.chosen.iter().map(|&i| candidates[i]).collect();
    progress.stage(
        &format!("rendering {} exemplars", chosen.len()),
        chosen.len(),
    );
    const GROUP: usize = 16;
    let render_group = |group: &[Candidate]| -> Result<Vec<Option<Exemplar>>> {
        check_cancelled(progress)?;
        let out = group
            .iter()
            .map(|c| render_candidate(c, training, grid, features))
            .collect();
        progress.advance(group.len());
        out
    };
    #[cfg(feature = "rayon")]
    let rendered: Vec<Result<Vec<Option<Exemplar>>>> = {
        use rayon::prelude::*;
        chosen.par_chunks(GROUP).map(render_group).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let rendered: Vec<Result<Vec<Option<Exemplar>>>> =
        chosen.chunks(GROUP).map(render_group).collect();
    let mut kept = Vec::with_capacity(chosen.len());
    let mut rejected = 0;
    for group in rendered {
        for e in group? {
            match e {
                Some(e) => kept.push(e),
                None => rejected += 1,
            }
        }
    }
    if kept.is_empty() {
        return Err(VisionError::Empty {
            what: "exemplar renders in view (check the distances and the image size)",
        });
    }
    let coverage = if held_out.poses.is_empty() {
        None
    } else {
        Some(held_out_coverage(
            held_out,
            grid,
            params.depth_weight,
            &descriptors,
            &selection.chosen,
        )?)
    };
    let kept_count = kept.len();
    let set = ExemplarSet::new(features.shape_context, kept)?;
    Ok((
        set,
        BuildReport {
            poses: training.poses.len(),
            candidates: candidates.len(),
            selection,
            rejected,
            kept: kept_count,
            coverage,
        },
    ))
}

/// Offsets of the held-out poses, each in one view of the grid taken in turn, to the nearest
/// chosen candidate.
fn held_out_coverage(
    held_out: &TrainingPoses,
    grid: &ViewGrid,
    depth_weight: Real,
    descriptors: &[f32],
    chosen: &[usize],
) -> Result<HeldOutCoverage> {
    let mut offsets = Vec::with_capacity(held_out.poses.len());
    let mut d = vec![0.0f32; VIEW_DESCRIPTOR_LEN];
    let (ne, nd) = (grid.elevations_deg.len(), grid.distances_m.len());
    for (i, pose) in held_out.poses.iter().enumerate() {
        let Some(model) = held_out.bodies.get(pose.body) else {
            continue;
        };
        let (h, e, dist) = (i % grid.headings, i % ne, i % nd);
        // Half-way between two headings of the grid: the hardest place for a grid.
        let yaw = grid.heading_rad(h) + PI / grid.headings as Real;
        let camera = grid.camera(e, dist, pose.state[dof::ROOT_Z])?;
        if !view_descriptor(
            model,
            &placed(&pose.state, yaw),
            &camera,
            depth_weight,
            &mut d,
        ) {
            continue;
        }
        let nearest = chosen
            .iter()
            .map(|&c| {
                squared_distance(
                    &d,
                    &descriptors[c * VIEW_DESCRIPTOR_LEN..(c + 1) * VIEW_DESCRIPTOR_LEN],
                )
            })
            .fold(f32::INFINITY, f32::min);
        offsets.push(Real::from(nearest).sqrt() / (JOINT_COUNT as Real).sqrt());
    }
    offsets.sort_by(Real::total_cmp);
    let views = offsets.len();
    let mean_offset_m = offsets.iter().sum::<Real>() / views.max(1) as Real;
    let p90_offset_m = offsets
        .get(((0.9 * views as Real).ceil() as usize).clamp(1, views.max(1)) - 1)
        .copied()
        .unwrap_or(0.0);
    Ok(HeldOutCoverage {
        views,
        mean_offset_m,
        p90_offset_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> ViewGrid {
        ViewGrid {
            headings: 8,
            elevations_deg: vec![10.0],
            distances_m: vec![5.5],
            focal_px: 760.0,
            width_px: 644,
            height_px: 484,
        }
    }

    fn standing(model: &BodyModel) -> BodyState {
        let l = &model.shape().lengths_m;
        let mut s = BodyState::zeros();
        s[dof::ROOT_Z] = l.calf + l.thigh + model.shape().ankle_height_m();
        s
    }

    #[test]
    fn descriptors_do_not_depend_on_the_distance_or_the_stature_much() {
        let model = BodyModel::default();
        let state = standing(&model);
        let g = grid();
        let mut near = vec![0.0f32; VIEW_DESCRIPTOR_LEN];
        let mut far = near.clone();
        let cam = |d: Real| {
            let mut g = g.clone();
            g.distances_m = vec![d];
            g.camera(0, 0, state[dof::ROOT_Z]).unwrap()
        };
        assert!(view_descriptor(&model, &state, &cam(4.0), 0.5, &mut near));
        assert!(view_descriptor(&model, &state, &cam(8.0), 0.5, &mut far));
        let offset = Real::from(squared_distance(&near, &far)).sqrt() / 15f64.sqrt();
        assert!(offset < 0.02, "{offset} m between 4 and 8 m");
        // A raised arm is far from the rest pose.
        let mut raised = state;
        raised[dof::L_SHOULDER_ABD] = 1.5;
        let mut arm = near.clone();
        assert!(view_descriptor(&model, &raised, &cam(4.0), 0.5, &mut arm));
        let moved = Real::from(squared_distance(&near, &arm)).sqrt() / 15f64.sqrt();
        assert!(moved > 0.05, "{moved}");
    }

    #[test]
    fn a_build_renders_only_what_it_keeps_and_is_deterministic() {
        let model = BodyModel::default();
        let base = standing(&model);
        let poses: Vec<TrainingPose> = (0..6)
            .map(|i| {
                let mut s = base;
                s[dof::L_SHOULDER_FLEX] = 0.3 * i as Real;
                s[dof::R_HIP_FLEX] = -0.1 * i as Real;
                TrainingPose {
                    body: 0,
                    state: s,
                    label: format!("pose {i}"),
                    weight: 1.0,
                }
            })
            .collect();
        let training = TrainingPoses {
            bodies: vec![model],
            poses,
        };
        let params = SelectionParams {
            target: 10,
            depth_weight: 0.5,
            refine_passes: 5,
            seed: 1,
        };
        let features = FeatureParams::default();
        let build = || {
            build_exemplar_set(
                &training,
                &training,
                &grid(),
                &params,
                &features,
                &crate::progress::Silent,
            )
            .unwrap()
        };
        let (set, report) = build();
        assert_eq!(report.candidates, 48);
        assert_eq!(report.kept + report.rejected, 10);
        assert_eq!(set.len(), report.kept);
        assert!(report.coverage.is_some());
        let (again, _) = build();
        assert_eq!(set.to_bytes(), again.to_bytes());
        // A stop request ends the build.
        let stop = std::sync::atomic::AtomicBool::new(true);
        let stopped = build_exemplar_set(&training, &training, &grid(), &params, &features, &stop);
        assert!(matches!(stopped, Err(VisionError::Interrupted)));
    }
}
