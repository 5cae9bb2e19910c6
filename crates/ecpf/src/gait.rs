//! Realistic walking and running for the built-in synthetic takes: joint-angle curves over the
//! gait cycle from published normative gait data, a speed-dependent gait, and a path follower
//! (circle, sharp turns, stop-and-go) that turns them into [`BodyState`]s of the 25-DOF body.
//!
//! # Sources
//!
//! - **Walking, lower limb and pelvis.** D. A. Winter, *The Biomechanics and Motor Control of
//!   Human Gait: Normal, Elderly and Pathological*, 2nd ed., University of Waterloo Press, 1991
//!   (ensemble means of adults at natural cadence), and the normative curves of M. P. Kadaba,
//!   H. K. Ramakrishnan, M. E. Wootten, "Measurement of lower extremity kinematics during level
//!   walking", *J. Orthop. Res.* 8 (1990) 383–392, as summarised by J. Perry & J. M. Burnfield,
//!   *Gait Analysis: Normal and Pathological Function*, 2nd ed., SLACK, 2010.
//! - **Walking, arms.** M. P. Murray, S. B. Sepic, E. J. Barnard, "Patterns of sagittal rotation
//!   of the upper limbs in walking", *Phys. Ther.* 47 (1967) 272–284 (free-speed walking).
//! - **Running.** T. F. Novacheck, "The biomechanics of running", *Gait & Posture* 7 (1998)
//!   77–95 (running, not sprinting: toe-off at about 39 % of the cycle, two float phases);
//!   arm action after R. N. Hinrichs, "Upper extremity function in running", *Int. J. Sport
//!   Biomech.* 3 (1987) 222–263 (elbows held near 90°, larger shoulder swing than in walking).
//! - **Cadence.** Winter (1991): about 105 steps/min at natural cadence (≈ 1.35 m/s); over the
//!   walking range stride length and cadence each grow roughly as the square root of speed.
//!   Running: P. R. Cavanagh & R. Kram, "Stride length in distance running", *Med. Sci. Sports
//!   Exerc.* 21 (1989) 467–479 (runners go faster mostly by lengthening the stride; the rate
//!   rises only slowly, ≈ 160–180 steps/min).
//! - **Ankle height.** Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed.,
//!   Wiley, 2009, Fig. 4.1: the ankle (lateral malleolus) is at 0.039 × stature.
//!
//! # How the curves are encoded
//!
//! Each curve is a table of 51 values, at 0 %, 2 %, …, 100 % of the cycle of the *left* leg (0 %
//! = left heel strike), in degrees, in this crate's sign conventions (hip and knee flexion
//! positive, see [`ecpf_core::body`]). The values were reconstructed from the landmarks the
//! sources report for their mean curves — each extremum's value and timing, the toe-off time —
//! by smooth monotone (Fritsch–Carlson) interpolation between them. They follow the published
//! means to within about 2–3°, which is well inside the inter-subject spread; they are not a
//! verbatim digitisation of a published table. Between samples a curve is evaluated with a
//! periodic Catmull–Rom spline. The right side is the left shifted by half a cycle. The ankle
//! curve is not used: the body model has no feet.
//!
//! The model's trunk is rigid with the pelvis, so the pelvic obliquity and rotation (which a
//! real trunk partly cancels above the waist) are applied at half their clinical amplitude, and
//! only the pelvic tilt's oscillation about its mean is applied (a constant forward lean takes
//! the place of the mean anterior tilt). The pelvis is placed vertically so that the lower ankle
//! stays at [`ecpf_core::body::ANKLE_HEIGHT_FRACTION`] of stature above the ground, which gives the two bumps per
//! cycle of the vertical motion (highest at mid-stance, lowest in double support). Without feet
//! that compass gait dips ≈ 7 cm; walking lifts the dips smoothly (standing in for the heel rise
//! of terminal stance) to ≈ 5 cm peak to peak, the ±2.5 cm of normal gait, so the trailing ankle
//! is then slightly off the ground. In running the float phases follow a ballistic arc.
//!
//! # Speed dependence
//!
//! Excursions about the standing posture scale with `√(v / v_ref)` (capped at 1.3), where
//! `v_ref` is the speed the curves describe (1.35 m/s walking, 3.0 m/s running), so that stride
//! length grows as √v, and the limbs return to standing as the speed goes to zero. The gait phase
//! advances at the cadence of the current speed, so it freezes when the subject stands still.

use ecpf_core::{BodyModel, BodyState, Joint, PI, Real, dof};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};

/// Number of samples of a [`GaitCurve`]: 0 %, 2 %, …, 100 % of the cycle.
pub const CURVE_SAMPLES: usize = 51;

/// Gravity, m/s², for the float phase of running and the lean into turns.
const GRAVITY: Real = 9.81;

const DEG: Real = PI / 180.0;
const TAU: Real = 2.0 * PI;

/// One joint-angle curve over the gait cycle: 51 samples in degrees from 0 % (left heel strike)
/// to 100 % of the cycle, in 2 % steps (the last equals the first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitCurve {
    /// What the curve is, e.g. `"walk hip flexion"`.
    pub name: &'static str,
    /// The values, degrees.
    pub degrees: [Real; CURVE_SAMPLES],
}

impl GaitCurve {
    /// The curve at `phase` (in cycles; only the fractional part matters), degrees, by a
    /// periodic Catmull–Rom spline through the samples.
    pub fn at_deg(&self, phase: Real) -> Real {
        let n = CURVE_SAMPLES - 1;
        let p = phase.rem_euclid(1.0);
        let u = if p.is_finite() { p * n as Real } else { 0.0 };
        let i = (u.floor() as usize).min(n - 1);
        let t = u - i as Real;
        let s = &self.degrees;
        let p0 = s[(i + n - 1) % n];
        let p1 = s[i];
        let p2 = s[(i + 1) % n];
        let p3 = s[(i + 2) % n];
        0.5 * (2.0 * p1
            + (p2 - p0) * t
            + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t * t
            + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t * t * t)
    }

    /// Smallest sample, degrees.
    pub fn min_deg(&self) -> Real {
        self.degrees.iter().copied().fold(Real::INFINITY, Real::min)
    }

    /// Largest sample, degrees.
    pub fn max_deg(&self) -> Real {
        self.degrees
            .iter()
            .copied()
            .fold(Real::NEG_INFINITY, Real::max)
    }
}

/// Walking, hip flexion (thigh relative to the trunk), degrees. Winter (1991) / Kadaba et al.
/// (1990) natural-cadence means: ≈ +28° at heel strike, extending steadily through stance to a
/// peak extension of ≈ −10° at 52 % (just before toe-off at ≈ 60 %), then flexing through swing
/// to ≈ +30° at 86–88 % with a slight extension before the next heel strike. Range ≈ 40°.
pub const WALK_HIP_FLEX: GaitCurve = GaitCurve {
    name: "walk hip flexion",
    degrees: [
        28.0, 27.7, 27.4, 27.0, 26.1, 24.6, 22.8, 21.0, 19.2, 17.2, 15.1, 13.0, 11.0, //
        9.1, 7.3, 5.5, 3.7, 2.0, 0.3, -1.5, -3.1, -4.7, -6.0, -7.3, -8.6, -9.6, //
        -10.0, -9.6, -8.7, -7.5, -5.7, -3.0, 0.0, 3.5, 7.4, 11.0, 14.1, 17.0, 19.6, //
        22.0, 24.4, 26.9, 29.0, 30.3, 30.5, 30.3, 30.0, 29.6, 29.1, 28.5, 28.0,
    ],
};

/// Walking, knee flexion, degrees. Winter (1991) / Perry & Burnfield (2010): ≈ 5° at heel
/// strike, loading-response peak ≈ 18° at 14 %, near-full extension ≈ 5° at 40 %, ≈ 35–40° at
/// toe-off (≈ 60 %), swing peak ≈ 62° at 70 %, back to ≈ 5° by the next heel strike.
pub const WALK_KNEE_FLEX: GaitCurve = GaitCurve {
    name: "walk knee flexion",
    degrees: [
        5.0, 6.4, 9.4, 12.0, 14.0, 15.9, 17.4, 18.0, 17.6, 16.6, 15.5, 14.2, 12.5, //
        10.8, 9.2, 8.0, 7.1, 6.3, 5.6, 5.2, 5.0, 5.4, 6.5, 8.0, 10.3, 13.9, //
        18.0, 23.0, 29.0, 35.0, 41.0, 47.0, 52.0, 56.5, 60.3, 62.0, 61.7, 61.0, 59.2, //
        55.9, 52.0, 47.2, 41.2, 35.0, 28.6, 21.9, 16.0, 10.6, 7.0, 5.6, 5.0,
    ],
};

/// Walking, pelvic tilt about its mean, degrees, anterior positive. Kadaba et al. (1990): a
/// small double bump (≈ ±1.2°), posterior after each heel strike (≈ 12 %, 62 %), anterior in
/// terminal stance and terminal swing (≈ 45 %, 95 %). The mean anterior tilt (≈ 10°) is not
/// applied (the model's trunk is rigid with the pelvis).
pub const WALK_PELVIS_TILT: GaitCurve = GaitCurve {
    name: "walk pelvic tilt",
    degrees: [
        0.4, 0.1, -0.3, -0.6, -0.9, -1.1, -1.2, -1.2, -1.1, -0.9, -0.8, -0.6, -0.3, //
        -0.1, 0.0, 0.2, 0.3, 0.5, 0.7, 0.8, 1.0, 1.1, 1.2, 1.2, 1.1, 0.8, //
        0.4, 0.0, -0.4, -0.8, -1.1, -1.2, -1.2, -1.1, -0.9, -0.8, -0.6, -0.3, -0.1, //
        0.0, 0.2, 0.3, 0.5, 0.7, 0.8, 1.0, 1.1, 1.2, 1.2, 0.9, 0.4,
    ],
};

/// Walking, pelvic obliquity, degrees, left side up positive. Kadaba et al. (1990) / Perry &
/// Burnfield (2010): the pelvis rises ≈ 4° on the stance side in loading response (peak ≈ 14 %)
/// and drops on the swing side; antisymmetric over the two halves of the cycle.
pub const WALK_PELVIS_OBLIQUITY: GaitCurve = GaitCurve {
    name: "walk pelvic obliquity",
    degrees: [
        0.5, 0.9, 1.5, 2.2, 2.9, 3.4, 3.8, 4.0, 3.9, 3.8, 3.5, 3.2, 2.9, //
        2.6, 2.3, 2.0, 1.8, 1.5, 1.3, 1.1, 0.9, 0.6, 0.4, 0.1, -0.2, -0.5, //
        -0.9, -1.5, -2.2, -2.9, -3.4, -3.8, -4.0, -3.9, -3.8, -3.5, -3.2, -2.9, -2.6, //
        -2.3, -2.0, -1.8, -1.5, -1.3, -1.1, -0.9, -0.6, -0.4, -0.1, 0.2, 0.5,
    ],
};

/// Walking, pelvic rotation, degrees, left side forward positive. Kadaba et al. (1990): ≈ ±4°,
/// the side of the leading leg forward at its heel strike (0 % left, 50 % right).
pub const WALK_PELVIS_ROTATION: GaitCurve = GaitCurve {
    name: "walk pelvic rotation",
    degrees: [
        4.0, 4.0, 3.9, 3.9, 3.8, 3.6, 3.5, 3.3, 3.0, 2.6, 2.2, 1.7, 1.2, //
        0.8, 0.2, -0.4, -1.0, -1.6, -2.1, -2.5, -2.8, -3.2, -3.5, -3.8, -3.9, -4.0, //
        -4.0, -3.9, -3.9, -3.8, -3.6, -3.5, -3.3, -3.0, -2.6, -2.2, -1.7, -1.2, -0.8, //
        -0.2, 0.4, 1.0, 1.6, 2.1, 2.5, 2.8, 3.2, 3.5, 3.8, 3.9, 4.0,
    ],
};

/// Walking, left shoulder flexion, degrees. Murray et al. (1967), free speed: the arm swings
/// opposite to the ipsilateral leg, ≈ 18° extension at the ipsilateral heel strike to ≈ 12°
/// flexion near the contralateral heel strike (≈ 52 %); range ≈ 30°, mostly behind the trunk.
pub const WALK_SHOULDER_FLEX: GaitCurve = GaitCurve {
    name: "walk shoulder flexion",
    degrees: [
        -17.8, -18.0, -17.9, -17.5, -16.9, -16.2, -15.3, -14.4, -13.5, -12.3, -10.8, -9.1,
        -7.2, //
        -5.4, -3.6, -2.0, -0.4, 1.2, 2.8, 4.3, 5.8, 7.2, 8.5, 9.6, 10.7, 11.6, //
        12.0, 11.9, 11.5, 10.9, 10.2, 9.3, 8.4, 7.5, 6.3, 4.9, 3.2, 1.4, -0.4, //
        -2.2, -4.0, -5.9, -8.0, -10.1, -12.1, -13.8, -15.0, -15.9, -16.7, -17.4, -17.8,
    ],
};

/// Walking, left elbow flexion, degrees. Murray et al. (1967): ≈ 11° when the arm is back, ≈ 36°
/// at the end of the forward swing (≈ 54 %).
pub const WALK_ELBOW_FLEX: GaitCurve = GaitCurve {
    name: "walk elbow flexion",
    degrees: [
        11.1, 11.0, 11.1, 11.4, 11.8, 12.3, 13.0, 13.7, 14.5, 15.2, 16.0, 16.8, 17.8, //
        19.0, 20.2, 21.5, 22.8, 24.2, 25.5, 26.8, 28.0, 29.3, 30.8, 32.3, 33.7, 34.9, //
        35.7, 36.0, 35.8, 35.4, 34.7, 33.8, 32.9, 32.0, 30.9, 29.5, 27.9, 26.2, 24.5, //
        22.8, 21.3, 20.0, 18.8, 17.6, 16.4, 15.2, 14.1, 13.1, 12.2, 11.6, 11.1,
    ],
};

/// Running, hip flexion, degrees. Novacheck (1998), running: ≈ 35° at initial contact,
/// extending to ≈ −7° around toe-off (≈ 39–44 %), flexing through swing to ≈ 40° at ≈ 84 %.
pub const RUN_HIP_FLEX: GaitCurve = GaitCurve {
    name: "run hip flexion",
    degrees: [
        35.0, 34.1, 33.2, 32.3, 31.2, 30.0, 28.4, 26.3, 24.0, 21.4, 18.7, 15.9, 13.3, //
        10.7, 7.7, 4.5, 1.3, -1.6, -4.0, -5.6, -6.3, -6.7, -7.0, -6.8, -5.2, -2.7, //
        0.0, 3.0, 6.6, 10.5, 14.4, 18.0, 21.4, 24.8, 28.0, 30.8, 33.0, 34.8, 36.5, //
        38.1, 39.3, 40.2, 40.5, 40.4, 40.0, 39.5, 39.0, 38.3, 37.2, 36.1, 35.0,
    ],
};

/// Running, knee flexion, degrees. Novacheck (1998), running: ≈ 18° at initial contact, a
/// stance peak of ≈ 40° at ≈ 15 % (mid-stance), ≈ 19° at toe-off (≈ 39 %), a swing peak of
/// ≈ 95° at ≈ 68 %, extending to ≈ 18° before the next contact.
pub const RUN_KNEE_FLEX: GaitCurve = GaitCurve {
    name: "run knee flexion",
    degrees: [
        18.0, 19.1, 21.9, 25.7, 30.1, 34.3, 37.7, 39.7, 39.9, 38.8, 37.0, 34.6, 32.0, //
        29.3, 26.9, 25.0, 23.3, 21.5, 20.0, 19.1, 19.4, 22.1, 26.7, 32.6, 38.9, 45.0, //
        51.5, 59.1, 66.9, 74.2, 80.0, 85.1, 89.9, 93.6, 95.0, 94.7, 94.0, 93.0, 90.1, //
        84.4, 77.3, 70.0, 61.9, 52.3, 42.9, 35.0, 28.1, 22.1, 19.0, 18.3, 18.0,
    ],
};

/// Running, left shoulder flexion, degrees. After Hinrichs (1987): a larger swing than in
/// walking, ≈ 30° extension at the ipsilateral contact to ≈ 20° flexion at ≈ 54 %.
pub const RUN_SHOULDER_FLEX: GaitCurve = GaitCurve {
    name: "run shoulder flexion",
    degrees: [
        -29.8, -30.0, -29.8, -29.1, -28.0, -26.7, -25.1, -23.4, -21.7, -20.0, -18.1, -16.0,
        -13.5, //
        -10.9, -8.1, -5.4, -2.6, 0.0, 2.7, 5.8, 8.8, 11.8, 14.5, 16.6, 18.0, 19.0, //
        19.7, 20.0, 19.8, 19.1, 18.1, 16.8, 15.3, 13.6, 12.0, 10.1, 7.6, 4.7, 1.5, //
        -1.9, -5.4, -8.8, -12.0, -15.5, -19.5, -23.3, -26.3, -28.0, -28.8, -29.4, -29.8,
    ],
};

/// Running, left elbow flexion, degrees. After Hinrichs (1987): held bent, ≈ 80° with the arm
/// back to ≈ 100° at the end of the forward swing.
pub const RUN_ELBOW_FLEX: GaitCurve = GaitCurve {
    name: "run elbow flexion",
    degrees: [
        80.1, 80.0, 80.1, 80.3, 80.6, 81.0, 81.5, 82.1, 82.8, 83.5, 84.2, 84.9, 85.6, //
        86.4, 87.4, 88.6, 90.0, 91.4, 93.0, 94.5, 95.9, 97.2, 98.4, 99.2, 99.8, 100.0, //
        99.9, 99.6, 99.1, 98.6, 98.0, 97.4, 96.5, 95.6, 94.5, 93.4, 92.2, 91.1, 89.9, //
        88.9, 88.0, 87.1, 86.2, 85.2, 84.2, 83.3, 82.4, 81.6, 81.0, 80.4, 80.1,
    ],
};

/// Walking or running: which set of curves drives the limbs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Gait {
    /// Walking (Winter 1991, Kadaba et al. 1990, Murray et al. 1967).
    Walk,
    /// Running or jogging (Novacheck 1998, Hinrichs 1987), with two float phases per cycle.
    Run,
}

/// The curves of one gait, all in the left leg's cycle.
#[derive(Debug, Clone, Copy)]
pub struct GaitCurves {
    /// Hip flexion.
    pub hip_flex: &'static GaitCurve,
    /// Knee flexion.
    pub knee_flex: &'static GaitCurve,
    /// Left shoulder flexion.
    pub shoulder_flex: &'static GaitCurve,
    /// Left elbow flexion.
    pub elbow_flex: &'static GaitCurve,
    /// Pelvic tilt about its mean (anterior positive).
    pub pelvis_tilt: &'static GaitCurve,
    /// Pelvic obliquity (left side up positive).
    pub pelvis_obliquity: &'static GaitCurve,
    /// Pelvic rotation (left side forward positive).
    pub pelvis_rotation: &'static GaitCurve,
}

impl Gait {
    /// The curves of this gait. Running uses the walking pelvis curves (its pelvic motion is of
    /// similar size and the rigid trunk damps it anyway): a documented simplification.
    pub fn curves(self) -> GaitCurves {
        match self {
            Gait::Walk => GaitCurves {
                hip_flex: &WALK_HIP_FLEX,
                knee_flex: &WALK_KNEE_FLEX,
                shoulder_flex: &WALK_SHOULDER_FLEX,
                elbow_flex: &WALK_ELBOW_FLEX,
                pelvis_tilt: &WALK_PELVIS_TILT,
                pelvis_obliquity: &WALK_PELVIS_OBLIQUITY,
                pelvis_rotation: &WALK_PELVIS_ROTATION,
            },
            Gait::Run => GaitCurves {
                hip_flex: &RUN_HIP_FLEX,
                knee_flex: &RUN_KNEE_FLEX,
                shoulder_flex: &RUN_SHOULDER_FLEX,
                elbow_flex: &RUN_ELBOW_FLEX,
                pelvis_tilt: &WALK_PELVIS_TILT,
                pelvis_obliquity: &WALK_PELVIS_OBLIQUITY,
                pelvis_rotation: &WALK_PELVIS_ROTATION,
            },
        }
    }

    /// The speed the curves describe, m/s: 1.35 for walking, 3.0 for running.
    pub fn reference_speed_m_s(self) -> Real {
        match self {
            Gait::Walk => 1.35,
            Gait::Run => 3.0,
        }
    }

    /// Cadence at `speed_m_s`, steps per minute. Walking: 105 · √(v / 1.35) (Winter's natural
    /// cadence with the square-root law). Running: 140 + 10 · v (≈ 165 at 2.5 m/s, 180 at
    /// 4 m/s, after Cavanagh & Kram 1989), tapering to 0 below 1 m/s. Zero at zero speed.
    pub fn cadence_steps_per_min(self, speed_m_s: Real) -> Real {
        let v = speed_m_s.max(0.0);
        match self {
            Gait::Walk => 105.0 * (v / 1.35).sqrt(),
            Gait::Run => (140.0 + 10.0 * v) * v.min(1.0),
        }
    }

    /// Fraction of the cycle at which the foot leaves the ground (≈ 0.60 walking, 0.39 running).
    pub fn toe_off(self) -> Real {
        match self {
            Gait::Walk => 0.60,
            Gait::Run => 0.39,
        }
    }

    /// Forward lean of the trunk at the reference speed, degrees (≈ 3° walking, 8° running).
    fn trunk_lean_deg(self) -> Real {
        match self {
            Gait::Walk => 3.0,
            Gait::Run => 8.0,
        }
    }

    /// Lateral sway amplitude of the pelvis at the reference speed, m (≈ ±2 cm walking).
    fn sway_m(self) -> Real {
        match self {
            Gait::Walk => 0.02,
            Gait::Run => 0.012,
        }
    }

    /// Shoulder abduction that keeps the arms clear of the trunk, degrees.
    fn shoulder_abd_deg(self) -> Real {
        match self {
            Gait::Walk => 6.0,
            Gait::Run => 10.0,
        }
    }
}

/// A gait at one speed: the derived cadence and stride length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitParams {
    /// Walking or running.
    pub gait: Gait,
    /// Speed of progression, m/s.
    pub speed_m_s: Real,
    /// Steps per minute (two steps per stride).
    pub cadence_steps_per_min: Real,
    /// Distance per stride (one full cycle), m.
    pub stride_length_m: Real,
    /// Scale of the arm swing (1 = the published amplitude).
    pub arm_swing: Real,
}

impl GaitParams {
    /// The gait at `speed_m_s` with cadence from [`Gait::cadence_steps_per_min`] and the
    /// published arm swing.
    pub fn new(gait: Gait, speed_m_s: Real) -> Self {
        let cadence = gait.cadence_steps_per_min(speed_m_s);
        let stride = if cadence > 0.0 {
            speed_m_s * 120.0 / cadence
        } else {
            0.0
        };
        Self {
            gait,
            speed_m_s,
            cadence_steps_per_min: cadence,
            stride_length_m: stride,
            arm_swing: 1.0,
        }
    }

    /// Strides (full cycles) per second.
    pub fn stride_frequency_hz(&self) -> Real {
        self.cadence_steps_per_min / 120.0
    }
}

/// Scale of the excursions about the standing posture at `speed_m_s`: √(v / v_ref), at most 1.3.
pub fn excursion_scale(gait: Gait, speed_m_s: Real) -> Real {
    (speed_m_s.max(0.0) / gait.reference_speed_m_s())
        .sqrt()
        .min(1.3)
}

/// The built-in kinds of motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Motion {
    /// Walking round a circle at constant speed, as in the Brown sequence of the paper's §5.1.
    Walk,
    /// Jogging round a (slightly larger) circle.
    Jog,
    /// Walking straight, a sharp turn, straight again, repeatedly (a star-shaped path).
    Turn,
    /// Walking round a circle, stopping within ~0.5 s, standing ~1 s, walking on at another speed.
    StopGo,
}

impl Motion {
    /// The gait of this motion.
    pub fn gait(self) -> Gait {
        match self {
            Motion::Jog => Gait::Run,
            _ => Gait::Walk,
        }
    }
}

/// Everything that defines a generated motion. [`MotionParams::new`] gives each motion's
/// defaults; the `seed` varies the take (see [`generate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionParams {
    /// The kind of motion.
    pub motion: Motion,
    /// Frame rate, Hz.
    pub fps: Real,
    /// Number of frames.
    pub frames: usize,
    /// Cruise speed, m/s (for [`Motion::StopGo`], the speed before the stop); the seed varies it
    /// by up to ±5 %.
    pub speed_m_s: Real,
    /// Radius of the circle of [`Motion::Walk`], [`Motion::Jog`] and [`Motion::StopGo`], m.
    pub path_radius_m: Real,
    /// Centre of the path in the world (x, y), m.
    pub centre_xy_m: [Real; 2],
    /// [`Motion::Turn`]: heading change of each turn, degrees (its sign is drawn from the seed).
    pub turn_angle_deg: Real,
    /// [`Motion::Turn`]: duration of each turn, s.
    pub turn_duration_s: Real,
    /// [`Motion::Turn`]: straight walking before each turn, s.
    pub straight_s: Real,
    /// [`Motion::StopGo`]: time at which the deceleration starts, s.
    pub stop_at_s: Real,
    /// [`Motion::StopGo`]: duration of the deceleration to a standstill, s.
    pub stop_duration_s: Real,
    /// [`Motion::StopGo`]: time standing still, s.
    pub stand_s: Real,
    /// [`Motion::StopGo`]: duration of the acceleration to the new speed, s.
    pub restart_duration_s: Real,
    /// [`Motion::StopGo`]: speed after the stop as a multiple of the speed before. The seed
    /// picks either this factor (faster) or `2 − factor` (slower by the same fraction).
    pub speed_after_factor: Real,
    /// Varies the take: gait phase, speed (±5 %), start point and direction on the path, arm
    /// swing amplitude (±15 %), faster or slower after a stop.
    pub seed: u64,
}

impl MotionParams {
    /// The defaults of `motion` at 60 Hz: walk 480 frames at 1.3 m/s on a 1.25 m circle; jog
    /// 360 frames at 2.5 m/s on a 1.4 m circle; turn 360 frames at 1.2 m/s, 1.6 s straight then
    /// a 135° turn in 0.5 s; stop-go 420 frames at 1.15 m/s on a 1.25 m circle, stopping at
    /// 2.5 s within 0.5 s, standing 1 s, then 0.3 s to 1.4× (or 0.6×) the speed.
    pub fn new(motion: Motion) -> Self {
        let mut p = Self {
            motion,
            fps: 60.0,
            frames: 480,
            speed_m_s: 1.3,
            path_radius_m: 1.25,
            centre_xy_m: [0.0, 0.0],
            turn_angle_deg: 135.0,
            turn_duration_s: 0.5,
            straight_s: 1.6,
            stop_at_s: 2.5,
            stop_duration_s: 0.5,
            stand_s: 1.0,
            restart_duration_s: 0.3,
            speed_after_factor: 1.4,
            seed: 0,
        };
        match motion {
            Motion::Walk => {}
            Motion::Jog => {
                p.frames = 360;
                p.speed_m_s = 2.5;
                p.path_radius_m = 1.4;
            }
            Motion::Turn => {
                p.frames = 360;
                p.speed_m_s = 1.2;
            }
            Motion::StopGo => {
                p.frames = 420;
                p.speed_m_s = 1.15;
            }
        }
        p
    }

    /// The same parameters with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: Real, expected: &str| -> Result<()> {
            Err(Error::Argument {
                name,
                value: value.to_string(),
                expected: expected.to_string(),
            })
        };
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 10_000.0) {
            return bad("fps", self.fps, "a frame rate in (0, 10000] Hz");
        }
        if self.frames == 0 || self.frames > 10_000_000 {
            return Err(Error::Argument {
                name: "frames",
                value: self.frames.to_string(),
                expected: "1 to 10000000 frames".to_string(),
            });
        }
        if !(self.speed_m_s.is_finite() && (0.0..=12.0).contains(&self.speed_m_s)) {
            return bad("speed", self.speed_m_s, "a speed in [0, 12] m/s");
        }
        if !(self.path_radius_m.is_finite() && (0.3..=1000.0).contains(&self.path_radius_m)) {
            return bad(
                "path radius",
                self.path_radius_m,
                "a radius in [0.3, 1000] m",
            );
        }
        if !self.centre_xy_m.iter().all(|v| v.is_finite()) {
            return bad("path centre", self.centre_xy_m[0], "finite coordinates");
        }
        if !(self.turn_angle_deg.is_finite() && self.turn_angle_deg.abs() <= 360.0) {
            return bad(
                "turn angle",
                self.turn_angle_deg,
                "an angle in [-360, 360] degrees",
            );
        }
        for (name, v) in [
            ("turn duration", self.turn_duration_s),
            ("stop duration", self.stop_duration_s),
            ("restart duration", self.restart_duration_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return bad(name, v, "a duration in (0, 1000] s");
            }
        }
        for (name, v) in [
            ("straight time", self.straight_s),
            ("stop time", self.stop_at_s),
            ("stand time", self.stand_s),
        ] {
            if !(v.is_finite() && (0.0..=1.0e6).contains(&v)) {
                return bad(name, v, "a time in [0, 1e6] s");
            }
        }
        if !(self.speed_after_factor.is_finite() && (0.0..=2.0).contains(&self.speed_after_factor))
        {
            return bad(
                "speed after factor",
                self.speed_after_factor,
                "a factor in [0, 2]",
            );
        }
        Ok(())
    }
}

/// Where the path follower is at one frame (before the gait's sway is added).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Time since the first frame, s.
    pub time_s: Real,
    /// Position on the path (x, y), m.
    pub position_xy_m: [Real; 2],
    /// Heading, rad, as the root yaw: 0 faces +y, positive turns left.
    pub yaw_rad: Real,
    /// Speed of progression, m/s.
    pub speed_m_s: Real,
    /// Rate of turn, rad/s (positive turns left).
    pub yaw_rate_rad_s: Real,
    /// Gait phase of the left leg, cycles (continuous; the fractional part is the phase).
    pub phase: Real,
}

/// A generated motion: one body state per frame and the path it follows.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// The body states, within the model's joint limits.
    pub states: Vec<BodyState>,
    /// The path follower's samples, one per frame.
    pub path: Vec<PathSample>,
    /// The gait at the cruise speed (speed after the seed's variation).
    pub gait: GaitParams,
    /// For [`Motion::StopGo`], the speed after the stop, m/s; otherwise the cruise speed.
    pub speed_after_m_s: Real,
    /// Frame rate, Hz.
    pub fps: Real,
}

/// SplitMix64: mixes a seed with a tag into a well-spread stream seed.
pub(crate) fn mix_seed(seed: u64, tag: u64) -> u64 {
    let mut z = seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Raised-cosine ramp from 0 (at `x ≤ 0`) to 1 (at `x ≥ 1`).
fn smooth_ramp(x: Real) -> Real {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        0.5 * (1.0 - (PI * x).cos())
    }
}

/// The seed's variations of a take.
struct Variation {
    phase0: Real,
    speed_factor: Real,
    start_angle: Real,
    direction: Real,
    arm_swing: Real,
    faster_after_stop: bool,
}

impl Variation {
    fn from_seed(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, 0x6761_6974)); // "gait"
        Self {
            phase0: rng.random::<Real>(),
            speed_factor: 1.0 + 0.05 * (2.0 * rng.random::<Real>() - 1.0),
            start_angle: rng.random::<Real>() * TAU,
            direction: if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            arm_swing: 0.85 + 0.3 * rng.random::<Real>(),
            faster_after_stop: rng.random_bool(0.5),
        }
    }
}

/// Speed (m/s) and rate of turn (rad/s) of the path at time `t`.
fn profile(p: &MotionParams, var: &Variation, v0: Real, v_after: Real, t: Real) -> (Real, Real) {
    match p.motion {
        Motion::Walk | Motion::Jog => (v0, var.direction * v0 / p.path_radius_m),
        Motion::StopGo => {
            let t_stop = p.stop_at_s;
            let t_stand = t_stop + p.stop_duration_s;
            let t_go = t_stand + p.stand_s;
            let v = if t < t_stand {
                v0 * (1.0 - smooth_ramp((t - t_stop) / p.stop_duration_s))
            } else if t < t_go {
                0.0
            } else {
                v_after * smooth_ramp((t - t_go) / p.restart_duration_s)
            };
            (v, var.direction * v / p.path_radius_m)
        }
        Motion::Turn => {
            let period = p.straight_s + p.turn_duration_s;
            let k = ((t - p.straight_s) / period).floor().max(0.0);
            let start = p.straight_s + k * period;
            let tau = t - start;
            let omega = if (0.0..p.turn_duration_s).contains(&tau) {
                let total = var.direction * p.turn_angle_deg * DEG;
                total / p.turn_duration_s * (1.0 - (TAU * tau / p.turn_duration_s).cos())
            } else {
                0.0
            };
            (v0, omega)
        }
    }
}

/// The limb angles of a gait at one phase and excursion scale, rad, plus the pelvic sway (m).
struct GaitPose {
    hip: [Real; 2],
    knee: [Real; 2],
    shoulder: [Real; 2],
    elbow: [Real; 2],
    tilt: Real,
    obliquity: Real,
    rotation: Real,
    lean: Real,
    sway_m: Real,
}

/// Standing posture: hip 0°, knee 2°, shoulder 0°, elbow 8°.
const STAND_KNEE_DEG: Real = 2.0;
const STAND_ELBOW_DEG: Real = 8.0;
/// Clinical pelvic obliquity and rotation applied at this fraction (rigid trunk).
const PELVIS_FRONTAL_TRANSVERSE_SCALE: Real = 0.5;

fn gait_pose(gait: Gait, phase: Real, scale: Real, arm_swing: Real) -> GaitPose {
    let c = gait.curves();
    let sides = [phase, phase + 0.5];
    let blend = |curve: &GaitCurve, stand: Real, ph: Real, extra: Real| {
        (stand + scale * extra * (curve.at_deg(ph) - stand)) * DEG
    };
    GaitPose {
        hip: sides.map(|ph| blend(c.hip_flex, 0.0, ph, 1.0)),
        knee: sides.map(|ph| blend(c.knee_flex, STAND_KNEE_DEG, ph, 1.0)),
        shoulder: sides.map(|ph| blend(c.shoulder_flex, 0.0, ph, arm_swing)),
        elbow: sides.map(|ph| blend(c.elbow_flex, STAND_ELBOW_DEG, ph, 1.0)),
        tilt: scale * c.pelvis_tilt.at_deg(phase) * DEG,
        obliquity: PELVIS_FRONTAL_TRANSVERSE_SCALE * scale * c.pelvis_obliquity.at_deg(phase) * DEG,
        rotation: PELVIS_FRONTAL_TRANSVERSE_SCALE * scale * c.pelvis_rotation.at_deg(phase) * DEG,
        lean: scale * gait.trunk_lean_deg() * DEG,
        // Towards the stance leg: the left (−x) at left mid-stance (≈ 30 %).
        sway_m: -gait.sway_m() * scale * (TAU * (phase - 0.05)).sin(),
    }
}

/// Generates the motion of `params` for `model`'s body. Every state is within the model's joint
/// limits; the lower ankle stays at [`ecpf_core::body::ANKLE_HEIGHT_FRACTION`] of stature above the ground
/// (except in running's float phases and walking's heel rise, when it is higher; never lower).
///
/// The seed varies the gait phase at the first frame, the speed (±5 %), where on the path the
/// subject starts and which way round it goes (or which way it turns), the arm swing (±15 %)
/// and, for stop-go, whether the subject walks on faster or slower. The same parameters give the
/// same trajectory. Invalid parameters are an [`Error::Argument`].
pub fn generate(params: &MotionParams, model: &BodyModel) -> Result<Trajectory> {
    params.validate()?;
    let var = Variation::from_seed(params.seed);
    let gait_kind = params.motion.gait();
    let v0 = params.speed_m_s * var.speed_factor;
    let v_after = if var.faster_after_stop {
        v0 * params.speed_after_factor
    } else {
        v0 * (2.0 - params.speed_after_factor)
    };
    let mut gait = GaitParams::new(gait_kind, v0);
    gait.arm_swing = var.arm_swing;
    let dt = 1.0 / params.fps;
    let n = params.frames;

    // Path follower: exact arcs between frames (constant speed and turn rate per step, taken
    // at the step's midpoint), so a constant-curvature path is an exact circle.
    let (mut x, mut y, mut yaw) = match params.motion {
        Motion::Turn => (0.0, 0.0, var.start_angle),
        _ => {
            let a = var.start_angle;
            let r = params.path_radius_m;
            let yaw = if var.direction > 0.0 { a } else { a + PI };
            (r * a.cos(), r * a.sin(), yaw)
        }
    };
    let mut phase = var.phase0;
    let mut path = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as Real * dt;
        let (v, omega) = profile(params, &var, v0, v_after, t);
        path.push(PathSample {
            time_s: t,
            position_xy_m: [x, y],
            yaw_rad: yaw,
            speed_m_s: v,
            yaw_rate_rad_s: omega,
            phase,
        });
        let (vm, om) = profile(params, &var, v0, v_after, t + 0.5 * dt);
        let ds = vm * dt;
        let dyaw = om * dt;
        let half = 0.5 * dyaw;
        let chord = if half.abs() < 1e-9 {
            ds
        } else {
            ds * half.sin() / half
        };
        let mid = yaw + half;
        x += -mid.sin() * chord;
        y += mid.cos() * chord;
        yaw += dyaw;
        phase += gait_kind.cadence_steps_per_min(vm) / 120.0 * dt;
    }
    // Place the path: circles are centred by construction; the turn's star is centred by its
    // bounding box.
    let offset = match params.motion {
        Motion::Turn => {
            let (mut x0, mut y0, mut x1, mut y1) = (
                Real::INFINITY,
                Real::INFINITY,
                Real::NEG_INFINITY,
                Real::NEG_INFINITY,
            );
            for s in &path {
                x0 = x0.min(s.position_xy_m[0]);
                x1 = x1.max(s.position_xy_m[0]);
                y0 = y0.min(s.position_xy_m[1]);
                y1 = y1.max(s.position_xy_m[1]);
            }
            [
                params.centre_xy_m[0] - 0.5 * (x0 + x1),
                params.centre_xy_m[1] - 0.5 * (y0 + y1),
            ]
        }
        _ => params.centre_xy_m,
    };
    for s in &mut path {
        s.position_xy_m[0] += offset[0];
        s.position_xy_m[1] += offset[1];
    }

    let shape = model.shape();
    let l = &shape.lengths_m;
    let leg = l.thigh + l.calf;
    let ankle_height = shape.ankle_height_m();

    let mut states = Vec::with_capacity(n);
    let mut contact_z = Vec::with_capacity(n);
    for s in &path {
        let scale = excursion_scale(gait_kind, s.speed_m_s);
        let g = gait_pose(gait_kind, s.phase, scale, var.arm_swing);
        let mut st = BodyState::zeros();
        let right = [s.yaw_rad.cos(), s.yaw_rad.sin()];
        st[dof::ROOT_X] = s.position_xy_m[0] + right[0] * g.sway_m;
        st[dof::ROOT_Y] = s.position_xy_m[1] + right[1] * g.sway_m;
        st[dof::ROOT_YAW] = s.yaw_rad - g.rotation;
        st[dof::ROOT_PITCH] = -(g.lean + g.tilt);
        // Lean into the turn (centripetal acceleration v·ω), at most 20°.
        let turn_lean = -(s.speed_m_s * s.yaw_rate_rad_s / GRAVITY)
            .atan()
            .clamp(-20.0 * DEG, 20.0 * DEG);
        st[dof::ROOT_ROLL] = g.obliquity + turn_lean;
        // Keep the head level and looking along the path, glancing into turns.
        st[dof::NECK_FLEX] = -0.7 * (g.lean + g.tilt);
        st[dof::NECK_LATERAL] = -0.6 * st[dof::ROOT_ROLL];
        st[dof::NECK_TWIST] = g.rotation + (0.25 * s.yaw_rate_rad_s).clamp(-0.5, 0.5);
        let abd = gait_kind.shoulder_abd_deg() * DEG;
        st[dof::L_SHOULDER_FLEX] = g.shoulder[0];
        st[dof::R_SHOULDER_FLEX] = g.shoulder[1];
        st[dof::L_SHOULDER_ABD] = abd;
        st[dof::R_SHOULDER_ABD] = abd;
        st[dof::L_ELBOW_FLEX] = g.elbow[0];
        st[dof::R_ELBOW_FLEX] = g.elbow[1];
        st[dof::L_HIP_FLEX] = g.hip[0];
        st[dof::R_HIP_FLEX] = g.hip[1];
        st[dof::L_KNEE_FLEX] = g.knee[0];
        st[dof::R_KNEE_FLEX] = g.knee[1];
        // The hips mirror the pelvic obliquity and the sway so that the legs stay under the
        // body (this is most of the clinical hip ab/adduction curve).
        let sway_angle = (g.sway_m / leg).clamp(-0.2, 0.2);
        st[dof::L_HIP_ABD] = -g.obliquity + sway_angle;
        st[dof::R_HIP_ABD] = g.obliquity - sway_angle;
        model.clamp(&mut st);
        let fk = model.forward_kinematics(&st);
        let lowest = fk.joint(Joint::LAnkle).z.min(fk.joint(Joint::RAnkle).z);
        contact_z.push(ankle_height - lowest);
        states.push(st);
    }

    let mut root_z = contact_z.clone();
    if gait_kind == Gait::Walk {
        root_z = heel_rise(&contact_z, params.fps);
    }
    // Running: ballistic float phases between the stance phases.
    if gait_kind == Gait::Run {
        let toe_off = gait_kind.toe_off();
        let flying = |s: &PathSample| {
            let l = s.phase.rem_euclid(1.0);
            let r = (s.phase + 0.5).rem_euclid(1.0);
            s.speed_m_s > 0.5 && l >= toe_off && r >= toe_off
        };
        let mut k = 0;
        while k < n {
            if !flying(&path[k]) {
                k += 1;
                continue;
            }
            let start = k;
            while k < n && flying(&path[k]) {
                k += 1;
            }
            // Frames start..k are in the air; start − 1 and k are the contacts around them.
            if start == 0 || k >= n {
                continue;
            }
            let za = contact_z[start - 1];
            let zb = contact_z[k];
            let span = (k - start + 1) as Real * dt;
            for (j, z) in root_z.iter_mut().enumerate().take(k).skip(start) {
                let tau = (j + 1 - start) as Real * dt;
                let w = tau / span;
                let arc = za + (zb - za) * w + 0.5 * GRAVITY * tau * (span - tau);
                *z = arc.max(contact_z[j]);
            }
        }
    }
    for (st, z) in states.iter_mut().zip(&root_z) {
        st[dof::ROOT_Z] = *z;
    }
    Ok(Trajectory {
        states,
        path,
        gait,
        speed_after_m_s: if params.motion == Motion::StopGo {
            v_after
        } else {
            v0
        },
        fps: params.fps,
    })
}

/// Largest dip of the walking pelvis below its mid-stance height, m (the soft limit of
/// [`heel_rise`]): ≈ 5 cm peak to peak, i.e. about ±2.5 cm.
const WALK_DIP_M: Real = 0.055;

/// Walking without feet: with the lower ankle pinned at ankle height, the pelvis dips ≈ 7 cm in
/// double support (the compass gait), where a real one dips ≈ 5 cm because the trailing heel
/// rises and the foot rolls over the toes. This lifts the dips smoothly: with `d` the depth below
/// the local mid-stance height (a moving maximum over ±0.35 s, smoothed over ±0.2 s), the pelvis
/// is placed `WALK_DIP_M · tanh(d / WALK_DIP_M)` below it, never lower than `contact_z`, so the
/// lower ankle is at or above ankle height.
fn heel_rise(contact_z: &[Real], fps: Real) -> Vec<Real> {
    let n = contact_z.len();
    let w_max = (0.35 * fps).round() as usize;
    let w_avg = (0.2 * fps).round() as usize;
    let peak: Vec<Real> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(w_max), (i + w_max + 1).min(n));
            contact_z[a..b]
                .iter()
                .copied()
                .fold(Real::NEG_INFINITY, Real::max)
        })
        .collect();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(w_avg), (i + w_avg + 1).min(n));
            let reference = (peak[a..b].iter().sum::<Real>() / (b - a) as Real).max(contact_z[i]);
            let d = reference - contact_z[i];
            (reference - WALK_DIP_M * (d / WALK_DIP_M).tanh()).max(contact_z[i])
        })
        .collect()
}

/// The body states of [`generate`] alone.
pub fn trajectory(params: &MotionParams, model: &BodyModel) -> Result<Vec<BodyState>> {
    generate(params, model).map(|t| t.states)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_periodic_and_interpolate_their_samples() {
        for gait in [Gait::Walk, Gait::Run] {
            let c = gait.curves();
            for curve in [
                c.hip_flex,
                c.knee_flex,
                c.shoulder_flex,
                c.elbow_flex,
                c.pelvis_tilt,
                c.pelvis_obliquity,
                c.pelvis_rotation,
            ] {
                let d = &curve.degrees;
                assert!((d[0] - d[CURVE_SAMPLES - 1]).abs() < 0.5, "{}", curve.name);
                for (k, v) in d.iter().enumerate() {
                    let at = curve.at_deg(k as Real / 50.0);
                    assert!((at - v).abs() < 0.45, "{} at {k}: {at} vs {v}", curve.name);
                }
            }
        }
    }

    #[test]
    fn cadence_and_stride_are_plausible() {
        let walk = GaitParams::new(Gait::Walk, 1.35);
        assert!((walk.cadence_steps_per_min - 105.0).abs() < 1e-9);
        assert!((1.4..1.7).contains(&walk.stride_length_m));
        let run = GaitParams::new(Gait::Run, 3.0);
        assert!((160.0..180.0).contains(&run.cadence_steps_per_min));
        assert_eq!(GaitParams::new(Gait::Walk, 0.0).stride_length_m, 0.0);
    }
}
