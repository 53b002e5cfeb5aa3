//! The experiment runner: every method of a trial flies against the same radar realization;
//! different trials get different realizations; results do not depend on the thread count.

use risk_guidance::sim::Scenario;
use risk_guidance::sim::experiment::{Suite, run_experiment, tables_markdown};

fn short_default() -> Scenario {
    let mut sc = Scenario::embedded_default().unwrap();
    sc.sim.max_time_s = 45.0; // a few MPC updates per run: this test is about bookkeeping
    sc
}

#[test]
fn every_method_of_a_trial_sees_the_same_realization() {
    let sc = short_default();
    let rows = run_experiment(&sc, Suite::Ablation, 3, 11, 2, &|| {});
    assert_eq!(rows.len(), 3 * 3);
    for k in 0..3 {
        let fp: Vec<u64> = rows
            .iter()
            .filter(|r| r.trial == k)
            .map(|r| r.truth_fingerprint)
            .collect();
        assert_eq!(fp.len(), 3);
        assert!(fp.iter().all(|&f| f == fp[0]), "trial {k}: {fp:?}");
        assert!(
            rows.iter()
                .filter(|r| r.trial == k)
                .all(|r| r.seed == 11 + k as u64)
        );
    }
    let firsts: Vec<u64> = (0..3)
        .map(|k| {
            rows.iter()
                .find(|r| r.trial == k)
                .unwrap()
                .truth_fingerprint
        })
        .collect();
    assert!(
        firsts[0] != firsts[1] && firsts[1] != firsts[2],
        "trials must differ: {firsts:?}"
    );
    // Same rows (but solve times) on one thread.
    let one = run_experiment(&sc, Suite::Ablation, 3, 11, 1, &|| {});
    for (a, b) in rows.iter().zip(&one) {
        assert_eq!(
            (a.trial, &a.method, a.truth_fingerprint),
            (b.trial, &b.method, b.truth_fingerprint)
        );
        assert_eq!(a.total_time_s.to_bits(), b.total_time_s.to_bits());
        assert_eq!(a.path_length_m.to_bits(), b.path_length_m.to_bits());
    }
    let md = tables_markdown(&rows, "test");
    assert!(
        md.contains("| Risk-A*-MPC |")
            && md.contains("| MPC alone |")
            && md.contains("| Risk-A* alone |")
    );
    assert!(md.contains("Welch"));
}

/// The tables' paper semantics: SR (paper) counts a trial with an update without a feasible
/// rollout as a failure; T and L average only the trials that reached the goal.
#[test]
fn tables_report_paper_sr_and_goal_reaching_means() {
    use risk_guidance::sim::experiment::ExperimentRow;
    let row =
        |trial: usize, success: bool, reached: bool, t: f64, infeasible: usize| ExperimentRow {
            variant: "v".into(),
            method: "Risk-A*-MPC".into(),
            trial,
            seed: trial as u64,
            success,
            reached_goal: reached,
            total_time_s: t,
            path_length_m: 10.0 * t,
            exposure_time_s: 0.0,
            los_visible_s: 0.0,
            min_margin: 1.0,
            infeasible_updates: infeasible,
            uncovered_updates: 0,
            below_min_time_s: 0.0,
            above_max_time_s: 0.0,
            min_agl_m: 50.0,
            crashed: false,
            dense_exposure_time_s: 0.0,
            dense_peak_metric_ratio: 0.0,
            exposed_at_start: false,
            solve_ms: vec![1.0],
            truth_fingerprint: 0,
            error: None,
        };
    // Two successes (one after 2 fallback updates), one time-out at the 900 s limit.
    let rows = vec![
        row(0, true, true, 100.0, 0),
        row(1, true, true, 200.0, 2),
        row(2, false, false, 900.0, 0),
    ];
    let md = tables_markdown(&rows, "t");
    let line = md
        .lines()
        .find(|l| l.starts_with("| Risk-A*-MPC | 2/3 |"))
        .unwrap_or_else(|| panic!("no SR 2/3 row in:\n{md}"));
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    assert_eq!(cells[3], "1/3", "SR (paper): {line}");
    // T over the two goal-reaching trials: mean 150, not 400.
    assert!(cells[4].starts_with("150.0 ± 70.7"), "T: {line}");
    assert!(cells[7].starts_with("1500 ± 707"), "L: {line}");
}

mod shards {
    use super::short_default;
    use risk_guidance::app::{self, AppError, ExperimentOptions};
    use risk_guidance::sim::experiment::{Shard, Suite};
    use std::path::{Path, PathBuf};

    fn opts(out: &Path, shard: Option<Shard>) -> ExperimentOptions {
        ExperimentOptions {
            suite: Suite::Ablation,
            trials: 5,
            seed: 7,
            jobs: 2,
            out: out.to_path_buf(),
            figures: false,
            shard,
        }
    }

    /// `tables.md` without the MPC solve-time table (wall times).
    fn without_solve_times(md: &str) -> String {
        let mut keep = Vec::new();
        let mut skipping = false;
        for line in md.lines() {
            if line.starts_with("MPC solve time per update") {
                skipping = true;
            } else if skipping && !(line.starts_with('|') || line.is_empty()) {
                skipping = false;
            }
            if !skipping {
                keep.push(line);
            }
        }
        keep.join("\n")
    }

    fn read(p: PathBuf) -> String {
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    #[test]
    fn three_shards_merge_into_the_single_run() {
        let sc = short_default();
        let d = tempfile::tempdir().unwrap();
        let whole = d.path().join("whole");
        app::experiment(&sc, &opts(&whole, None), &|| {}).unwrap();
        let shard_dirs: Vec<PathBuf> = (0..3).map(|i| d.path().join(format!("s{i}"))).collect();
        // Shards run in any order, each with another thread count.
        for i in [2, 0, 1] {
            let mut o = opts(&shard_dirs[i], Some(Shard { index: i, count: 3 }));
            o.jobs = 1 + i % 2;
            let out = app::experiment(&sc, &o, &|| {}).unwrap();
            let trials: Vec<usize> = out.rows.iter().map(|r| r.trial).collect();
            assert!(trials.iter().all(|k| k % 3 == i), "shard {i}: {trials:?}");
        }
        let merged = d.path().join("merged");
        // Directory order on the command line does not matter either.
        let given = vec![
            shard_dirs[1].clone(),
            shard_dirs[2].clone(),
            shard_dirs[0].clone(),
        ];
        let m = app::experiment_merge(&given, &merged).unwrap();
        assert_eq!(m.rows.len(), 3 * 5);
        for f in ["trials.csv", "summary.json"] {
            assert!(
                read(whole.join(f)) == read(merged.join(f)),
                "{f} of the merge differs from the single run"
            );
        }
        let (a, b) = (
            read(whole.join("tables.md")),
            read(merged.join("tables.md")),
        );
        assert_eq!(without_solve_times(&a), without_solve_times(&b));
        assert!(a.contains("MPC solve time") && b.contains("MPC solve time"));
        // The solve-time table counts the same updates (its values are wall times).
        let updates = |md: &str| -> Vec<String> {
            md.lines()
                .skip_while(|l| !l.starts_with("MPC solve time"))
                .filter(|l| l.starts_with("| ") && !l.starts_with("| Method"))
                .map(|l| l.rsplit('|').nth(1).unwrap().trim().to_string())
                .collect()
        };
        assert_eq!(updates(&a), updates(&b));
        assert!(!updates(&a).is_empty());
        assert_eq!(
            read(whole.join("solve_times.csv")).lines().count(),
            read(merged.join("solve_times.csv")).lines().count()
        );
    }

    fn merge_err(dirs: &[PathBuf], out: &Path) -> (PathBuf, &'static str, String) {
        match app::experiment_merge(dirs, out) {
            Err(AppError::Merge {
                dir,
                field,
                message,
            }) => (dir, field, message),
            Err(e) => panic!("expected a merge error, got {e}"),
            Ok(_) => panic!("merge of {dirs:?} succeeded"),
        }
    }

    #[test]
    fn merge_refuses_missing_duplicate_and_foreign_shards() {
        let mut sc = short_default();
        sc.sim.max_time_s = 10.0;
        let d = tempfile::tempdir().unwrap();
        let dir = |n: &str| d.path().join(n);
        let run = |sc: &risk_guidance::sim::Scenario, name: &str, i: usize, n: usize, seed: u64| {
            let mut o = opts(&dir(name), Some(Shard { index: i, count: n }));
            o.trials = 2;
            o.seed = seed;
            app::experiment(sc, &o, &|| {}).unwrap();
        };
        run(&sc, "a0", 0, 2, 7);
        run(&sc, "a1", 1, 2, 7);
        run(&sc, "b1", 1, 2, 8);
        let mut other = sc.clone();
        other.limits.speed_mps *= 0.9;
        run(&other, "c1", 1, 2, 7);
        let out = dir("out");

        let (_, field, msg) = merge_err(&[dir("a0")], &out);
        assert_eq!(field, "shard.index");
        assert!(msg.contains("shard 1/2 is missing"), "{msg}");

        let (_, field, msg) = merge_err(&[dir("a0"), dir("a1"), dir("a1")], &out);
        assert_eq!(field, "shard.index");
        assert!(msg.contains("also in"), "{msg}");

        let (bad, field, msg) = merge_err(&[dir("a0"), dir("b1")], &out);
        assert_eq!((bad, field), (dir("b1"), "seed"));
        assert!(msg.contains('8') && msg.contains('7'), "{msg}");

        let (bad, field, _) = merge_err(&[dir("a0"), dir("c1")], &out);
        assert_eq!((bad, field), (dir("c1"), "scenario_fingerprint"));

        let (bad, field, msg) = merge_err(&[dir("a0"), d.path().to_path_buf()], &out);
        assert_eq!((bad, field), (d.path().to_path_buf(), "shard.json"));
        assert!(msg.contains("not a shard directory"), "{msg}");

        // A truncated trials.csv is caught, not merged.
        let csv = dir("a1").join("trials.csv");
        let text = std::fs::read_to_string(&csv).unwrap();
        let cut: Vec<&str> = text.lines().collect();
        std::fs::write(&csv, cut[..cut.len() - 1].join("\n") + "\n").unwrap();
        let (bad, field, msg) = merge_err(&[dir("a0"), dir("a1")], &out);
        assert_eq!((bad, field), (dir("a1"), "trials.csv"), "{msg}");
        assert!(
            !out.join("tables.md").exists(),
            "nothing is written on error"
        );
    }

    #[test]
    fn shard_specs_parse_and_slice() {
        let s = Shard::parse("2/5").unwrap();
        assert_eq!(s.trials(12), vec![2, 7]);
        assert_eq!(s.to_string(), "2/5");
        for bad in ["5/5", "1", "-1/3", "0/0", "a/2", "1/x", "0/100001"] {
            let e = Shard::parse(bad).unwrap_err();
            assert_eq!(e.value, bad);
        }
        // Every trial in exactly one shard.
        let mut all: Vec<usize> = (0..4)
            .flat_map(|i| Shard { index: i, count: 4 }.trials(10))
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
    }
}
