//! `risk-guidance`: simulate, plan, and single MPC steps from the command line.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use risk_guidance::geo::GridPoint;
use risk_guidance::kinematics::{AltitudeModel, UavState, wrap_angle};
use risk_guidance::mpc::{Control, Mpc, MpcInput};
use risk_guidance::radar::TrackForecast;
use risk_guidance::report::{self, SummaryJson};
use risk_guidance::sim::experiment::{Suite, rows_csv, run_experiment, tables_markdown};
use risk_guidance::sim::{Scenario, TrialResult, plan_from, radar_truth, run_trial, tracks_at};

#[derive(Parser)]
#[command(
    name = "risk-guidance",
    version,
    about = "Detection-risk-aware low-altitude guidance: Risk-A* + finite-control-set MPC"
)]
struct Cli {
    /// Directory against which relative DEM paths resolve (else $RISK_GUIDANCE_DATA_DIR, else ../shared/data/dem).
    #[arg(long, global = true)]
    data_dir: Option<PathBuf>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Closed-loop simulation: Risk-A* reference, MPC every control period, independent evaluation.
    Simulate {
        /// Scenario YAML (default: the embedded synthetic scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Replace the scenario's terrain with this GeoTIFF DEM.
        #[arg(long)]
        dem: Option<PathBuf>,
        /// Number of trials (radar realizations).
        #[arg(long, default_value_t = 1)]
        trials: usize,
        /// Base seed; trial k uses seed + k.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output directory.
        #[arg(long, default_value = "out/simulate")]
        out: PathBuf,
        /// Skip the PNG figures.
        #[arg(long)]
        no_figures: bool,
        /// Override the scenario's altitude model (clip = the paper, strict = AGL bounds are violations).
        #[arg(long, value_parser = parse_altitude_model)]
        altitude_model: Option<AltitudeModel>,
        /// Also write the first trial as a rosbag2 MCAP bag into this (new) directory.
        #[arg(long)]
        bag: Option<PathBuf>,
    },
    /// Risk-A* alone: reference path (JSON, CSV) and a figure.
    Plan {
        /// Scenario YAML (default: the embedded synthetic scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Seed of the radar realization whose t = 0 positions the planner observes.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Override the altitude model (strict: flyable references; clip: the paper's graph).
        #[arg(long, value_parser = parse_altitude_model)]
        altitude_model: Option<AltitudeModel>,
        /// Output directory.
        #[arg(long, default_value = "out/plan")]
        out: PathBuf,
    },
    /// Experiment suites: methods compared on identical radar realizations per trial.
    Experiment {
        /// compare | ablation | sensitivity.
        #[arg(long, value_parser = parse_suite)]
        suite: Suite,
        /// Scenario YAML (default: the embedded synthetic scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Trials (radar realizations) per method.
        #[arg(long, default_value_t = 50)]
        trials: usize,
        /// Base seed; trial k uses seed + k for every method.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Parallel trials (0 = one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Override the altitude model (clip | strict).
        #[arg(long, value_parser = parse_altitude_model)]
        altitude_model: Option<AltitudeModel>,
        /// Output directory.
        #[arg(long, default_value = "out/experiment")]
        out: PathBuf,
    },
    /// Writes the scenario's terrain as a GeoTIFF and the resolved scenario as JSON (the inputs
    /// an external checker, such as the rclpy harness, needs without this code).
    Export {
        /// Scenario YAML (default: the embedded synthetic scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Replace the scenario's terrain with this GeoTIFF DEM.
        #[arg(long)]
        dem: Option<PathBuf>,
        /// Output directory (terrain.tif, scenario.json).
        #[arg(long, default_value = "out/export")]
        out: PathBuf,
    },
    /// One MPC update from a given state, with every rollout's verdict.
    MpcStep {
        /// Scenario YAML.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Time [s] (radar positions: the nominal patrols, observed at this time).
        #[arg(long)]
        time: f64,
        /// State R,C,PSI,H_ASL: grid row, column [cells], heading [rad, grid convention], altitude ASL [m].
        #[arg(long, value_parser = parse_state, allow_hyphen_values = true)]
        state: [f64; 4],
        /// Previous control W,VZ [rad/s, m/s].
        #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
        prev_control: Option<[f64; 2]>,
        /// Seed of the radar realization (0 = nominal patrols).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Override the altitude model (clip | strict).
        #[arg(long, value_parser = parse_altitude_model)]
        altitude_model: Option<AltitudeModel>,
        /// Output JSON file.
        #[arg(long)]
        json: PathBuf,
    },
}

fn parse_floats<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<&str> = s.split(',').collect();
    if v.len() != N {
        return Err(format!(
            "{what}: expected {N} comma-separated numbers, got {:?}",
            s
        ));
    }
    let mut out = [0.0; N];
    for (i, t) in v.iter().enumerate() {
        let x: f64 = t
            .trim()
            .parse()
            .map_err(|_| format!("{what}: {t:?} is not a number"))?;
        if !x.is_finite() {
            return Err(format!("{what}: value {i} is {x}, must be finite"));
        }
        out[i] = x;
    }
    Ok(out)
}
fn parse_suite(s: &str) -> Result<Suite, String> {
    match s {
        "compare" => Ok(Suite::Compare),
        "ablation" => Ok(Suite::Ablation),
        "sensitivity" => Ok(Suite::Sensitivity),
        other => Err(format!(
            "--suite: {other:?} is not compare, ablation or sensitivity"
        )),
    }
}

fn parse_altitude_model(s: &str) -> Result<AltitudeModel, String> {
    match s {
        "clip" => Ok(AltitudeModel::Clip),
        "strict" => Ok(AltitudeModel::Strict),
        other => Err(format!("--altitude-model: {other:?} is not clip or strict")),
    }
}
fn parse_state(s: &str) -> Result<[f64; 4], String> {
    parse_floats::<4>(s, "--state R,C,PSI,H_ASL")
}
fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    parse_floats::<2>(s, "--prev-control W,VZ")
}

fn load(scenario: Option<&Path>, data_dir: Option<&Path>, dem: Option<&Path>) -> Result<Scenario> {
    let sc = match scenario {
        Some(p) => Scenario::load(p, data_dir, dem)?,
        None if dem.is_some() => Scenario::from_yaml(
            risk_guidance::sim::DEFAULT_SCENARIO_YAML,
            "<embedded default>",
            data_dir,
            dem,
        )?,
        None => Scenario::embedded_default()?,
    };
    Ok(sc)
}

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    let data_dir = cli.data_dir.as_deref();
    match cli.cmd {
        Cmd::Simulate {
            scenario,
            dem,
            trials,
            seed,
            out,
            no_figures,
            altitude_model,
            bag,
        } => {
            if trials == 0 {
                bail!("--trials must be >= 1");
            }
            let mut sc = load(scenario.as_deref(), data_dir, dem.as_deref())?;
            if let Some(m) = altitude_model {
                sc.sim.altitude_model = m;
            }
            if let Some(b) = &bag
                && b.exists()
            {
                bail!(
                    "--bag {}: already exists (a bag directory must be new)",
                    b.display()
                );
            }
            simulate(&sc, trials, seed, &out, !no_figures, bag.as_deref())
        }
        Cmd::Experiment {
            suite,
            scenario,
            trials,
            seed,
            jobs,
            altitude_model,
            out,
        } => {
            if trials == 0 {
                bail!("--trials must be >= 1");
            }
            let mut sc = load(scenario.as_deref(), data_dir, None)?;
            if let Some(m) = altitude_model {
                sc.sim.altitude_model = m;
            }
            experiment(&sc, suite, trials, seed, jobs, &out)
        }
        Cmd::Plan {
            scenario,
            seed,
            altitude_model,
            out,
        } => {
            let mut sc = load(scenario.as_deref(), data_dir, None)?;
            if let Some(m) = altitude_model {
                sc.sim.altitude_model = m;
            }
            plan(&sc, seed, &out)
        }
        Cmd::Export { scenario, dem, out } => {
            let sc = load(scenario.as_deref(), data_dir, dem.as_deref())?;
            export(&sc, &out)
        }
        Cmd::MpcStep {
            scenario,
            time,
            state,
            prev_control,
            seed,
            altitude_model,
            json,
        } => {
            let mut sc = load(scenario.as_deref(), data_dir, None)?;
            if let Some(m) = altitude_model {
                sc.sim.altitude_model = m;
            }
            mpc_step(&sc, time, state, prev_control, seed, &json)
        }
    }
}

fn simulate(
    sc: &Scenario,
    trials: usize,
    seed: u64,
    out: &Path,
    figures: bool,
    bag: Option<&Path>,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    println!(
        "scenario {} | terrain {} ({} x {} @ {:.1} m) | {} radars | eta = {:.1} | altitude model {:?}",
        sc.name,
        sc.terrain_source,
        sc.terrain.rows(),
        sc.terrain.cols(),
        sc.terrain.cell_size_m(),
        sc.radars.len(),
        sc.detection.eta(),
        sc.sim.altitude_model
    );
    let bar = ProgressBar::new((trials * 1000) as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent}% {msg}")
            .unwrap()
            .progress_chars("=> "),
    );
    let t0 = Instant::now();
    // Trials run one after another; each MPC update is itself parallel over rollouts.
    let mut results: Vec<TrialResult> = Vec::with_capacity(trials);
    let mut failures: Vec<(usize, u64, String)> = Vec::new();
    for k in 0..trials {
        let s = seed + k as u64;
        match run_trial(sc, s, &|f| {
            bar.set_position((k * 1000) as u64 + (f * 1000.0) as u64)
        }) {
            Ok(r) => {
                bar.set_message(format!(
                    "trial {k}: {}",
                    if r.metrics.success { "success" } else { "FAIL" }
                ));
                results.push(r);
            }
            Err(e) => {
                let msg = format!("{:#}", anyhow::Error::new(e));
                log::error!("trial {k} (seed {s}) could not fly: {msg}");
                failures.push((k, s, msg));
            }
        }
    }
    bar.finish_and_clear();
    let mut summary = SummaryJson::new(sc, &results);
    summary.failed_to_start = failures
        .iter()
        .map(|(k, s, m)| report::FailedTrial {
            trial: *k,
            seed: *s,
            error: m.clone(),
        })
        .collect();
    for (i, t) in summary.trials.iter_mut().enumerate() {
        // Trial indices count the failed ones too.
        t.trial = (results[i].seed - seed) as usize;
    }
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    for (k, r) in results.iter().enumerate() {
        std::fs::write(
            out.join(format!("trajectory_{k:03}.csv")),
            report::trajectory_csv(sc, r),
        )?;
    }
    if let Some(r) = results.first() {
        std::fs::write(
            out.join("reference_000.csv"),
            report::reference_csv(sc, &r.reference),
        )?;
        if let Some(b) = bag {
            let counts = report::bag::write_trial_bag(sc, r, b)?;
            println!("bag {} (trial seed {}): {counts:?}", b.display(), r.seed);
        }
    }
    println!(
        "{:>5} {:>8} {:>8} {:>8} {:>10} {:>8} {:>8} {:>10} {:>7} {:>6}",
        "trial",
        "success",
        "goal",
        "T [s]",
        "L [m]",
        "LOS [s]",
        "Texp [s]",
        "min marg",
        "replan",
        "infeas"
    );
    for t in &summary.trials {
        println!(
            "{:>5} {:>8} {:>8} {:>8.1} {:>10.0} {:>8.1} {:>8.1} {:>10.1} {:>7} {:>6}",
            t.trial,
            t.metrics.success,
            t.metrics.reached_goal,
            t.metrics.total_time_s,
            t.metrics.path_length_m,
            t.metrics.los_visible_s,
            t.metrics.exposure_time_s,
            t.metrics.min_margin,
            t.replans,
            t.infeasible_updates
        );
    }
    for f in &summary.failed_to_start {
        println!("{:>5} {:>8} {}", f.trial, "false", f.error);
    }
    let m = summary.mpc_solve_ms;
    println!(
        "success {}/{} | MPC solve ms: mean {:.1}, median {:.1}, p95 {:.1}, p99 {:.1}, max {:.1} over {} updates | wall {:.1} s",
        summary.successes,
        trials,
        m.mean,
        m.median,
        m.p95,
        m.p99,
        m.max,
        m.count,
        t0.elapsed().as_secs_f64()
    );
    if figures && let Some(r) = results.first() {
        write_figures(sc, r, out)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}

fn radar_sites_at(
    sc: &Scenario,
    tracks: &[risk_guidance::radar::RadarTrack],
    t: f64,
) -> Vec<risk_guidance::radar::RadarSite> {
    use risk_guidance::radar::Forecast;
    let mut v = Vec::new();
    TrackForecast::new(&sc.terrain, tracks).sites_at(t, &mut v);
    v
}

fn routes(sc: &Scenario) -> Vec<Vec<(f64, f64)>> {
    sc.radars
        .iter()
        .map(|r| r.route.iter().map(|p| (p.x_m, p.y_m)).collect())
        .collect()
}

fn write_figures(sc: &Scenario, r: &TrialResult, out: &Path) -> Result<()> {
    let truth = radar_truth(sc, r.seed);
    let sites = radar_sites_at(sc, &tracks_at(sc, &truth, 0.0), 0.0);
    let agl = sc.sim.heatmap_agl_m;
    report::plot_heatmap(
        &out.join("risk_heatmap.png"),
        &format!(
            "{}: risk at {agl:.0} m AGL (t = 0, sigma_max), trial seed {}",
            sc.name, r.seed
        ),
        &sc.terrain,
        &sc.detection,
        &sites,
        &routes(sc),
        agl,
        Some(&r.reference),
        &[("executed", &r.samples)],
    )?;
    report::plot_terrain_3d(
        &out.join("terrain_3d.png"),
        &format!("{}: terrain and executed trajectory", sc.name),
        &sc.terrain,
        &r.samples,
    )?;
    let t: Vec<f64> = r.samples.iter().map(|s| s.t_s).collect();
    report::plot_series(
        &out.join("metric.png"),
        "Fused detectability M(t) / eta",
        "M / eta",
        &t,
        &[("M / eta", &r.series.metric_ratio)],
        Some(("threshold (M = eta)", 1.0)),
    )?;
    let los: Vec<f64> = r.series.los.iter().map(|&b| b as u8 as f64).collect();
    report::plot_series(
        &out.join("los.png"),
        "LOS to any radar in range",
        "LOS",
        &t,
        &[("LOS", &los)],
        None,
    )?;
    report::plot_series(
        &out.join("sigma.png"),
        "RCS towards the most detecting (else nearest) radar",
        "sigma [m^2]",
        &t,
        &[("sigma(alpha)", &r.series.sigma_m2)],
        None,
    )?;
    Ok(())
}

fn experiment(
    sc: &Scenario,
    suite: Suite,
    trials: usize,
    seed: u64,
    jobs: usize,
    out: &Path,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let n_runs = trials;
    let bar = ProgressBar::new(n_runs as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} trials")
            .unwrap()
            .progress_chars("=> "),
    );
    let t0 = Instant::now();
    let rows = run_experiment(sc, suite, trials, seed, jobs, &|| bar.inc(1));
    bar.finish_and_clear();
    let title = format!(
        "{} — {:?} suite, {} trials from seed {}, altitude model {:?}",
        sc.name, suite, trials, seed, sc.sim.altitude_model
    );
    let md = tables_markdown(&rows, &title);
    std::fs::write(out.join("tables.md"), &md)?;
    std::fs::write(out.join("trials.csv"), rows_csv(&rows))?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&rows)?,
    )?;
    // Figures: box plots of T and LOS-visible time per (variant, method); paths of trial 0.
    let mut groups_t = Vec::new();
    let mut groups_los = Vec::new();
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in &rows {
        let k = (r.variant.clone(), r.method.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (v, m) in &keys {
        let label = if v == "nominal" {
            m.clone()
        } else {
            format!("{m} ({v})")
        };
        let sel: Vec<&risk_guidance::sim::experiment::ExperimentRow> = rows
            .iter()
            .filter(|r| &r.variant == v && &r.method == m && r.error.is_none())
            .collect();
        groups_t.push((
            label.clone(),
            sel.iter().map(|r| r.total_time_s).collect::<Vec<f64>>(),
        ));
        groups_los.push((
            label,
            sel.iter().map(|r| r.los_visible_s).collect::<Vec<f64>>(),
        ));
    }
    report::plot_boxplots(
        &out.join("box_total_time.png"),
        "Total time T per method",
        "T [s]",
        &groups_t,
    )?;
    report::plot_boxplots(
        &out.join("box_los_visible.png"),
        "LOS-visible duration per method",
        "LOS-visible [s]",
        &groups_los,
    )?;
    if suite != Suite::Sensitivity {
        let mut flown = Vec::new();
        for m in suite.methods() {
            if let Ok(r) = risk_guidance::sim::run_method_trial(sc, seed, m, &|_| {}) {
                flown.push((m.label(), r));
            }
        }
        let truth = radar_truth(sc, seed);
        let sites = radar_sites_at(sc, &tracks_at(sc, &truth, 0.0), 0.0);
        let ex: Vec<(&str, &[risk_guidance::sim::Sample])> = flown
            .iter()
            .map(|(l, r)| (*l, r.samples.as_slice()))
            .collect();
        report::plot_heatmap(
            &out.join("paths.png"),
            &format!(
                "{}: executed paths, trial 0 (seed {seed}), risk at {:.0} m AGL (t = 0)",
                sc.name, sc.sim.heatmap_agl_m
            ),
            &sc.terrain,
            &sc.detection,
            &sites,
            &routes(sc),
            sc.sim.heatmap_agl_m,
            None,
            &ex,
        )?;
    }
    println!("{md}");
    println!(
        "wall {:.1} s; wrote {}",
        t0.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

fn plan(sc: &Scenario, seed: u64, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let truth = radar_truth(sc, seed);
    let tracks = tracks_at(sc, &truth, 0.0);
    let o = plan_from(sc, &tracks, sc.start, 0.0)?;
    println!(
        "Risk-A* ({:?} altitude model, {} search): {} expansions, {:.3} s, downsample {} | path {:.0} m, {} points, min margin {:.1} (eta {:.1})",
        sc.sim.altitude_model,
        if o.flyable { "flyable" } else { "paper's" },
        o.expansions,
        o.planning_time_s,
        o.downsample,
        o.path.length_m(),
        o.path.points.len(),
        o.path.min_margin(),
        sc.detection.eta()
    );
    let mut doc = serde_json::to_value(&o)?;
    doc["altitude_model"] = serde_json::to_value(sc.sim.altitude_model)?;
    std::fs::write(
        out.join("reference.json"),
        serde_json::to_string_pretty(&doc)?,
    )?;
    std::fs::write(
        out.join("reference.csv"),
        report::reference_csv(sc, &o.path),
    )?;
    let sites = radar_sites_at(sc, &tracks, 0.0);
    report::plot_heatmap(
        &out.join("reference.png"),
        &format!(
            "{}: Risk-A* reference over risk at {:.0} m AGL (t = 0)",
            sc.name, sc.sim.heatmap_agl_m
        ),
        &sc.terrain,
        &sc.detection,
        &sites,
        &routes(sc),
        sc.sim.heatmap_agl_m,
        Some(&o.path),
        &[],
    )?;
    println!("wrote {}", out.display());
    Ok(())
}

fn mpc_step(
    sc: &Scenario,
    time: f64,
    st: [f64; 4],
    prev: Option<[f64; 2]>,
    seed: u64,
    json: &Path,
) -> Result<()> {
    let state = UavState {
        r: st[0],
        c: st[1],
        psi_rad: wrap_angle(st[2]),
        h_asl_m: st[3],
    };
    if !sc.terrain.contains(state.r, state.c) {
        bail!(
            "--state: position (r={}, c={}) is outside the map ({} x {} cells)",
            state.r,
            state.c,
            sc.terrain.rows(),
            sc.terrain.cols()
        );
    }
    let tracks = if seed == 0 {
        let nominal: Vec<_> = sc
            .radars
            .iter()
            .map(|r| {
                risk_guidance::radar::RadarTrajectory::nominal(
                    &r.path,
                    r.speed_mps,
                    r.start_offset_m,
                )
            })
            .collect();
        tracks_at(sc, &nominal, time)
    } else {
        tracks_at(sc, &radar_truth(sc, seed), time)
    };
    let fc = TrackForecast::new(&sc.terrain, &tracks);
    // Reference: Risk-A* from this state at this time.
    let plan =
        plan_from(sc, &tracks, state, time).context("planning the reference for the MPC step")?;
    let mut mpc = Mpc::new(sc.mpc);
    let prev_control = prev
        .map(|p| Control {
            heading_rate_rad_s: p[0],
            climb_rate_m_s: p[1],
        })
        .unwrap_or_default();
    let out = mpc.update(&MpcInput {
        terrain: &sc.terrain,
        detection: &sc.detection,
        limits: sc.limits,
        altitude_model: sc.sim.altitude_model,
        state,
        time_s: time,
        prev_control,
        reference: &plan.path,
        forecast: &fc,
    });
    let controls = mpc.last_controls().to_vec();
    let g = sc.terrain.geometry();
    let radar_steps: Vec<_> = mpc
        .last_instant_sites()
        .iter()
        .enumerate()
        .map(|(j, sites)| {
            serde_json::json!({
                "step": j + 1,
                "time_s": time + (j + 1) as f64 * sc.mpc.dt_s,
                "radars": sites.iter().zip(&sc.radars).map(|(s, spec)| {
                    let m = g.to_map(GridPoint { r: s.r, c: s.c });
                    serde_json::json!({"id": spec.id, "row": s.r, "col": s.c, "x_m": m.x_m, "y_m": m.y_m, "antenna_asl_m": s.antenna_asl_m})
                }).collect::<Vec<_>>()
            })
        })
        .collect();
    let rollouts: Vec<_> = mpc
        .last_rollouts()
        .par_iter()
        .enumerate()
        .map(|(i, e)| {
            let (a, b) = (controls[e.first], controls[e.second]);
            serde_json::json!({
                "index": i,
                "segment1": {"horizontal": a.0, "vertical": a.1},
                "segment2": {"horizontal": b.0, "vertical": b.1},
                "first_step": {"heading_rate_rad_s": e.first_heading_rate_rad_s, "climb_rate_m_s": e.first_climb_m_s},
                "feasible": e.feasible,
                "reject_reason": e.reject.map(|r| r.reason),
                "reject_step": e.reject.map(|r| r.step),
                "reject_substep": e.reject.map(|r| r.substep),
                "cost": if e.feasible { Some(e.cost.total()) } else { None },
                "cost_terms": if e.feasible { Some(e.cost) } else { None },
                "min_margin": if e.min_margin.is_finite() { Some(e.min_margin) } else { None },
            })
        })
        .collect();
    let doc = serde_json::json!({
        "scenario": sc.name,
        "altitude_model": sc.sim.altitude_model,
        "time_s": time,
        "state": {"row": state.r, "col": state.c, "heading_rad": state.psi_rad, "h_asl_m": state.h_asl_m},
        "eta": sc.detection.eta(),
        "control": out.control,
        "feasible": out.feasible,
        "mode": out.status.mode,
        "reason": out.status.reason,
        "candidate_count": out.status.candidates,
        "feasible_count": out.status.feasible_count,
        "best_cost": out.status.best_cost,
        "min_margin": out.status.min_margin,
        "solve_ms": out.status.solve_time_s * 1e3,
        "predicted_states": out.predicted,
        "predicted_radars": radar_steps,
        "rollouts": rollouts,
    });
    if let Some(dir) = json.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(json, serde_json::to_string_pretty(&doc)?)?;
    println!(
        "command ({:?} altitude model): heading rate {:.4} rad/s, climb {:.2} m/s | feasible {}/{} | min margin {:.1} | {:.1} ms | mode {:?}",
        sc.sim.altitude_model,
        out.control.heading_rate_rad_s,
        out.control.climb_rate_m_s,
        out.status.feasible_count,
        out.status.candidates,
        out.status.min_margin,
        out.status.solve_time_s * 1e3,
        out.status.mode
    );
    Ok(())
}

fn export(sc: &Scenario, out: &Path) -> Result<()> {
    use risk_guidance::geo::grid_heading_to_enu_yaw;
    use risk_guidance::terrain::{DemSampleFormat, WriteCompression, write_geotiff};
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let tif = out.join("terrain.tif");
    write_geotiff(
        &tif,
        &sc.terrain,
        DemSampleFormat::F32,
        WriteCompression::Deflate,
        true,
        None,
    )?;
    let g = sc.terrain.geometry();
    let to_map = |r: f64, c: f64| {
        let p = g.to_map(GridPoint { r, c });
        [p.x_m, p.y_m]
    };
    let start = to_map(sc.start.r, sc.start.c);
    let goal = to_map(sc.goal.0, sc.goal.1);
    let lim = &sc.limits;
    let doc = serde_json::json!({
        "name": sc.name,
        "frame": "map: ENU metres, origin at the centre of the south-west DEM cell; x = c * cell, y = (rows - 1 - r) * cell",
        "terrain_file": "terrain.tif",
        "rows": sc.terrain.rows(),
        "cols": sc.terrain.cols(),
        "cell_size_m": sc.terrain.cell_size_m(),
        "uav": {
            "speed_mps": lim.speed_mps,
            "omega_max_rad_s": lim.omega_max_rad_s,
            "vz_max_mps": lim.vz_max_mps,
            "h_min_agl_m": lim.h_min_agl_m,
            "h_max_agl_m": lim.h_max_agl_m,
        },
        "radar_equation": sc.detection.equation,
        "eta": sc.detection.eta(),
        "rcs": sc.detection.rcs,
        "los_clearance_m": sc.detection.los_clearance_m,
        "altitude_model": sc.sim.altitude_model,
        "control_period_s": sc.mpc.dt_s,
        "start": {
            "x_m": start[0], "y_m": start[1],
            "h_asl_m": sc.start.h_asl_m,
            "yaw_rad": grid_heading_to_enu_yaw(sc.start.psi_rad),
        },
        "goal": { "x_m": goal[0], "y_m": goal[1], "agl_m": sc.goal_agl_m },
        "goal_radius_m": sc.goal_radius_m,
        "radars": sc.radars.iter().map(|r| serde_json::json!({
            "id": r.id,
            "antenna_agl_m": r.antenna_agl_m,
            "speed_m_s": r.speed_mps,
            "mode": r.mode,
            "start_offset_m": r.start_offset_m,
            "route": r.route.iter().map(|p| [p.x_m, p.y_m]).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    std::fs::write(
        out.join("scenario.json"),
        serde_json::to_string_pretty(&doc)?,
    )?;
    println!(
        "wrote {} and {}",
        tif.display(),
        out.join("scenario.json").display()
    );
    Ok(())
}
