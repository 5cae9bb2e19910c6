//! 3D lifting of 2D joints after Taylor (2000), "Reconstruction of articulated objects from
//! point correspondences in a single uncalibrated image", with the scale from perpendicular
//! body segments as in §4.2.2 of the EC-PF paper.
//!
//! Under scaled orthography a joint at camera coordinates `(X, Y, Z)` images at
//! `(x, y) = s · (X, Y)`. For a bone of known length `l` whose ends image `Δ = (Δx, Δy)` apart,
//! the depth offset between its ends is `dZ = ±sqrt(l² − |Δ|²/s²)`, real only when
//! `s ≥ |Δ|/l`; the sign says which end is nearer the camera (the exemplar's relative-depth
//! label). The unknown scale comes from two bones known to be perpendicular (the torso and the
//! shoulder line, the torso and the hip line): `(Δ_A·Δ_B)/s² + dZ_A dZ_B = 0` is a quadratic in
//! `1/s²`. When no admissible root exists (noise, degenerate views) the smallest admissible
//! scale `max |Δ|/l` is used, which assumes the most foreshortened bone lies in the image
//! plane (the short half-width bones are left out of that bound, their noise would dominate);
//! the caller can also impose a scale, e.g. from the silhouette's size.
//!
//! Input coordinates are *normalised* image coordinates (`(u − cx)/fx`, undistorted), so
//! `s = 1/Z` for a camera at depth `Z`; the lifted joints are returned in camera coordinates
//! with the reference depth `1/s`, and perspective is approximated by back-projecting each
//! joint along its own ray at its lifted depth.

use serde::{Deserialize, Serialize};

use crate::body::{BodyShape, JOINT_COUNT, Joint};
use crate::math::{Pt3, Real, Vec2};

/// Number of bones of the lifting tree.
pub const BONE_COUNT: usize = 14;

/// The tree of bones that connects the 15 joints, parents first: `(parent, child)`.
pub const BONES: [(Joint, Joint); BONE_COUNT] = [
    (Joint::Pelvis, Joint::Thorax),
    (Joint::Thorax, Joint::Head),
    (Joint::Thorax, Joint::LShoulder),
    (Joint::LShoulder, Joint::LElbow),
    (Joint::LElbow, Joint::LWrist),
    (Joint::Thorax, Joint::RShoulder),
    (Joint::RShoulder, Joint::RElbow),
    (Joint::RElbow, Joint::RWrist),
    (Joint::Pelvis, Joint::LHip),
    (Joint::LHip, Joint::LKnee),
    (Joint::LKnee, Joint::LAnkle),
    (Joint::Pelvis, Joint::RHip),
    (Joint::RHip, Joint::RKnee),
    (Joint::RKnee, Joint::RAnkle),
];

/// Indices in [`BONES`] of the half shoulder and hip widths.
const WIDTH_BONES: [usize; 4] = [2, 5, 8, 11];

/// Which end of a bone is nearer the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthOrder {
    /// The child joint is farther from the camera than the parent.
    ChildFarther,
    /// The child joint is nearer the camera than the parent.
    ChildNearer,
}

impl DepthOrder {
    /// The label of a bone from the camera-frame depths of its ends.
    pub fn from_depths(parent_z: Real, child_z: Real) -> Self {
        if child_z >= parent_z {
            DepthOrder::ChildFarther
        } else {
            DepthOrder::ChildNearer
        }
    }

    /// The other order.
    pub fn flipped(self) -> Self {
        match self {
            DepthOrder::ChildFarther => DepthOrder::ChildNearer,
            DepthOrder::ChildNearer => DepthOrder::ChildFarther,
        }
    }

    fn sign(self) -> Real {
        match self {
            DepthOrder::ChildFarther => 1.0,
            DepthOrder::ChildNearer => -1.0,
        }
    }
}

/// Length of each bone of [`BONES`] for a body, m.
pub fn bone_lengths(shape: &BodyShape) -> [Real; BONE_COUNT] {
    let l = &shape.lengths_m;
    let hs = 0.5 * shape.shoulder_width_m;
    let hh = 0.5 * shape.hip_width_m;
    [
        l.torso,
        l.head,
        hs,
        l.upper_arm,
        l.lower_arm,
        hs,
        l.upper_arm,
        l.lower_arm,
        hh,
        l.thigh,
        l.calf,
        hh,
        l.thigh,
        l.calf,
    ]
}

/// How the scale is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScaleChoice {
    /// From the perpendicular torso/shoulder and torso/hip bones (§4.2.2), falling back to the
    /// smallest admissible scale.
    Perpendicular,
    /// A given scale (normalised units per metre, i.e. `1/Z`). Bones whose projection is
    /// longer than this scale allows get a zero depth offset.
    Fixed(Real),
}

/// Where the scale came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScaleSource {
    /// The perpendicularity constraints.
    Perpendicular,
    /// The smallest admissible scale `max |Δ|/l` over the long bones.
    Minimum,
    /// The caller's scale.
    Fixed,
}

/// The lifted skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Lifted {
    /// Joints in camera coordinates, m (x right, y down, z forward).
    pub joints_in_camera: [Pt3; JOINT_COUNT],
    /// The scale used, normalised image units per metre (`1/Z` of the reference depth).
    pub scale: Real,
    /// Where the scale came from.
    pub scale_source: ScaleSource,
    /// Relative depth of each joint from the pelvis under scaled orthography, m.
    pub relative_depth_m: [Real; JOINT_COUNT],
}

fn delta(uv: &[Vec2; JOINT_COUNT], a: Joint, b: Joint) -> Vec2 {
    uv[b.index()] - uv[a.index()]
}

/// Admissible `k = 1/s²` roots of the perpendicularity of bones A and B.
fn perpendicular_k(
    da: &Vec2,
    la: Real,
    sign_a: Real,
    db: &Vec2,
    lb: Real,
    sign_b: Real,
    k_max: Real,
) -> Option<Real> {
    // (Δa·Δb) k + σa σb sqrt(la² − |Δa|² k) sqrt(lb² − |Δb|² k) = 0, squared:
    // (A2 B2 − d²) k² − (la² B2 + lb² A2) k + la² lb² = 0.
    let d = da.dot(db);
    let a2 = da.norm_squared();
    let b2 = db.norm_squared();
    let qa = a2 * b2 - d * d;
    let qb = -(la * la * b2 + lb * lb * a2);
    let qc = la * la * lb * lb;
    let mut roots = [Real::NAN; 2];
    if qa.abs() < 1e-18 {
        if qb.abs() > 0.0 {
            roots[0] = -qc / qb;
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        roots[0] = (-qb - sq) / (2.0 * qa);
        roots[1] = (-qb + sq) / (2.0 * qa);
    }
    let mut best: Option<Real> = None;
    for k in roots {
        if !(k.is_finite() && k > 0.0 && k <= k_max * (1.0 + 1e-9)) {
            continue;
        }
        let k = k.min(k_max);
        let za = sign_a * (la * la - a2 * k).max(0.0).sqrt();
        let zb = sign_b * (lb * lb - b2 * k).max(0.0).sqrt();
        let residual = d * k + za * zb;
        let tolerance = 1e-9 * (la * lb).max(1e-12);
        if residual.abs() <= tolerance.max(1e-6 * (d * k).abs()) {
            // Prefer the larger k (smaller scale, farther body) only if both fit: the smaller
            // root is the physical one for bodies farther away than their size; keep the first
            // admissible in increasing order of k.
            best = Some(best.map_or(k, |b: Real| b.min(k)));
        }
    }
    best
}

/// A prior on the joints' depths for [`lift_joints_with_prior`]: the relative depths of a
/// similar pose (an exemplar's), with how far they are trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthPrior<'a> {
    /// Each joint's depth relative to the pelvis, m (positive: farther from the camera).
    pub relative_depth_m: &'a [Real; JOINT_COUNT],
    /// Standard deviation of each bone's depth offset under the prior, m.
    pub bone_sigma_m: Real,
    /// Standard deviation of each joint's image position, normalised image units (px over
    /// the focal length).
    pub joint_sigma: Real,
}

/// Lifts 2D joints (normalised image coordinates) to 3D camera coordinates.
///
/// `depth` gives each bone of [`BONES`] its relative-depth label. Returns `None` when the input
/// is not finite or every bone has zero length.
pub fn lift_joints(
    uv: &[Vec2; JOINT_COUNT],
    depth: &[DepthOrder; BONE_COUNT],
    shape: &BodyShape,
    scale: ScaleChoice,
) -> Option<Lifted> {
    lift_joints_with_prior(uv, depth, shape, scale, None)
}

/// [`lift_joints`] with each bone's depth offset fused with a prior's.
///
/// Taylor's offset `sqrt(l² − p²)` (`p` the bone's projected length in metres) is a square
/// root of a small difference for a bone near the image plane: its standard deviation is
/// `p·σ_p / dZ` to first order, `σ_p` the projected length's (from
/// [`DepthPrior::joint_sigma`]), which grows without bound as `dZ` goes to 0. Each bone's
/// offset is then the inverse-variance mean of Taylor's, signed by its label, and the
/// prior's: Taylor's where the bone is well foreshortened, the prior's where the bone lies in
/// the image plane, and nothing changes the scale or the image positions. `None` as the prior
/// gives Taylor's offsets exactly.
pub fn lift_joints_with_prior(
    uv: &[Vec2; JOINT_COUNT],
    depth: &[DepthOrder; BONE_COUNT],
    shape: &BodyShape,
    scale: ScaleChoice,
    prior: Option<&DepthPrior<'_>>,
) -> Option<Lifted> {
    if uv.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return None;
    }
    let lengths = bone_lengths(shape);
    // Smallest admissible scale: every long bone's projection must fit its length. The half
    // shoulder and hip widths are left out: they are short, so noise in their joints would
    // dominate the bound.
    let mut s_min: Real = 0.0;
    for (i, (&(a, b), &l)) in BONES.iter().zip(&lengths).enumerate() {
        if l > 0.0 && !WIDTH_BONES.contains(&i) {
            s_min = s_min.max(delta(uv, a, b).norm() / l);
        }
    }
    if !(s_min > 0.0 && s_min.is_finite()) {
        return None;
    }
    let k_max = 1.0 / (s_min * s_min);
    let (s, source) = match scale {
        ScaleChoice::Fixed(s) if s.is_finite() && s > 0.0 => (s, ScaleSource::Fixed),
        ScaleChoice::Fixed(_) => (s_min, ScaleSource::Minimum),
        ScaleChoice::Perpendicular => {
            let torso = delta(uv, Joint::Pelvis, Joint::Thorax);
            let shoulders = delta(uv, Joint::LShoulder, Joint::RShoulder);
            let hips = delta(uv, Joint::LHip, Joint::RHip);
            let sign = |i: usize| depth[i].sign();
            // Shoulder line L→R: its depth sign is that of thorax→right shoulder (bone 5),
            // equivalently the opposite of thorax→left shoulder (bone 2).
            let torso_sign = sign(0);
            let shoulder_sign = sign(5);
            let hip_sign = sign(11);
            let l = &shape.lengths_m;
            let candidates = [
                perpendicular_k(
                    &torso,
                    l.torso,
                    torso_sign,
                    &shoulders,
                    shape.shoulder_width_m,
                    shoulder_sign,
                    k_max,
                ),
                perpendicular_k(
                    &torso,
                    l.torso,
                    torso_sign,
                    &hips,
                    shape.hip_width_m,
                    hip_sign,
                    k_max,
                ),
            ];
            let found: Vec<Real> = candidates.iter().flatten().copied().collect();
            if found.is_empty() {
                (s_min, ScaleSource::Minimum)
            } else {
                let k = found.iter().sum::<Real>() / found.len() as Real;
                ((1.0 / k.sqrt()).max(s_min), ScaleSource::Perpendicular)
            }
        }
    };
    let mut dz = [0.0; JOINT_COUNT];
    for ((&(a, b), &l), order) in BONES.iter().zip(&lengths).zip(depth) {
        let proj = delta(uv, a, b).norm() / s;
        let offset = (l * l - proj * proj).max(0.0).sqrt();
        let taylor = order.sign() * offset;
        let fused = match prior {
            Some(p) if p.bone_sigma_m > 0.0 && p.joint_sigma > 0.0 => {
                let sigma_proj = std::f64::consts::SQRT_2 * p.joint_sigma / s;
                let sigma_taylor = proj * sigma_proj / offset.max(sigma_proj);
                let prior_offset = p.relative_depth_m[b.index()] - p.relative_depth_m[a.index()];
                let (wt, wp) = (
                    1.0 / (sigma_taylor * sigma_taylor).max(Real::MIN_POSITIVE),
                    1.0 / (p.bone_sigma_m * p.bone_sigma_m),
                );
                if prior_offset.is_finite() {
                    (wt * taylor + wp * prior_offset) / (wt + wp)
                } else {
                    taylor
                }
            }
            _ => taylor,
        };
        dz[b.index()] = dz[a.index()] + fused;
    }
    let z_ref = 1.0 / s;
    let mut joints = [Pt3::origin(); JOINT_COUNT];
    for (i, p) in joints.iter_mut().enumerate() {
        let z = z_ref + dz[i];
        *p = Pt3::new(uv[i].x * z, uv[i].y * z, z);
    }
    Some(Lifted {
        joints_in_camera: joints,
        scale: s,
        scale_source: source,
        relative_depth_m: dz,
    })
}

/// The mirror interpretation of labelled 2D joints: the same image explained by the body
/// reflected through the plane at the pelvis facing the camera (the reflective ambiguity of
/// monocular views: a walker seen from the front and one seen from the back, with the other
/// leg forward, cast the same outline).
///
/// The reflected body is a left-right mirror image, so it is a valid body once its sides are
/// renamed: joint `j` takes the image position of `j`'s mirror, and every bone takes the
/// opposite depth order of its mirror bone. Lifting the result gives the reflected skeleton
/// (exactly under scaled orthography).
pub fn mirror_interpretation<T: Copy>(
    joints: &[T; JOINT_COUNT],
    depth: &[DepthOrder; BONE_COUNT],
) -> ([T; JOINT_COUNT], [DepthOrder; BONE_COUNT]) {
    let joints_mirrored = Joint::ALL.map(|j| joints[j.mirrored().index()]);
    let mut depth_mirrored = *depth;
    for (d, &(a, b)) in depth_mirrored.iter_mut().zip(&BONES) {
        let mirror = (a.mirrored(), b.mirrored());
        // Every bone's mirror is a bone of the tree: mirroring maps the tree onto itself.
        if let Some(k) = BONES.iter().position(|&bone| bone == mirror) {
            *d = depth[k].flipped();
        }
    }
    (joints_mirrored, depth_mirrored)
}

/// The depth labels of a skeleton given in camera coordinates (for building exemplars).
pub fn depth_orders(joints_in_camera: &[Pt3; JOINT_COUNT]) -> [DepthOrder; BONE_COUNT] {
    BONES.map(|(a, b)| {
        DepthOrder::from_depths(joints_in_camera[a.index()].z, joints_in_camera[b.index()].z)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bones_are_a_tree_with_parents_first() {
        let mut reached = [false; JOINT_COUNT];
        reached[Joint::Pelvis.index()] = true;
        for (a, b) in BONES {
            assert!(reached[a.index()], "{a:?} used before it is reached");
            assert!(!reached[b.index()], "{b:?} reached twice");
            reached[b.index()] = true;
        }
        assert!(reached.iter().all(|&r| r));
    }

    #[test]
    fn every_bone_has_a_mirror_bone() {
        for (a, b) in BONES {
            assert!(BONES.contains(&(a.mirrored(), b.mirrored())), "{a:?}-{b:?}");
        }
    }

    #[test]
    fn mirror_interpretation_lifts_to_the_reflected_skeleton() {
        // A skeleton in camera coordinates with every bone at its length, imaged under
        // scaled orthography at depth 4 m.
        let shape = BodyShape::default();
        let model = crate::BodyModel::new(shape).unwrap();
        let mut state = crate::BodyState::zeros();
        for (i, v) in state.iter_mut().enumerate().skip(3) {
            *v = 0.3 * ((i as Real) * 1.7).sin();
        }
        state[crate::body::dof::ROOT_Z] = 4.0;
        let joints = model.forward_kinematics(&state).joints_in_world;
        let z_ref = joints[0].z;
        let s = 1.0 / z_ref;
        let uv = joints.map(|p| Vec2::new(p.x * s, p.y * s));
        let depth = depth_orders(&joints);
        let (uv_m, depth_m) = mirror_interpretation(&uv, &depth);
        let lifted = lift_joints(&uv_m, &depth_m, &shape, ScaleChoice::Fixed(s)).unwrap();
        // The reflected skeleton, renamed: joint j is the reflection of j's mirror.
        for j in Joint::ALL {
            let p = joints[j.mirrored().index()];
            let expected_dz = -(p.z - z_ref);
            let got = lifted.relative_depth_m[j.index()];
            assert!(
                (got - expected_dz).abs() < 1e-9,
                "{j:?}: relative depth {got} instead of {expected_dz}"
            );
        }
        // Twice is the identity.
        let (uv_2, depth_2) = mirror_interpretation(&uv_m, &depth_m);
        assert_eq!(uv_2, uv);
        assert_eq!(depth_2, depth);
    }
}
