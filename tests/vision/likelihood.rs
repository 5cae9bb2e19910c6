//! The §4.3 likelihood on rendered bodies: it peaks at the true pose and falls off along random
//! directions; cameras add up; serial and parallel evaluation agree.

use ecpf_core::rng::stream_rng;
use ecpf_core::{BodyModel, BodyState, Camera, Likelihood, Pt3, Real, evaluate_log_likelihoods};
use ecpf_vision::{
    DEFAULT_SEGMENT_COLORS, EdgeMap, EdgeMapParams, EdgeScratch, ImageLikelihood, LikelihoodParams,
    Rasterizer, RenderBuffers, ViewObservation, edge_map_into,
};
use image::{Rgb, RgbImage};
use rand::Rng;

use crate::raster::{format_camera, test_pose};

/// Renders `state` into `camera` over a textured background and builds the observation the
/// tracker would: p_e from the shaded gray image, the rendered mask as foreground.
pub fn rendered_view(model: &BodyModel, camera: &Camera, state: &BodyState) -> ViewObservation {
    let (w, h) = (camera.width_px(), camera.height_px());
    let raster = Rasterizer::new(camera.clone());
    let mut buf = RenderBuffers::new(w, h);
    raster.render_body_into(model, state, &mut buf).unwrap();
    let background = RgbImage::from_fn(w, h, |x, y| {
        let v = 110 + ((x * 7 + y * 13) % 23) as u8;
        Rgb([v, v, v])
    });
    let mut rgb = RgbImage::new(w, h);
    raster
        .shade_into(&buf, &background, &DEFAULT_SEGMENT_COLORS, &mut rgb)
        .unwrap();
    let gray = image::DynamicImage::ImageRgb8(rgb).to_luma8();
    let mut edges = EdgeMap::new(w as usize, h as usize);
    edge_map_into(
        &gray,
        &EdgeMapParams::bodytrack(),
        &mut EdgeScratch::new(),
        &mut edges,
    )
    .unwrap();
    ViewObservation::new(edges, Some(buf.mask.clone()), 4).unwrap()
}

/// A random unit direction in state space, scaled to 0.1 m for translation and 0.25 rad for
/// angles, touching the DOFs of a random subset of the body.
fn random_direction(seed: u64) -> BodyState {
    let mut rng = stream_rng(seed, 0, 0);
    let mut d = BodyState::zeros();
    for i in 0..25 {
        if rng.random::<f64>() < 0.5 {
            let scale = if i < 3 { 0.1 } else { 0.25 };
            d[i] = scale * (rng.random::<f64>() * 2.0 - 1.0);
        }
    }
    let norm = d.norm();
    if norm == 0.0 {
        d[0] = 0.1;
        return d;
    }
    d * (0.25 / norm)
}

fn params() -> LikelihoodParams {
    LikelihoodParams {
        uncovered_weight: 1.0,
        ..LikelihoodParams::paper()
    }
}

#[test]
fn likelihood_peaks_at_the_true_pose_and_falls_off_along_random_directions() {
    let model = BodyModel::default();
    let camera = format_camera();
    let truth = test_pose();
    let views = vec![rendered_view(&model, &camera, &truth)];
    let lik = ImageLikelihood::new(model.clone(), vec![camera], params()).unwrap();
    let at_truth = lik.log_likelihood(&truth, &views, &mut Default::default());
    eprintln!(
        "log-likelihood at the truth: {at_truth:.4} ({:?})",
        lik.terms(&truth, &views)
    );
    let steps = [0.0, 0.25, 0.5, 1.0, 2.0];
    let mut violations = 0;
    for seed in 0..20 {
        let d = random_direction(seed);
        let mut last = Real::INFINITY;
        for &alpha in &steps {
            let mut x = truth + d * alpha;
            model.clamp(&mut x);
            let v = lik.log_likelihood(&x, &views, &mut Default::default());
            if alpha > 0.0 {
                assert!(
                    v < at_truth,
                    "seed {seed}, step {alpha}: {v} >= {at_truth} at the truth"
                );
            }
            // Falls off monotonically; sampling on pixels allows a hair of slack.
            if v > last + 1e-3 {
                violations += 1;
                eprintln!("seed {seed}: rises from {last:.4} to {v:.4} at step {alpha}");
            }
            last = v;
        }
    }
    assert_eq!(
        violations, 0,
        "the likelihood rose along {violations} steps"
    );
}

#[test]
fn cameras_add_their_terms() {
    let model = BodyModel::default();
    let truth = test_pose();
    let front = format_camera();
    let k = *front.intrinsics();
    let side = Camera::look_at(
        "side",
        644,
        484,
        k,
        Pt3::new(5.0, 0.0, 1.0),
        Pt3::new(0.0, 0.0, 0.9),
    )
    .unwrap();
    let views = vec![
        rendered_view(&model, &front, &truth),
        rendered_view(&model, &side, &truth),
    ];
    let probe = {
        let mut x = truth;
        x[0] += 0.05;
        x[10] += 0.3;
        x
    };
    let both =
        ImageLikelihood::new(model.clone(), vec![front.clone(), side.clone()], params()).unwrap();
    let one = ImageLikelihood::new(model.clone(), vec![front], params()).unwrap();
    let other = ImageLikelihood::new(model.clone(), vec![side], params()).unwrap();
    let sum = one.log_likelihood(&probe, &views[..1], &mut Default::default())
        + other.log_likelihood(&probe, &views[1..], &mut Default::default());
    let joint = both.log_likelihood(&probe, &views, &mut Default::default());
    assert!((sum - joint).abs() < 1e-12, "{sum} vs {joint}");
}

#[test]
fn parallel_and_serial_evaluation_agree() {
    let model = BodyModel::default();
    let camera = format_camera();
    let truth = test_pose();
    let views = [rendered_view(&model, &camera, &truth)];
    let lik = ImageLikelihood::new(model, vec![camera], params()).unwrap();
    let states: Vec<BodyState> = (0..200)
        .map(|i| truth + random_direction(i) * 0.5)
        .collect();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    evaluate_log_likelihoods(&lik, &views[..], &states, &mut a, false);
    evaluate_log_likelihoods(&lik, &views[..], &states, &mut b, true);
    assert_eq!(a, b);
    assert!(a.iter().all(|v| v.is_finite() && *v <= 0.0));
}

#[test]
fn a_frame_without_silhouette_uses_edges_only_and_invalid_settings_are_refused() {
    let model = BodyModel::default();
    let camera = format_camera();
    let truth = test_pose();
    let mut view = rendered_view(&model, &camera, &truth);
    view.foreground = None;
    let lik = ImageLikelihood::new(model.clone(), vec![camera.clone()], params()).unwrap();
    let t = lik.terms(&truth, std::slice::from_ref(&view));
    assert_eq!(t.silhouette, 0.0);
    assert!(t.edge > 0.0 && t.edge < 0.5, "{t:?}");
    let bad = LikelihoodParams {
        edge_step_px: 0.0,
        ..LikelihoodParams::paper()
    };
    assert!(ImageLikelihood::new(model.clone(), vec![camera], bad).is_err());
    assert!(ImageLikelihood::new(model, vec![], LikelihoodParams::paper()).is_err());
}

/// A camera above the subject, looking down at the pelvis as a room camera does.
fn room_camera() -> Camera {
    Camera::look_at(
        "cam1",
        644,
        484,
        *format_camera().intrinsics(),
        Pt3::new(1.0, -5.5, 1.9),
        Pt3::new(0.0, 0.0, 0.9),
    )
    .unwrap()
}

/// The likelihood of the default body in [`room_camera`] with `params`.
fn room_likelihood(params: LikelihoodParams) -> ImageLikelihood {
    ImageLikelihood::new(BodyModel::default(), vec![room_camera()], params).unwrap()
}

/// Asserts that a likelihood with `bad` settings is refused with an error naming `field`.
fn assert_refused(bad: LikelihoodParams, field: &str) {
    let err = ImageLikelihood::new(BodyModel::default(), vec![room_camera()], bad).unwrap_err();
    assert!(err.to_string().contains(field), "{field}: {err}");
}

/// The default body standing upright with the pelvis 0.9 m above the floor, and its view in
/// [`room_camera`].
fn standing_in_room() -> (BodyState, Vec<ViewObservation>) {
    let mut state = BodyState::zeros();
    state[ecpf_core::dof::ROOT_Z] = 0.9;
    let views = vec![rendered_view(&BodyModel::default(), &room_camera(), &state)];
    (state, views)
}

#[test]
fn the_floor_prior_pins_the_depth_the_image_leaves_loose() {
    let model = BodyModel::default();
    let camera = room_camera();
    // The test pose with its lower ankle at the standing ankle height.
    let mut truth = test_pose();
    let joints = model.forward_kinematics(&truth).joints_in_world;
    let lowest = joints[ecpf_core::Joint::LAnkle.index()]
        .z
        .min(joints[ecpf_core::Joint::RAnkle.index()].z);
    truth[ecpf_core::dof::ROOT_Z] += model.shape().ankle_height_m() - lowest;
    let views = vec![rendered_view(&model, &camera, &truth)];
    let ground = ecpf_vision::GroundParams {
        weight: 1.0,
        ..Default::default()
    };
    let with = room_likelihood(LikelihoodParams { ground, ..params() });
    let without = ImageLikelihood::new(model.clone(), vec![camera.clone()], params()).unwrap();
    // On the floor the prior costs nothing; off it, it is ½((h − h₀)/σ)² with σ by side.
    assert!(with.terms(&truth, &views).ground.abs() < 1e-12);
    for (dz, sigma) in [(0.03, ground.sigma_above_m), (-0.03, ground.sigma_below_m)] {
        let mut x = truth;
        x[ecpf_core::dof::ROOT_Z] += dz;
        let t = with.terms(&x, &views);
        let expected = 0.5 * (dz / sigma) * (dz / sigma);
        assert!((t.ground - expected).abs() < 1e-9, "{dz}: {t:?}");
        assert_eq!(without.terms(&x, &views).ground, 0.0);
        let drop = with.log_likelihood(&truth, &views, &mut Default::default())
            - with.log_likelihood(&x, &views, &mut Default::default());
        let drop_image = without.log_likelihood(&truth, &views, &mut Default::default())
            - without.log_likelihood(&x, &views, &mut Default::default());
        assert!((drop - drop_image - expected).abs() < 1e-9);
    }
    // Sliding the body along the line of sight through the pelvis, which the image terms
    // barely feel, lifts or sinks the feet by the ray's descent.
    let pelvis = Pt3::new(truth[0], truth[1], truth[2]);
    let ray = (pelvis - camera.center_in_world())
        .try_normalize(1e-9)
        .unwrap();
    assert!(ray.z < -0.05, "the camera looks down on the pelvis");
    for along in [-0.3, 0.3] {
        let mut x = truth;
        for i in 0..3 {
            x[i] += ray[i] * along;
        }
        let dh = along * ray.z;
        let sigma = if dh < 0.0 {
            ground.sigma_below_m
        } else {
            ground.sigma_above_m
        };
        let t = with.terms(&x, &views);
        assert!(
            (t.ground - 0.5 * (dh / sigma).powi(2)).abs() < 1e-9,
            "{along}: {t:?}"
        );
    }
    // The stance term depends on the posture alone: the shift along the ray left it as it was.
    let stance = with.terms(&truth, &views).stance;
    for along in [-0.3, 0.3] {
        let mut x = truth;
        x[ecpf_core::dof::ROOT_X] += along;
        assert!((with.terms(&x, &views).stance - stance).abs() < 1e-12);
    }
    let bad = LikelihoodParams {
        ground: ecpf_vision::GroundParams {
            sigma_below_m: 0.0,
            ..ground
        },
        ..params()
    };
    assert_refused(bad, "ground.sigma_below_m");
}

#[test]
fn the_stance_prior_keeps_the_leg_on_the_floor_straight() {
    use ecpf_core::{Joint, dof};
    let model = BodyModel::default();
    let camera = room_camera();
    let ground = ecpf_vision::GroundParams {
        weight: 2.0,
        ..Default::default()
    };
    let with = room_likelihood(LikelihoodParams { ground, ..params() });
    let rest = model.rest_joints();
    let standing_leg = rest[Joint::Pelvis.index()].z - rest[Joint::LAnkle.index()].z;
    assert!(standing_leg > 0.7, "{standing_leg}");
    // Straight legs cost nothing; bending both knees by the same angle lowers the pelvis
    // towards the ankles and costs weight · ½ (shortfall / σ)².
    let (straight, views) = standing_in_room();
    assert!(with.terms(&straight, &views).stance < 1e-12);
    let mut previous = 0.0;
    for knee in [0.2, 0.4, 0.8] {
        let mut bent = straight;
        bent[dof::L_KNEE_FLEX] = knee;
        bent[dof::R_KNEE_FLEX] = knee;
        let joints = model.forward_kinematics(&bent).joints_in_world;
        let extension = bent[dof::ROOT_Z]
            - joints[Joint::LAnkle.index()]
                .z
                .min(joints[Joint::RAnkle.index()].z);
        let shortfall = standing_leg - extension;
        assert!(shortfall > 0.0, "{knee}: {extension}");
        let expected = 2.0 * 0.5 * (shortfall / ground.leg_sigma_m).powi(2);
        let t = with.terms(&bent, &views);
        assert!((t.stance - expected).abs() < 1e-9, "{knee}: {t:?}");
        assert!(t.stance > previous);
        previous = t.stance;
        assert_eq!(ground.stance_penalty(extension, standing_leg), expected);
    }
    // One straight leg is enough: it is the lower ankle's leg that is judged.
    let mut one = straight;
    one[dof::R_KNEE_FLEX] = 0.8;
    assert!(with.terms(&one, &views).stance < 1e-12);
    // Off with the rest of the floor prior.
    let without = ImageLikelihood::new(model, vec![camera], params()).unwrap();
    let mut bent = straight;
    bent[dof::L_KNEE_FLEX] = 0.5;
    bent[dof::R_KNEE_FLEX] = 0.5;
    assert_eq!(without.terms(&bent, &views).stance, 0.0);
    let bad = LikelihoodParams {
        ground: ecpf_vision::GroundParams {
            leg_sigma_m: 0.0,
            ..ground
        },
        ..params()
    };
    assert_refused(bad, "ground.leg_sigma_m");
}

#[test]
fn the_posture_prior_lets_the_upper_arms_hang() {
    use ecpf_core::dof;
    let model = BodyModel::default();
    let camera = room_camera();
    let posture = ecpf_vision::PostureParams {
        weight: 2.0,
        ..Default::default()
    };
    assert_eq!(LikelihoodParams::paper().posture.weight, 0.0);
    let with = room_likelihood(LikelihoodParams {
        posture,
        ..params()
    });
    let (down, views) = standing_in_room();
    assert!(with.terms(&down, &views).posture < 1e-12);
    // Raising one upper arm by a (flexion of an upright body) costs weight · ½ (a/σ)², both
    // arms twice that; the elbow and the body's place do not count.
    for a in [0.3, 0.8, 1.5] {
        let mut raised = down;
        raised[dof::L_SHOULDER_FLEX] = a;
        raised[dof::L_ELBOW_FLEX] = 1.0;
        raised[dof::ROOT_X] += 0.4;
        let expected = 2.0 * 0.5 * (a / posture.upper_arm_sigma_rad).powi(2);
        let t = with.terms(&raised, &views);
        assert!((t.posture - expected).abs() < 1e-9, "{a}: {t:?}");
        assert!((posture.upper_arm_penalty(a) - expected).abs() < 1e-12);
        raised[dof::R_SHOULDER_FLEX] = a;
        let t = with.terms(&raised, &views);
        assert!((t.posture - 2.0 * expected).abs() < 1e-9, "{a}: {t:?}");
        // What the tracker leaves out when it judges the images: the body terms alone.
        let body = t.ground + t.stance + t.posture;
        assert!(
            (with.body_penalty(&raised) - body).abs() < 1e-12,
            "{a}: {t:?}"
        );
        let drop = with.log_likelihood(&down, &views, &mut Default::default())
            - with.log_likelihood(&raised, &views, &mut Default::default());
        let image = ImageLikelihood::new(model.clone(), vec![camera.clone()], params()).unwrap();
        let drop_image = image.log_likelihood(&down, &views, &mut Default::default())
            - image.log_likelihood(&raised, &views, &mut Default::default());
        assert!((drop - drop_image - 2.0 * expected).abs() < 1e-9);
    }
    let bad = LikelihoodParams {
        posture: ecpf_vision::PostureParams {
            upper_arm_sigma_rad: -1.0,
            ..posture
        },
        ..params()
    };
    assert_refused(bad, "posture.upper_arm_sigma_rad");
}

#[test]
fn the_heading_prior_turns_the_body_to_face_its_travel() {
    use ecpf_core::{Vec2, dof, facing_on_ground};
    let heading = ecpf_vision::HeadingParams {
        weight: 2.0,
        ..Default::default()
    };
    assert_eq!(LikelihoodParams::paper().heading.weight, 0.0);
    let mut with = room_likelihood(LikelihoodParams {
        heading,
        ..params()
    });
    let (state, views) = standing_in_room();
    // No travel, no term, whichever way the body faces.
    let mut turned = state;
    turned[dof::ROOT_YAW] = 2.0;
    assert_eq!(with.travel_on_ground(), None);
    assert_eq!(with.terms(&turned, &views).heading, 0.0);
    // Travel the way the body faces (any length): no penalty; turned by a, 2 (1 − cos a)/σ².
    with.set_travel_on_ground(Some(facing_on_ground(&state) * 3.0));
    let travel = with.travel_on_ground().unwrap();
    assert!((travel.norm() - 1.0).abs() < 1e-12);
    assert!(with.terms(&state, &views).heading.abs() < 1e-12);
    let mut last = 0.0;
    for a in [0.1, 0.5, 1.5, 3.0] {
        let mut turned = state;
        turned[dof::ROOT_YAW] = a;
        turned[dof::ROOT_X] += 0.3;
        let t = with.terms(&turned, &views);
        let expected = 2.0 * (1.0 - a.cos()) / (heading.sigma_rad * heading.sigma_rad);
        assert!((t.heading - expected).abs() < 1e-9, "{a}: {t:?}");
        assert!((heading.penalty(facing_on_ground(&turned), travel) - expected).abs() < 1e-9);
        assert!(t.heading > last, "{a}: the penalty grows with the angle");
        last = t.heading;
        let body = t.ground + t.stance + t.posture + t.heading;
        assert!((with.body_penalty(&turned) - body).abs() < 1e-12);
    }
    // A small angle costs about weight · ½ (a/σ)², the Gaussian of σ.
    let mut small = state;
    small[dof::ROOT_YAW] = -0.05;
    let gaussian = 2.0 * 0.5 * (0.05 / heading.sigma_rad).powi(2);
    assert!((with.terms(&small, &views).heading - gaussian).abs() < 1e-3 * gaussian);
    // A direction that is no direction clears the travel.
    for none in [Some(Vec2::zeros()), Some(Vec2::new(Real::NAN, 1.0)), None] {
        with.set_travel_on_ground(none);
        assert_eq!(with.travel_on_ground(), None, "{none:?}");
        assert_eq!(with.terms(&turned, &views).heading, 0.0);
    }
    let bad = LikelihoodParams {
        heading: ecpf_vision::HeadingParams {
            sigma_rad: 0.0,
            ..heading
        },
        ..params()
    };
    assert_refused(bad, "heading.sigma_rad");
}

#[test]
fn the_joint_prior_penalises_poses_unlike_the_learned_ones() {
    use ecpf_core::{JointAnglePrior, dof};
    let joint_prior = ecpf_vision::JointPriorParams {
        weight: 2.0,
        ..Default::default()
    };
    assert_eq!(LikelihoodParams::paper().joint_prior.weight, 0.0);
    let (state, views) = standing_in_room();
    // Learned poses: the hips swing in opposition, the rest stays as it stands.
    let poses: Vec<BodyState> = (0..24)
        .map(|k| {
            let swing = 0.5 * (k as Real / 24.0 * std::f64::consts::TAU).sin();
            let mut s = state;
            s[dof::L_HIP_FLEX] = swing;
            s[dof::R_HIP_FLEX] = -swing;
            s
        })
        .collect();
    let prior = JointAnglePrior::fit(&poses, joint_prior.floor_rad).unwrap();
    let mut with = room_likelihood(LikelihoodParams {
        joint_prior,
        ..params()
    });
    // Without a learned Gaussian, no term, whatever the weight.
    let mut together = state;
    together[dof::L_HIP_FLEX] = 0.4;
    together[dof::R_HIP_FLEX] = 0.4;
    assert!(with.joint_prior().is_none());
    assert_eq!(with.terms(&together, &views).joint, 0.0);
    with.set_joint_prior(Some(prior.clone()));
    // The learned stance costs weight · ½ d², and breaking the coupling costs far more than
    // keeping it at the same angles; the body's place and heading do not count.
    let mut opposed = state;
    opposed[dof::L_HIP_FLEX] = 0.4;
    opposed[dof::R_HIP_FLEX] = -0.4;
    opposed[dof::ROOT_X] += 0.3;
    opposed[dof::ROOT_YAW] = 1.0;
    for s in [state, opposed, together] {
        let t = with.terms(&s, &views);
        let expected = joint_prior.penalty(prior.mahalanobis_squared(&s));
        assert!((t.joint - expected).abs() < 1e-9, "{t:?}");
        assert!((expected - 2.0 * 0.5 * prior.mahalanobis_squared(&s)).abs() < 1e-12);
        let body = t.ground + t.stance + t.posture + t.heading + t.joint;
        assert!((with.body_penalty(&s) - body).abs() < 1e-12);
    }
    let kept = with.terms(&opposed, &views).joint;
    let broken = with.terms(&together, &views).joint;
    assert!(broken > 5.0 * kept, "{broken} against {kept}");
    // It lowers the log-likelihood by exactly its penalty.
    let image = room_likelihood(params());
    let drop = image.log_likelihood(&together, &views, &mut Default::default())
        - with.log_likelihood(&together, &views, &mut Default::default());
    assert!((drop - broken).abs() < 1e-9, "{drop} against {broken}");
    // A weight of 0 turns it off with the Gaussian set.
    let mut off = room_likelihood(params());
    off.set_joint_prior(Some(prior));
    assert_eq!(off.terms(&together, &views).joint, 0.0);
    let bad = LikelihoodParams {
        joint_prior: ecpf_vision::JointPriorParams {
            floor_rad: Real::NAN,
            ..joint_prior
        },
        ..params()
    };
    assert_refused(bad, "joint_prior.floor_rad");
}

#[test]
fn the_extent_term_sizes_the_body_to_its_silhouette() {
    use ecpf_vision::{ExtentParams, PixelExtent, SilhouetteExtent};
    let model = BodyModel::default();
    let camera = room_camera();
    let extent = ExtentParams {
        weight: 1.0,
        ..Default::default()
    };
    assert_eq!(LikelihoodParams::paper().extent.weight, 0.0);
    let with = room_likelihood(LikelihoodParams { extent, ..params() });
    let without = room_likelihood(params());
    let (truth, views) = standing_in_room();
    let observed = *views[0].silhouette_extent().unwrap();
    assert_eq!(
        observed.clipped, [false; 4],
        "the body stands inside the image"
    );
    // The cylinders' sides meet the rendered mask's within a pixel or so: the term is small at
    // the truth and grows as the body slides along the line of sight (smaller or larger in the
    // image), nearer and further alike.
    let at_truth = with.terms(&truth, &views).extent;
    assert!(at_truth < 0.5, "{at_truth}");
    assert_eq!(without.terms(&truth, &views).extent, 0.0);
    let pelvis = Pt3::new(truth[0], truth[1], truth[2]);
    let ray = (pelvis - camera.center_in_world())
        .try_normalize(1e-9)
        .unwrap();
    for along in [-0.3, 0.3] {
        let mut x = truth;
        for i in 0..3 {
            x[i] += ray[i] * along;
        }
        let t = with.terms(&x, &views);
        assert!(t.extent > at_truth + 2.0, "{along}: {t:?}");
        let drop = with.log_likelihood(&truth, &views, &mut Default::default())
            - with.log_likelihood(&x, &views, &mut Default::default());
        let drop_image = without.log_likelihood(&truth, &views, &mut Default::default())
            - without.log_likelihood(&x, &views, &mut Default::default());
        assert!((drop - drop_image - (t.extent - at_truth)).abs() < 1e-9);
        // An image term: not among the body priors, but outside eq. (16)'s SSDs.
        assert_eq!(with.body_penalty(&x), without.body_penalty(&x));
        let besides = with.penalty_besides_ssd(&x, &views);
        assert!((besides - with.body_penalty(&x) - t.extent).abs() < 1e-12);
        // With `params()` (scale 1, unit weights) the rest is the SSDs' sum.
        let rest = with.log_likelihood(&x, &views, &mut Default::default()) + besides;
        assert!((rest + (t.edge + t.silhouette + t.uncovered)).abs() < 1e-9);
    }
    // Through a lens with distortion the sides are mapped point by point, without one once:
    // a negligible distortion gives the same term.
    let iso = camera.camera_from_world();
    let r = iso.rotation.to_rotation_matrix();
    let m = r.matrix();
    let lens = Camera::new(
        "cam1",
        camera.width_px(),
        camera.height_px(),
        *camera.intrinsics(),
        ecpf_core::Distortion([1e-9, 0.0, 0.0, 0.0, 0.0]),
        [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]),
        [
            iso.translation.vector.x,
            iso.translation.vector.y,
            iso.translation.vector.z,
        ],
    )
    .unwrap();
    assert!(!lens.distortion().is_zero());
    let through_lens = ImageLikelihood::new(
        model.clone(),
        vec![lens],
        LikelihoodParams { extent, ..params() },
    )
    .unwrap();
    let mut off = truth;
    off[ecpf_core::dof::ROOT_X] += 0.1;
    let (a, b) = (
        with.terms(&off, &views).extent,
        through_lens.terms(&off, &views).extent,
    );
    assert!(a > 0.1 && (a - b).abs() < 1e-3 * a, "{a} {b}");
    // Each side costs ½ (Δ/σ)², up to ½ max_z²; a side on the border only when the model stops
    // short of it.
    let sides = PixelExtent {
        top: 10.0,
        bottom: 100.0,
        left: 20.0,
        right: 60.0,
    };
    let mask = SilhouetteExtent {
        extent: sides,
        clipped: [false; 4],
    };
    assert_eq!(extent.penalty(&sides, &mask), 0.0);
    let low = PixelExtent {
        bottom: 104.0,
        ..sides
    };
    let expected = 0.5 * (4.0 / extent.sigma_px).powi(2);
    assert!((extent.penalty(&low, &mask) - expected).abs() < 1e-12);
    let far = PixelExtent {
        bottom: 1000.0,
        ..sides
    };
    let cap = 0.5 * extent.max_z * extent.max_z;
    assert!((extent.penalty(&far, &mask) - cap).abs() < 1e-12);
    let cut = SilhouetteExtent {
        clipped: [false, true, false, false],
        ..mask
    };
    assert_eq!(extent.penalty(&far, &cut), 0.0, "past the border");
    let short = PixelExtent {
        bottom: 96.0,
        ..sides
    };
    assert!((extent.penalty(&short, &cut) - expected).abs() < 1e-12);
    let bad = LikelihoodParams {
        extent: ExtentParams {
            sigma_px: 0.0,
            ..extent
        },
        ..params()
    };
    assert_refused(bad, "extent.sigma_px");
}

#[test]
fn a_silhouette_extent_is_its_outermost_pixels_and_knows_the_border() {
    use ecpf_vision::SilhouetteExtent;
    let mut mask = image::GrayImage::new(40, 30);
    assert_eq!(
        SilhouetteExtent::of(&mask),
        None,
        "an empty mask has no extent"
    );
    for (x, y) in [(5, 7), (12, 3), (30, 20), (6, 29)] {
        mask.put_pixel(x, y, image::Luma([255]));
    }
    let e = SilhouetteExtent::of(&mask).unwrap();
    assert_eq!(
        [e.extent.top, e.extent.bottom, e.extent.left, e.extent.right],
        [2.5, 29.5, 4.5, 30.5]
    );
    assert_eq!(e.clipped, [false, true, false, false]);
}

#[test]
fn self_occlusion_leaves_out_only_the_edges_another_cylinder_hides() {
    use ecpf_core::dof;
    let model = BodyModel::default();
    let camera = room_camera();
    let terms = |state: &BodyState, self_occlusion: bool| {
        let likelihood = ImageLikelihood::new(
            model.clone(),
            vec![camera.clone()],
            LikelihoodParams {
                self_occlusion,
                ..params()
            },
        )
        .unwrap();
        let views = vec![rendered_view(&model, &camera, state)];
        likelihood.terms(state, &views)
    };
    // Arms raised to the sides and legs apart, facing the camera: no cylinder passes in front
    // of another's contours, so the option changes nothing.
    let mut spread = BodyState::zeros();
    spread[dof::ROOT_Z] = 0.9;
    spread[dof::ROOT_YAW] = 0.2;
    spread[dof::L_SHOULDER_ABD] = 1.4;
    spread[dof::R_SHOULDER_ABD] = 1.4;
    spread[dof::L_HIP_ABD] = 0.25;
    spread[dof::R_HIP_ABD] = 0.25;
    assert_eq!(terms(&spread, true), terms(&spread, false));
    // Seen from the side in mid-stride, the near thigh crosses the far one and the near arm
    // swings over the torso: the hidden contour samples, which fall inside the nearer cylinder
    // where the image has no edge, are left out, and the true pose's edge SSD falls (0.29 to
    // 0.18 when written). The silhouette terms do not depend on the option.
    let mut stride = BodyState::zeros();
    stride[dof::ROOT_Z] = 0.9;
    stride[dof::ROOT_YAW] = 1.7;
    stride[dof::L_HIP_FLEX] = 0.45;
    stride[dof::R_HIP_FLEX] = -0.35;
    stride[dof::R_KNEE_FLEX] = 0.5;
    stride[dof::L_SHOULDER_FLEX] = -0.4;
    stride[dof::R_SHOULDER_FLEX] = 0.4;
    let (plain, occluded) = (terms(&stride, false), terms(&stride, true));
    assert!(
        occluded.edge < plain.edge - 0.05,
        "{} against {}",
        occluded.edge,
        plain.edge
    );
    assert_eq!(
        (occluded.silhouette, occluded.uncovered, occluded.extent),
        (plain.silhouette, plain.uncovered, plain.extent)
    );
}
