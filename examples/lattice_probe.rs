//! Probe of the many-radar MPC updates (issue 14 part 4): the 48 update states of
//! `benches/many_radars.rs`'s "lattice, unknown to the planner" rows (Big Tujunga, clip, the
//! scenario's 3 radars plus a lattice the reference was not planned around), each updated
//! `PROBE_REPS` times (default 3). Prints each state's median and fastest wall time and, with
//! `PROBE_SIG=1`, a decision signature per state (command, feasibility, margin, status reason,
//! cost): two builds whose signatures are equal made the same decisions, so an exact speed-up
//! is checked by `diff`ing them. `PROBE_TOTALS` = comma-separated radar totals (default
//! `10,30`), `PROBE_ONLY` = one state index. Under `valgrind --tool=callgrind` with
//! `RAYON_NUM_THREADS=1` its instruction count compares builds on a noisy machine.
//!
//! `cargo run --release --example lattice_probe` (DEMs from `../shared/data/dem`, or
//! `RISK_GUIDANCE_DATA_DIR`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use risk_guidance::kinematics::AltitudeModel;
use risk_guidance::mpc::{Control, Mpc, MpcInput};
use risk_guidance::radar::TrackForecast;
use risk_guidance::sim::{
    Scenario, lattice_tracks, plan_from, radar_truth, states_along, tracks_at,
};

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> Result<T> {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .map_err(|_| anyhow::anyhow!("{name}: cannot parse {v:?}")),
        Err(_) => Ok(default),
    }
}

fn main() -> Result<()> {
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/bigtujunga.yaml");
    let mut sc = Scenario::load(&f, Some(&dir), None).context("Big Tujunga scenario")?;
    sc.sim.altitude_model = AltitudeModel::Clip;
    let truth = radar_truth(&sc, 1);
    let reference = plan_from(&sc, &tracks_at(&sc, &truth, 0.0), sc.start, 0.0)
        .context("plan around the scenario's radars")?
        .path;
    let totals: Vec<usize> = std::env::var("PROBE_TOTALS")
        .unwrap_or_else(|_| "10,30".into())
        .split(',')
        .map(|s| s.trim().parse().context("PROBE_TOTALS"))
        .collect::<Result<_>>()?;
    let only: Option<usize> = std::env::var("PROBE_ONLY")
        .ok()
        .map(|s| s.parse().context("PROBE_ONLY"))
        .transpose()?;
    let reps: usize = env_or("PROBE_REPS", 3usize)?.max(1);
    let sig = std::env::var_os("PROBE_SIG").is_some();
    let states = states_along(&reference, 48);
    for total in totals {
        let extra = total.saturating_sub(sc.radars.len());
        let mut mpc = Mpc::new(sc.mpc);
        let mut medians = Vec::new();
        for (k, &(state, t)) in states.iter().enumerate() {
            if only.is_some_and(|o| o != k) {
                continue;
            }
            let mut tracks = tracks_at(&sc, &truth, t);
            tracks.extend(lattice_tracks(&sc, extra, t));
            let fc = TrackForecast::new(&sc.terrain, &tracks);
            let mut times = Vec::new();
            let mut line = String::new();
            for _ in 0..reps {
                mpc.reset_tracking();
                let t0 = Instant::now();
                let out = mpc.update(&MpcInput {
                    terrain: &sc.terrain,
                    detection: &sc.detection,
                    limits: sc.limits,
                    altitude_model: sc.sim.altitude_model,
                    state,
                    time_s: t,
                    prev_control: Control::default(),
                    reference: &reference,
                    forecast: &fc,
                });
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                line = format!(
                    "{:?} {} {} {:?} {}",
                    out.control,
                    out.feasible,
                    out.status.min_margin,
                    out.status.reason,
                    out.status.best_cost
                );
            }
            times.sort_by(f64::total_cmp);
            let median = times[times.len() / 2];
            medians.push(median);
            if sig {
                println!("SIG {total} {k} {line}");
            }
            println!(
                "{total} radars, state {k}: median {median:.2} ms (fastest {:.2})",
                times[0]
            );
        }
        medians.sort_by(f64::total_cmp);
        if let Some(max) = medians.last() {
            println!(
                "{total} radars: sum of medians {:.1} ms, largest {max:.2} ms",
                medians.iter().sum::<f64>()
            );
        }
    }
    Ok(())
}
