//! The CLI: bad input fails with a clear message naming the field and value (never a panic);
//! `mpc-step` explains its command; `simulate` writes its outputs.

use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_risk-guidance"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).env("RUST_LOG", "warn").output().unwrap()
}

fn assert_clean_failure(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
}

fn write_scenario(dir: &Path, from: &str, to: &str) -> String {
    let yaml = risk_guidance::sim::DEFAULT_SCENARIO_YAML.replacen(from, to, 1);
    assert_ne!(
        yaml,
        risk_guidance::sim::DEFAULT_SCENARIO_YAML,
        "replacement {from:?} did not apply"
    );
    let p = dir.join("s.yaml");
    std::fs::write(&p, yaml).unwrap();
    p.display().to_string()
}

#[test]
fn bad_scenarios_name_the_field_and_value() {
    let d = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "route: [[6000.0, 33500.0],",
            "route: [[96000.0, 33500.0],",
            &["radars[0].route[0]", "96000", "outside the map"],
        ),
        (
            "start: { x_m: 2000.0, y_m: 22138.0, agl_m: 80.0 }",
            "start: { x_m: 2000.0, y_m: 22138.0, agl_m: 10.0 }",
            &["mission.start.agl_m", "10", "in terrain"],
        ),
        (
            "  speed_kmh: 600.0",
            "  speed_kmh: .nan",
            &["uav.speed_kmh", "NaN"],
        ),
        (
            "  vz_max_m_s: 8.0",
            "  vz_max_m_s: -8.0",
            &["uav.vz_max_m_s", "-8"],
        ),
        (
            "  sample_hz: 10.0",
            "  sample_hz: 10.0\n  warp_drive: true",
            &["unknown field", "warp_drive"],
        ),
        (
            "    speed_m_s: 8.0\n",
            "    speed_m_s: -1.0\n",
            &["radars[0].speed_m_s", "-1"],
        ),
        (
            "    cell_size_m: 30.0",
            "    cell_size_m: 0.0",
            &["terrain.synthetic.cell_size_m", "0"],
        ),
    ];
    for (from, to, needles) in cases {
        let p = write_scenario(d.path(), from, to);
        let out = run(&[
            "plan",
            "--scenario",
            &p,
            "--out",
            d.path().join("o").to_str().unwrap(),
        ]);
        assert_clean_failure(&out, needles);
    }
}

#[test]
fn bad_dems_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let not = d.path().join("not.tif");
    std::fs::write(&not, b"plain text").unwrap();
    let out = run(&[
        "simulate",
        "--dem",
        not.to_str().unwrap(),
        "--out",
        d.path().join("o").to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["not a TIFF", "not.tif"]);
    // A truncated real-format file.
    let t = risk_guidance::terrain::Terrain::new(
        40,
        40,
        30.0,
        vec![100.0; 1600],
        risk_guidance::geo::Georef::synthetic(),
    )
    .unwrap();
    let good = d.path().join("good.tif");
    risk_guidance::terrain::write_geotiff(
        &good,
        &t,
        risk_guidance::terrain::DemSampleFormat::F32,
        risk_guidance::terrain::WriteCompression::None,
        false,
        None,
    )
    .unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = d.path().join("cut.tif");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let out = run(&[
        "simulate",
        "--dem",
        cut.to_str().unwrap(),
        "--out",
        d.path().join("o").to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["cut.tif"]);
    // Missing file.
    let out = run(&["simulate", "--dem", "/nonexistent/dem.tif"]);
    assert_clean_failure(&out, &["dem.tif"]);
    // Zero and negative pixel size: patch the ModelPixelScale doubles (30.0) of a good file.
    let needle = 30.0f64.to_le_bytes();
    let pos = bytes
        .windows(8)
        .position(|w| w == needle)
        .expect("pixel scale in file");
    for (v, text) in [
        (0.0f64, "ModelPixelScale.x = 0"),
        (-30.0, "ModelPixelScale.x = -30"),
    ] {
        let mut b = bytes.clone();
        b[pos..pos + 8].copy_from_slice(&v.to_le_bytes());
        let p = d.path().join("px.tif");
        std::fs::write(&p, &b).unwrap();
        let out = run(&[
            "simulate",
            "--dem",
            p.to_str().unwrap(),
            "--out",
            d.path().join("o").to_str().unwrap(),
        ]);
        assert_clean_failure(&out, &[text]);
    }
    // Unsupported sample format: an RGB image.
    let rgb = d.path().join("rgb.tif");
    let mut enc = tiff::encoder::TiffEncoder::new(std::fs::File::create(&rgb).unwrap()).unwrap();
    enc.write_image::<tiff::encoder::colortype::RGB8>(4, 4, &[0u8; 48])
        .unwrap();
    let out = run(&[
        "simulate",
        "--dem",
        rgb.to_str().unwrap(),
        "--out",
        d.path().join("o").to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["unsupported sample format", "RGB"]);
}

#[test]
fn bad_cli_values_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let j = d.path().join("x.json");
    let out = run(&[
        "mpc-step",
        "--time",
        "0",
        "--state",
        "1,2,nan,4",
        "--json",
        j.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["--state", "finite"]);
    let out = run(&[
        "mpc-step",
        "--time",
        "0",
        "--state",
        "99999,2,0,900",
        "--json",
        j.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["outside the map"]);
    let out = run(&[
        "mpc-step",
        "--time",
        "0",
        "--state",
        "461.07,66.67,0.12,1e300",
        "--json",
        j.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, &["--state", "1e300", "m ASL"]);
    let out = run(&["simulate", "--trials", "0"]);
    assert_clean_failure(&out, &["--trials"]);
    let out = run(&["simulate", "--method", "a-star-mpc"]);
    assert_clean_failure(&out, &["--method", "a-star-mpc", "theta-star-mpc"]);
}

#[test]
fn mpc_step_explains_its_command() {
    let d = tempfile::tempdir().unwrap();
    let j = d.path().join("step.json");
    // The default start: row 461.07, col 66.67 (x 2000, y 22138), heading towards the goal.
    let sc = risk_guidance::sim::Scenario::embedded_default().unwrap();
    let st = format!(
        "{},{},{},{}",
        sc.start.r, sc.start.c, sc.start.psi_rad, sc.start.h_asl_m
    );
    let out = run(&[
        "mpc-step",
        "--time",
        "0",
        "--state",
        &st,
        "--prev-control",
        "0,0",
        "--json",
        j.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
    // Strict (the default): (9 rates + the pursuit law) x 5 vertical laws per segment.
    assert_eq!(v["altitude_model"], "strict");
    assert_eq!(v["candidate_count"], 2500);
    let rollouts = v["rollouts"].as_array().unwrap();
    assert_eq!(rollouts.len(), 2500);
    let feasible: Vec<&serde_json::Value> =
        rollouts.iter().filter(|r| r["feasible"] == true).collect();
    assert_eq!(
        v["feasible_count"].as_u64().unwrap() as usize,
        feasible.len()
    );
    assert!(!feasible.is_empty());
    // The command is the first step of the cheapest feasible rollout (ties: lowest index).
    let best = feasible
        .iter()
        .min_by(|a, b| {
            a["cost"]
                .as_f64()
                .unwrap()
                .total_cmp(&b["cost"].as_f64().unwrap())
        })
        .unwrap();
    assert_eq!(
        v["control"]["heading_rate_rad_s"],
        best["first_step"]["heading_rate_rad_s"]
    );
    assert_eq!(
        v["control"]["climb_rate_m_s"],
        best["first_step"]["climb_rate_m_s"]
    );
    // Infeasible rollouts say why and where.
    for r in rollouts.iter().filter(|r| r["feasible"] == false) {
        assert!(r["reject_reason"].is_string() && r["reject_step"].as_u64().unwrap() >= 1);
    }
    assert_eq!(v["predicted_radars"].as_array().unwrap().len(), 12);
    assert!(v["min_margin"].as_f64().unwrap() > 0.0);
}

#[test]
fn simulate_writes_summary_csv_and_figures() {
    let d = tempfile::tempdir().unwrap();
    let o = d.path().join("sim");
    let out = run(&["simulate", "--out", o.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    let t = &v["trials"][0];
    for k in [
        "success",
        "reached_goal",
        "exposure_time_s",
        "total_time_s",
        "path_length_m",
        "los_visible_s",
        "min_margin",
    ] {
        assert!(!t[k].is_null(), "summary lacks {k}");
    }
    for k in ["mean", "p95", "max"] {
        assert!(v["mpc_solve_ms"][k].as_f64().unwrap() > 0.0);
    }
    let csv = std::fs::read_to_string(o.join("trajectory_000.csv")).unwrap();
    assert!(csv.lines().count() > 100);
    for f in [
        "risk_heatmap.png",
        "terrain_3d.png",
        "metric.png",
        "los.png",
        "sigma.png",
    ] {
        let b = std::fs::read(o.join(f)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{f}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("success 1/1"), "{stdout}");
}

#[test]
fn mpc_step_refuses_bad_saved_inputs_by_name() {
    let d = tempfile::tempdir().unwrap();
    let j = d.path().join("x.json");
    let j = j.to_str().unwrap();
    let missing = d.path().join("missing.csv");
    let out = run(&[
        "mpc-step",
        "--trajectory",
        missing.to_str().unwrap(),
        "--row",
        "0",
        "--json",
        j,
    ]);
    assert_clean_failure(&out, &["missing.csv"]);
    // A trajectory row with a NaN altitude and a reference whose arc length runs backwards.
    let header = "t_s,x_m,y_m,row,col,heading_rad,h_asl_m,h_agl_m,heading_rate_rad_s,climb_rate_m_s,metric_over_eta,los,sigma_m2\n";
    let traj = d.path().join("t.csv");
    std::fs::write(
        &traj,
        format!("{header}0.0,2000,22138,461.07,66.67,0.12,NaN,80,0,0,0,0,1\n"),
    )
    .unwrap();
    let out = run(&[
        "mpc-step",
        "--trajectory",
        traj.to_str().unwrap(),
        "--row",
        "0",
        "--json",
        j,
    ]);
    assert_clean_failure(&out, &["--state", "finite"]);
    let out = run(&[
        "mpc-step",
        "--trajectory",
        traj.to_str().unwrap(),
        "--row",
        "5",
        "--json",
        j,
    ]);
    assert_clean_failure(&out, &["--row", "5"]);
    let reference = d.path().join("r.csv");
    std::fs::write(
        &reference,
        "s_m,x_m,y_m,row,col,h_asl_m,eta_s,margin\n0,0,0,461,66,900,0,1\n-5,0,0,461,67,900,1,1\n",
    )
    .unwrap();
    let out = run(&[
        "mpc-step",
        "--time",
        "0",
        "--state",
        "461.07,66.67,0.12,860",
        "--reference",
        reference.to_str().unwrap(),
        "--json",
        j,
    ]);
    assert_clean_failure(&out, &["r.csv", "s_m = -5", "decreases"]);
    let out = run(&[
        "mpc-step",
        "--trajectory",
        traj.to_str().unwrap(),
        "--json",
        j,
    ]);
    assert_clean_failure(&out, &["--row"]);
}
