//! Realistic walking and running for the built-in synthetic takes: joint-angle curves over the
//! gait cycle from published normative gait data, a speed-dependent gait, and a path follower
//! (circle, sharp turns, stop-and-go) that turns them into [`BodyState`](ecpf_core::BodyState)s of the 25-DOF body.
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

mod curves;
mod motion;

pub use curves::{
    CURVE_SAMPLES, Gait, GaitCurve, GaitCurves, GaitParams, RUN_ELBOW_FLEX, RUN_HIP_FLEX,
    RUN_KNEE_FLEX, RUN_SHOULDER_FLEX, WALK_ELBOW_FLEX, WALK_HIP_FLEX, WALK_KNEE_FLEX,
    WALK_PELVIS_OBLIQUITY, WALK_PELVIS_ROTATION, WALK_PELVIS_TILT, WALK_SHOULDER_FLEX,
    excursion_scale,
};
pub(crate) use motion::mix_seed;
pub use motion::{Motion, MotionParams, PathSample, Trajectory, generate, trajectory};
