//! Renders a DEM's terrain (grey) with optional radars: a helper for designing scenarios.
//! `cargo run --release --example dem_view -- FILE.tif OUT.png [x_m,y_m ...]`
use risk_guidance::radar::{DetectionModel, RadarEquation, RadarSite};
use risk_guidance::rcs::RcsModel;
use risk_guidance::terrain::{NodataPolicy, read_geotiff};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let t = read_geotiff(std::path::Path::new(&a[1]), &NodataPolicy::default()).expect("dem");
    let g = *t.geometry();
    let sites: Vec<RadarSite> = a[3..]
        .iter()
        .map(|s| {
            let v: Vec<f64> = s.split(',').map(|x| x.parse().unwrap()).collect();
            let p = g.to_grid(risk_guidance::geo::MapPoint {
                x_m: v[0],
                y_m: v[1],
            });
            RadarSite::on_terrain(&t, p.r, p.c, 15.0)
        })
        .collect();
    // Highest cells at least 3 km apart.
    let mut idx: Vec<usize> = (0..t.rows() * t.cols()).collect();
    idx.sort_by(|&a, &b| t.samples()[b].total_cmp(&t.samples()[a]));
    let mut peaks: Vec<(f64, f64, f64)> = Vec::new();
    for i in idx {
        let p = g.to_map(risk_guidance::geo::GridPoint {
            r: (i / t.cols()) as f64,
            c: (i % t.cols()) as f64,
        });
        if peaks
            .iter()
            .all(|q| (q.0 - p.x_m).hypot(q.1 - p.y_m) > 3000.0)
        {
            peaks.push((p.x_m, p.y_m, t.samples()[i] as f64));
        }
        if peaks.len() == 12 {
            break;
        }
    }
    for p in &peaks {
        println!("peak {:.0},{:.0} {:.0} m", p.0, p.1, p.2);
    }
    let det = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
    println!(
        "{} x {} cells of {:.1} m, {:.0}..{:.0} m",
        t.rows(),
        t.cols(),
        t.cell_size_m(),
        t.min_elevation_m(),
        t.max_elevation_m()
    );
    risk_guidance::report::plot_heatmap(
        std::path::Path::new(&a[2]),
        &a[1],
        &t,
        &det,
        &sites,
        &[],
        80.0,
        None,
        &[],
    )
    .unwrap();
}
