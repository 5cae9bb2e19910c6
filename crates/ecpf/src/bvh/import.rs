//! From a parsed BVH to the sequence format's world: units and the up axis (given or detected),
//! the ground, our 15 joints per frame, the subject's measurements and the body states that
//! reproduce the take with our body model.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use ecpf_core::{BodyModel, BodyShape, BodyState, Joint, Pt3, Real, Rot3, Vec3};
use nalgebra::Matrix3;

use super::parse::invalid;
use super::{
    Bvh, FPS_RATIO_TOLERANCE, GROUND_TOLERANCE_M, JointMap, NOMINAL_HEAD_TO_ANKLE_M,
    PLAUSIBLE_HEAD_TO_ANKLE_M, ResolvedMap, SCALE_CANDIDATES,
};
use crate::error::{Error, Result};
use crate::source::Joints;

/// A BVH file's up axis (the direction from the feet to the head).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// +x is up.
    X,
    /// +y is up (CMU and most BVH files).
    Y,
    /// +z is up.
    Z,
    /// −x is up.
    NegX,
    /// −y is up.
    NegY,
    /// −z is up.
    NegZ,
}

impl Axis {
    /// The name accepted by [`Axis::from_str`]: `x`, `y`, `z`, `-x`, `-y`, `-z`.
    pub const fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
            Axis::NegX => "-x",
            Axis::NegY => "-y",
            Axis::NegZ => "-z",
        }
    }

    /// The unit vector of the axis in the file's coordinates.
    pub fn vector(self) -> Vec3 {
        match self {
            Axis::X => Vec3::x(),
            Axis::Y => Vec3::y(),
            Axis::Z => Vec3::z(),
            Axis::NegX => -Vec3::x(),
            Axis::NegY => -Vec3::y(),
            Axis::NegZ => -Vec3::z(),
        }
    }

    /// The proper rotation (determinant +1, so handedness is kept) from the file's axes to the
    /// format's z-up world that takes this axis to +z:
    ///
    /// | up | `(x, y, z)` becomes |
    /// | --- | --- |
    /// | `y` | `(x, −z, y)` (a quarter turn about x) |
    /// | `z` | `(x, y, z)` |
    /// | `x` | `(y, z, x)` |
    /// | `-y` | `(x, z, −y)` |
    /// | `-z` | `(x, −y, −z)` |
    /// | `-x` | `(z, y, −x)` |
    pub fn to_z_up(self) -> Rot3 {
        #[rustfmt::skip]
        let m = match self {
            Axis::Z => Matrix3::identity(),
            Axis::Y => Matrix3::new(1.0, 0.0, 0.0,  0.0, 0.0, -1.0,  0.0, 1.0, 0.0),
            Axis::X => Matrix3::new(0.0, 1.0, 0.0,  0.0, 0.0, 1.0,  1.0, 0.0, 0.0),
            Axis::NegY => Matrix3::new(1.0, 0.0, 0.0,  0.0, 0.0, 1.0,  0.0, -1.0, 0.0),
            Axis::NegZ => Matrix3::new(1.0, 0.0, 0.0,  0.0, -1.0, 0.0,  0.0, 0.0, -1.0),
            Axis::NegX => Matrix3::new(0.0, 0.0, 1.0,  0.0, 1.0, 0.0,  -1.0, 0.0, 0.0),
        };
        Rot3::from_matrix_unchecked(m)
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Axis {
    type Err = Error;

    /// Parses `x`, `y`, `z`, `+x`, `-x`, … (case-insensitive).
    fn from_str(s: &str) -> Result<Axis> {
        let t = s.trim().to_ascii_lowercase();
        let t = t.strip_prefix('+').unwrap_or(&t);
        match t {
            "x" => Ok(Axis::X),
            "y" => Ok(Axis::Y),
            "z" => Ok(Axis::Z),
            "-x" => Ok(Axis::NegX),
            "-y" => Ok(Axis::NegY),
            "-z" => Ok(Axis::NegZ),
            _ => Err(Error::Argument {
                name: "up axis",
                value: s.to_string(),
                expected: "one of x, y, z, -x, -y, -z".to_string(),
            }),
        }
    }
}

/// How to bring a BVH take into the format's world. Each field is detected when `None`.
///
/// - **Up axis**: the coordinate axis (with its sign) nearest to the mean over the take of the
///   vector from the midpoint of the mapped ankles to the mapped head (the rest pose when the
///   file has no frames). CMU: `y`.
/// - **Scale**: the candidate of [`SCALE_CANDIDATES`] (m, cm, inch, mm, CMU unit) that brings
///   the head-to-ankle distance of the rest skeleton (every channel zero) nearest, in ratio, to
///   [`NOMINAL_HEAD_TO_ANKLE_M`]; when even the best one gives a distance outside
///   [`PLAUSIBLE_HEAD_TO_ANKLE_M`] the import fails and asks for the scale. CMU:
///   [`CMU_M_PER_UNIT`](super::CMU_M_PER_UNIT) (subject 131's rest skeleton measures 1.35 m head to ankle with it,
///   0.60 m in inches).
/// - **Ground**: after scaling and turning, the lowest point of the whole skeleton (every
///   joint and End Site) over the take is found. Within [`GROUND_TOLERANCE_M`] of z = 0 the
///   mocap's own origin is kept (it is already at ground level, as CMU's is); otherwise the
///   take is shifted down (or up) by that height, so its lowest point touches z = 0.
///   Horizontal coordinates are kept as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BvhImport {
    /// Metres per file unit; `None` detects it.
    pub scale_m_per_unit: Option<f64>,
    /// The file's up axis; `None` detects it.
    pub up_axis: Option<Axis>,
}

/// The units, axes and ground shift of one imported take, as given or detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolvedImport {
    /// Metres per file unit.
    pub scale_m_per_unit: f64,
    /// The file's up axis.
    pub up_axis: Axis,
    /// Subtracted from every z after scaling and turning, m (0 when the mocap's origin is
    /// already on the ground).
    pub ground_shift_m: f64,
    /// Head-to-ankle distance of the rest skeleton, m, with this scale.
    pub rest_head_to_ankle_m: f64,
}

impl ResolvedImport {
    /// A point in the file's units and axes, in the format's world (metres, z up, ground at 0).
    pub fn to_world(&self, p: &Pt3) -> Pt3 {
        let q = self.up_axis.to_z_up() * (p.coords * self.scale_m_per_unit);
        Pt3::new(q.x, q.y, q.z - self.ground_shift_m)
    }
}

/// A BVH take in the format's world: what [`bvh_import`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhTake {
    /// The units, axes and ground shift used.
    pub import: ResolvedImport,
    /// Which skeleton points our joints came from.
    pub map: ResolvedMap,
    /// Our 15 joints per frame, world metres, z up.
    pub joints: Vec<Joints>,
}

fn head_to_ankles(j: &Joints) -> Vec3 {
    let ankles = (j[Joint::LAnkle.index()].coords + j[Joint::RAnkle.index()].coords) * 0.5;
    j[Joint::Head.index()].coords - ankles
}

/// Imports a take: maps its joints, resolves the units, up axis and ground as [`BvhImport`]
/// documents and converts every frame to our 15 joints in the format's world.
pub fn bvh_import(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<BvhTake> {
    let path = bvh.path();
    let resolved_map = map.resolve(bvh)?;
    let mut points = Vec::with_capacity(bvh.point_count());
    bvh.rest_positions(&mut points);
    let rest = resolved_map.joints(&points);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut extend = |points: &[Pt3]| {
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    };
    let mut raw: Vec<Joints> = Vec::with_capacity(bvh.frame_count());
    let mut up_sum = Vec3::zeros();
    for frame in 0..bvh.frame_count() {
        bvh.global_positions(frame, &mut points);
        let j = resolved_map.joints(&points);
        up_sum += head_to_ankles(&j);
        raw.push(j);
        extend(&points);
    }
    if bvh.frame_count() == 0 {
        bvh.rest_positions(&mut points);
        extend(&points);
        up_sum = head_to_ankles(&rest);
    }

    let up_axis = match import.up_axis {
        Some(axis) => axis,
        None => {
            let k = up_sum.iamax();
            if !(up_sum.iter().all(|v| v.is_finite()) && up_sum[k].abs() > 0.0) {
                return Err(Error::Invalid {
                    path: path.to_path_buf(),
                    location: "HIERARCHY".to_string(),
                    message: "cannot detect the up axis: the mapped head and ankles coincide; \
                              give the up axis"
                        .to_string(),
                });
            }
            match (k, up_sum[k] > 0.0) {
                (0, true) => Axis::X,
                (1, true) => Axis::Y,
                (2, true) => Axis::Z,
                (0, false) => Axis::NegX,
                (1, false) => Axis::NegY,
                _ => Axis::NegZ,
            }
        }
    };

    let rest_height_units = head_to_ankles(&rest).norm();
    let scale_m_per_unit = match import.scale_m_per_unit {
        Some(s) if s.is_finite() && s > 0.0 => s,
        Some(s) => {
            return Err(Error::Argument {
                name: "BVH scale",
                value: s.to_string(),
                expected: "a positive number of metres per file unit".to_string(),
            });
        }
        None => detect_scale(path, rest_height_units)?,
    };

    let up = up_axis.vector();
    let k = up.iamax();
    let lowest_units = if up[k] > 0.0 { lo[k] } else { -hi[k] };
    let lowest_m = lowest_units * scale_m_per_unit;
    let ground_shift_m = if !lowest_m.is_finite() || lowest_m.abs() <= GROUND_TOLERANCE_M {
        0.0
    } else {
        lowest_m
    };
    let resolved = ResolvedImport {
        scale_m_per_unit,
        up_axis,
        ground_shift_m,
        rest_head_to_ankle_m: rest_height_units * scale_m_per_unit,
    };
    let joints = raw
        .iter()
        .map(|j| j.map(|p| resolved.to_world(&p)))
        .collect();
    Ok(BvhTake {
        import: resolved,
        map: resolved_map,
        joints,
    })
}

fn detect_scale(path: &Path, rest_height_units: f64) -> Result<f64> {
    let mut best: Option<(f64, f64)> = None;
    for (scale, _) in SCALE_CANDIDATES {
        let miss = (rest_height_units * scale / NOMINAL_HEAD_TO_ANKLE_M)
            .ln()
            .abs();
        if miss.is_finite() && best.is_none_or(|(_, m)| miss < m) {
            best = Some((scale, miss));
        }
    }
    let (lo, hi) = PLAUSIBLE_HEAD_TO_ANKLE_M;
    match best {
        Some((scale, _)) if (lo..=hi).contains(&(rest_height_units * scale)) => Ok(scale),
        _ => Err(Error::Invalid {
            path: path.to_path_buf(),
            location: "HIERARCHY".to_string(),
            message: format!(
                "cannot tell the units: the rest skeleton measures {rest_height_units} units \
                 from the ankles to the head, which is not {lo}–{hi} m in m, cm, inches, mm \
                 or CMU units; give the scale in metres per unit"
            ),
        }),
    }
}

/// Our 15 joints per frame, in world metres, z up, ground at z = 0 ([`bvh_import`]'s joints).
pub fn bvh_joints(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<Vec<Joints>> {
    Ok(bvh_import(bvh, import, map)?.joints)
}

/// Body states that reproduce the take: [`BodyModel::inverse_kinematics`] frame by frame, each
/// frame falling back on the previous state (the zero state for the first), so that
/// unobservable twists stay continuous. A frame whose mapped joints are degenerate (coincident)
/// is an error naming its line.
pub fn bvh_states(
    bvh: &Bvh,
    import: &BvhImport,
    map: &JointMap,
    model: &BodyModel,
) -> Result<Vec<BodyState>> {
    let joints = bvh_joints(bvh, import, map)?;
    let mut states = Vec::with_capacity(joints.len());
    let mut previous = BodyState::zeros();
    for (frame, j) in joints.iter().enumerate() {
        let Some(state) = model.inverse_kinematics(j, &previous) else {
            return Err(invalid(
                bvh.path(),
                bvh.frame_line(frame).unwrap_or(0),
                format!(
                    "frame {}: the mapped joints coincide, so no body state fits them",
                    frame + 1
                ),
            ));
        };
        states.push(state);
        previous = state;
    }
    Ok(states)
}

/// The subject's measurements from joints: each segment length and the shoulder and hip widths
/// as the mean over the frames (left and right averaged), so that [`BodyModel`] with this shape
/// reproduces the joints as closely as a rigid torso can. Radii keep their defaults. No frames
/// (or only non-finite ones) give the default shape.
pub fn body_shape_from_joints(frames: &[Joints]) -> BodyShape {
    let pairs: [&[(Joint, Joint)]; 8] = [
        &[(Joint::Pelvis, Joint::Thorax)],
        &[(Joint::Thorax, Joint::Head)],
        &[
            (Joint::LShoulder, Joint::LElbow),
            (Joint::RShoulder, Joint::RElbow),
        ],
        &[
            (Joint::LElbow, Joint::LWrist),
            (Joint::RElbow, Joint::RWrist),
        ],
        &[(Joint::LHip, Joint::LKnee), (Joint::RHip, Joint::RKnee)],
        &[(Joint::LKnee, Joint::LAnkle), (Joint::RKnee, Joint::RAnkle)],
        &[(Joint::LShoulder, Joint::RShoulder)],
        &[(Joint::LHip, Joint::RHip)],
    ];
    let mut sums = [0.0; 8];
    let mut count = 0usize;
    for j in frames {
        let mut lengths = [0.0; 8];
        for (value, list) in lengths.iter_mut().zip(&pairs) {
            *value = list
                .iter()
                .map(|(a, b)| (j[a.index()] - j[b.index()]).norm())
                .sum::<Real>()
                / list.len() as Real;
        }
        if lengths.iter().all(|v| v.is_finite()) {
            for (s, v) in sums.iter_mut().zip(lengths) {
                *s += v;
            }
            count += 1;
        }
    }
    let mut shape = BodyShape::default();
    if count == 0 {
        return shape;
    }
    let m = sums.map(|s| s / count as Real);
    shape.lengths_m.torso = m[0];
    shape.lengths_m.head = m[1];
    shape.lengths_m.upper_arm = m[2];
    shape.lengths_m.lower_arm = m[3];
    shape.lengths_m.thigh = m[4];
    shape.lengths_m.calf = m[5];
    shape.shoulder_width_m = m[6];
    shape.hip_width_m = m[7];
    shape
}

/// The subject's measurements from a BVH take: [`body_shape_from_joints`] over every frame of
/// [`bvh_joints`] (the rest pose when the file has no frames). Fails when the import fails or
/// the measurements are not human ([`BodyShape::validate`]).
pub fn body_shape_from_bvh(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<BodyShape> {
    let take = bvh_import(bvh, import, map)?;
    let shape = if take.joints.is_empty() {
        let mut points = Vec::new();
        bvh.rest_positions(&mut points);
        let rest = take.map.joints(&points).map(|p| take.import.to_world(&p));
        body_shape_from_joints(&[rest])
    } else {
        body_shape_from_joints(&take.joints)
    };
    shape.validate().map_err(|source| Error::Core {
        path: bvh.path().to_path_buf(),
        location: "measured body".to_string(),
        source,
    })?;
    Ok(shape)
}

/// The frame step that turns `fps_source` into `fps_target` by keeping every step-th frame
/// (120 Hz → 60 Hz is 2). The ratio must be a whole number within [`FPS_RATIO_TOLERANCE`]
/// (so a `Frame Time: .0083333` file counts as 120 Hz); anything else, including a target
/// above the source, is an argument error.
pub fn frame_step_for(fps_source: f64, fps_target: f64) -> Result<usize> {
    if !(fps_source.is_finite() && fps_source > 0.0) {
        return Err(Error::Argument {
            name: "source fps",
            value: fps_source.to_string(),
            expected: "a positive frame rate in Hz".to_string(),
        });
    }
    let ratio = fps_source / fps_target;
    let step = ratio.round();
    let ok = fps_target.is_finite()
        && fps_target > 0.0
        && (1.0..=1e9).contains(&step)
        && (ratio - step).abs() <= FPS_RATIO_TOLERANCE * step;
    if !ok {
        let s = fps_source;
        return Err(Error::Argument {
            name: "fps",
            value: fps_target.to_string(),
            expected: format!(
                "the source's {s:.6} Hz divided by a whole number ({:.6}, {:.6}, {:.6}, …)",
                s,
                s / 2.0,
                s / 3.0
            ),
        });
    }
    Ok(step as usize)
}
