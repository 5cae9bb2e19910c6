//! The gait generator: published curves, joint limits, ground contact, paths and profiles.

use ecpf::gait::{
    self, Gait, GaitParams, Motion, MotionParams, Trajectory, WALK_HIP_FLEX, WALK_KNEE_FLEX,
};
use ecpf_core::{BodyModel, BodyState, Joint, PI, Real, dof, wrap_angle};

const MOTIONS: [Motion; 4] = [Motion::Walk, Motion::Jog, Motion::Turn, Motion::StopGo];

fn make(motion: Motion, seed: u64) -> (MotionParams, Trajectory, BodyModel) {
    let model = BodyModel::default();
    let params = MotionParams::new(motion).with_seed(seed);
    let t = gait::generate(&params, &model).unwrap();
    assert_eq!(t.states.len(), params.frames);
    assert_eq!(t.path.len(), params.frames);
    (params, t, model)
}

fn deg(series: impl Iterator<Item = Real>) -> Vec<Real> {
    series.map(|v| v.to_degrees()).collect()
}

/// Frames per gait cycle at the cruise speed.
fn cycle_frames(t: &Trajectory) -> Real {
    t.fps / t.gait.stride_frequency_hz()
}

#[test]
fn curves_have_the_published_landmarks() {
    let hip_range = WALK_HIP_FLEX.max_deg() - WALK_HIP_FLEX.min_deg();
    assert!((35.0..=45.0).contains(&hip_range), "{hip_range}");
    assert!((25.0..=32.0).contains(&WALK_HIP_FLEX.at_deg(0.0)));
    assert!((-12.0..=-8.0).contains(&WALK_HIP_FLEX.at_deg(0.52)));
    assert!((3.0..=7.0).contains(&WALK_KNEE_FLEX.at_deg(0.0)));
    assert!((15.0..=21.0).contains(&WALK_KNEE_FLEX.at_deg(0.14)));
    assert!((58.0..=66.0).contains(&WALK_KNEE_FLEX.at_deg(0.70)));
    let run = Gait::Run.curves();
    assert!((88.0..=100.0).contains(&run.knee_flex.max_deg()));
    assert!((37.0..=45.0).contains(&run.hip_flex.max_deg()));
    let w = GaitParams::new(Gait::Walk, 1.3);
    assert!((95.0..=115.0).contains(&w.cadence_steps_per_min), "{w:?}");
    assert!((1.3..=1.7).contains(&w.stride_length_m), "{w:?}");
    let r = GaitParams::new(Gait::Run, 2.7);
    assert!((155.0..=185.0).contains(&r.cadence_steps_per_min), "{r:?}");
}

#[test]
fn every_state_is_within_the_joint_limits() {
    for motion in MOTIONS {
        for seed in [0, 1, 7] {
            let (_, t, model) = make(motion, seed);
            for (k, s) in t.states.iter().enumerate() {
                assert!(model.is_valid(s), "{motion:?} seed {seed} frame {k}: {s:?}");
            }
        }
    }
}

#[test]
fn same_seed_same_motion_other_seed_other_motion() {
    let (_, a, _) = make(Motion::Walk, 3);
    let (_, b, _) = make(Motion::Walk, 3);
    let (_, c, _) = make(Motion::Walk, 4);
    assert_eq!(a.states, b.states);
    assert_ne!(a.states, c.states);
    let diff: Real = a.states[0]
        .iter()
        .zip(c.states[0].iter())
        .map(|(x, y)| (x - y).abs())
        .sum();
    assert!(
        diff > 0.1,
        "seeds should give visibly different takes: {diff}"
    );
}

#[test]
fn walking_hip_and_knee_match_the_clinical_ranges() {
    for seed in [0, 1, 2] {
        let (_, t, _) = make(Motion::Walk, seed);
        let n = cycle_frames(&t).ceil() as usize;
        let hip = deg(t.states[..n].iter().map(|s| s[dof::L_HIP_FLEX]));
        let knee = deg(t.states[..n].iter().map(|s| s[dof::R_KNEE_FLEX]));
        let range = hip.iter().cloned().fold(Real::MIN, Real::max)
            - hip.iter().cloned().fold(Real::MAX, Real::min);
        let knee_peak = knee.iter().cloned().fold(Real::MIN, Real::max);
        assert!(
            (35.0..=45.0).contains(&range),
            "seed {seed}: hip range {range}"
        );
        assert!(
            (55.0..=70.0).contains(&knee_peak),
            "seed {seed}: knee peak {knee_peak}"
        );
    }
}

#[test]
fn jogging_has_large_knee_flexion_and_float_phases() {
    let (_, t, model) = make(Motion::Jog, 1);
    let knee_peak = deg(t.states.iter().map(|s| s[dof::L_KNEE_FLEX]))
        .into_iter()
        .fold(Real::MIN, Real::max);
    assert!((85.0..=100.0).contains(&knee_peak), "{knee_peak}");
    let lowest: Vec<Real> = t
        .states
        .iter()
        .map(|s| {
            let fk = model.forward_kinematics(s);
            fk.joint(Joint::LAnkle).z.min(fk.joint(Joint::RAnkle).z)
        })
        .collect();
    let contact = lowest.iter().cloned().fold(Real::MAX, Real::min);
    let airborne = lowest.iter().filter(|&&z| z > contact + 0.01).count();
    let frac = airborne as Real / lowest.len() as Real;
    assert!((0.05..=0.4).contains(&frac), "float fraction {frac}");
}

#[test]
fn left_and_right_are_half_a_cycle_apart() {
    for motion in [Motion::Walk, Motion::Jog] {
        let (_, t, _) = make(motion, 2);
        let period = cycle_frames(&t);
        let l: Vec<Real> = t.states.iter().map(|s| s[dof::L_HIP_FLEX]).collect();
        let r: Vec<Real> = t.states.iter().map(|s| s[dof::R_HIP_FLEX]).collect();
        // The lag (in frames) at which the right hip best repeats the left one.
        let max_lag = period.ceil() as usize;
        let n = l.len() - max_lag;
        let best = (1..max_lag)
            .min_by(|&a, &b| {
                let err = |lag: usize| (0..n).map(|i| (r[i] - l[i + lag]).powi(2)).sum::<Real>();
                err(a).total_cmp(&err(b))
            })
            .unwrap();
        assert!(
            (best as Real - 0.5 * period).abs() <= 1.5,
            "{motion:?}: lag {best} frames, half cycle {:.1}",
            0.5 * period
        );
    }
}

#[test]
fn feet_never_go_below_the_ground() {
    for motion in MOTIONS {
        for seed in [0, 5] {
            let (_, t, model) = make(motion, seed);
            let mut lowest = Real::MAX;
            for s in &t.states {
                let fk = model.forward_kinematics(s);
                for j in [Joint::LAnkle, Joint::RAnkle] {
                    lowest = lowest.min(fk.joint(j).z);
                }
            }
            assert!(lowest >= 0.0, "{motion:?}: ankle at {lowest}");
            // The lower ankle touches down at the ankle height (≈ 6–7 cm).
            assert!(
                (0.05..0.08).contains(&lowest),
                "{motion:?}: lowest ankle {lowest}"
            );
        }
    }
}

#[test]
fn walking_pelvis_bobs_twice_per_cycle() {
    let (_, t, _) = make(Motion::Walk, 1);
    let n = (2.0 * cycle_frames(&t)) as usize;
    let z: Vec<Real> = t.states[..n].iter().map(|s| s[dof::ROOT_Z]).collect();
    let amp =
        z.iter().cloned().fold(Real::MIN, Real::max) - z.iter().cloned().fold(Real::MAX, Real::min);
    assert!((0.035..=0.06).contains(&amp), "vertical excursion {amp}");
    // Count local maxima of a lightly smoothed series: two per cycle.
    let smooth: Vec<Real> = (2..n - 2)
        .map(|i| z[i - 2..=i + 2].iter().sum::<Real>() / 5.0)
        .collect();
    let peaks = (1..smooth.len() - 1)
        .filter(|&i| smooth[i] > smooth[i - 1] && smooth[i] >= smooth[i + 1])
        .count();
    assert!((3..=5).contains(&peaks), "{peaks} maxima in two cycles");
}

#[test]
fn speed_along_the_path_matches_the_parameter() {
    for motion in [Motion::Walk, Motion::Jog, Motion::Turn] {
        for seed in [0, 3] {
            let (params, t, _) = make(motion, seed);
            let v = t.gait.speed_m_s;
            assert!(
                (v / params.speed_m_s - 1.0).abs() <= 0.05 + 1e-12,
                "{motion:?}: {v}"
            );
            let dist: Real = t
                .states
                .windows(2)
                .map(|w| {
                    (w[1][dof::ROOT_X] - w[0][dof::ROOT_X])
                        .hypot(w[1][dof::ROOT_Y] - w[0][dof::ROOT_Y])
                })
                .sum();
            let measured = dist * t.fps / (t.states.len() - 1) as Real;
            assert!(
                (measured / v - 1.0).abs() < 0.05,
                "{motion:?} seed {seed}: {measured} m/s vs {v} m/s"
            );
            assert!((measured / params.speed_m_s - 1.0).abs() < 0.1);
        }
    }
}

/// Kåsa's algebraic circle fit: (centre x, centre y, radius).
fn fit_circle(points: &[(Real, Real)]) -> (Real, Real, Real) {
    let n = points.len() as Real;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (mut suu, mut svv, mut suv, mut suuu, mut svvv, mut suvv, mut svuu) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for &(x, y) in points {
        let (u, v) = (x - mx, y - my);
        suu += u * u;
        svv += v * v;
        suv += u * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let (b1, b2) = (0.5 * (suuu + suvv), 0.5 * (svvv + svuu));
    let det = suu * svv - suv * suv;
    let uc = (b1 * svv - b2 * suv) / det;
    let vc = (suu * b2 - suv * b1) / det;
    let r = (uc * uc + vc * vc + (suu + svv) / n).sqrt();
    (mx + uc, my + vc, r)
}

#[test]
fn the_walk_is_a_circle_of_the_given_radius() {
    for (motion, seed) in [(Motion::Walk, 0), (Motion::Walk, 9), (Motion::Jog, 2)] {
        let (params, t, _) = make(motion, seed);
        let pts: Vec<(Real, Real)> = t
            .states
            .iter()
            .map(|s| (s[dof::ROOT_X], s[dof::ROOT_Y]))
            .collect();
        let (cx, cy, r) = fit_circle(&pts);
        assert!(
            (r / params.path_radius_m - 1.0).abs() < 0.02,
            "{motion:?}: radius {r} vs {}",
            params.path_radius_m
        );
        assert!(cx.hypot(cy) < 0.03, "{motion:?}: centre ({cx}, {cy})");
        // The path samples themselves lie on the circle exactly.
        for s in &t.path {
            let d = s.position_xy_m[0].hypot(s.position_xy_m[1]);
            assert!((d - params.path_radius_m).abs() < 1e-6);
        }
        // The root faces along the tangent (within the pelvic rotation).
        for (s, p) in t.states.iter().zip(&t.path) {
            let [x, y] = p.position_xy_m;
            let tangent = if p.yaw_rate_rad_s > 0.0 {
                (-y, x)
            } else {
                (y, -x)
            };
            let yaw_tangent = (-tangent.0).atan2(tangent.1);
            assert!(wrap_angle(s[dof::ROOT_YAW] - yaw_tangent).abs() < 4.0_f64.to_radians());
        }
    }
}

fn root_speeds(t: &Trajectory) -> Vec<Real> {
    t.states
        .windows(2)
        .map(|w| {
            (w[1][dof::ROOT_X] - w[0][dof::ROOT_X]).hypot(w[1][dof::ROOT_Y] - w[0][dof::ROOT_Y])
                * t.fps
        })
        .collect()
}

#[test]
fn stopgo_stops_stands_and_walks_on_at_another_speed() {
    for seed in [0, 1, 2, 3] {
        let (params, t, model) = make(Motion::StopGo, seed);
        let v = root_speeds(&t);
        // Longest run of frames below 5 cm/s.
        let (mut run, mut longest, mut end) = (0, 0, 0);
        for (i, &s) in v.iter().enumerate() {
            run = if s < 0.05 { run + 1 } else { 0 };
            if run > longest {
                longest = run;
                end = i;
            }
        }
        assert!(
            longest as Real / t.fps >= 0.5,
            "seed {seed}: stood still {:.2} s",
            longest as Real / t.fps
        );
        // It stops within about half a second of starting to slow down.
        let start = end + 1 - longest;
        let slow_from = (params.stop_at_s * t.fps) as usize;
        assert!(
            start <= slow_from + (0.6 * t.fps) as usize,
            "seed {seed}: stopped at {start}"
        );
        // Limbs return to standing while still.
        let still = &t.states[start + longest / 2];
        assert!(still[dof::L_HIP_FLEX].abs() < 3.0_f64.to_radians());
        assert!(still[dof::R_HIP_FLEX].abs() < 3.0_f64.to_radians());
        assert!(model.is_valid(still));
        let before: Real = v[..slow_from].iter().sum::<Real>() / slow_from as Real;
        let tail = &v[v.len() - 60..];
        let after: Real = tail.iter().sum::<Real>() / tail.len() as Real;
        assert!(
            (after / before - 1.0).abs() >= 0.2,
            "seed {seed}: {before} m/s before, {after} m/s after"
        );
        assert!((t.speed_after_m_s / after - 1.0).abs() < 0.05);
    }
}

#[test]
fn turns_change_heading_by_the_requested_angle_in_the_requested_time() {
    for seed in [0, 1, 4] {
        let (params, t, _) = make(Motion::Turn, seed);
        let turning: Vec<bool> = t
            .path
            .iter()
            .map(|p| p.yaw_rate_rad_s.abs() > 1e-6)
            .collect();
        let mut windows = Vec::new();
        let mut k = 0;
        while k < turning.len() {
            if !turning[k] {
                k += 1;
                continue;
            }
            let s = k;
            while k < turning.len() && turning[k] {
                k += 1;
            }
            windows.push((s, k));
        }
        assert!(windows.len() >= 2, "seed {seed}: {} turns", windows.len());
        let want = params.turn_angle_deg.to_radians();
        for &(s, e) in &windows {
            if e >= t.path.len() {
                continue; // cut off by the end of the take
            }
            let duration = (e - s) as Real / t.fps;
            assert!(
                duration <= params.turn_duration_s + 1.5 / t.fps,
                "{duration} s"
            );
            let before = t.path[s - 1].yaw_rad;
            let after = t.path[e].yaw_rad;
            let change = (after - before).abs();
            assert!(
                (change - want).abs() < 1.0_f64.to_radians(),
                "seed {seed}: turned {:.1}°",
                change.to_degrees()
            );
            // The body's yaw, averaged over a cycle, follows.
            let n = cycle_frames(&t) as usize;
            let mean_yaw = |states: &[BodyState]| {
                let (sx, sy) = states.iter().fold((0.0, 0.0), |a, st| {
                    (a.0 + st[dof::ROOT_YAW].cos(), a.1 + st[dof::ROOT_YAW].sin())
                });
                sy.atan2(sx)
            };
            if s >= n && e + n <= t.states.len() {
                let yb = mean_yaw(&t.states[s - n..s]);
                let ya = mean_yaw(&t.states[e..e + n]);
                let body_change = wrap_angle(ya - yb).abs();
                assert!(
                    (body_change - want.min(2.0 * PI - want)).abs() < 3.0_f64.to_radians(),
                    "seed {seed}: body turned {:.1}°",
                    body_change.to_degrees()
                );
            }
        }
    }
}

#[test]
fn the_turn_path_stays_in_the_capture_area() {
    for seed in [0, 1, 2, 3, 4] {
        let (_, t, _) = make(Motion::Turn, seed);
        let r = t
            .states
            .iter()
            .map(|s| s[dof::ROOT_X].hypot(s[dof::ROOT_Y]))
            .fold(0.0, Real::max);
        assert!(r < 1.8, "seed {seed}: {r} m from the centre");
    }
}

#[test]
fn invalid_parameters_are_argument_errors() {
    let model = BodyModel::default();
    let mut p = MotionParams::new(Motion::Walk);
    p.fps = 0.0;
    let e = gait::generate(&p, &model).unwrap_err();
    assert!(e.to_string().contains("fps"), "{e}");
    let mut p = MotionParams::new(Motion::Walk);
    p.speed_m_s = Real::NAN;
    assert!(gait::trajectory(&p, &model).is_err());
    let mut p = MotionParams::new(Motion::Walk);
    p.frames = 0;
    assert!(gait::trajectory(&p, &model).is_err());
}
