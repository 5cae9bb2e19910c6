//! The built-in motions ([`Motion`]): a path on the floor (circle, star of sharp turns,
//! stop-and-go) followed at a speed profile, with the gait of [`super::curves`] on top, as
//! [`BodyState`]s of the 25-DOF body.

use ecpf_core::{BodyModel, BodyState, Joint, PI, Real, dof};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::curves::{DEG, GRAVITY, Gait, GaitCurve, GaitParams, TAU, excursion_scale};
use crate::error::{Error, Result};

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
pub(super) fn smooth_ramp(x: Real) -> Real {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        0.5 * (1.0 - (PI * x).cos())
    }
}

/// The seed's variations of a take.
pub(super) struct Variation {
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
pub(super) fn profile(
    p: &MotionParams,
    var: &Variation,
    v0: Real,
    v_after: Real,
    t: Real,
) -> (Real, Real) {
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
pub(super) struct GaitPose {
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
pub(super) const STAND_KNEE_DEG: Real = 2.0;
pub(super) const STAND_ELBOW_DEG: Real = 8.0;
/// Clinical pelvic obliquity and rotation applied at this fraction (rigid trunk).
pub(super) const PELVIS_FRONTAL_TRANSVERSE_SCALE: Real = 0.5;

pub(super) fn gait_pose(gait: Gait, phase: Real, scale: Real, arm_swing: Real) -> GaitPose {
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
pub(super) const WALK_DIP_M: Real = 0.055;

/// Walking without feet: with the lower ankle pinned at ankle height, the pelvis dips ≈ 7 cm in
/// double support (the compass gait), where a real one dips ≈ 5 cm because the trailing heel
/// rises and the foot rolls over the toes. This lifts the dips smoothly: with `d` the depth below
/// the local mid-stance height (a moving maximum over ±0.35 s, smoothed over ±0.2 s), the pelvis
/// is placed `WALK_DIP_M · tanh(d / WALK_DIP_M)` below it, never lower than `contact_z`, so the
/// lower ankle is at or above ankle height.
pub(super) fn heel_rise(contact_z: &[Real], fps: Real) -> Vec<Real> {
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
    use crate::gait::CURVE_SAMPLES;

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
