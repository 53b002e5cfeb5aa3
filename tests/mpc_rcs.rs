//! The §4.4 dynamic-RCS ablation's MPC (`mpc.rcs: max`): with `σ_max` at every aspect no
//! rollout is feasible that the `σ(α)` MPC rejects (`σ(α) ≤ σ_max`, so every metric is at
//! least as large), and along a flight of the default scenario some rollouts are feasible
//! only with `σ(α)` — the heading-dependent RCS is what admits them. The suites that run the
//! ablation and the RCS sensitivity build the variants they name.

mod common;

use risk_guidance::mpc::{ContinuousCheck, Control, Mpc, MpcParams, MpcRcs};
use risk_guidance::radar::TrackForecast;
use risk_guidance::rcs::RcsModel;
use risk_guidance::sim::experiment::Suite;
use risk_guidance::sim::{Scenario, radar_truth, run_trial, tracks_at};

#[test]
fn sigma_max_everywhere_admits_a_subset_of_the_aspect_rollouts() {
    let sc = Scenario::embedded_default().unwrap();
    let r = run_trial(&sc, 1, &|_| {}).unwrap();
    let truth = radar_truth(&sc, 1);
    // Every rollout evaluated at its checks (no branch and bound; no certification of the
    // cheapest, which marks some infeasible depending on which is cheapest), nothing carried
    // between updates.
    let aspect = MpcParams {
        branch_and_bound: false,
        replay_previous: false,
        continuous_check: ContinuousCheck::Off,
        ..sc.mpc
    };
    let max = MpcParams {
        rcs: MpcRcs::Max,
        ..aspect
    };
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let (mut only_aspect, mut both, mut updates) = (0usize, 0usize, 0usize);
    let mut prev = Control::default();
    for (k, s) in r.samples.iter().enumerate().step_by(per_update * 2) {
        let tracks = tracks_at(&sc, &truth, s.t_s);
        let fc = TrackForecast::new(&sc.terrain, &tracks);
        let input = common::mpc_input(&sc, &sc.terrain, s, prev, &r.reference, &fc);
        let (mut a, mut m) = (Mpc::new(aspect), Mpc::new(max));
        a.update(&input);
        m.update(&input);
        let (ra, rm) = (a.last_rollouts(), m.last_rollouts());
        assert_eq!(ra.len(), rm.len());
        for (x, y) in ra.iter().zip(rm) {
            assert_eq!((x.first, x.second), (y.first, y.second));
            assert!(
                !y.feasible || x.feasible,
                "rollout {}/{} at t={} feasible with sigma_max but not with sigma(alpha)",
                x.first,
                x.second,
                s.t_s
            );
            only_aspect += (x.feasible && !y.feasible) as usize;
            both += (x.feasible && y.feasible) as usize;
        }
        prev = r.samples.get(k + 1).map(|n| n.control).unwrap_or(prev);
        updates += 1;
    }
    eprintln!(
        "{updates} updates: {both} rollouts feasible with both, {only_aspect} only with sigma(alpha)"
    );
    assert!(both > 0, "rollouts feasible under both models");
    assert!(
        only_aspect > 0,
        "the heading-dependent RCS admits rollouts that sigma_max rejects"
    );
}

#[test]
fn rcs_suites_build_the_variants_they_name() {
    let sc = Scenario::embedded_default().unwrap();
    let v = Suite::Rcs.variants(&sc);
    assert_eq!(v.len(), 2);
    assert_eq!(v[0].1.mpc.rcs, MpcRcs::Aspect);
    assert_eq!(v[1].1.mpc.rcs, MpcRcs::Max);
    // The world and the evaluator keep sigma(alpha): only the MPC changes.
    for (_, s) in &v {
        assert_eq!(s.detection.rcs, sc.detection.rcs);
        assert_eq!(s.detection.eta(), sc.detection.eta());
    }
    let v = Suite::RcsSensitivity.variants(&sc);
    let labels: Vec<&str> = v.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(
        labels,
        [
            "sigma_ref 1 m2",
            "sigma_ref 2 m2",
            "sigma_ref 4 m2",
            "sigma_front 0.05 m2",
            "sigma_front 0.2 m2"
        ]
    );
    let eta = sc.detection.eta();
    for (label, s) in &v {
        // eta is kept (the peak power scaled with sigma_ref): within rounding.
        assert!(
            (s.detection.eta() / eta - 1.0).abs() < 1e-12,
            "{label}: eta {}",
            s.detection.eta()
        );
        let want: f64 = label.split(' ').nth(1).unwrap().parse().unwrap();
        if label.starts_with("sigma_ref") {
            assert_eq!(s.detection.equation.sigma_ref_m2, want);
            assert_eq!(s.detection.rcs, sc.detection.rcs);
        } else {
            assert_eq!(s.detection.rcs.sigma_front_m2, want);
            assert_eq!(s.detection.equation, sc.detection.equation);
        }
        // The broadside detection range follows sigma_ref: R = R_max (sigma_side / sigma_ref)^(1/4).
        let r_side = s.detection.equation.r_max_m
            * (s.detection.rcs.sigma_side_m2 / s.detection.equation.sigma_ref_m2).powf(0.25);
        assert!(r_side <= s.detection.equation.r_max_m + 1e-9);
    }
}

#[test]
fn fixed_at_max_is_sigma_max_at_every_aspect() {
    let rcs = RcsModel {
        sigma_front_m2: 0.1,
        sigma_side_m2: 1.0,
    };
    let f = rcs.fixed_at_max();
    for k in 0..=180 {
        let a = (k as f64).to_radians();
        assert_eq!(f.sigma(a), rcs.sigma_max());
        assert!(rcs.sigma(a) <= f.sigma(a));
    }
}
