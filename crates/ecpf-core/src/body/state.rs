//! The state layout of the module docs in code: its size ([`STATE_DIM`]), the index constants
//! ([`dof`]), the names ([`DOF_NAMES`], and serde of a state by name), and the anatomical
//! limits of every DOF ([`body_state_space`]).

use crate::math::{PI, Real, StateVector};
use crate::space::StateSpace;

/// Number of degrees of freedom of the body state.
pub const STATE_DIM: usize = 25;

/// A full body state, laid out as the [module docs](super) describe.
pub type BodyState = StateVector<STATE_DIM>;

/// Index constants of the [`BodyState`] layout.
pub mod dof {
    /// Pelvis x in the world, m.
    pub const ROOT_X: usize = 0;
    /// Pelvis y in the world, m.
    pub const ROOT_Y: usize = 1;
    /// Pelvis z in the world, m.
    pub const ROOT_Z: usize = 2;
    /// Heading about world z, rad.
    pub const ROOT_YAW: usize = 3;
    /// Lean about the pelvis x axis, rad (positive leans back).
    pub const ROOT_PITCH: usize = 4;
    /// Roll about the pelvis y axis, rad (positive tilts right).
    pub const ROOT_ROLL: usize = 5;
    /// Neck flexion, rad (positive nods forward).
    pub const NECK_FLEX: usize = 6;
    /// Neck lateral bend, rad (positive tilts right).
    pub const NECK_LATERAL: usize = 7;
    /// Neck twist, rad (positive turns the face left).
    pub const NECK_TWIST: usize = 8;
    /// Left shoulder flexion, rad.
    pub const L_SHOULDER_FLEX: usize = 9;
    /// Left shoulder abduction, rad.
    pub const L_SHOULDER_ABD: usize = 10;
    /// Left shoulder twist, rad.
    pub const L_SHOULDER_TWIST: usize = 11;
    /// Left elbow flexion, rad.
    pub const L_ELBOW_FLEX: usize = 12;
    /// Right shoulder flexion, rad.
    pub const R_SHOULDER_FLEX: usize = 13;
    /// Right shoulder abduction, rad.
    pub const R_SHOULDER_ABD: usize = 14;
    /// Right shoulder twist, rad.
    pub const R_SHOULDER_TWIST: usize = 15;
    /// Right elbow flexion, rad.
    pub const R_ELBOW_FLEX: usize = 16;
    /// Left hip flexion, rad.
    pub const L_HIP_FLEX: usize = 17;
    /// Left hip abduction, rad.
    pub const L_HIP_ABD: usize = 18;
    /// Left hip twist, rad.
    pub const L_HIP_TWIST: usize = 19;
    /// Left knee flexion, rad.
    pub const L_KNEE_FLEX: usize = 20;
    /// Right hip flexion, rad.
    pub const R_HIP_FLEX: usize = 21;
    /// Right hip abduction, rad.
    pub const R_HIP_ABD: usize = 22;
    /// Right hip twist, rad.
    pub const R_HIP_TWIST: usize = 23;
    /// Right knee flexion, rad.
    pub const R_KNEE_FLEX: usize = 24;
}

/// The name of each state index, as used in `pose.csv` headers and config files.
pub const DOF_NAMES: [&str; STATE_DIM] = [
    "root_x",
    "root_y",
    "root_z",
    "root_yaw",
    "root_pitch",
    "root_roll",
    "neck_flex",
    "neck_lateral",
    "neck_twist",
    "l_shoulder_flex",
    "l_shoulder_abd",
    "l_shoulder_twist",
    "l_elbow_flex",
    "r_shoulder_flex",
    "r_shoulder_abd",
    "r_shoulder_twist",
    "r_elbow_flex",
    "l_hip_flex",
    "l_hip_abd",
    "l_hip_twist",
    "l_knee_flex",
    "r_hip_flex",
    "r_hip_abd",
    "r_hip_twist",
    "r_knee_flex",
];

/// Serde for a [`BodyState`] as a map from each [`DOF_NAMES`] entry to its value, for
/// configuration files (`#[serde(with = "ecpf_core::body::state_by_name")]`). Reading
/// requires all 25 names once each and refuses any other key, naming it.
pub mod state_by_name {
    use std::collections::BTreeMap;

    use serde::de::Error as _;
    use serde::ser::SerializeMap as _;
    use serde::{Deserializer, Serializer};

    use super::{BodyState, DOF_NAMES};
    use crate::math::Real;

    /// Writes the state as `name = value` pairs in state order.
    pub fn serialize<S: Serializer>(state: &BodyState, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(DOF_NAMES.len()))?;
        for (name, value) in DOF_NAMES.iter().zip(state.iter()) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }

    /// Reads a state written by [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<BodyState, D::Error> {
        let map: BTreeMap<String, Real> = serde::Deserialize::deserialize(deserializer)?;
        let mut state = BodyState::zeros();
        for (key, value) in &map {
            let Some(i) = DOF_NAMES.iter().position(|n| n == key) else {
                return Err(D::Error::custom(format!(
                    "unknown degree of freedom `{key}` (expected one of {})",
                    DOF_NAMES.join(", ")
                )));
            };
            state[i] = *value;
        }
        if let Some(missing) = DOF_NAMES.iter().find(|n| !map.contains_key(**n)) {
            return Err(D::Error::custom(format!(
                "missing degree of freedom `{missing}` (all 25 are required)"
            )));
        }
        Ok(state)
    }
}

/// The anatomical limits of every DOF and which DOFs are angles.
///
/// Limits, in degrees: root pitch and roll ±90; neck flex −45…60, lateral ±35, twist ±70;
/// shoulder flex −60…180, abduction −30…180, twist ±90; elbow 0…150; hip flex −30…125,
/// abduction −30…45, twist ±45; knee 0…150. Root translation is unbounded, root yaw wraps.
pub fn body_state_space() -> StateSpace<STATE_DIM> {
    let deg = PI / 180.0;
    let inf = Real::INFINITY;
    let mut lower = [0.0; STATE_DIM];
    let mut upper = [0.0; STATE_DIM];
    let mut angular = [true; STATE_DIM];
    let mut set = |i: usize, lo: Real, hi: Real| {
        lower[i] = lo;
        upper[i] = hi;
    };
    for i in 0..3 {
        set(i, -inf, inf);
    }
    set(dof::ROOT_YAW, -inf, inf);
    set(dof::ROOT_PITCH, -90.0 * deg, 90.0 * deg);
    set(dof::ROOT_ROLL, -90.0 * deg, 90.0 * deg);
    set(dof::NECK_FLEX, -45.0 * deg, 60.0 * deg);
    set(dof::NECK_LATERAL, -35.0 * deg, 35.0 * deg);
    set(dof::NECK_TWIST, -70.0 * deg, 70.0 * deg);
    for (flex, abd, twist, elbow) in [
        (
            dof::L_SHOULDER_FLEX,
            dof::L_SHOULDER_ABD,
            dof::L_SHOULDER_TWIST,
            dof::L_ELBOW_FLEX,
        ),
        (
            dof::R_SHOULDER_FLEX,
            dof::R_SHOULDER_ABD,
            dof::R_SHOULDER_TWIST,
            dof::R_ELBOW_FLEX,
        ),
    ] {
        set(flex, -60.0 * deg, 180.0 * deg);
        set(abd, -30.0 * deg, 180.0 * deg);
        set(twist, -90.0 * deg, 90.0 * deg);
        set(elbow, 0.0, 150.0 * deg);
    }
    for (flex, abd, twist, knee) in [
        (
            dof::L_HIP_FLEX,
            dof::L_HIP_ABD,
            dof::L_HIP_TWIST,
            dof::L_KNEE_FLEX,
        ),
        (
            dof::R_HIP_FLEX,
            dof::R_HIP_ABD,
            dof::R_HIP_TWIST,
            dof::R_KNEE_FLEX,
        ),
    ] {
        set(flex, -30.0 * deg, 125.0 * deg);
        set(abd, -30.0 * deg, 45.0 * deg);
        set(twist, -45.0 * deg, 45.0 * deg);
        set(knee, 0.0, 150.0 * deg);
    }
    for a in angular.iter_mut().take(3) {
        *a = false;
    }
    StateSpace::new(lower, upper, angular)
}
