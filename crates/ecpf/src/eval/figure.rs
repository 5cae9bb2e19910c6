//! The evaluation figure: a person made from a motion-capture skeleton's own bones, not from
//! the tracker's ten cylinders.
//!
//! Every bone of the BVH skeleton (parent joint to child joint or End Site) is a capsule, so
//! the figure has the mocap subject's own proportions, a spine of several bones that bends,
//! clavicles, hands and feet. The radius of a bone follows from where it sits in the skeleton,
//! read from the rest pose: the chains that leave the root downwards are legs (hip joint,
//! thigh, shin, foot, toe), the one that rises is the spine (lower back to head), and the
//! chains that leave the top of the spine sideways are arms (clavicle, upper arm, forearm,
//! hand, fingers). [`Clothing::bulk`] widens the torso and the limbs (a coat, loose trousers)
//! so that the outline is not the body's.

use ecpf_core::{Pt3, Real, Vec3};

use crate::bvh::{Bvh, ResolvedImport};

/// What a bone is, for its radius and its clothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Lower back, spine, chest.
    Torso,
    /// The bones from the pelvis's centre to the hip joints.
    Pelvis,
    /// Neck.
    Neck,
    /// The head (a large capsule from the head joint to its End Site).
    Head,
    /// Clavicle.
    Clavicle,
    /// Upper arm.
    UpperArm,
    /// Forearm.
    Forearm,
    /// Hand and fingers.
    Hand,
    /// Thigh.
    Thigh,
    /// Shin.
    Shin,
    /// Foot and toes.
    Foot,
}

impl Part {
    /// Radius of the bare body part, m.
    pub fn radius_m(self) -> Real {
        match self {
            Part::Torso => 0.13,
            Part::Pelvis => 0.1,
            Part::Neck => 0.055,
            Part::Head => 0.1,
            Part::Clavicle => 0.06,
            Part::UpperArm => 0.048,
            Part::Forearm => 0.038,
            Part::Hand => 0.03,
            Part::Thigh => 0.075,
            Part::Shin => 0.055,
            Part::Foot => 0.045,
        }
    }

    /// Whether clothes cover it (the head and hands are skin).
    pub fn clothed(self) -> bool {
        !matches!(self, Part::Head | Part::Hand)
    }

    /// Whether it belongs to the upper body's clothes (a shirt or coat), else the lower's.
    pub fn upper(self) -> bool {
        matches!(
            self,
            Part::Torso | Part::Neck | Part::Clavicle | Part::UpperArm | Part::Forearm
        )
    }
}

/// How the figure is dressed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clothing {
    /// Radius factor of clothed parts: 1 is skin-tight, 1.3 a coat and loose trousers.
    pub bulk: Real,
}

/// One bone as a capsule, in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis, m.
    pub a: Pt3,
    /// The other end, m.
    pub b: Pt3,
    /// Radius, m.
    pub radius_m: Real,
    /// What it is.
    pub part: Part,
}

/// The bones of a BVH skeleton and what each is: built once, posed frame by frame.
#[derive(Debug, Clone)]
pub struct Figure {
    /// `(parent point, child point, part)` per bone, points as [`Bvh::global_positions`]
    /// indexes them.
    bones: Vec<(usize, usize, Part)>,
    import: ResolvedImport,
    clothing: Clothing,
}

/// Bones shorter than this are left out (CMU's zero-length hip joints), m.
const MIN_BONE_M: Real = 0.01;

impl Figure {
    /// The figure of `bvh`, whose units and axes `import` resolves, dressed in `clothing`.
    pub fn new(bvh: &Bvh, import: ResolvedImport, clothing: Clothing) -> Self {
        let mut rest = Vec::new();
        bvh.rest_positions(&mut rest);
        let rest: Vec<Pt3> = rest.iter().map(|p| import.to_world(p)).collect();
        let joints = bvh.joints();
        let n = joints.len();
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (j, joint) in joints.iter().enumerate() {
            if let Some(p) = joint.parent {
                children[p].push(j);
            }
        }
        // The rest-pose height a subtree reaches, for telling legs from the spine.
        let mut top = vec![Real::NEG_INFINITY; n];
        for j in (0..n).rev() {
            let mut t = rest[j].z;
            if let Some(site) = bvh.end_site_point(j) {
                t = t.max(rest[site].z);
            }
            for &c in &children[j] {
                t = t.max(top[c]);
            }
            top[j] = t;
        }
        let mut bones = Vec::new();
        let root = 0;
        let spine = children[root]
            .iter()
            .copied()
            .max_by(|&a, &b| top[a].total_cmp(&top[b]));
        for &c in &children[root] {
            let kind = if Some(c) == spine {
                Chain::Spine
            } else {
                Chain::Leg
            };
            Self::chain(bvh, &children, &rest, &top, root, c, kind, 0, &mut bones);
        }
        Self {
            bones,
            import,
            clothing,
        }
    }

    /// Adds the bone `parent → joint` as the `depth`-th of a chain of `kind` (bones of no
    /// length are left out and do not count), then the bones below `joint`. `top` is the
    /// rest-pose height each joint's subtree reaches.
    #[allow(clippy::too_many_arguments)]
    fn chain(
        bvh: &Bvh,
        children: &[Vec<usize>],
        rest: &[Pt3],
        top: &[Real],
        parent: usize,
        joint: usize,
        kind: Chain,
        depth: usize,
        bones: &mut Vec<(usize, usize, Part)>,
    ) {
        let part = kind.part(depth);
        let added = (rest[joint] - rest[parent]).norm() >= MIN_BONE_M;
        if added {
            bones.push((parent, joint, part));
        }
        let depth = depth + usize::from(added);
        let below = &children[joint];
        if let Some(site) = bvh.end_site_point(joint)
            && (rest[site] - rest[joint]).norm() >= MIN_BONE_M
        {
            // The neck chain ends in the head; other chains in their last part.
            let part = if kind == Chain::Neck {
                Part::Head
            } else {
                kind.part(depth)
            };
            bones.push((joint, site, part));
        }
        match (kind, below.len()) {
            // The top of the spine: the neck goes on up, the arms leave sideways.
            (Chain::Spine, k) if k >= 2 => {
                // The neck's subtree reaches highest (the head).
                let neck = below
                    .iter()
                    .copied()
                    .max_by(|&a, &b| top[a].total_cmp(&top[b]));
                for &c in below {
                    let kind = if Some(c) == neck {
                        Chain::Neck
                    } else {
                        Chain::Arm
                    };
                    Self::chain(bvh, children, rest, top, joint, c, kind, 0, bones);
                }
            }
            _ => {
                for &c in below {
                    Self::chain(bvh, children, rest, top, joint, c, kind, depth, bones);
                }
            }
        }
    }

    /// The capsules of frame `frame` (0-based) into `out`; `false` when the frame does not
    /// exist.
    pub fn pose_into(
        &self,
        bvh: &Bvh,
        frame: usize,
        points: &mut Vec<Pt3>,
        out: &mut Vec<Capsule>,
    ) -> bool {
        if !bvh.global_positions(frame, points) {
            return false;
        }
        out.clear();
        for &(a, b, part) in &self.bones {
            let (Some(pa), Some(pb)) = (points.get(a), points.get(b)) else {
                continue;
            };
            let bulk = if part.clothed() {
                self.clothing.bulk
            } else {
                1.0
            };
            out.push(Capsule {
                a: self.import.to_world(pa),
                b: self.import.to_world(pb),
                radius_m: part.radius_m() * bulk,
                part,
            });
        }
        true
    }

    /// Number of bones.
    pub fn len(&self) -> usize {
        self.bones.len()
    }

    /// Whether the skeleton gave no bone.
    pub fn is_empty(&self) -> bool {
        self.bones.is_empty()
    }
}

/// The kind of a chain of bones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Chain {
    Leg,
    Spine,
    Neck,
    Arm,
}

impl Chain {
    /// The part of the `depth`-th bone of the chain.
    fn part(self, depth: usize) -> Part {
        match self {
            Chain::Leg => [Part::Pelvis, Part::Thigh, Part::Shin, Part::Foot][depth.min(3)],
            Chain::Spine => Part::Torso,
            Chain::Neck => Part::Neck,
            Chain::Arm => [Part::Clavicle, Part::UpperArm, Part::Forearm, Part::Hand][depth.min(3)],
        }
    }
}

/// Where the ray `origin + t·dir` (unit `dir`) first meets `c`, as `t`, and the outward normal
/// there; `None` when it misses or meets it behind the origin.
pub fn hit_capsule(origin: &Pt3, dir: &Vec3, c: &Capsule) -> Option<(Real, Vec3)> {
    let ba = c.b - c.a;
    let oa = origin - c.a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(dir);
    let baoa = ba.dot(&oa);
    let rdoa = dir.dot(&oa);
    let oaoa = oa.dot(&oa);
    let r = c.radius_m;
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let cc = baba * oaoa - baoa * baoa - r * r * baba;
    let h = b * b - a * cc;
    if h >= 0.0 && a > 1e-12 {
        let t = (-b - h.sqrt()) / a;
        let y = baoa + t * bard;
        // The body of the capsule.
        if y > 0.0 && y < baba && t > 0.0 {
            let p = origin + dir * t;
            let axis = c.a + ba * (y / baba);
            return Some((t, (p - axis) / r));
        }
    }
    // The caps.
    let mut best: Option<(Real, Vec3)> = None;
    for centre in [c.a, c.b] {
        let oc = origin - centre;
        let b = dir.dot(&oc);
        let cc = oc.dot(&oc) - r * r;
        let h = b * b - cc;
        if h < 0.0 {
            continue;
        }
        let t = -b - h.sqrt();
        if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
            let p = origin + dir * t;
            best = Some((t, (p - centre) / r));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_meet_a_capsule_on_its_surface() {
        let c = Capsule {
            a: Pt3::new(0.0, 0.0, 0.0),
            b: Pt3::new(0.0, 0.0, 1.0),
            radius_m: 0.1,
            part: Part::Thigh,
        };
        let o = Pt3::new(0.0, -5.0, 0.5);
        let (t, n) = hit_capsule(&o, &Vec3::y(), &c).unwrap();
        assert!((t - 4.9).abs() < 1e-9 && (n - (-Vec3::y())).norm() < 1e-9);
        // Through a cap.
        let o = Pt3::new(0.0, 0.0, 3.0);
        let (t, n) = hit_capsule(&o, &(-Vec3::z()), &c).unwrap();
        assert!((t - 1.9).abs() < 1e-9 && (n - Vec3::z()).norm() < 1e-9);
        // A miss, and a capsule behind the origin.
        assert!(hit_capsule(&Pt3::new(0.5, -5.0, 0.5), &Vec3::y(), &c).is_none());
        assert!(hit_capsule(&Pt3::new(0.0, 5.0, 0.5), &Vec3::y(), &c).is_none());
    }

    #[test]
    fn the_cmu_skeletons_get_their_parts() {
        for name in ["131_03.bvh", "01_01.bvh"] {
            let file = crate::mocap::file(name).unwrap();
            let bvh = Bvh::parse(file.text, std::path::Path::new(name)).unwrap();
            let import = crate::bvh::bvh_import(
                &bvh,
                &crate::bvh::BvhImport::default(),
                &crate::bvh::JointMap::generic(),
            )
            .unwrap()
            .import;
            let figure = Figure::new(&bvh, import, Clothing { bulk: 1.0 });
            let (mut points, mut capsules) = (Vec::new(), Vec::new());
            assert!(figure.pose_into(&bvh, 200, &mut points, &mut capsules));
            let count = |part: Part| capsules.iter().filter(|c| c.part == part).count();
            let head_top = capsules
                .iter()
                .filter(|c| c.part == Part::Head)
                .map(|c| c.a.z.max(c.b.z))
                .fold(Real::NEG_INFINITY, Real::max);
            assert_eq!(count(Part::Thigh), 2, "{name}");
            assert_eq!(count(Part::Shin), 2, "{name}");
            assert_eq!(count(Part::UpperArm), 2, "{name}");
            assert_eq!(count(Part::Forearm), 2, "{name}");
            assert_eq!(count(Part::Clavicle), 2, "{name}");
            assert_eq!(count(Part::Pelvis), 2, "{name}");
            assert!(count(Part::Head) >= 1 && count(Part::Torso) >= 2, "{name}");
            // Only raised hands reach far above the head; the thighs are about 0.4 m long.
            assert!(
                capsules
                    .iter()
                    .filter(|c| !matches!(c.part, Part::Hand | Part::Forearm | Part::UpperArm))
                    .all(|c| c.a.z.max(c.b.z) <= head_top + 0.05),
                "{name}: a part of the trunk or legs is above the head"
            );
            for c in capsules.iter().filter(|c| c.part == Part::Thigh) {
                let length = (c.b - c.a).norm();
                assert!((0.3..0.55).contains(&length), "{name}: thigh {length}");
            }
        }
    }
}
