//! Which points of a BVH skeleton are our 15 joints: [`JointMap::cmu`] for the CMU skeletons,
//! [`JointMap::generic`] for common names, [`JointMap::parse`] for an explicit list.

use ecpf_core::{JOINT_COUNT, Joint, Pt3, Vec3};

use super::Bvh;
use crate::error::{Error, Result};
use crate::source::Joints;

/// A point of a BVH skeleton named by the user or a built-in map.
#[derive(Debug, Clone, PartialEq, Eq)]
enum PointName {
    Joint(String),
    EndSite(String),
}

impl PointName {
    fn resolve(&self, bvh: &Bvh) -> Option<usize> {
        match self {
            PointName::Joint(n) => bvh.joint_index(n),
            PointName::EndSite(n) => bvh.joint_index(n).and_then(|j| bvh.end_site_point(j)),
        }
    }

    fn describe(&self) -> String {
        match self {
            PointName::Joint(n) => n.clone(),
            PointName::EndSite(n) => format!("{n}.end"),
        }
    }
}

/// The midpoint of one or more points.
type Target = Vec<PointName>;

/// Which points of a BVH skeleton are our 15 joints.
///
/// Three kinds, which can be combined through [`JointMap::parse`]:
///
/// - [`JointMap::cmu`]: the CMU 31-joint skeleton under the names of its BVH conversions
///   (MotionBuilder-friendly `LeftUpLeg`/`LeftLeg`/`LeftFoot`/`LeftArm`/`LeftForeArm`/
///   `LeftHand`, 3ds Max-friendly `LeftHip`/`LeftKnee`/`LeftAnkle`/`LeftShoulder`/
///   `LeftElbow`/`LeftWrist`, Daz-friendly `lThigh`/`lShin`/`lFoot`/`lShldr`/`lForeArm`/
///   `lHand`, and the right side alike); the head is the `Head` joint's End Site.
/// - [`JointMap::generic`]: common names, compared after lower-casing, dropping a namespace
///   (`mixamorig:`), a `Bip01` prefix and every non-alphanumeric character, with a side
///   prefix or suffix `left`/`l`/`right`/`r` (`LeftUpLeg`, `l_hip`, `LThigh`, `Thigh_L`,
///   `Bip01 L Thigh`). Bases in order of preference: hip `upleg, upperleg, thigh, hip, femur`;
///   knee `leg, knee, shin, calf, lowerleg, loleg, tibia`; ankle `foot, ankle`; shoulder
///   `arm, uparm, upperarm, humerus, shldr, shoulder` (so `LeftShoulder` is taken only when
///   there is no `LeftArm`, i.e. when it is the humerus); elbow `forearm, elbow, lowerarm,
///   loarm, radius`; wrist `wrist, hand`; head a `HeadTop_End`/`HeadTop`/`HeadEnd`/`HeadNub`
///   joint, else the End Site of `Head`, else `Head` itself.
/// - Explicit: `ours=theirs,…` (see [`JointMap::parse`]).
///
/// In every kind `pelvis` is, unless given explicitly, the midpoint of the two hips and
/// `thorax` the midpoint of the two shoulders, as the format defines them (a skeleton's root
/// such as `Hips` usually sits above the hip line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointMap {
    /// Alternatives per joint; the first that resolves wins.
    rules: [Vec<Target>; JOINT_COUNT],
    /// Whether a joint's rules were given explicitly (no fallback then).
    explicit: [bool; JOINT_COUNT],
    /// Whether joints without a resolving rule try the generic names.
    generic: bool,
}

impl Default for JointMap {
    /// [`JointMap::generic`].
    fn default() -> Self {
        JointMap::generic()
    }
}

/// Which of our joints a resolved [`JointMap`] found where: weighted sums of skeleton points.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedMap {
    weights: [Vec<(usize, f64)>; JOINT_COUNT],
    sources: [String; JOINT_COUNT],
}

impl ResolvedMap {
    /// Our joints from the points of [`Bvh::global_positions`] (or [`Bvh::rest_positions`])
    /// of the BVH this map was resolved for. A point index out of range gives NaN.
    pub fn joints(&self, points: &[Pt3]) -> Joints {
        std::array::from_fn(|j| {
            let mut sum = Vec3::zeros();
            for &(i, w) in &self.weights[j] {
                match points.get(i) {
                    Some(p) => sum += p.coords * w,
                    None => return Pt3::new(f64::NAN, f64::NAN, f64::NAN),
                }
            }
            Pt3::from(sum)
        })
    }

    /// What joint `joint` was mapped to, e.g. `Head.end` or `mid(LeftHip, RightHip)`.
    pub fn source(&self, joint: Joint) -> &str {
        &self.sources[joint.index()]
    }
}

const SIDED: [(Joint, bool, &[&str]); 12] = [
    (
        Joint::LHip,
        true,
        &["upleg", "upperleg", "thigh", "hip", "femur"],
    ),
    (
        Joint::RHip,
        false,
        &["upleg", "upperleg", "thigh", "hip", "femur"],
    ),
    (
        Joint::LKnee,
        true,
        &["leg", "knee", "shin", "calf", "lowerleg", "loleg", "tibia"],
    ),
    (
        Joint::RKnee,
        false,
        &["leg", "knee", "shin", "calf", "lowerleg", "loleg", "tibia"],
    ),
    (Joint::LAnkle, true, &["foot", "ankle"]),
    (Joint::RAnkle, false, &["foot", "ankle"]),
    (
        Joint::LShoulder,
        true,
        &["arm", "uparm", "upperarm", "humerus", "shldr", "shoulder"],
    ),
    (
        Joint::RShoulder,
        false,
        &["arm", "uparm", "upperarm", "humerus", "shldr", "shoulder"],
    ),
    (
        Joint::LElbow,
        true,
        &["forearm", "elbow", "lowerarm", "loarm", "radius"],
    ),
    (
        Joint::RElbow,
        false,
        &["forearm", "elbow", "lowerarm", "loarm", "radius"],
    ),
    (Joint::LWrist, true, &["wrist", "hand"]),
    (Joint::RWrist, false, &["wrist", "hand"]),
];

/// What the generic matcher looks for, for messages.
fn generic_hint(joint: Joint) -> &'static str {
    match joint {
        Joint::Pelvis => "the midpoint of the hips",
        Joint::Thorax => "the midpoint of the shoulders",
        Joint::Head => "HeadTop_End, HeadEnd or the End Site of Head",
        Joint::LShoulder => "LeftArm, LUpperArm, LeftShoulder",
        Joint::RShoulder => "RightArm, RUpperArm, RightShoulder",
        Joint::LElbow => "LeftForeArm, LeftElbow, LLowerArm",
        Joint::RElbow => "RightForeArm, RightElbow, RLowerArm",
        Joint::LWrist => "LeftWrist, LeftHand",
        Joint::RWrist => "RightWrist, RightHand",
        Joint::LHip => "LeftUpLeg, LThigh, LeftHip",
        Joint::RHip => "RightUpLeg, RThigh, RightHip",
        Joint::LKnee => "LeftLeg, LeftKnee, LShin, LCalf",
        Joint::RKnee => "RightLeg, RightKnee, RShin, RCalf",
        Joint::LAnkle => "LeftFoot, LeftAnkle",
        Joint::RAnkle => "RightFoot, RightAnkle",
    }
}

/// Lower case, no namespace, no `Bip01`/`mixamorig` prefix, alphanumerics only.
fn normalize(name: &str) -> String {
    let name = name.rsplit(':').next().unwrap_or(name);
    let mut n: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect();
    for prefix in ["bip001", "bip01", "mixamorig"] {
        if let Some(rest) = n.strip_prefix(prefix) {
            n = rest.to_string();
            break;
        }
    }
    n
}

fn generic_candidates(joint: Joint) -> Vec<String> {
    let Some((_, left, bases)) = SIDED.iter().find(|(j, _, _)| *j == joint) else {
        return Vec::new();
    };
    let (word, letter) = if *left { ("left", "l") } else { ("right", "r") };
    bases
        .iter()
        .flat_map(|b| {
            [
                format!("{word}{b}"),
                format!("{letter}{b}"),
                format!("{b}{word}"),
                format!("{b}{letter}"),
            ]
        })
        .collect()
}

impl JointMap {
    /// The built-in map of the CMU 31-joint skeleton (see the [type docs](JointMap)); no
    /// generic fallback.
    pub fn cmu() -> JointMap {
        let j = |n: &str| vec![PointName::Joint(n.to_string())];
        let alternatives = |names: &[&str]| names.iter().map(|n| j(n)).collect::<Vec<_>>();
        let mut rules: [Vec<Target>; JOINT_COUNT] = std::array::from_fn(|_| Vec::new());
        rules[Joint::Head.index()] = vec![
            vec![PointName::EndSite("Head".to_string())],
            vec![PointName::EndSite("head".to_string())],
        ];
        for (joint, names) in [
            (Joint::LShoulder, &["LeftArm", "LeftShoulder", "lShldr"]),
            (Joint::LElbow, &["LeftForeArm", "LeftElbow", "lForeArm"]),
            (Joint::LWrist, &["LeftHand", "LeftWrist", "lHand"]),
            (Joint::RShoulder, &["RightArm", "RightShoulder", "rShldr"]),
            (Joint::RElbow, &["RightForeArm", "RightElbow", "rForeArm"]),
            (Joint::RWrist, &["RightHand", "RightWrist", "rHand"]),
            (Joint::LHip, &["LeftUpLeg", "LeftHip", "lThigh"]),
            (Joint::LKnee, &["LeftLeg", "LeftKnee", "lShin"]),
            (Joint::LAnkle, &["LeftFoot", "LeftAnkle", "lFoot"]),
            (Joint::RHip, &["RightUpLeg", "RightHip", "rThigh"]),
            (Joint::RKnee, &["RightLeg", "RightKnee", "rShin"]),
            (Joint::RAnkle, &["RightFoot", "RightAnkle", "rFoot"]),
        ] {
            rules[joint.index()] = alternatives(names);
        }
        JointMap {
            rules,
            explicit: [false; JOINT_COUNT],
            generic: false,
        }
    }

    /// The generic matcher by common names (see the [type docs](JointMap)).
    pub fn generic() -> JointMap {
        JointMap {
            rules: std::array::from_fn(|_| Vec::new()),
            explicit: [false; JOINT_COUNT],
            generic: true,
        }
    }

    /// An explicit map, `ours=theirs,ours=theirs`: `ours` is one of our joint names
    /// (`l_knee`), `theirs` a joint of the skeleton (exact name, else case-insensitive),
    /// `Name.end` for that joint's End Site, and `A+B` for the midpoint of several points
    /// (`pelvis=LeftUpLeg+RightUpLeg`). Whitespace around entries is ignored. Joints not
    /// listed fall back on the generic matcher (and `pelvis`/`thorax` on the midpoint of the
    /// hips/shoulders); a listed joint whose points are not in the skeleton is an error when
    /// the map is resolved.
    pub fn parse(text: &str) -> Result<JointMap> {
        let mut map = JointMap::generic();
        let bad = |entry: &str, expected: String| Error::Argument {
            name: "joint map",
            value: entry.to_string(),
            expected,
        };
        for entry in text.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let Some((ours, theirs)) = entry.split_once('=') else {
                return Err(bad(
                    entry,
                    "`ours=theirs`, e.g. `l_knee=LeftLeg` or `head=Head.end`".to_string(),
                ));
            };
            let ours = ours.trim();
            let Some(joint) = Joint::from_name(&ours.to_ascii_lowercase()) else {
                let names: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
                return Err(bad(
                    entry,
                    format!("one of our joints on the left: {}", names.join(", ")),
                ));
            };
            if map.explicit[joint.index()] {
                return Err(bad(
                    entry,
                    format!(
                        "each of our joints once; `{}` is mapped twice",
                        joint.name()
                    ),
                ));
            }
            let mut target = Vec::new();
            for term in theirs.split('+').map(str::trim) {
                if term.is_empty() {
                    return Err(bad(
                        entry,
                        "a skeleton joint name (or `Name.end`, or `A+B`) on the right".to_string(),
                    ));
                }
                target.push(PointName::Joint(term.to_string()));
            }
            map.rules[joint.index()] = vec![target];
            map.explicit[joint.index()] = true;
        }
        Ok(map)
    }

    /// Finds every one of our joints in `bvh`'s skeleton. Fails with one error that lists each
    /// joint that could not be found and what was looked for.
    pub fn resolve(&self, bvh: &Bvh) -> Result<ResolvedMap> {
        let normalized: Vec<String> = bvh.joints().iter().map(|j| normalize(&j.name)).collect();
        let find_norm = |n: &str| normalized.iter().position(|m| m == n);
        let mut weights: [Vec<(usize, f64)>; JOINT_COUNT] = std::array::from_fn(|_| Vec::new());
        let mut sources: [String; JOINT_COUNT] = std::array::from_fn(|_| String::new());
        let mut missing: Vec<String> = Vec::new();

        // A user's `Name` may also mean `Name.end` written as a suffix.
        let resolve_term = |p: &PointName| -> Option<(usize, String)> {
            if let Some(i) = p.resolve(bvh) {
                return Some((i, p.describe()));
            }
            if let PointName::Joint(n) = p {
                let lower = n.to_ascii_lowercase();
                if let Some(stem) = lower.strip_suffix(".end") {
                    let stem = n.get(..stem.len()).unwrap_or(stem);
                    let site = PointName::EndSite(stem.to_string());
                    return site.resolve(bvh).map(|i| (i, site.describe()));
                }
            }
            None
        };
        let resolve_target = |t: &Target| -> Option<(Vec<(usize, f64)>, String)> {
            let mut points = Vec::with_capacity(t.len());
            let mut names = Vec::with_capacity(t.len());
            for p in t {
                let (i, name) = resolve_term(p)?;
                points.push(i);
                names.push(name);
            }
            if points.is_empty() {
                return None;
            }
            let w = 1.0 / points.len() as f64;
            let desc = if names.len() == 1 {
                names.concat()
            } else {
                format!("mid({})", names.join(", "))
            };
            Some((points.into_iter().map(|i| (i, w)).collect(), desc))
        };
        let describe_rules = |rules: &[Target]| -> String {
            rules
                .iter()
                .map(|t| t.iter().map(|p| p.describe()).collect::<Vec<_>>().join("+"))
                .collect::<Vec<_>>()
                .join(" or ")
        };

        for joint in Joint::ALL {
            if matches!(joint, Joint::Pelvis | Joint::Thorax) {
                continue;
            }
            let j = joint.index();
            if let Some((w, d)) = self.rules[j].iter().find_map(&resolve_target) {
                weights[j] = w;
                sources[j] = d;
                continue;
            }
            if self.generic && !self.explicit[j] {
                let found = if joint == Joint::Head {
                    ["headtopend", "headtop", "headend", "headnub", "headsite"]
                        .iter()
                        .find_map(|n| find_norm(n))
                        .or_else(|| find_norm("head").and_then(|h| bvh.end_site_point(h)))
                        .or_else(|| find_norm("head"))
                } else {
                    generic_candidates(joint).iter().find_map(|n| find_norm(n))
                };
                if let Some(i) = found {
                    weights[j] = vec![(i, 1.0)];
                    sources[j] = point_name(bvh, i);
                    continue;
                }
            }
            let mut looked = describe_rules(&self.rules[j]);
            if self.generic && !self.explicit[j] {
                if !looked.is_empty() {
                    looked.push_str(", then ");
                }
                looked.push_str(generic_hint(joint));
            }
            missing.push(format!("{} (looked for {looked})", joint.name()));
        }
        for (joint, a, b) in [
            (Joint::Pelvis, Joint::LHip, Joint::RHip),
            (Joint::Thorax, Joint::LShoulder, Joint::RShoulder),
        ] {
            let j = joint.index();
            if let Some((w, d)) = self.rules[j].iter().find_map(&resolve_target) {
                weights[j] = w;
                sources[j] = d;
                continue;
            }
            if self.explicit[j] {
                missing.push(format!(
                    "{} (looked for {})",
                    joint.name(),
                    describe_rules(&self.rules[j])
                ));
                continue;
            }
            let (wa, wb) = (&weights[a.index()], &weights[b.index()]);
            if wa.is_empty() || wb.is_empty() {
                missing.push(format!(
                    "{} (the midpoint of {} and {}, not found)",
                    joint.name(),
                    a.name(),
                    b.name()
                ));
                continue;
            }
            let w: Vec<(usize, f64)> = wa
                .iter()
                .chain(wb.iter())
                .map(|&(i, w)| (i, 0.5 * w))
                .collect();
            weights[j] = w;
            sources[j] = format!("mid({}, {})", sources[a.index()], sources[b.index()]);
        }
        if !missing.is_empty() {
            return Err(Error::Invalid {
                path: bvh.path().to_path_buf(),
                location: "HIERARCHY".to_string(),
                message: format!(
                    "cannot map our joints onto this skeleton: {}; give an explicit map such as \
                     `l_knee=LKnee,head=Head.end`",
                    missing.join("; ")
                ),
            });
        }
        Ok(ResolvedMap { weights, sources })
    }
}

/// A point's name: the joint's, or `Joint.end` for an End Site.
fn point_name(bvh: &Bvh, point: usize) -> String {
    if let Some(j) = bvh.joints().get(point) {
        return j.name.clone();
    }
    bvh.joints()
        .iter()
        .enumerate()
        .find(|(j, _)| bvh.end_site_point(*j) == Some(point))
        .map(|(_, joint)| format!("{}.end", joint.name))
        .unwrap_or_else(|| format!("point {point}"))
}
