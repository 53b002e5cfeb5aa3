//! The MPC's hard threshold and reported margin cover every check of the chosen rollout — the
//! sub-step checks between control instants too — recomputed independently here from the
//! chosen plan (heading and climb rate per step) with the reference LOS: under
//! `hard_fraction = 0.5`, no check of a feasible choice reaches `0.5 η`, and `min_margin` equals
//! `η − max M` over all of its checks.

mod common;

use risk_guidance::kinematics::{AltitudeModel, UavState, advance_horizontal};
use risk_guidance::mpc::{
    ContinuousCheck, Control, CostWeights, Mpc, MpcInput, MpcOutput, MpcParams,
};
use risk_guidance::planner::ReferencePath;
use risk_guidance::radar::{
    DetectionModel, Forecast, RadarEquation, RadarSite, StaticForecast, TrackForecast,
};
use risk_guidance::sim::{Scenario, lattice_tracks, radar_truth, run_trial, tracks_at};
use risk_guidance::terrain::{GridPoint3, LosMode, Terrain};

/// Verifies one feasible update against the independent recomputation; returns (largest
/// metric over every check, over the control instants).
#[allow(clippy::too_many_arguments)]
fn verify(
    mpc: &Mpc,
    out: &MpcOutput,
    params: &MpcParams,
    det: &DetectionModel,
    reference: &Terrain,
    fc: &dyn Forecast,
    state: UavState,
    t_s: f64,
    speed_px: f64,
) -> (f64, f64) {
    let eta = det.eta();
    let s = state;
    let mut sites = Vec::new();
    let n_sub = mpc.last_checks_per_step();
    let (mut max_all, mut max_instants) = (0.0f64, 0.0f64);
    let mut st = s;
    for (k, &(omega, vz)) in mpc.last_plan().iter().enumerate() {
        for j in 1..=n_sub {
            let tau = params.dt_s * j as f64 / n_sub as f64;
            let (r_, c_, psi) = advance_horizontal(&st, omega, speed_px, tau, params.integration);
            let p = GridPoint3 {
                r: r_,
                c: c_,
                h_asl_m: st.h_asl_m + vz * tau,
            };
            fc.sites_at(t_s + k as f64 * params.dt_s + tau, &mut sites);
            let m = det.max_metric(reference, p, Some(psi), &sites);
            assert!(
                m < 0.5 * eta,
                "t={}: check {j} of step {} has M/eta {} >= hard_fraction 0.5",
                t_s,
                k + 1,
                m / eta
            );
            max_all = max_all.max(m);
            if j == n_sub {
                max_instants = max_instants.max(m);
                st = UavState {
                    r: r_,
                    c: c_,
                    psi_rad: psi,
                    h_asl_m: p.h_asl_m,
                };
            }
        }
    }
    let want = eta - max_all;
    assert!(
        (out.status.min_margin - want).abs() <= 1e-9 * eta,
        "t={}: min_margin {} but eta - max M over every check = {want}",
        t_s,
        out.status.min_margin
    );
    (max_all, max_instants)
}

/// Returns (updates checked, updates whose largest metric lies between instants).
fn check(sc: &Scenario, seed: u64) -> (usize, usize) {
    assert_eq!(sc.sim.altitude_model, AltitudeModel::Strict);
    let params = MpcParams {
        hard_fraction: 0.5,
        ..sc.mpc
    };
    // σ_ref = 3 m²: detection ranges shrink (33.6 -> 27 km broadside), so the aircraft is
    // often LOS-visible below the threshold and margins vary along a rollout.
    let eq = RadarEquation {
        sigma_ref_m2: 3.0,
        ..sc.detection.equation
    };
    let sc = Scenario {
        mpc: params,
        detection: DetectionModel::new(eq, sc.detection.rcs, sc.detection.los_clearance_m),
        ..sc.clone()
    };
    let r = run_trial(&sc, seed, &|_| {}).unwrap();
    let reference = sc.terrain.clone().with_los_mode(LosMode::Reference);
    let det = sc.detection.with_masking_margin(params.masking_margin_m);
    let truth = radar_truth(&sc, seed);
    let mut mpc = Mpc::new(params);
    let mut prev = Control::default();
    let per_update = (params.dt_s * sc.sim.sample_hz).round() as usize;
    let (mut checked, mut between, mut visible) = (0, 0, 0);
    let speed_px = sc.limits.speed_mps / sc.terrain.cell_size_m();
    for s in r.samples.iter().step_by(per_update * 2) {
        // Three more static radars on a lattice: long-range views the aircraft cannot always
        // avoid (visible below the threshold).
        let mut tracks = tracks_at(&sc, &truth, s.t_s);
        tracks.extend(lattice_tracks(&sc, 3, s.t_s));
        let fc = TrackForecast::new(&sc.terrain, &tracks);
        let out = mpc.update(&common::mpc_input(
            &sc,
            &sc.terrain,
            s,
            prev,
            &r.reference,
            &fc,
        ));
        prev = out.control;
        if !out.feasible {
            continue;
        }
        let (max_all, max_instants) = verify(
            &mpc, &out, &params, &det, &reference, &fc, s.state, s.t_s, speed_px,
        );
        checked += 1;
        between += (max_all > max_instants) as usize;
        visible += (max_all > 0.0) as usize;
    }
    println!(
        "{}: {checked} updates, {visible} with a visible check, {between} peaking between instants",
        sc.name
    );
    (checked, between)
}

/// Flat ground seen by one static radar at `radar` (grid), the aircraft starting at row 400,
/// column `c0`, heading east along a straight reference; `sigma_ref_m2` calibrates how visible it
/// is. Every rollout is visible; flying away from the radar, the largest metric is at the first
/// sub-step check, not at a control instant.
fn flat_case(
    radar: (f64, f64),
    sigma_ref_m2: f64,
    c0: f64,
    continuous_check: ContinuousCheck,
) -> (usize, usize) {
    let (rows, cols, cell) = (500usize, 500usize, 100.0);
    let terrain = common::flat(rows, cols, cell);
    let reference = terrain.clone().with_los_mode(LosMode::Reference);
    let base = Scenario::embedded_default().unwrap();
    let eq = RadarEquation {
        sigma_ref_m2,
        ..base.detection.equation
    };
    let detection = DetectionModel::new(eq, base.detection.rcs, base.detection.los_clearance_m);
    // No risk cost: the cheapest rollout is the one that tracks the reference, straight on,
    // whatever its margin; only the hard constraint keeps it away from the radar.
    let params = MpcParams {
        hard_fraction: 0.5,
        continuous_check,
        weights: CostWeights {
            risk: 0.0,
            ..base.mpc.weights
        },
        ..base.mpc
    };
    let det = detection.with_masking_margin(params.masking_margin_m);
    let lim = base.limits;
    let fc = StaticForecast(vec![RadarSite::on_terrain(
        &terrain, radar.0, radar.1, 15.0,
    )]);
    let path = ReferencePath::from_polyline(
        &[(400.0, c0 - 10.0, 100.0), (400.0, 490.0, 100.0)],
        cell,
        100.0,
        0.0,
        lim.speed_mps,
        |_, _, _, _| f64::INFINITY,
    );
    let mut mpc = Mpc::new(params);
    let speed_px = lim.speed_mps / cell;
    let mut state = UavState {
        r: 400.0,
        c: c0,
        psi_rad: 0.0,
        h_asl_m: 100.0,
    };
    let (mut checked, mut between) = (0, 0);
    let mut prev = Control::default();
    for k in 0..10 {
        let t_s = k as f64 * params.dt_s;
        let out = mpc.update(&MpcInput {
            terrain: &terrain,
            detection: &detection,
            limits: lim,
            altitude_model: AltitudeModel::Strict,
            state,
            time_s: t_s,
            prev_control: prev,
            reference: &path,
            forecast: &fc,
        });
        prev = out.control;
        if out.feasible {
            let (all, instants) = verify(
                &mpc, &out, &params, &det, &reference, &fc, state, t_s, speed_px,
            );
            assert!(all > 0.0, "the flat case must be visible");
            checked += 1;
            between += (all > instants) as usize;
        }
        state = out.predicted[0];
    }
    println!("flat case: {checked} updates checked, {between} peaking between instants");
    (checked, between)
}

#[test]
fn hard_fraction_and_margin_cover_every_check() {
    // 28 km north, slightly behind, broadside M/η ≈ 0.4: the margin's case.
    let (mut checked, mut between) = flat_case((120.0, 45.0), 10.0, 50.0, ContinuousCheck::Auto);
    assert!(
        checked >= 5,
        "only {checked} feasible updates in the flat case"
    );
    // 25 km behind-left at 45°, M/η ≈ 0.52 at the first sub-step check and below 0.5 at every
    // control instant of flying straight on: only a threshold applied between instants
    // rejects the straight rollout (the check in `verify` fails if it is chosen). Without the
    // continuous check, which would reject it too: the point checks alone must.
    let (c, b) = flat_case((223.0, 73.0), 6.8, 250.0, ContinuousCheck::Off);
    assert!(c >= 5, "only {c} feasible updates in the second flat case");
    checked += c;
    between += b;
    let sc = Scenario::embedded_default().unwrap();
    let (c, b) = check(&sc, 1);
    checked += c;
    between += b;
    if let Some(bt) = common::real_scenario("bigtujunga.yaml") {
        let (c, b) = check(&bt, 1);
        checked += c;
        between += b;
    }
    println!(
        "{checked} feasible updates checked, {between} with their largest metric between instants"
    );
    assert!(
        between > 0,
        "no update had its largest metric between instants: the margin test has no teeth"
    );
}
