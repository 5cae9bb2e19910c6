//! `ecpf run --out/--mcap/--rrd/--json`, `ecpf config` and `ecpf compare`, through the binary.

use std::path::Path;
use std::process::{Command, Output};

use ecpf::bvh::Bvh;
use ecpf_cli::config::ConfigFile;
use ecpf_core::{Joint, Pt3};

fn ecpf() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ecpf"))
}

fn run_ok(args: &[&str]) -> Output {
    let out = ecpf().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "ecpf {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A short PF run started from the ground truth: no exemplar set is needed.
const SHORT_RUN: [&str; 12] = [
    "run",
    "--seq",
    "walk",
    "--frames",
    "1..12",
    "--filter",
    "pf",
    "--init",
    "gt",
    "--particles",
    "60",
    "--quiet",
];

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// The index of the column `name` in a CSV `header`.
fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

#[test]
fn run_writes_every_output_and_they_read_back() {
    let scratch = crate::Scratch::new("all");
    let dir = scratch.path().to_path_buf();
    let out = dir.join("results");
    let mcap = dir.join("run.mcap");
    let rrd = dir.join("run.rrd");
    let mut args: Vec<&str> = SHORT_RUN.to_vec();
    let (out_s, mcap_s, rrd_s) = (
        out.to_str().unwrap(),
        mcap.to_str().unwrap(),
        rrd.to_str().unwrap(),
    );
    args.extend([
        "--out",
        out_s,
        "--overlay",
        "--mcap",
        mcap_s,
        "--rrd",
        rrd_s,
        "--json",
    ]);
    let output = run_ok(&args);

    // --json: one object with the promised fields.
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for field in [
        "filter",
        "frames",
        "mean_error_mm",
        "median_error_mm",
        "max_error_mm",
        "root_aligned_mean_error_mm",
        "pelvis_depth_mean_abs_error_mm",
        "fps",
        "tracking_fps",
        "seconds",
        "likelihood_evaluations_per_frame",
        "mean_effective_sample_size",
    ] {
        assert!(json.get(field).is_some(), "--json lacks `{field}`: {json}");
    }
    assert_eq!(json["filter"], "pf");
    assert_eq!(json["frames"], 12);
    let mean = json["mean_error_mm"].as_f64().unwrap();
    assert!(mean > 0.0 && mean < 300.0, "mean error {mean} mm");

    // joints.csv: 15 rows per frame, world mm, a finite posterior std.
    let (header, rows) = csv_rows(&out.join("joints.csv"));
    assert_eq!(
        header,
        ["frame", "time_s", "joint", "x_mm", "y_mm", "z_mm", "std_mm"]
    );
    assert_eq!(rows.len(), 12 * 15);
    for row in &rows {
        assert!(Joint::from_name(&row[2]).is_some(), "joint {}", row[2]);
        let std: f64 = row[6].parse().unwrap();
        assert!(std.is_finite() && std >= 0.0);
    }
    // pose.csv: frame, time and the 25 named state values.
    let (header, rows) = csv_rows(&out.join("pose.csv"));
    assert_eq!(header.len(), 27);
    assert_eq!(&header[2..], &ecpf_core::DOF_NAMES);
    assert_eq!(rows.len(), 12);
    // errors.csv agrees with the summary.
    let (header, rows) = csv_rows(&out.join("errors.csv"));
    assert_eq!(header[2], "error_mm");
    let errors: Vec<f64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    let mean_csv = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!((mean_csv - mean).abs() < 1e-6 * mean.max(1.0));
    // So does the effective sample size: between 1 and the 60 particles on every frame, and
    // the summary's is their mean.
    let n_eff: Vec<f64> = rows
        .iter()
        .map(|r| r[column(&header, "effective_sample_size")].parse().unwrap())
        .collect();
    assert!(
        n_eff.iter().all(|n| (1.0 - 1e-9..=60.0 + 1e-9).contains(n)),
        "{n_eff:?}"
    );
    let mean_n_eff = n_eff.iter().sum::<f64>() / n_eff.len() as f64;
    let reported = json["mean_effective_sample_size"].as_f64().unwrap();
    assert!(
        (reported - mean_n_eff).abs() < 1e-6 * mean_n_eff,
        "{reported} vs {mean_n_eff}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["frames"], 12);
    assert_eq!(summary["interrupted"], false);
    // A built-in take gives its body: the tracker keeps its stature.
    assert_eq!(summary["body"], "sequence");
    let stature = summary["stature_m"].as_f64().unwrap();
    assert!((1.5..1.8).contains(&stature), "{summary}");
    assert!(summary["jump_frames"].is_array(), "{summary}");
    assert!(
        summary.get("keypoints").is_none(),
        "no 2D scores without --keypoints"
    );
    assert!(
        summary.get("fps").is_none(),
        "timings stay out of summary.json"
    );
    assert!(out.join("timing.json").is_file());
    assert!(out.join("error.png").is_file());
    let plot = image::open(out.join("error.png")).unwrap();
    assert!(plot.width() >= 600);
    assert_eq!(
        std::fs::read_dir(out.join("overlay")).unwrap().count(),
        12,
        "one overlay frame per tracked frame"
    );
    // The overlay shows the silhouette the tracker used: its outline, in its own colour.
    let overlay = image::open(out.join("overlay").join("000001.png"))
        .unwrap()
        .to_rgb8();
    let c = ecpf_cli::output::OUTLINE_COLOUR;
    let outline = overlay.pixels().filter(|p| **p == c).count();
    assert!(outline > 200, "{outline} outline pixels");

    // motion.bvh re-parses, and its joints are joints.csv's (Y-up cm against Z-up mm).
    let bvh = Bvh::load(&out.join("motion.bvh")).unwrap();
    assert_eq!(bvh.frame_count(), 12);
    let (_, joint_rows) = csv_rows(&out.join("joints.csv"));
    let mut points = Vec::new();
    for frame in [0usize, 11] {
        assert!(bvh.global_positions(frame, &mut points));
        for joint in [
            Joint::Pelvis,
            Joint::LKnee,
            Joint::RElbow,
            Joint::Head,
            Joint::LAnkle,
            Joint::RWrist,
        ] {
            let point = match joint {
                Joint::Head => bvh.end_site_point(bvh.joint_index("neck").unwrap()),
                Joint::LAnkle => bvh.end_site_point(bvh.joint_index("l_knee").unwrap()),
                Joint::RWrist => bvh.end_site_point(bvh.joint_index("r_elbow").unwrap()),
                j => bvh.joint_index(j.name()),
            }
            .unwrap();
            let p_cm = points[point];
            // BVH (x, y, z) = world (x, z, −y), in cm.
            let from_bvh = Pt3::new(p_cm.x * 10.0, -p_cm.z * 10.0, p_cm.y * 10.0);
            let row = &joint_rows[frame * 15 + joint.index()];
            let from_csv = Pt3::new(
                row[3].parse().unwrap(),
                row[4].parse().unwrap(),
                row[5].parse().unwrap(),
            );
            assert!(
                (from_bvh - from_csv).norm() < 0.5,
                "{joint:?} at frame {frame}: BVH {from_bvh} mm, CSV {from_csv} mm"
            );
        }
    }

    // The MCAP file reads back with the official reader: every channel, one message per
    // frame each.
    let bytes = std::fs::read(&mcap).unwrap();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(message.channel.message_encoding, "json");
        let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        if message.channel.topic.ends_with("/image") {
            assert_eq!(schema.name, "foxglove.CompressedImage");
            assert_eq!(value["format"], "jpeg");
        }
        if message.channel.topic == "/ecpf/estimate" {
            let n_eff = value["effective_sample_size"].as_f64();
            assert!(n_eff.is_some_and(|n| (1.0..=60.0).contains(&n)), "{value}");
        }
        if message.channel.topic == "/ecpf/error" {
            for field in ["error_mm", "root_aligned_error_mm", "pelvis_depth_error_mm"] {
                assert!(value[field].as_f64().is_some(), "{field} missing: {value}");
            }
        }
        *counts.entry(message.channel.topic.clone()).or_default() += 1;
    }
    let expected: std::collections::BTreeMap<String, usize> = [
        ("/camera/cam1/image", 12),
        ("/ecpf/error", 12),
        ("/ecpf/estimate", 12),
        ("/ecpf/ground_truth", 12),
    ]
    .into_iter()
    .map(|(t, n)| (t.to_string(), n))
    .collect();
    assert_eq!(counts, expected);
    assert!(mcap::read::Summary::read(&bytes).unwrap().is_some());

    // The Rerun recording exists and is not empty.
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
    // Nothing temporary is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn smoothing_writes_its_own_folder_and_leaves_the_filter_as_it_is() {
    let scratch = crate::Scratch::new("smooth");
    let out = scratch.path().join("results");
    let json = |extra: &[&str]| -> serde_json::Value {
        let mut args: Vec<&str> = SHORT_RUN.to_vec();
        args.extend(extra);
        args.push("--json");
        serde_json::from_slice(&run_ok(&args).stdout).unwrap()
    };
    let plain = json(&[]);
    assert!(plain.get("smoothed").is_none(), "{plain}");
    let (mcap, rrd) = (
        scratch.path().join("run.mcap"),
        scratch.path().join("run.rrd"),
    );
    let paths = [&out, &mcap, &rrd].map(|p| p.to_str().unwrap());
    let mut extra = vec!["--smooth", "0.05"];
    extra.extend(
        ["--out", "--mcap", "--rrd"]
            .into_iter()
            .zip(paths)
            .flat_map(|(f, p)| [f, p]),
    );
    let smoothed = json(&extra);
    // The filter's own figures do not change.
    assert_eq!(smoothed["mean_error_mm"], plain["mean_error_mm"]);
    assert_eq!(smoothed["smoothed"]["sigma_s"], 0.05);
    let mean = smoothed["smoothed"]["mean_error_mm"].as_f64().unwrap();
    assert!(mean > 0.0 && mean < 300.0, "smoothed mean {mean} mm");

    let dir = out.join("smoothed");
    let (header, rows) = csv_rows(&dir.join("pose.csv"));
    assert_eq!(&header[2..], &ecpf_core::DOF_NAMES);
    assert_eq!(rows.len(), 12);
    // Smoothing moved the states (the filter's pose.csv is beside it, unsmoothed).
    let (_, raw_rows) = csv_rows(&out.join("pose.csv"));
    assert_ne!(rows, raw_rows);
    assert_eq!(csv_rows(&dir.join("joints.csv")).1.len(), 12 * 15);
    let (header, rows) = csv_rows(&dir.join("errors.csv"));
    assert_eq!(header[2], "error_mm");
    let errors: Vec<f64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    let mean_csv = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        (mean_csv - mean).abs() < 1e-6 * mean,
        "{mean_csv} against {mean}"
    );
    assert_eq!(
        Bvh::load(&dir.join("motion.bvh")).unwrap().frame_count(),
        12
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["smoothed"], smoothed["smoothed"]);

    // The MCAP file carries the smoothed trajectory on its own topic, a message per frame
    // with smoothed/joints.csv's joints (m against mm); the Rerun recording is written.
    let (_, joint_rows) = csv_rows(&dir.join("joints.csv"));
    let bytes = std::fs::read(&mcap).unwrap();
    let mut frames = Vec::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic != ecpf_cli::mcap_log::TOPIC_SMOOTHED {
            continue;
        }
        assert_eq!(
            message.channel.schema.as_ref().unwrap().name,
            "ecpf.Smoothed"
        );
        let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        let k = frames.len();
        for (j, joint) in value["joints"].as_array().unwrap().iter().enumerate() {
            let row = &joint_rows[k * 15 + j];
            assert_eq!(joint["name"], row[2].as_str());
            for (axis, col) in [("x", 3), ("y", 4), ("z", 5)] {
                let csv_mm: f64 = row[col].parse().unwrap();
                let mcap_mm = joint[axis].as_f64().unwrap() * 1000.0;
                assert!((csv_mm - mcap_mm).abs() < 1e-6, "frame {k} {joint}");
            }
        }
        assert_eq!(value["pose"].as_object().unwrap().len(), 25);
        frames.push(value["frame"].as_i64().unwrap());
    }
    assert_eq!(frames.len(), 12, "{frames:?}");
    assert!(frames.windows(2).all(|w| w[0] < w[1]));
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);

    // σ = 0 is the identity; `--smooth` alone takes the documented default.
    let zero = json(&["--smooth", "0"]);
    assert_eq!(zero["smoothed"]["mean_error_mm"], plain["mean_error_mm"]);
    assert_eq!(json(&["--smooth"])["smoothed"]["sigma_s"], 0.1);
}

#[test]
fn ecpf_reports_the_exemplar_estimates_error_and_its_distance_error() {
    let scratch = crate::Scratch::new("exemplar-columns");
    let exemplars = scratch.path().join("small.ecpfx");
    std::fs::write(&exemplars, crate::small_exemplar_set().0.to_bytes()).unwrap();
    // Eight frames of EC-PF with the small set into `scratch/name`, with `extra` flags.
    let run_into = |name: &str, extra: &[&str]| {
        let out = scratch.path().join(name);
        let mut args = vec![
            "run",
            "--seq",
            "walk",
            "--frames",
            "1..8",
            "--exemplars",
            exemplars.to_str().unwrap(),
            "--particles",
            "60",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        run_ok(&args);
        out
    };
    let out = run_into("results", &[]);
    let (header, rows) = csv_rows(&out.join("errors.csv"));
    let (error, depth) = (
        column(&header, "exemplar_error_mm"),
        column(&header, "exemplar_pelvis_depth_error_mm"),
    );
    assert_eq!(rows.len(), 8);
    let mut filled = 0;
    for row in &rows {
        // Both cells are filled together: where the frame has an exemplar estimate.
        assert_eq!(row[error].is_empty(), row[depth].is_empty(), "{row:?}");
        if row[error].is_empty() {
            continue;
        }
        filled += 1;
        let (error_mm, depth_mm): (f64, f64) =
            (row[error].parse().unwrap(), row[depth].parse().unwrap());
        // The pelvis is off by at most the sum of the 15 joints' errors.
        assert!(error_mm > 0.0 && error_mm.is_finite(), "{row:?}");
        assert!(
            depth_mm.abs() <= 15.0 * error_mm + 1e-6,
            "{depth_mm} vs {error_mm}"
        );
    }
    assert!(
        filled >= 6,
        "{filled} of 8 frames have an exemplar estimate"
    );
    // The estimate's own distance error is a different figure from the exemplar's.
    let own = column(&header, "pelvis_depth_error_mm");
    assert!(rows.iter().any(|r| r[own] != r[depth]));
    let summary = |dir: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    assert!(summary(&out).get("oracle").is_none());

    // The `--oracle depth` diagnosis: the exemplar estimate's distance is the truth's, and the
    // summary says so.
    let oracle_out = run_into("oracle", &["--oracle", "depth"]);
    assert_eq!(summary(&oracle_out)["oracle"], "depth");
    let (header, rows) = csv_rows(&oracle_out.join("errors.csv"));
    let (error, depth) = (
        column(&header, "exemplar_error_mm"),
        column(&header, "exemplar_pelvis_depth_error_mm"),
    );
    let filled: Vec<_> = rows.iter().filter(|r| !r[depth].is_empty()).collect();
    assert!(filled.len() >= 6, "{} of 8 frames", filled.len());
    for row in filled {
        let (error_mm, depth_mm): (f64, f64) =
            (row[error].parse().unwrap(), row[depth].parse().unwrap());
        // Moved along its own viewing ray, measured along the truth's: a few millimetres
        // apart when the pelvis is off across the line of sight.
        assert!(depth_mm.abs() < 5.0 && error_mm > 5.0, "{row:?}");
    }
}

#[test]
fn outputs_are_never_overwritten_without_force() {
    let scratch = crate::Scratch::new("force");
    let dir = scratch.path().to_path_buf();
    let out = dir.join("results");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep me").unwrap();
    let mut args: Vec<&str> = SHORT_RUN.to_vec();
    args.extend(["--out", out.to_str().unwrap()]);
    let refused = ecpf().args(&args).output().unwrap();
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("--force"), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(out.join("mine.txt")).unwrap(),
        "keep me"
    );
    let file = dir.join("run.mcap");
    std::fs::write(&file, "old").unwrap();
    let mut args: Vec<&str> = SHORT_RUN.to_vec();
    args.extend(["--mcap", file.to_str().unwrap()]);
    assert_eq!(ecpf().args(&args).output().unwrap().status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "old");
    args.push("--force");
    run_ok(&args);
    assert!(std::fs::read(&file).unwrap().starts_with(b"\x89MCAP0\r\n"));
}

#[test]
fn identical_runs_give_identical_results() {
    let scratch = crate::Scratch::new("determinism");
    let dir = scratch.path().to_path_buf();
    let mut texts = Vec::new();
    for (k, threads) in ["1", "2", "2"].iter().enumerate() {
        let out = dir.join(format!("r{k}"));
        let mut args: Vec<&str> = SHORT_RUN.to_vec();
        args.extend(["--threads", threads, "--out", out.to_str().unwrap()]);
        run_ok(&args);
        texts.push((
            std::fs::read(out.join("joints.csv")).unwrap(),
            std::fs::read(out.join("summary.json")).unwrap(),
        ));
    }
    assert!(texts.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn config_prints_defaults_that_read_back_and_bad_files_are_refused() {
    let out = run_ok(&["config"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let parsed = ConfigFile::parse(&text, Path::new("defaults.toml")).unwrap();
    assert_eq!(parsed, ConfigFile::default());

    let scratch = crate::Scratch::new("config");
    let dir = scratch.path().to_path_buf();
    let cases = [
        ("unknown.toml", "[tracker]\nparticle = 3\n", "particle"),
        (
            "range.toml",
            "[tracker.likelihood]\nscale = -1.0\n",
            "scale",
        ),
        (
            "trust.toml",
            "[tracker]\ntranslation_trust = 2.0\n",
            "translation_trust",
        ),
        (
            "joints.toml",
            "[tracker]\njoint_trust = -0.5\n",
            "joint_trust",
        ),
        (
            "speed.toml",
            "[tracker]\nmax_limb_speed_m_s = -5.0\n",
            "max_limb_speed_m_s",
        ),
        (
            "temperature.toml",
            "[tracker]\ncandidate_temperature = -1.0\n",
            "candidate_temperature",
        ),
        (
            "heading.toml",
            "[tracker.likelihood.heading]\nsigma_rad = 0.0\n",
            "heading.sigma_rad",
        ),
        (
            "travel.toml",
            "[tracker.travel]\ndistance_m = 0.0\n",
            "travel.distance_m",
        ),
        (
            "trust_interval.toml",
            "[tracker]\ntrust_interval_s = 0.0\n",
            "trust_interval_s",
        ),
        (
            "joint_prior.toml",
            "[tracker.likelihood.joint_prior]\nweight = -1.0\n",
            "joint_prior.weight",
        ),
        (
            "extent.toml",
            "[tracker.likelihood.extent]\nmax_z = 0.0\n",
            "extent.max_z",
        ),
        ("syntax.toml", "[tracker\n", "line 1"),
        (
            "dof.toml",
            "[tracker.sigma_smooth]\nroot_q = 0.1\n",
            "root_q",
        ),
    ];
    for (name, body, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        let mut args: Vec<&str> = SHORT_RUN.to_vec();
        args.extend(["--config", path.to_str().unwrap()]);
        let out = ecpf().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains(needle),
            "{name}: {stderr}"
        );
    }
    // A partial file changes only what it names.
    let path = dir.join("partial.toml");
    std::fs::write(&path, "[tracker.particles]\nparticles = 40\n").unwrap();
    let parsed = ConfigFile::load(&path).unwrap();
    assert_eq!(parsed.tracker.particles.particles, 40);
    assert_eq!(
        parsed.tracker.likelihood,
        ConfigFile::default().tracker.likelihood
    );
    // A table that names one key keeps the tracker's defaults for the others, also where
    // the table's own type has other defaults (the likelihood's scale, the floor's weight).
    std::fs::write(
        &path,
        "[tracker.likelihood]\nedge_step_px = 4.0\n[tracker.likelihood.ground]\nsigma_below_m = 0.05\n",
    )
    .unwrap();
    let parsed = ConfigFile::load(&path).unwrap();
    let mut expected = ConfigFile::default();
    expected.tracker.likelihood.edge_step_px = 4.0;
    expected.tracker.likelihood.ground.sigma_below_m = 0.05;
    assert_eq!(parsed, expected);
    assert_ne!(
        expected.tracker.likelihood,
        ecpf_vision::LikelihoodParams {
            edge_step_px: 4.0,
            ..Default::default()
        }
    );
}

#[test]
fn a_folder_take_runs_and_an_unwritable_output_fails_before_the_run() {
    let scratch = crate::Scratch::new("folder");
    let dir = scratch.path().to_path_buf();
    let take = dir.join("take");
    run_ok(&[
        "synth",
        "--seq",
        "walk",
        "--frames",
        "1..8",
        "--out",
        take.to_str().unwrap(),
    ]);
    let out = dir.join("results");
    run_ok(&[
        "run",
        "--input",
        take.to_str().unwrap(),
        "--filter",
        "apf",
        "--particles",
        "20",
        "--layers",
        "3",
        "--cameras",
        "all",
        "--init",
        "gt",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (header, rows) = csv_rows(&out.join("errors.csv"));
    assert_eq!(
        header,
        [
            "frame",
            "time_s",
            "error_mm",
            "reprojection_px_cam1",
            "reprojection_px_cam2",
            "reprojection_px_cam3",
            "reprojection_px_cam4",
            "confidence",
            "observed",
            "initialized",
            "exemplar_error_mm",
            "root_aligned_error_mm",
            "pelvis_depth_error_mm",
            "exemplar_pelvis_depth_error_mm",
            "effective_sample_size"
        ]
    );
    assert_eq!(rows.len(), 8);
    // Both parts are filled in where the error is, within what the error allows: the pelvis
    // is off by at most the sum of the 15 joint errors, and aligning it moves every joint by
    // that much at most.
    for row in &rows {
        let value = |name: &str| -> f64 { row[column(&header, name)].parse().unwrap() };
        let error = value("error_mm");
        let (aligned, depth) = (
            value("root_aligned_error_mm"),
            value("pelvis_depth_error_mm"),
        );
        assert!(aligned.is_finite() && depth.is_finite(), "{row:?}");
        assert!(depth.abs() <= 15.0 * error + 1e-6, "{depth} vs {error}");
        assert!(aligned <= 16.0 * error + 1e-6, "{aligned} vs {error}");
        // The APF picks each layer's β so that the share of the 20 particles that survive
        // (N_eff / N) is at least its survival rate, 0.5: the last layer's weights give the
        // column.
        let n_eff = value("effective_sample_size");
        assert!((10.0 - 1e-9..=20.0 + 1e-9).contains(&n_eff), "{row:?}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mean_n_eff = summary["mean_effective_sample_size"].as_f64().unwrap();
    assert!((10.0..=20.0).contains(&mean_n_eff), "{summary}");
    // A folder that cannot be created is reported at once, before any frame is tracked.
    let missing = dir.join("no-such-parent").join("results");
    let started = std::time::Instant::now();
    let output = ecpf()
        .args([
            "run",
            "--input",
            take.to_str().unwrap(),
            "--filter",
            "pf",
            "--init",
            "gt",
            "--quiet",
            "--out",
            missing.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("no-such-parent"), "{stderr}");
    assert!(output.stdout.is_empty(), "no frame was tracked");
    assert!(started.elapsed().as_secs() < 30);
}

/// A running `ecpf` whose stderr lines arrive on a channel, so a test can wait for a stage.
#[cfg(unix)]
struct Running {
    child: std::process::Child,
    lines: std::sync::mpsc::Receiver<String>,
    seen: Vec<String>,
}

#[cfg(unix)]
impl Running {
    fn start(args: &[&str], cache: &Path) -> Self {
        use std::io::BufRead as _;
        let mut child = ecpf()
            .args(args)
            .env("ECPF_CACHE_DIR", cache)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (send, lines) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("ecpf-stderr".into())
            .spawn(move || {
                for line in std::io::BufReader::new(stderr).lines() {
                    let Ok(line) = line else { break };
                    if send.send(line).is_err() {
                        break;
                    }
                }
            })
            .unwrap();
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits (at most 10 minutes) for a stderr line holding `needle`.
    fn wait_for(&mut self, needle: &str) {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
        while std::time::Instant::now() < deadline {
            match self
                .lines
                .recv_timeout(std::time::Duration::from_millis(200))
            {
                Ok(line) => {
                    let hit = line.contains(needle);
                    self.seen.push(line);
                    if hit {
                        return;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        panic!(
            "no line with `{needle}`; stderr so far:\n{}",
            self.seen.join("\n")
        );
    }

    fn signal(&self, signal: &str) {
        let killed = Command::new("kill")
            .args([&format!("-{signal}"), &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
    }

    /// The exit code, and every stderr line.
    fn finish(mut self) -> (Option<i32>, String) {
        let status = self.child.wait().unwrap();
        self.seen.extend(self.lines.try_iter());
        (status.code(), self.seen.join("\n"))
    }
}

/// Whatever is left under `dir` that ecpf uses while writing (staging folders, probes).
fn temporaries(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if name.contains(".ecpf-tmp-")
                || name.contains(".ecpf-old-")
                || name.contains(".ecpf-probe-")
            {
                found.push(path.clone());
            }
            if path.is_dir() && !path.is_symlink() {
                stack.push(path);
            }
        }
    }
    found
}

/// The results folder, the MCAP file and the Rerun recording of an interrupted run all read
/// back and hold the same `frames` frames; returns that count.
#[cfg(unix)]
fn complete_outputs(out: &Path, mcap: &Path, rrd: &Path) -> usize {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let frames = summary["frames"].as_u64().unwrap() as usize;
    let (_, rows) = csv_rows(&out.join("joints.csv"));
    assert_eq!(rows.len(), 15 * frames);
    let bvh = Bvh::load(&out.join("motion.bvh")).unwrap();
    assert_eq!(bvh.frame_count(), frames);
    assert!(out.join(".ecpf-output").is_file());
    let bytes = std::fs::read(mcap).unwrap();
    let estimates = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/ecpf/estimate")
        .count();
    assert_eq!(estimates, frames);
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "the MCAP has its summary"
    );
    #[cfg(feature = "rerun")]
    {
        let file = std::io::BufReader::new(std::fs::File::open(rrd).unwrap());
        let mut messages = 0;
        for message in rerun::external::re_log_encoding::DecoderApp::decode_eager(file).unwrap() {
            let _decoded = message.unwrap();
            messages += 1;
        }
        assert!(messages > 0, "the recording decodes");
    }
    #[cfg(not(feature = "rerun"))]
    let _ = rrd;
    frames
}

/// When a Ctrl-C (or SIGTERM) arrives in a run.
#[cfg(unix)]
#[derive(Debug, Clone, Copy, PartialEq)]
enum Moment {
    /// While the default exemplar set is being built (an empty cache).
    Loading,
    /// While frames are tracked.
    Tracking,
    /// While the outputs are written at the end.
    Writing,
}

#[cfg(unix)]
fn interrupted_run(moment: Moment, signal: &str) {
    let scratch = crate::Scratch::new(&format!("sig-{moment:?}-{signal}"));
    let dir = scratch.path();
    let (out, mcap, rrd) = (
        dir.join("results"),
        dir.join("run.mcap"),
        dir.join("run.rrd"),
    );
    let (filter, frames) = match moment {
        Moment::Loading => ("ecpf", "1..480"),
        Moment::Tracking => ("pf", "1..480"),
        Moment::Writing => ("pf", "1..20"),
    };
    let mut args = vec![
        "run",
        "--seq",
        "walk",
        "--frames",
        frames,
        "--filter",
        filter,
        "--init",
        "gt",
        "--particles",
        "300",
        "--out",
        out.to_str().unwrap(),
        "--mcap",
        mcap.to_str().unwrap(),
    ];
    if cfg!(feature = "rerun") {
        args.extend(["--rrd", rrd.to_str().unwrap()]);
    }
    let mut run = Running::start(&args, &dir.join("cache"));
    run.wait_for(match moment {
        Moment::Loading => "describing",
        Moment::Tracking => " of 480)",
        Moment::Writing => "writing the outputs",
    });
    run.signal(signal);
    let (code, stderr) = run.finish();
    let done = complete_outputs(&out, &mcap, &rrd);
    match moment {
        Moment::Loading => {
            assert_eq!(code, Some(130), "{stderr}");
            assert_eq!(done, 0, "no frame is tracked while the exemplars load");
        }
        Moment::Tracking => {
            assert_eq!(code, Some(130), "{stderr}");
            assert!(done > 0 && done < 480, "{done} frames done");
        }
        // The frames were all done; the signal may land before the last file or after.
        Moment::Writing => {
            assert!(matches!(code, Some(0 | 130)), "{code:?}: {stderr}");
            assert_eq!(done, 20);
        }
    }
    assert_eq!(
        temporaries(dir),
        Vec::<std::path::PathBuf>::new(),
        "{stderr}"
    );
}

#[cfg(unix)]
#[test]
fn interrupted_while_the_exemplars_load_the_outputs_hold_no_frame() {
    interrupted_run(Moment::Loading, "INT");
}

#[cfg(unix)]
#[test]
fn interrupted_while_tracking_the_outputs_hold_the_frames_done() {
    interrupted_run(Moment::Tracking, "INT");
    interrupted_run(Moment::Tracking, "TERM");
}

#[cfg(unix)]
#[test]
fn interrupted_while_writing_the_outputs_are_complete() {
    interrupted_run(Moment::Writing, "INT");
}

#[cfg(unix)]
#[test]
fn a_second_ctrl_c_leaves_no_temporary_file() {
    let scratch = crate::Scratch::new("sig-twice");
    let dir = scratch.path();
    let (out, mcap) = (dir.join("results"), dir.join("run.mcap"));
    let mut run = Running::start(
        &[
            "run",
            "--seq",
            "walk",
            "--filter",
            "pf",
            "--init",
            "gt",
            "--particles",
            "300",
            "--out",
            out.to_str().unwrap(),
            "--mcap",
            mcap.to_str().unwrap(),
        ],
        &dir.join("cache"),
    );
    run.wait_for(" of 480)");
    run.signal("INT");
    run.signal("INT");
    let (code, stderr) = run.finish();
    assert_eq!(code, Some(130), "{stderr}");
    assert_eq!(
        temporaries(dir),
        Vec::<std::path::PathBuf>::new(),
        "{stderr}"
    );
    // Whatever was already in place is complete.
    if mcap.exists() {
        let bytes = std::fs::read(&mcap).unwrap();
        assert!(mcap::Summary::read(&bytes).unwrap().is_some());
    }
    if out.exists() {
        assert!(out.join("summary.json").is_file());
    }
}

#[test]
fn the_text_report_states_the_particles_and_their_effective_sample_size() {
    let json: serde_json::Value = {
        let mut args: Vec<&str> = SHORT_RUN.to_vec();
        args.push("--json");
        serde_json::from_slice(&run_ok(&args).stdout).unwrap()
    };
    let text = String::from_utf8(run_ok(&SHORT_RUN).stdout).unwrap();
    let ess = json["mean_effective_sample_size"].as_f64().unwrap();
    assert!(ess > 0.0 && ess <= 60.0, "ESS {ess} of 60 particles");
    let evaluations = json["likelihood_evaluations_per_frame"].as_f64().unwrap();
    let line = format!(
        "particles: 60, {evaluations:.0} likelihood evaluations a frame, effective sample size {ess:.1} on average"
    );
    assert!(
        text.lines().any(|l| l == line),
        "no line `{line}` in:\n{text}"
    );
}

#[test]
fn a_take_without_ground_truth_says_so_instead_of_n_a() {
    let scratch = crate::Scratch::new("no-gt");
    let seq = scratch.path().join("seq");
    run_ok(&[
        "synth",
        "--seq",
        "walk",
        "--frames",
        "1..6",
        "--out",
        seq.to_str().unwrap(),
    ]);
    let manifest = seq.join("sequence.json");
    let mut value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    value.as_object_mut().unwrap().remove("ground_truth");
    std::fs::write(&manifest, value.to_string()).unwrap();
    let out = run_ok(&[
        "run",
        "--input",
        seq.to_str().unwrap(),
        "--filter",
        "pf",
        "--particles",
        "40",
        "--quiet",
    ]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("not scored, the take has no ground truth"),
        "{text}"
    );
    assert!(!text.contains("n/a"), "{text}");
}

/// The default set of one commit is the same whatever the working folder and wherever the
/// binary lies (an installed copy): its training data is compiled in, no path is looked up.
#[test]
fn the_exemplar_set_does_not_depend_on_the_working_folder_or_the_binary_s_place() {
    let scratch = crate::Scratch::new("same-set");
    let dir = scratch.path();
    let installed = dir.join("bin/ecpf");
    std::fs::create_dir_all(installed.parent().unwrap()).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_ecpf"), &installed).unwrap();
    let mut outputs = Vec::new();
    for (k, (binary, cwd)) in [
        (
            std::path::PathBuf::from(env!("CARGO_BIN_EXE_ecpf")),
            dir.to_path_buf(),
        ),
        (installed.clone(), std::env::temp_dir()),
        (installed, dir.join("bin")),
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.join(format!("set{k}.ecpfx"));
        let result = Command::new(&binary)
            .current_dir(&cwd)
            .env_remove("ECPF_SHARED_DIR")
            .args([
                "exemplars",
                "build",
                "--target",
                "40",
                "--headings",
                "4",
                "--frames-per-motion",
                "2",
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            result.status.success(),
            "{}",
            String::from_utf8_lossy(&result.stderr)
        );
        let provenance: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(ecpf::exemplars::sidecar_path(&out)).unwrap(),
        )
        .unwrap();
        outputs.push((
            std::fs::read(&out).unwrap(),
            provenance["params_hash"].clone(),
        ));
    }
    assert!(outputs.windows(2).all(|w| w[0] == w[1]));
    // The CMU training walks are in it, from the binary itself.
    let provenance: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(ecpf::exemplars::sidecar_path(&dir.join("set0.ecpfx"))).unwrap(),
    )
    .unwrap();
    assert!(
        provenance["takes"].to_string().contains("cmu 131_01"),
        "{provenance}"
    );
}
