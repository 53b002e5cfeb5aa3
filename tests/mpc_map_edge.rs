//! Near the edge of the map, with a radar that sees every point of it, no rollout is feasible.
//! Off the map the terrain is unknown (and no check there counts as a detection), so a fallback
//! that ranked detections first would fly off the map to be "seen less". The MPC must rank
//! leaving the map with terrain safety: the rollout flown stays on the map, under both altitude
//! models, and the status says it is terrain-safe. Checked here by propagating the chosen plan
//! independently (`advance_horizontal` at every sub-step check).

mod common;

use risk_guidance::kinematics::{AltitudeModel, UavState, advance_horizontal};
use risk_guidance::mpc::{Control, Mpc, MpcInput};
use risk_guidance::planner::ReferencePath;
use risk_guidance::radar::{RadarSite, StaticForecast};
use risk_guidance::sim::Scenario;

/// Flat ground 20 × 20 km (100 m cells), a radar 2 km west of the aircraft, the aircraft
/// 1 km from the eastern edge heading east along a reference that runs off the map's edge.
/// Returns, per update, (feasible, terrain-safe, chosen plan stays on the map).
fn fly_at_the_edge(model: AltitudeModel) -> Vec<(bool, bool, bool)> {
    let (rows, cols, cell) = (200usize, 200usize, 100.0);
    let terrain = common::flat(rows, cols, cell);
    let base = Scenario::embedded_default().unwrap();
    let lim = base.limits;
    let params = base.mpc;
    let fc = StaticForecast(vec![RadarSite::on_terrain(&terrain, 100.0, 170.0, 15.0)]);
    let path = ReferencePath::from_polyline(
        &[(100.0, 150.0, 100.0), (100.0, 199.0, 100.0)],
        cell,
        100.0,
        0.0,
        lim.speed_mps,
        |_, _, _, _| f64::INFINITY,
    );
    let speed_px = lim.speed_mps / cell;
    let mut mpc = Mpc::new(params);
    let mut state = UavState {
        r: 100.0,
        c: 190.0,
        psi_rad: 0.0,
        h_asl_m: 100.0,
    };
    let mut prev = Control::default();
    let mut verdicts = Vec::new();
    for k in 0..3 {
        let t_s = k as f64 * params.dt_s;
        let out = mpc.update(&MpcInput {
            terrain: &terrain,
            detection: &base.detection,
            limits: lim,
            altitude_model: model,
            state,
            time_s: t_s,
            prev_control: prev,
            reference: &path,
            forecast: &fc,
        });
        prev = out.control;
        // Every sub-step check of the chosen plan, propagated here.
        let n_sub = mpc.last_checks_per_step().max(1);
        let mut st = state;
        let mut on_map = true;
        for &(omega, vz) in mpc.last_plan() {
            for j in 1..=n_sub {
                let tau = params.dt_s * j as f64 / n_sub as f64;
                let (r, c, psi) = advance_horizontal(&st, omega, speed_px, tau, params.integration);
                on_map &= terrain.contains(r, c);
                if j == n_sub {
                    st = UavState {
                        r,
                        c,
                        psi_rad: psi,
                        h_asl_m: st.h_asl_m + vz * params.dt_s,
                    };
                }
            }
        }
        verdicts.push((out.feasible, out.status.terrain_safe, on_map));
        // The plant: the first step of the chosen plan.
        let (omega, vz) = mpc.last_plan()[0];
        let (r, c, psi) =
            advance_horizontal(&state, omega, speed_px, params.dt_s, params.integration);
        state = UavState {
            r,
            c,
            psi_rad: psi,
            h_asl_m: state.h_asl_m + vz * params.dt_s,
        };
    }
    verdicts
}

#[test]
fn the_fallback_never_flies_off_the_map_to_be_seen_less() {
    for model in [AltitudeModel::Strict, AltitudeModel::Clip] {
        let v = fly_at_the_edge(model);
        assert!(
            v.iter().any(|x| !x.0),
            "{model:?}: the radar must leave no feasible rollout at the edge: {v:?}"
        );
        for (k, &(feasible, safe, on_map)) in v.iter().enumerate() {
            assert!(
                on_map,
                "{model:?}, update {k} (feasible {feasible}): the plan flown leaves the map"
            );
            assert!(safe, "{model:?}, update {k}: the status calls it unsafe");
        }
    }
}
