//! Whole MPC updates agree between the fast path (fast LOS, LOS answers shared between rollouts
//! on one horizontal track) and the oracle (reference sampled LOS, nothing shared): every
//! rollout's feasible flag and rejection, and the chosen control, over the states of closed-loop
//! flights (the default scenario and, when the fixtures are present, Big Tujunga).

mod common;

use risk_guidance::mpc::{Control, Mpc, RolloutEval};
use risk_guidance::radar::TrackForecast;
use risk_guidance::sim::{Scenario, lattice_tracks, radar_truth, run_trial, tracks_at};
use risk_guidance::terrain::LosMode;

/// Compares every `stride`-th update of the flight; `RISK_GUIDANCE_MPC_DIFF_STRIDE` overrides
/// it for longer runs (1 = every update; CI keeps the default).
fn compare(sc: &Scenario, seed: u64, stride: usize) -> usize {
    let stride = std::env::var("RISK_GUIDANCE_MPC_DIFF_STRIDE")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&v: &usize| v >= 1)
        .unwrap_or(stride);
    let n = compare_with(sc, seed, stride, 0, &|_| true).0;
    eprintln!("stride {stride}: {n} updates compared");
    n
}

/// Compares `(updates, fallback updates, updates where the certificate refused a rollout)`
/// along the flight (the updates at times `keep` accepts), with `extra` lattice radars added
/// to the scenario's in every compared update.
fn compare_with(
    sc: &Scenario,
    seed: u64,
    stride: usize,
    extra: usize,
    keep: &dyn Fn(f64) -> bool,
) -> (usize, usize, usize) {
    let r = run_trial(sc, seed, &|_| {}).unwrap();
    let reference_terrain = sc.terrain.clone().with_los_mode(LosMode::Reference);
    assert_eq!(sc.terrain.los_mode(), LosMode::Fast);
    let truth = radar_truth(sc, seed);
    assert!(sc.mpc.share_los);
    let oracle = risk_guidance::mpc::MpcParams {
        share_los: false,
        ..sc.mpc
    };
    let (mut fast, mut slow) = (Mpc::new(sc.mpc), Mpc::new(oracle));
    // The oracle's fallback evaluates every rollout exactly; the fast path only those that can
    // still be chosen (two passes with a violation-count cutoff).
    slow.set_exhaustive_fallback(true);
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let mut compared = 0;
    let mut fallbacks = 0;
    let mut pruned_total = 0;
    let mut uncertified = 0;
    let mut prev = Control::default();
    for (k, s) in r.samples.iter().enumerate().step_by(per_update * stride) {
        if !keep(s.t_s) {
            prev = r.samples.get(k + 1).map(|n| n.control).unwrap_or(prev);
            continue;
        }
        let mut tracks = tracks_at(sc, &truth, s.t_s);
        tracks.extend(lattice_tracks(sc, extra, s.t_s));
        let mut outs = Vec::new();
        for (mpc, terrain) in [(&mut fast, &sc.terrain), (&mut slow, &reference_terrain)] {
            let fc = TrackForecast::new(terrain, &tracks);
            let out = mpc.update(&common::mpc_input(sc, terrain, s, prev, &r.reference, &fc));
            outs.push(out);
        }
        assert_eq!(outs[0].control, outs[1].control, "update at t={}", s.t_s);
        assert_eq!(outs[0].feasible, outs[1].feasible);
        assert_eq!(outs[0].status.best_cost, outs[1].status.best_cost);
        assert_eq!(outs[0].status.feasible_count, outs[1].status.feasible_count);
        assert_eq!(outs[0].status.min_margin, outs[1].status.min_margin);
        assert_eq!(outs[0].status.mode, outs[1].status.mode);
        assert_eq!(outs[0].status.reason, outs[1].status.reason);
        assert_eq!(
            outs[0].status.min_agl_bound_m,
            outs[1].status.min_agl_bound_m
        );
        assert_eq!(outs[0].predicted, outs[1].predicted);
        assert_eq!(outs[0].status.uncertified, outs[1].status.uncertified);
        assert_eq!(
            outs[0].status.uncertainty_uncovered,
            outs[1].status.uncertainty_uncovered
        );
        uncertified += (outs[0].status.uncertified > 0) as usize;
        let (a, b) = (fast.last_rollouts(), slow.last_rollouts());
        assert_eq!(a.len(), b.len());
        fallbacks += (!outs[0].feasible) as usize;
        if !outs[0].feasible {
            ranked_out_after_best(a, b, sc, s.t_s);
        }
        let pruned = a.iter().filter(|x| x.pruned).count();
        pruned_total += pruned;
        assert!(
            b.iter().all(|y| !y.pruned),
            "the exhaustive oracle prunes nothing"
        );
        for (x, y) in a.iter().zip(b) {
            assert_eq!(
                (x.feasible, x.reject),
                (y.feasible, y.reject),
                "rollout {}/{} at t={}",
                x.first,
                x.second,
                s.t_s
            );
            if outs[0].feasible {
                assert_eq!(x.peak_ratio, y.peak_ratio);
            }
            if x.skipped && !outs[0].feasible {
                // Ranked out by the fallback's bounds: exact terrain figures, a lower bound of
                // the violations (checked against the exhaustive rank below).
                assert_eq!(
                    (x.terrain_violations, x.min_agl_bound_m),
                    (y.terrain_violations, y.min_agl_bound_m)
                );
                assert!(x.violations <= y.violations);
            } else if !x.pruned {
                // Counted exactly in the fallback's first pass (and in normal updates, up to
                // the first violation on both paths).
                assert_eq!(
                    (x.violations, x.terrain_violations, x.min_agl_bound_m),
                    (y.violations, y.terrain_violations, y.min_agl_bound_m),
                    "rollout {}/{} at t={}",
                    x.first,
                    x.second,
                    s.t_s
                );
            } else if x.violations == 0 {
                // Left out as not terrain-safe (nothing counted): its exact AGL bound is below
                // h_min, and so is the fast path's (partial: at or above the exact one).
                let h_min = sc.limits.h_min_agl_m;
                assert!(
                    y.min_agl_bound_m < h_min
                        && x.min_agl_bound_m < h_min
                        && x.min_agl_bound_m >= y.min_agl_bound_m,
                    "rollout {}/{} left out as not terrain-safe: bounds {} / {}",
                    x.first,
                    x.second,
                    x.min_agl_bound_m,
                    y.min_agl_bound_m
                );
            } else {
                // A pruned rollout had more detection violations than the one flown; what was
                // counted of them (its first segment's, and a lower bound of the rest, or the
                // checks counted before the cutoff) is at most the exhaustive count.
                assert!(
                    y.violations - y.terrain_violations > 0,
                    "pruned rollout {}/{} without detections",
                    x.first,
                    x.second
                );
                assert_counted_at_most(x, y, &format!("t={}", s.t_s));
            }
        }
        prev = r.samples.get(k + 1).map(|n| n.control).unwrap_or(prev);
        compared += 1;
    }
    eprintln!(
        "{compared} updates, {fallbacks} fallbacks, {pruned_total} rollouts pruned, \
         {uncertified} with a rollout refused by the certificate"
    );
    (compared, fallbacks, uncertified)
}

#[test]
fn mpc_decisions_are_identical_with_the_reference_los_on_the_default_scenario() {
    let sc = Scenario::embedded_default().unwrap();
    let n = compare(&sc, 1, 3);
    assert!(n >= 20, "{n} updates compared");
}

/// Big Tujunga seed 7 with the radars' maximum speed known (the default): at t = 243 s the
/// cover refuses the 64 cheapest rollouts' certificates. The fast path keeps each first
/// segment's certificate for the rollouts that share it; the oracle certifies every piece of
/// every attempt. Same refusals, same decisions.
#[test]
fn certificate_refusals_are_identical_with_the_oracle() {
    let Some(sc) = common::real_scenario("bigtujunga.yaml") else {
        return;
    };
    let (n, _, uncertified) = compare_with(&sc, 7, 1, 0, &|t| (225.0..=255.0).contains(&t));
    assert!(n >= 10, "{n} updates compared");
    assert!(uncertified >= 1, "no update refused a certificate");
}

#[test]
fn mpc_decisions_are_identical_with_the_reference_los_on_big_tujunga() {
    let Some(sc) = common::real_scenario("bigtujunga.yaml") else {
        return;
    };
    let n = compare(&sc, 2, 4);
    assert!(n >= 10, "{n} updates compared");
}

/// Many radars (20 sites at every check, more than the max-metric search keeps on its short
/// list before) put most states in view: the fallback's full evaluation (every check of every
/// rollout, violations and peak M/η) must agree too. A smaller candidate grid keeps the oracle
/// affordable.
#[test]
fn mpc_fallback_is_identical_with_the_reference_los_and_many_radars() {
    let mut sc = Scenario::embedded_default().unwrap();
    sc.mpc.grid = risk_guidance::mpc::CandidateGrid {
        n_omega: 5,
        n_vz: 3,
    };
    let (n, fallbacks, _) = compare_with(&sc, 1, 6, 17, &|_| true);
    assert!(n >= 8, "{n} updates compared");
    assert!(
        fallbacks >= 1,
        "no fallback update among {n}: the case is not exercised"
    );
    eprintln!("{n} updates compared, {fallbacks} fallbacks");
}

/// The fallback's pruning (a counting pass with a violation cutoff, then exact evaluation of
/// the rollouts that can still be chosen) against the exhaustive fallback, both on the fast
/// path, with the paper's full candidate set (2025 rollouts) and 10 and 30 radars: the same
/// command, status, prediction and verdicts in every update, and rollouts were pruned; under
/// the strict model (terrain safety prunes) and under clip (where the floor bound of
/// `UpdateCtx::floor_detections` prunes and orders the counting pass).
#[test]
fn fallback_pruning_chooses_what_the_exhaustive_fallback_chooses() {
    let sc = Scenario::embedded_default().unwrap();
    fallback_pruning_agrees(&sc, true);
    let mut clip = sc.clone();
    clip.sim.altitude_model = risk_guidance::kinematics::AltitudeModel::Clip;
    fallback_pruning_agrees(&clip, false);
}

/// [`fallback_pruning_chooses_what_the_exhaustive_fallback_chooses`] on `sc`; `strict`: also
/// requires rollouts left out as not terrain-safe.
fn fallback_pruning_agrees(sc: &Scenario, strict: bool) {
    let sc = sc.clone();
    let r = run_trial(&sc, 4, &|_| {}).unwrap();
    let truth = radar_truth(&sc, 4);
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let (mut fallbacks, mut pruned, mut unsafe_left_out, mut ranked_out) = (0, 0, 0, 0);
    for extra in [7, 27] {
        let (mut fast, mut full) = (Mpc::new(sc.mpc), Mpc::new(sc.mpc));
        full.set_exhaustive_fallback(true);
        let mut prev = Control::default();
        for (k, s) in r.samples.iter().enumerate().step_by(per_update * 8) {
            let mut tracks = tracks_at(&sc, &truth, s.t_s);
            tracks.extend(lattice_tracks(&sc, extra, s.t_s));
            let fc = TrackForecast::new(&sc.terrain, &tracks);
            let inp = common::mpc_input(&sc, &sc.terrain, s, prev, &r.reference, &fc);
            let (a, b) = (fast.update(&inp), full.update(&inp));
            assert_eq!(a.control, b.control, "t={} extra={extra}", s.t_s);
            assert_eq!(a.status.reason, b.status.reason, "t={}", s.t_s);
            assert_eq!(a.status.best_cost, b.status.best_cost);
            assert_eq!(a.status.min_margin, b.status.min_margin);
            assert_eq!(a.predicted, b.predicted);
            for (x, y) in fast.last_rollouts().iter().zip(full.last_rollouts()) {
                assert_eq!((x.feasible, x.reject), (y.feasible, y.reject));
                if !x.pruned && !x.skipped {
                    assert_eq!(
                        (x.violations, x.terrain_violations),
                        (y.violations, y.terrain_violations)
                    );
                } else if x.pruned && x.violations > 0 {
                    // Counted up to the cutoff or bounded from below (the floor bound of
                    // `UpdateCtx::floor_detections`): never more than there are.
                    assert_counted_at_most(x, y, &format!("t={} extra={extra}", s.t_s));
                }
            }
            fallbacks += (!a.feasible) as usize;
            if !a.feasible {
                ranked_out +=
                    ranked_out_after_best(fast.last_rollouts(), full.last_rollouts(), &sc, s.t_s);
            }
            pruned += fast.last_rollouts().iter().filter(|x| x.pruned).count();
            // Left out as not terrain-safe (no violation counted, AGL bound below h_min).
            unsafe_left_out += fast
                .last_rollouts()
                .iter()
                .filter(|x| x.pruned && x.violations == 0)
                .inspect(|x| assert!(x.min_agl_bound_m < sc.limits.h_min_agl_m))
                .count();
            prev = r.samples.get(k + 1).map(|n| n.control).unwrap_or(prev);
        }
    }
    eprintln!(
        "{fallbacks} fallback updates, {pruned} rollouts pruned, {unsafe_left_out} left out as not terrain-safe"
    );
    assert!(
        !strict || unsafe_left_out > 0,
        "no rollout left out as not terrain-safe: that pruning is not exercised"
    );
    assert!(fallbacks >= 3, "only {fallbacks} fallback updates");
    assert!(
        pruned > 0,
        "nothing was pruned: the cutoff is not exercised"
    );
    eprintln!(
        "{ranked_out} fallback rollouts not evaluated exactly (their bounds ranked them out)"
    );
    assert!(
        ranked_out > 0,
        "the fallback's rank bound left nothing out: not exercised"
    );
}

/// The fallback's rank (the ranking `Mpc::update` documents, restated here from the exhaustive
/// evaluation): terrain-safe first, then fewest detection violations, lowest peak M/η, fewest
/// terrain violations, lowest cost.
/// A pruned rollout's counted detection violations (up to a cutoff, or a lower bound of the
/// rest) are at most what the exhaustive evaluation `full` counts for it.
fn assert_counted_at_most(pruned: &RolloutEval, full: &RolloutEval, at: &str) {
    let counted = pruned.violations - pruned.terrain_violations;
    let exist = full.violations - full.terrain_violations;
    assert!(
        counted <= exist,
        "{at}: pruned rollout {}/{} counted {counted} detection violations, {exist} exist",
        pruned.first,
        pruned.second
    );
}

fn fallback_key(e: &RolloutEval, h_min: f64) -> (bool, usize, f64, usize, f64) {
    (
        e.min_agl_bound_m < h_min,
        e.violations - e.terrain_violations,
        e.peak_ratio,
        e.terrain_violations,
        e.cost.total(),
    )
}

/// The rollouts a fallback update did not evaluate exactly (`skipped`) must rank, by their
/// exhaustive values, strictly after the best terrain-safe rollout of the exhaustive
/// evaluation; their terrain figures are exact, their violations, peak and cost lower bounds.
/// Returns how many there were.
fn ranked_out_after_best(
    fast: &[RolloutEval],
    full: &[RolloutEval],
    sc: &Scenario,
    t: f64,
) -> usize {
    let h_min = sc.limits.h_min_agl_m;
    let best = full
        .iter()
        .filter(|y| y.min_agl_bound_m >= h_min)
        .map(|y| fallback_key(y, h_min))
        .min_by(|x, y| x.partial_cmp(y).expect("finite keys"));
    let mut n = 0;
    for (x, y) in fast.iter().zip(full).filter(|(x, _)| x.skipped) {
        n += 1;
        let best = best.expect("a rollout is skipped only when one is terrain-safe");
        assert!(
            fallback_key(y, h_min).partial_cmp(&best) == Some(std::cmp::Ordering::Greater),
            "t={t}: rollout {}/{} not evaluated exactly ranks {:?}, not after the best {best:?}",
            y.first,
            y.second,
            fallback_key(y, h_min)
        );
        assert_eq!(
            (x.terrain_violations, x.min_agl_bound_m),
            (y.terrain_violations, y.min_agl_bound_m)
        );
        assert!(
            x.violations <= y.violations
                && x.peak_ratio <= y.peak_ratio
                && x.cost.total() <= y.cost.total(),
            "t={t}: rollout {}/{}: its bounds exceed its exhaustive values",
            y.first,
            y.second
        );
    }
    n
}

/// Branch and bound against the exhaustive search (every rollout evaluated), both on the fast
/// path, over the states of a closed-loop flight: the same command, cost, status and
/// prediction in every update; every evaluated rollout has the exhaustive verdict, and no
/// rollout left out is feasible and cheaper than the one chosen.
fn branch_and_bound_agrees(sc: &Scenario, seed: u64, stride: usize) -> (usize, usize) {
    let r = run_trial(sc, seed, &|_| {}).unwrap();
    let truth = radar_truth(sc, seed);
    assert!(sc.mpc.branch_and_bound);
    let all = risk_guidance::mpc::MpcParams {
        branch_and_bound: false,
        ..sc.mpc
    };
    let (mut bnb, mut full) = (Mpc::new(sc.mpc), Mpc::new(all));
    let per_update = (sc.mpc.dt_s * sc.sim.sample_hz).round() as usize;
    let (mut compared, mut skipped) = (0, 0);
    let mut prev = Control::default();
    for (k, s) in r.samples.iter().enumerate().step_by(per_update * stride) {
        let tracks = tracks_at(sc, &truth, s.t_s);
        let fc = TrackForecast::new(&sc.terrain, &tracks);
        let inp = sc.mpc_input(s.state, s.t_s, prev, &r.reference, &fc);
        let (a, b) = (bnb.update(&inp), full.update(&inp));
        assert_eq!(a.control, b.control, "t={}", s.t_s);
        assert_eq!(a.feasible, b.feasible);
        assert_eq!(a.status.best_cost, b.status.best_cost, "t={}", s.t_s);
        assert_eq!(a.status.min_margin, b.status.min_margin);
        assert_eq!(a.status.mode, b.status.mode);
        assert_eq!(a.status.reason, b.status.reason);
        assert_eq!(a.status.min_agl_bound_m, b.status.min_agl_bound_m);
        assert_eq!(a.predicted, b.predicted);
        for (x, y) in bnb.last_rollouts().iter().zip(full.last_rollouts()) {
            assert!(!y.skipped);
            if x.skipped {
                skipped += 1;
                assert!(
                    !(y.feasible && y.cost.total() < a.status.best_cost),
                    "t={}: rollout {}/{} left out is feasible at {} < {}",
                    s.t_s,
                    y.first,
                    y.second,
                    y.cost.total(),
                    a.status.best_cost
                );
            } else {
                assert_eq!((x.feasible, x.reject), (y.feasible, y.reject));
                if x.feasible {
                    assert_eq!(x.cost.total(), y.cost.total());
                }
            }
        }
        prev = r.samples.get(k + 1).map(|n| n.control).unwrap_or(prev);
        compared += 1;
    }
    eprintln!("{compared} updates, {skipped} rollouts left out by the bound");
    assert!(skipped > 0, "the bound left nothing out: no teeth");
    (compared, skipped)
}

#[test]
fn branch_and_bound_chooses_what_the_exhaustive_search_chooses() {
    let sc = Scenario::embedded_default().unwrap();
    let (n, _) = branch_and_bound_agrees(&sc, 3, 2);
    assert!(n >= 20, "{n} updates compared");
    let mut clip = sc.clone();
    clip.sim.altitude_model = risk_guidance::kinematics::AltitudeModel::Clip;
    branch_and_bound_agrees(&clip, 3, 4);
    if let Some(bt) = common::real_scenario("bigtujunga.yaml") {
        branch_and_bound_agrees(&bt, 5, 3);
    }
}
