//! Prints how the straight start → goal line fares against a scenario's radars.
//! `cargo run --release --example straight_line -- config/scenarios/default.yaml [seed]`
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = match args.get(1) {
        Some(p) => risk_guidance::sim::Scenario::load(std::path::Path::new(p), None, None)
            .expect("scenario"),
        None => risk_guidance::sim::Scenario::embedded_default().expect("default"),
    };
    let seed = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let m = risk_guidance::sim::straight_line_metrics(&sc, seed, 80.0);
    println!(
        "{}: straight line exposure {:.1} s, LOS {:.1} s, peak M/eta {:.2}, L {:.0} m",
        sc.name, m.exposure_time_s, m.los_visible_s, m.peak_metric_ratio, m.path_length_m
    );
}
