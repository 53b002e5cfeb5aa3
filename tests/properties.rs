//! Property tests: Risk-A* constraints and optimality, MPC safety of the commanded rollout
//! (checked by the independent evaluator), DEM round trips.

mod common;

use common::hills;
use proptest::prelude::*;

use risk_guidance::geo::{CrsKind, Georef};
use risk_guidance::kinematics::{
    AltitudeModel, Integration, UavLimits, UavState, advance_horizontal,
};
use risk_guidance::mpc::{Control, Mpc, MpcInput, MpcParams};
use risk_guidance::planner::{LayeredGrid, NodeId, PlanRequest, RiskAstarParams, plan_risk_astar};
use risk_guidance::radar::{DetectionModel, Forecast, RadarEquation, RadarSite, StaticForecast};
use risk_guidance::rcs::RcsModel;
use risk_guidance::sim::{Evaluator, Sample};
use risk_guidance::terrain::{
    DemSampleFormat, NodataPolicy, Terrain, WriteCompression, read_geotiff, write_geotiff,
};

fn bumps() -> impl Strategy<Value = Vec<(f64, f64, f64, f64)>> {
    prop::collection::vec(
        (0.0..60.0f64, 0.0..90.0f64, 50.0..400.0f64, 5.0..20.0f64),
        1..6,
    )
}

fn detection() -> DetectionModel {
    DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0)
}

fn slow_limits() -> UavLimits {
    // 100 m/s, so that a 2x down-sampled grid at 10 m layers allows climbs.
    UavLimits {
        speed_mps: 100.0,
        omega_max_rad_s: 0.4,
        vz_max_mps: 20.0,
        h_min_agl_m: 35.0,
        h_max_agl_m: 250.0,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn zero_risk_weight_matches_dijkstra(b in bumps()) {
        let t = hills(40, 50, &b);
        let det = detection();
        let fc = StaticForecast(vec![]);
        let lim = slow_limits();
        let start = UavState { r: 20.0, c: 2.0, psi_rad: 0.0, h_asl_m: t.elevation(20.0, 2.0) + 80.0 };
        let req = PlanRequest { terrain: &t, detection: &det, limits: lim, start, start_time_s: 0.0, goal: (20.0, 46.0), goal_agl_m: 80.0, forecast: &fc, cancel: &|| false, altitude_model: AltitudeModel::Clip };
        let params = RiskAstarParams { downsample: 2, risk_weight: 0.0, ..Default::default() };
        let astar = plan_risk_astar(&req, &params);
        // Plain Dijkstra over the same graph.
        let grid = LayeredGrid::new(&t, 2, params.layer_spacing_m, lim, true);
        let (si, sj) = grid.cell_of(start.r, start.c);
        let (lo, hi) = grid.layer_range(si, sj);
        let sl = (((start.h_asl_m - grid.h0_m) / params.layer_spacing_m).round() as i32).clamp(lo, hi);
        let s0 = grid.node(si, sj, sl).unwrap();
        let (gi, gj) = grid.cell_of(20.0, 46.0);
        let mut dist = vec![f64::INFINITY; grid.node_count()];
        let mut heap = std::collections::BinaryHeap::new();
        dist[s0 as usize] = 0.0;
        heap.push(std::cmp::Reverse((0u64, s0)));
        let mut best = None;
        while let Some(std::cmp::Reverse((d_bits, n))) = heap.pop() {
            let d = f64::from_bits(d_bits);
            if d > dist[n as usize] { continue; }
            let (i, j, _) = grid.decode(n);
            if (i, j) == (gi, gj) { best = Some(d); break; }
            grid.for_each_successor(n, |m: NodeId, _dxy, d3| {
                let nd = d + d3;
                if nd < dist[m as usize] {
                    dist[m as usize] = nd;
                    heap.push(std::cmp::Reverse((nd.to_bits(), m)));
                }
            });
        }
        match (astar, best) {
            (Ok(o), Some(d)) => prop_assert!((o.cost - d).abs() <= 1e-6 * d.max(1.0), "A* {} vs Dijkstra {}", o.cost, d),
            (Err(_), None) => {}
            (a, d) => prop_assert!(false, "A* {:?} vs Dijkstra {:?}", a.map(|o| o.cost), d),
        }
    }

    #[test]
    fn mpc_command_rollout_is_never_detected(b in bumps(), radar_c in 0.0..120.0f64, radar_r in 0.0..120.0f64, psi in -3.1..3.1f64) {
        // A 120 x 120 map (3.6 km) with a radar; the MPC at the centre.
        let t = hills(120, 120, &b.iter().map(|&(r, c, a, w)| (r * 2.0, c * 1.3, a, w * 2.0)).collect::<Vec<_>>());
        let det = detection();
        let site = RadarSite::on_terrain(&t, radar_r, radar_c, 15.0);
        let fc = StaticForecast(vec![site]);
        let lim = UavLimits { speed_mps: 40.0, ..UavLimits::default() };
        let state = UavState { r: 60.0, c: 60.0, psi_rad: psi, h_asl_m: t.elevation(60.0, 60.0) + 60.0 };
        let poly = [(60.0, 60.0, state.h_asl_m), (60.0, 110.0, state.h_asl_m)];
        let reference = risk_guidance::planner::ReferencePath::from_polyline(&poly, 30.0, 50.0, 0.0, lim.speed_mps, |_, _, _, _| 0.0);
        let params = MpcParams { n1: 3, n2: 3, masking_margin_m: 0.0, max_check_spacing_m: 20.0, ..MpcParams::default() };
        let mut mpc = Mpc::new(params);
        let out = mpc.update(&MpcInput { terrain: &t, detection: &det, limits: lim, altitude_model: AltitudeModel::Clip, state, time_s: 0.0, prev_control: Control::default(), reference: &reference, forecast: &fc });
        prop_assume!(out.feasible);
        // Re-fly the chosen rollout at every check point and score it with the evaluator.
        let e = mpc.last_rollouts().iter().filter(|e| e.feasible).min_by(|x, y| x.cost.total().total_cmp(&y.cost.total())).copied().unwrap();
        let controls = params.grid.controls(lim.omega_max_rad_s, lim.vz_max_mps);
        let n_sub = ((lim.speed_mps * params.dt_s / params.max_check_spacing_m).ceil()) as usize;
        let mut samples = Vec::new();
        let mut st = state;
        let mut t_s = 0.0;
        for seg in 0..2 {
            let (w, vz) = controls[if seg == 0 { e.first } else { e.second }];
            for _ in 0..3 {
                let mut h = st.h_asl_m;
                let start = st;
                for k in 1..=n_sub {
                    let tau = params.dt_s * k as f64 / n_sub as f64;
                    let (r, c, p) = advance_horizontal(&start, w, lim.speed_mps / 30.0, tau, Integration::Arc);
                    let z = t.elevation(r, c);
                    h = z + (h + vz * params.dt_s / n_sub as f64 - z).clamp(lim.h_min_agl_m, lim.h_max_agl_m);
                    st = UavState { r, c, psi_rad: p, h_asl_m: h };
                    samples.push(Sample { t_s: t_s + tau, state: st, h_agl_m: h - z, control: Control::default() });
                }
                t_s += params.dt_s;
            }
        }
        let ev = Evaluator::new(t.rows(), t.cols(), 30.0, t.samples(), RadarEquation::default(), RcsModel::default(), 0.0, lim);
        let g = *t.geometry();
        let pos = g.to_map(risk_guidance::geo::GridPoint { r: radar_r, c: radar_c });
        let (m, _) = ev.score(&samples, &|_| vec![(pos, 15.0)], true, false);
        prop_assert!(m.peak_metric_ratio < 1.0, "commanded rollout reaches M/eta = {}", m.peak_metric_ratio);
    }

    #[test]
    fn dem_reader_round_trips(vals in prop::collection::vec(-400i32..8000, 6 * 7), fmt in 0usize..5, comp in 0usize..3, pred in any::<bool>()) {
        let z: Vec<f32> = vals.iter().map(|&v| v as f32).collect();
        let t = Terrain::new(6, 7, 25.0, z, Georef { crs: CrsKind::Projected { epsg: Some(32648) }, origin_easting_m: 500_012.5, origin_northing_m: 3_600_012.5 }).unwrap();
        let fmt = [DemSampleFormat::I16, DemSampleFormat::U16, DemSampleFormat::I32, DemSampleFormat::F32, DemSampleFormat::F64][fmt];
        let comp = [WriteCompression::None, WriteCompression::Lzw, WriteCompression::Deflate][comp];
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.tif");
        write_geotiff(&p, &t, fmt, comp, pred, Some(32648)).unwrap();
        let back = read_geotiff(&p, &NodataPolicy::default()).unwrap();
        let expect: Vec<f32> = if fmt == DemSampleFormat::U16 { t.samples().iter().map(|v| v.max(0.0)).collect() } else { t.samples().to_vec() };
        prop_assert_eq!(back.samples(), &expect[..]);
        prop_assert_eq!(back.georef(), t.georef());
    }
}

#[test]
fn forecast_trait_is_object_safe() {
    let f: &dyn Forecast = &StaticForecast(vec![]);
    let mut v = vec![RadarSite {
        r: 0.0,
        c: 0.0,
        antenna_asl_m: 0.0,
        r_max_m: None,
        sigma_ref_m2: None,
    }];
    f.sites_at(0.0, &mut v);
    assert!(v.is_empty());
}

/// Risk-A* paths satisfy the terrain band, climb and radar constraints at their ETAs. The only
/// accepted failure is "no valid path", and enough random cases must have a path that the
/// property is really exercised.
#[test]
fn risk_astar_paths_satisfy_constraints() {
    let planned = std::cell::Cell::new(0usize);
    deterministic_runner(48)
        .run(
            &(bumps(), 0.0..90.0f64, 0.0..8.0f64),
            |(b, radar_c, radar_r)| {
                let t = ridge_terrain(&b);
                let det = detection();
                let site = RadarSite::on_terrain(&t, radar_r, radar_c, 15.0);
                let fc = StaticForecast(vec![site]);
                let req = ridge_request(&t, &det, &fc);
                let lim = req.limits;
                let params = RiskAstarParams {
                    downsample: 2,
                    start_escape_m: 0.0,
                    masking_margin_m: 0.0,
                    ..Default::default()
                };
                match plan_risk_astar(&req, &params) {
                    Ok(o) => {
                        planned.set(planned.get() + 1);
                        for w in o.nodes.windows(2) {
                            let (a, b) = (w[0], w[1]);
                            // Terrain band at the node (the DEM sample under it).
                            let agl = b.2 - t.at(b.0 as usize, b.1 as usize);
                            prop_assert!(
                                agl >= lim.h_min_agl_m - 1e-6 && agl <= lim.h_max_agl_m + 1e-6,
                                "agl {agl}"
                            );
                            // Climb rate between nodes at their ETAs.
                            let dt = b.3 - a.3;
                            prop_assert!(dt > 0.0);
                            prop_assert!((b.2 - a.2).abs() / dt <= lim.vz_max_mps + 1e-6);
                            // Radar: below threshold with σ_max at the node's ETA.
                            let m = det
                                .fused(
                                    &t,
                                    risk_guidance::terrain::GridPoint3 {
                                        r: b.0,
                                        c: b.1,
                                        h_asl_m: b.2,
                                    },
                                    None,
                                    &[site],
                                )
                                .metric;
                            prop_assert!(m < det.eta(), "M/eta = {}", m / det.eta());
                        }
                    }
                    Err(e) => prop_assert!(
                        matches!(e, risk_guidance::planner::PlanError::NoValidPath { .. }),
                        "unexpected error {e}"
                    ),
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!("{} of 48 cases had a path", planned.get());
    assert!(
        planned.get() >= 24,
        "only {} of 48 random cases had a path: the property is barely exercised",
        planned.get()
    );
}

/// A radar driving east at constant speed (a time-dependent forecast for the planner), its
/// antenna at a constant altitude; on the 30 m grids of these tests.
struct MovingRadar {
    start: RadarSite,
    cols_per_s: f64,
}

const MOVING_RADAR_CELL_M: f64 = 30.0;

impl Forecast for MovingRadar {
    fn sites_at(&self, t_s: f64, out: &mut Vec<RadarSite>) {
        out.clear();
        out.push(RadarSite {
            c: self.start.c + self.cols_per_s * t_s,
            ..self.start
        });
    }

    fn speed_bound_m_s(&self, _index: usize) -> f64 {
        self.cols_per_s.abs() * MOVING_RADAR_CELL_M
    }

    fn uncertainty_growth_m_s(&self, _index: usize) -> f64 {
        0.0
    }
}

/// Random hills with a ridge along row 12 that masks the ground south of it from radars north
/// of it (so plans exist but must respect the radars).
fn ridge_terrain(b: &[(f64, f64, f64, f64)]) -> Terrain {
    let h = hills(60, 90, b);
    let z: Vec<f32> = (0..60 * 90)
        .map(|i| h.samples()[i] + 600.0 * (-(((i / 90) as f32 - 12.0) / 3.0).powi(2)).exp())
        .collect();
    Terrain::new(60, 90, 30.0, z, Georef::synthetic()).unwrap()
}

fn never() -> bool {
    false
}

/// From the west edge (row 30, 80 m AGL) to the east edge of a [`ridge_terrain`] at t = 0.
fn ridge_request<'a>(
    t: &'a Terrain,
    det: &'a DetectionModel,
    fc: &'a dyn Forecast,
) -> PlanRequest<'a> {
    PlanRequest {
        terrain: t,
        detection: det,
        limits: slow_limits(),
        start: UavState {
            r: 30.0,
            c: 2.0,
            psi_rad: 0.0,
            h_asl_m: t.elevation(30.0, 2.0) + 80.0,
        },
        start_time_s: 0.0,
        goal: (30.0, 86.0),
        goal_agl_m: 80.0,
        forecast: fc,
        cancel: &never,
        altitude_model: AltitudeModel::Clip,
    }
}

fn deterministic_runner(cases: u32) -> proptest::test_runner::TestRunner {
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    TestRunner::new_with_rng(
        Config {
            cases,
            ..Config::default()
        },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    )
}

/// With radars, the risk term and pruning, Risk-A* (lazy, octile + risk-floor heuristic)
/// returns the cost of a plain Dijkstra search written here from MODEL §6 over the same graph
/// (static radars, so the graph does not depend on arrival times). `prune_fraction = 2`
/// makes the risk term vary (visible nodes with η ≤ M < 2η are allowed, at a price).
#[test]
fn risk_astar_with_radars_matches_dijkstra() {
    let compared = std::cell::Cell::new(0usize);
    deterministic_runner(32)
        .run(
            &(bumps(), 0.0..90.0f64, 0.0..8.0f64, any::<bool>()),
            |(b, radar_c, radar_r, soft)| {
                let t = ridge_terrain(&b);
                let det = detection();
                let site = RadarSite::on_terrain(&t, radar_r, radar_c, 15.0);
                let fc = StaticForecast(vec![site]);
                let req = ridge_request(&t, &det, &fc);
                let (lim, start, goal) = (req.limits, req.start, req.goal);
                let params = RiskAstarParams {
                    downsample: 2,
                    start_escape_m: 0.0,
                    edge_radar_spacing_m: 0.0,
                    prune_fraction: if soft { 2.0 } else { 1.0 },
                    ..Default::default()
                };
                let astar = plan_risk_astar(&req, &params);
                // Dijkstra: move cost = w_d·d3 + λ·exp(−(η − M)/κ), nodes with M ≥ prune removed.
                let dm = det.with_masking_margin(params.masking_margin_m);
                let (eta, kappa) = (dm.eta(), params.kappa_fraction * dm.eta());
                let grid = LayeredGrid::new(&t, 2, params.layer_spacing_m, lim, true);
                let node_cost = |m: NodeId| -> Option<f64> {
                    let (r, c, h) = grid.position(m);
                    let metric = dm
                        .fused(
                            &t,
                            risk_guidance::terrain::GridPoint3 { r, c, h_asl_m: h },
                            None,
                            &[site],
                        )
                        .metric;
                    (metric < params.prune_fraction * eta)
                        .then(|| params.risk_weight * (-(eta - metric) / kappa).min(50.0).exp())
                };
                let (si, sj) = grid.cell_of(start.r, start.c);
                let (lo, hi) = grid.layer_range(si, sj);
                let sl = (((start.h_asl_m - grid.h0_m) / params.layer_spacing_m).round() as i32)
                    .clamp(lo, hi);
                let s0 = grid.node(si, sj, sl).unwrap();
                let (gi, gj) = grid.cell_of(goal.0, goal.1);
                let mut dist = vec![f64::INFINITY; grid.node_count()];
                let mut heap = std::collections::BinaryHeap::new();
                dist[s0 as usize] = 0.0;
                heap.push(std::cmp::Reverse((0u64, s0)));
                let mut best = None;
                while let Some(std::cmp::Reverse((d_bits, n))) = heap.pop() {
                    let d = f64::from_bits(d_bits);
                    if d > dist[n as usize] {
                        continue;
                    }
                    let (i, j, _) = grid.decode(n);
                    if (i, j) == (gi, gj) {
                        best = Some(d);
                        break;
                    }
                    grid.for_each_successor(n, |m: NodeId, _dxy, d3| {
                        let Some(risk) = node_cost(m) else { return };
                        let nd = d + params.distance_weight * d3 + risk;
                        if nd < dist[m as usize] {
                            dist[m as usize] = nd;
                            heap.push(std::cmp::Reverse((nd.to_bits(), m)));
                        }
                    });
                }
                match (astar, best) {
                    (Ok(o), Some(d)) => {
                        compared.set(compared.get() + 1);
                        prop_assert!(
                            (o.cost - d).abs() <= 1e-9 * d.max(1.0),
                            "Risk-A* {} vs Dijkstra {}",
                            o.cost,
                            d
                        );
                    }
                    (Err(_), None) => {}
                    (a, d) => {
                        prop_assert!(false, "Risk-A* {:?} vs Dijkstra {:?}", a.map(|o| o.cost), d)
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    assert!(
        compared.get() >= 16,
        "only {} of 32 cases had a path",
        compared.get()
    );
}

/// The lazy search and the eager oracle (`lazy: false`, no edge-bounds memo) return the same
/// path node for node, with a moving radar (time-dependent pruning), edge checks and the start
/// escape zone: on the paper's graph (clip) and on the flyable heading-aware search (strict).
#[test]
fn lazy_risk_astar_matches_the_eager_oracle() {
    lazy_matches_eager(AltitudeModel::Clip, 2, 16);
}

/// The same on the flyable search of the strict model (automatic down-sampling).
#[test]
fn lazy_flyable_risk_astar_matches_the_eager_oracle() {
    lazy_matches_eager(AltitudeModel::Strict, 0, 8);
}

fn lazy_matches_eager(model: AltitudeModel, downsample: usize, min_planned: usize) {
    let planned = std::cell::Cell::new(0usize);
    deterministic_runner(32)
        .run(
            &(
                bumps(),
                0.0..90.0f64,
                0.0..8.0f64,
                -0.5..0.5f64,
                any::<bool>(),
            ),
            |(b, radar_c, radar_r, speed, soft)| {
                let t = ridge_terrain(&b);
                let det = detection();
                let fc = MovingRadar {
                    start: RadarSite::on_terrain(&t, radar_r, radar_c, 15.0),
                    cols_per_s: speed,
                };
                let req = PlanRequest {
                    start_time_s: 5.0,
                    altitude_model: model,
                    ..ridge_request(&t, &det, &fc)
                };
                let lazy = RiskAstarParams {
                    downsample,
                    edge_radar_spacing_m: 25.0,
                    start_escape_m: 200.0,
                    prune_fraction: if soft { 2.0 } else { 1.0 },
                    ..Default::default()
                };
                // The oracle also recomputes every edge's terrain bounds (no memo).
                let eager = RiskAstarParams {
                    lazy: false,
                    memo_max_pieces: 0,
                    ..lazy
                };
                match (plan_risk_astar(&req, &lazy), plan_risk_astar(&req, &eager)) {
                    (Ok(a), Ok(b)) => {
                        planned.set(planned.get() + 1);
                        prop_assert_eq!(a.flyable, model == AltitudeModel::Strict);
                        prop_assert_eq!(a.cost, b.cost);
                        prop_assert_eq!(a.nodes, b.nodes);
                        prop_assert_eq!(a.expansions, b.expansions);
                    }
                    (Err(a), Err(b)) => {
                        prop_assert_eq!(std::mem::discriminant(&a), std::mem::discriminant(&b))
                    }
                    (a, b) => prop_assert!(
                        false,
                        "lazy {:?} vs eager {:?}",
                        a.map(|o| o.cost),
                        b.map(|o| o.cost)
                    ),
                }
                Ok(())
            },
        )
        .unwrap();
    assert!(
        planned.get() >= min_planned,
        "only {} of 32 cases had a path ({model:?})",
        planned.get()
    );
}
