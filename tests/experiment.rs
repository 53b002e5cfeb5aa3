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
