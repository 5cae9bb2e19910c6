//! The normative joint-angle curves over the gait cycle (walking after Winter and Kadaba, arms after
//! Murray, running after Novacheck and Hinrichs), the gaits they make, and how their excursions
//! scale with speed.

use ecpf_core::{PI, Real};

/// Number of samples of a [`GaitCurve`]: 0 %, 2 %, …, 100 % of the cycle.
pub const CURVE_SAMPLES: usize = 51;

/// Gravity, m/s², for the float phase of running and the lean into turns.
pub(super) const GRAVITY: Real = 9.81;

pub(super) const DEG: Real = PI / 180.0;
pub(super) const TAU: Real = 2.0 * PI;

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
    pub(super) fn trunk_lean_deg(self) -> Real {
        match self {
            Gait::Walk => 3.0,
            Gait::Run => 8.0,
        }
    }

    /// Lateral sway amplitude of the pelvis at the reference speed, m (≈ ±2 cm walking).
    pub(super) fn sway_m(self) -> Real {
        match self {
            Gait::Walk => 0.02,
            Gait::Run => 0.012,
        }
    }

    /// Shoulder abduction that keeps the arms clear of the trunk, degrees.
    pub(super) fn shoulder_abd_deg(self) -> Real {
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
