//! `risk-guidance`: simulate, plan, and single MPC steps from the command line.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use risk_guidance::app::{self, ScenarioSource};
use risk_guidance::kinematics::{AltitudeModel, UavState};
use risk_guidance::mpc::Control;
use risk_guidance::report;
use risk_guidance::sim::experiment::{Shard, Suite};
use risk_guidance::sim::{Method, Scenario};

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

/// Which scenario a command runs on.
#[derive(clap::Args)]
struct ScenarioArgs {
    /// Scenario YAML (default: the embedded synthetic scenario).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Override the scenario's altitude model: strict (AGL bounds are violations, the terrain a
    /// crash; flyable references) or clip (the paper's idealisation).
    #[arg(long, value_parser = parse_altitude_model)]
    altitude_model: Option<AltitudeModel>,
}

impl ScenarioArgs {
    /// Loads the scenario, with `dem` replacing its terrain.
    fn load(
        &self,
        data_dir: Option<&std::path::Path>,
        dem: Option<&std::path::Path>,
    ) -> Result<Scenario> {
        Ok(app::load_scenario(&ScenarioSource {
            scenario: self.scenario.as_deref(),
            data_dir,
            dem,
            altitude_model: self.altitude_model,
        })?)
    }
}

#[derive(Subcommand)]
enum ExperimentCmd {
    /// Merges shard directories (every shard 0..N once, from one campaign) into the tables,
    /// trials.csv and summary.json of the whole campaign.
    Merge {
        /// Shard directories written by `experiment --shard I/N --out DIR`.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/experiment")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum Cmd {
    /// Closed-loop simulation: Risk-A* reference, MPC every control period, independent evaluation.
    Simulate {
        #[command(flatten)]
        scenario: ScenarioArgs,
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
        /// Also write the first trial as a rosbag2 MCAP bag into this (new) directory.
        #[arg(long)]
        bag: Option<PathBuf>,
        /// Method: risk-astar-mpc (the paper's) | theta-star-mpc | d-star-lite-mpc |
        /// rrt-star-mpc | mpc-alone | risk-astar-alone.
        #[arg(long, default_value = "risk-astar-mpc", value_parser = parse_method)]
        method: Method,
    },
    /// Risk-A* alone: reference path (JSON, CSV) and a figure.
    Plan {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Seed of the radar realization whose t = 0 positions the planner observes.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output directory.
        #[arg(long, default_value = "out/plan")]
        out: PathBuf,
    },
    /// Experiment suites: methods compared on identical radar realizations per trial. With
    /// --shard I/N a deterministic slice of the trials; `experiment merge DIR...` joins the
    /// shards into the tables of the whole campaign.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Experiment {
        #[command(subcommand)]
        action: Option<ExperimentCmd>,
        /// compare | ablation | sensitivity | intel (reports every 10/60 s, late and noisy:
        /// uncertainty-aware vs point tracks) | soak (Risk-A*-MPC alone) | rcs (§4.4: the MPC
        /// with sigma(alpha) vs sigma_max) | rcs-sensitivity (sigma_ref 1/2/4 m² with eta kept,
        /// sigma_front 0.05/0.2 m²).
        #[arg(long, value_parser = parse_suite, required = true)]
        suite: Option<Suite>,
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Trials (radar realizations) per method.
        #[arg(long, default_value_t = 50)]
        trials: usize,
        /// Base seed; trial k uses seed + k for every method.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Parallel trials (0 = one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Run only shard I of N (0-based): the trials k with k % N == I; writes shard.json
        /// for `experiment merge`.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<Shard>,
        /// Output directory.
        #[arg(long, default_value = "out/experiment")]
        out: PathBuf,
    },
    /// Writes the scenario's terrain as a GeoTIFF and the resolved scenario as JSON (the inputs
    /// an external checker, such as the rclpy harness, needs without this code).
    Export {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Replace the scenario's terrain with this GeoTIFF DEM.
        #[arg(long)]
        dem: Option<PathBuf>,
        /// Output directory (terrain.tif, scenario.json).
        #[arg(long, default_value = "out/export")]
        out: PathBuf,
    },
    /// Replays a recorded rosbag2 (MCAP) bag through the nodes' cores and reproduces every
    /// recorded GuidanceCommand and ReferencePath bit for bit, or names the first message that
    /// differs (exit status 1). The nodes' parameters are read as the nodes read them.
    Replay {
        /// The bag (a rosbag2 directory or its .mcap file), recorded with use_sim_time.
        bag: PathBuf,
        /// The params file the nodes ran with.
        #[arg(long, default_value = "config/params.yaml")]
        params_file: PathBuf,
        /// A parameter the nodes ran with (`-p dem:=export/terrain.tif`); applies to whichever
        /// node reads it.
        #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
        param: Vec<String>,
    },
    /// One MPC update from a given state (or a saved trajectory row), with every rollout's verdict.
    MpcStep {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Time [s] (radar positions: the nominal patrols, observed at this time).
        #[arg(
            long,
            required_unless_present = "trajectory",
            conflicts_with = "trajectory"
        )]
        time: Option<f64>,
        /// State R,C,PSI,H_ASL: grid row, column [cells], heading [rad, grid convention], altitude ASL [m].
        #[arg(long, value_parser = parse_state, allow_hyphen_values = true,
              required_unless_present = "trajectory", conflicts_with = "trajectory")]
        state: Option<[f64; 4]>,
        /// Previous control W,VZ [rad/s, m/s].
        #[arg(long, value_parser = parse_pair, allow_hyphen_values = true, conflicts_with = "trajectory")]
        prev_control: Option<[f64; 2]>,
        /// Take time, state and previous control from this trajectory CSV (`simulate`'s
        /// trajectory_NNN.csv), read back exactly.
        #[arg(long, requires = "row")]
        trajectory: Option<PathBuf>,
        /// Data row of --trajectory (0-based; an MPC update instant is every dt * sample_hz rows).
        #[arg(long, requires = "trajectory")]
        row: Option<usize>,
        /// Replay this many earlier updates of --trajectory first (default: all since its start),
        /// so the tracker, stall detector and replay candidate are as they were in flight.
        #[arg(long, requires = "trajectory")]
        history: Option<usize>,
        /// Track this reference CSV (`plan`'s reference.csv, `simulate`'s reference_000.csv)
        /// instead of planning one from the state.
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Seed of the radar realization (0 = nominal patrols).
        #[arg(long, default_value_t = 0)]
        seed: u64,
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
        "intel" => Ok(Suite::Intel),
        "soak" => Ok(Suite::Soak),
        "rcs" => Ok(Suite::Rcs),
        "rcs-sensitivity" => Ok(Suite::RcsSensitivity),
        other => Err(format!(
            "--suite: {other:?} is not compare, ablation, sensitivity, intel, soak, rcs or rcs-sensitivity"
        )),
    }
}

fn parse_method(s: &str) -> Result<Method, String> {
    Method::ALL
        .into_iter()
        .find(|m| m.cli_name() == s)
        .ok_or_else(|| {
            let names: Vec<_> = Method::ALL.iter().map(Method::cli_name).collect();
            format!("--method: {s:?} is not one of {}", names.join(", "))
        })
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| format!("--shard: {e}"))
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

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn bar(len: u64, template: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(template)
            .expect("a valid progress template")
            .progress_chars("=> "),
    );
    b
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
            bag,
            method,
        } => {
            let sc = scenario.load(data_dir, dem.as_deref())?;
            println!("{} | method {}", app::scenario_line(&sc), method.label());
            let pb = bar(
                (trials.max(1) * 1000) as u64,
                "{elapsed_precise} [{bar:40}] {percent}% {msg}",
            );
            let opts = app::SimulateOptions {
                trials,
                seed,
                out,
                figures: !no_figures,
                bag,
                method,
            };
            let o = app::simulate(&sc, &opts, &|p| match p {
                app::TrialProgress::Flying { trial, fraction } => {
                    pb.set_position((trial * 1000) as u64 + (fraction * 1000.0) as u64)
                }
                app::TrialProgress::Done { trial, success } => pb.set_message(format!(
                    "trial {trial}: {}",
                    match success {
                        Some(true) => "success",
                        Some(false) => "FAIL",
                        None => "could not fly",
                    }
                )),
            });
            pb.finish_and_clear();
            let o = o?;
            if let (Some(b), Some(counts), Some(r)) = (&opts.bag, &o.bag_counts, o.results.first())
            {
                println!("bag {} (trial seed {}): {counts:?}", b.display(), r.seed);
            }
            println!("{}", o.table());
            println!("wrote {}", opts.out.display());
        }
        Cmd::Experiment {
            action: Some(ExperimentCmd::Merge { dirs, out }),
            ..
        } => {
            let o = app::experiment_merge(&dirs, &out)?;
            println!("{}", o.markdown);
            println!(
                "merged {} shards ({} rows) in {:.1} s; wrote {}",
                dirs.len(),
                o.rows.len(),
                o.wall_s,
                out.display()
            );
        }
        Cmd::Experiment {
            action: None,
            suite,
            scenario,
            trials,
            seed,
            jobs,
            shard,
            out,
        } => {
            let suite = suite.expect("clap requires --suite without a subcommand");
            let sc = scenario.load(data_dir, None)?;
            let in_shard = shard.map_or(trials, |s| s.trials(trials).len());
            let pb = bar(
                in_shard as u64,
                "{elapsed_precise} [{bar:40}] {pos}/{len} trials",
            );
            let opts = app::ExperimentOptions {
                suite,
                trials,
                seed,
                jobs,
                out,
                figures: true,
                shard,
            };
            let o = app::experiment(&sc, &opts, &|| pb.inc(1));
            pb.finish_and_clear();
            let o = o?;
            println!("{}", o.markdown);
            println!("wall {:.1} s; wrote {}", o.wall_s, opts.out.display());
        }
        Cmd::Plan {
            scenario,
            seed,
            out,
        } => {
            let sc = scenario.load(data_dir, None)?;
            let rep = app::plan(&sc, seed, &out)?;
            println!("{}", rep.line(sc.detection.eta()));
            println!("wrote {}", out.display());
        }
        Cmd::Replay {
            bag,
            params_file,
            param,
        } => {
            let r = app::replay(&bag, &params_file, &param, data_dir)?;
            println!(
                "replayed {} messages: {} guidance commands and {} reference paths reproduced bit for bit \
                 ({} commands from the inputs their MpcStatus names: delivered in another order than \
                 recorded); {} not compared; node starts seen on /rosout: planner {}, MPC {}",
                r.messages,
                r.commands,
                r.references,
                r.pinned,
                r.not_compared,
                r.restarts.0,
                r.restarts.1
            );
            if let Some(d) = r.first_difference {
                println!(
                    "FIRST DIFFERENCE: {} message {} (log time {:.3} s): {}",
                    d.topic,
                    d.index,
                    d.log_time_ns as f64 * 1e-9,
                    d.what
                );
                std::process::exit(1);
            }
        }
        Cmd::Export { scenario, dem, out } => {
            let sc = scenario.load(data_dir, dem.as_deref())?;
            let o = app::export(&sc, &out)?;
            println!(
                "wrote {} and {}",
                o.terrain_tif.display(),
                o.scenario_json.display()
            );
        }
        Cmd::MpcStep {
            scenario,
            time,
            state,
            prev_control,
            trajectory,
            row,
            history,
            reference,
            seed,
            json,
        } => {
            let sc = scenario.load(data_dir, None)?;
            let mut req = match (&trajectory, row, time, state) {
                (Some(file), Some(row), _, _) => {
                    let rows: Vec<report::TrajectoryRow> = report::read_csv(file)?;
                    app::request_from_trajectory(&sc, &rows, row, history)?
                }
                (_, _, Some(time), Some(st)) => app::MpcStepRequest {
                    time_s: time,
                    state: UavState {
                        r: st[0],
                        c: st[1],
                        psi_rad: st[2],
                        h_asl_m: st[3],
                    },
                    prev_control: prev_control
                        .map(|p| Control {
                            heading_rate_rad_s: p[0],
                            climb_rate_m_s: p[1],
                        })
                        .unwrap_or_default(),
                    seed: 0,
                    reference: None,
                    history: Vec::new(),
                },
                _ => unreachable!("clap requires --time and --state unless --trajectory"),
            };
            req.seed = seed;
            if let Some(file) = &reference {
                req.reference = Some(report::read_reference_csv(file, sc.terrain.cell_size_m())?);
            }
            let rep = app::mpc_step(&sc, &req)?;
            app::write_json_file(&json, &rep)?;
            println!("{}", rep.line());
        }
    }
    Ok(())
}
