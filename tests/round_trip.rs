//! Outputs round-trip: CSV files read back bit for bit, and `mpc-step` rebuilt from a saved
//! trajectory row, reference and update history gives exactly the command the closed loop flew.

use risk_guidance::app::{self, HistoryUpdate, MpcStepRequest};
use risk_guidance::kinematics::AltitudeModel;
use risk_guidance::mpc::MpcMode;
use risk_guidance::report::{self, ReferenceRow, TrajectoryRow};
use risk_guidance::sim::experiment::ExperimentRow;
use risk_guidance::sim::{Scenario, run_trial};

#[test]
fn trajectory_and_reference_csv_read_back_exactly_under_clip() {
    // Under clip a sample sits exactly on the 35 m floor; it must read back on it, not below.
    let mut sc = Scenario::embedded_default().unwrap();
    sc.sim.altitude_model = AltitudeModel::Clip;
    let r = run_trial(&sc, 2, &|_| {}).unwrap();
    let d = tempfile::tempdir().unwrap();
    let rows = report::trajectory_rows(&sc, &r);
    let f = d.path().join("trajectory.csv");
    report::write_csv(&f, &rows).unwrap();
    let back: Vec<TrajectoryRow> = report::read_csv(&f).unwrap();
    assert_eq!(back, rows);
    for (b, s) in back.iter().zip(&r.samples) {
        assert_eq!(b.h_asl_m.to_bits(), s.state.h_asl_m.to_bits());
        assert_eq!(b.t_s.to_bits(), s.t_s.to_bits());
    }
    let h_min = sc.limits.h_min_agl_m;
    assert!(
        back.iter().all(|b| b.h_agl_m >= h_min - 1e-9),
        "a clipped sample read back below h_min"
    );
    let f = d.path().join("reference.csv");
    report::write_csv(
        &f,
        &report::reference_rows(sc.terrain.geometry(), &r.reference),
    )
    .unwrap();
    let path = report::read_reference_csv(&f, sc.terrain.cell_size_m()).unwrap();
    assert_eq!(path, r.reference);
    let rows: Vec<ReferenceRow> = report::read_csv(&f).unwrap();
    assert_eq!(rows.len(), r.reference.points.len());
}

#[test]
fn trials_csv_keeps_every_character_of_an_error() {
    let row = ExperimentRow {
        variant: "nominal".into(),
        method: "Risk-A*-MPC".into(),
        trial: 3,
        seed: 4,
        success: false,
        reached_goal: false,
        total_time_s: 0.1 + 0.2,
        path_length_m: 49717.123456789,
        exposure_time_s: 0.0,
        los_visible_s: 2.5,
        min_margin: 1.0 / 3.0,
        infeasible_updates: 2,
        uncovered_updates: 1,
        below_min_time_s: 0.0,
        above_max_time_s: 1e-300,
        min_agl_m: -0.0,
        crashed: false,
        dense_exposure_time_s: 0.0,
        dense_peak_metric_ratio: 0.031,
        exposed_at_start: true,
        solve_ms: vec![1.0, 2.0],
        truth_fingerprint: u64::MAX,
        error: Some("no path, \"really\"\nsecond line; third, part".into()),
    };
    let mut ok = row.clone();
    ok.error = None;
    let rows = vec![row, ok];
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("trials.csv");
    report::write_csv(&f, &rows).unwrap();
    let back: Vec<ExperimentRow> = report::read_csv(&f).unwrap();
    // The solve-time series is not a column (summary statistics live in the tables).
    let strip = |v: &[ExperimentRow]| {
        v.iter()
            .cloned()
            .map(|mut r| {
                r.solve_ms.clear();
                r
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&back), strip(&rows));
}

#[test]
fn mpc_step_from_a_saved_row_reproduces_the_flown_command() {
    let sc = Scenario::embedded_default().unwrap();
    let seed = 3;
    let r = run_trial(&sc, seed, &|_| {}).unwrap();
    assert_eq!(
        r.replans, 0,
        "the check needs the first reference to be the only one"
    );
    let d = tempfile::tempdir().unwrap();
    let (ft, fr) = (d.path().join("t.csv"), d.path().join("r.csv"));
    report::write_csv(&ft, &report::trajectory_rows(&sc, &r)).unwrap();
    report::write_csv(
        &fr,
        &report::reference_rows(sc.terrain.geometry(), &r.reference),
    )
    .unwrap();
    let rows: Vec<TrajectoryRow> = report::read_csv(&ft).unwrap();
    let reference = report::read_reference_csv(&fr, sc.terrain.cell_size_m()).unwrap();
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let updates = (rows.len() - 1) / per_update;
    assert!(updates > 40, "{updates} updates");
    for k in [0, 1, 9, 23, updates - 1] {
        let row = k * per_update;
        let mut req = app::request_from_trajectory(&sc, &rows, row, None).unwrap();
        assert_eq!(req.history.len(), k);
        req.seed = seed;
        req.reference = Some(reference.clone());
        let rep = app::mpc_step(&sc, &req).unwrap();
        let flown = &rows[row + 1];
        assert_eq!(
            (
                rep.control.heading_rate_rad_s.to_bits(),
                rep.control.climb_rate_m_s.to_bits()
            ),
            (
                flown.heading_rate_rad_s.to_bits(),
                flown.climb_rate_m_s.to_bits()
            ),
            "update {k} (row {row})"
        );
        assert_eq!(rep.reference, "given");
    }
    // Without the history the tracker starts afresh; the request still names its row's state.
    let req = app::request_from_trajectory(&sc, &rows, 5 * per_update, Some(0)).unwrap();
    assert!(req.history.is_empty());
    assert_eq!(
        req.state.h_asl_m.to_bits(),
        rows[5 * per_update].h_asl_m.to_bits()
    );
    let e = app::request_from_trajectory(&sc, &rows, 2 * per_update, Some(3)).unwrap_err();
    assert!(e.to_string().contains("--history"), "{e}");
    let e = app::request_from_trajectory(&sc, &rows, rows.len(), None).unwrap_err();
    assert!(e.to_string().contains("--row"), "{e}");
}

#[test]
fn a_history_without_progress_puts_mpc_step_in_stall_mode() {
    let sc = Scenario::embedded_default().unwrap();
    let fresh = MpcStepRequest {
        time_s: 12.0,
        state: sc.start,
        prev_control: Default::default(),
        seed: 0,
        reference: None,
        history: Vec::new(),
    };
    let rep = app::mpc_step(&sc, &fresh).unwrap();
    assert_eq!(rep.mode, MpcMode::Normal);
    // The same place at the four updates before: no progress over the stall window.
    let mut stuck = fresh.clone();
    stuck.history = (0..sc.mpc.stall.window_updates)
        .map(|k| HistoryUpdate {
            time_s: k as f64 * sc.mpc.dt_s,
            state: sc.start,
            prev_control: Default::default(),
        })
        .collect();
    let rep = app::mpc_step(&sc, &stuck).unwrap();
    assert_eq!(rep.mode, MpcMode::Stall, "{:?}", rep.reason);
    assert_eq!(rep.history_updates, sc.mpc.stall.window_updates);
}
