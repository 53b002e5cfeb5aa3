//! Figures (PNG, plotters): risk heat map with paths, 3-D terrain view, time series.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use rayon::prelude::*;

use crate::planner::ReferencePath;
use crate::radar::{DetectionModel, RadarSite};
use crate::sim::Sample;
use crate::terrain::{GridPoint3, Terrain};

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("figure {path}: {message}")]
pub struct FigureError {
    /// Output file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

fn fig_err(path: &Path, e: impl std::fmt::Display) -> FigureError {
    FigureError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn heat_colour(ratio: f64, ground: f64) -> RGBColor {
    // Terrain in grey; where a radar sees the cell, a colour from yellow (M/η ≪ 1) to red (≥ 1).
    let g = (60.0 + 170.0 * ground) as u8;
    if ratio <= 0.0 {
        return RGBColor(g, g, g);
    }
    if ratio >= 1.0 {
        return RGBColor(200, 20, 30);
    }
    let t = (1.0 + ratio.log10() / 3.0).clamp(0.0, 1.0); // 1e-3 .. 1
    RGBColor(
        (230.0 + 25.0 * t) as u8,
        (230.0 - 160.0 * t) as u8,
        (120.0 - 100.0 * t) as u8,
    )
}

/// Risk heat map at `agl_m` above ground for radar `sites` (with `σ_max`), with the reference
/// path, the executed trajectory, the radar positions and their patrol routes (map metres).
#[allow(clippy::too_many_arguments)]
pub fn plot_heatmap(
    path: &Path,
    title: &str,
    terrain: &Terrain,
    det: &DetectionModel,
    sites: &[RadarSite],
    routes: &[Vec<(f64, f64)>],
    agl_m: f64,
    reference: Option<&ReferencePath>,
    executed: &[(&str, &[Sample])],
) -> Result<(), FigureError> {
    register_font();
    let g = terrain.geometry();
    let (w_m, h_m) = g.extent_m();
    let px = 300usize;
    let f = ((terrain.cols().max(terrain.rows()) as f64) / px as f64).max(1.0);
    let (nc, nr) = (
        (terrain.cols() as f64 / f) as usize,
        (terrain.rows() as f64 / f) as usize,
    );
    let (zmin, zmax) = (terrain.min_elevation_m(), terrain.max_elevation_m());
    let cells: Vec<(usize, usize, RGBColor)> = (0..nr * nc)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k / nc, k % nc);
            let (r, c) = (i as f64 * f, j as f64 * f);
            let z = terrain.elevation(r, c);
            let m = det
                .fused(
                    terrain,
                    GridPoint3 {
                        r,
                        c,
                        h_asl_m: z + agl_m,
                    },
                    None,
                    sites,
                )
                .metric
                / det.eta();
            (i, j, heat_colour(m, (z - zmin) / (zmax - zmin).max(1.0)))
        })
        .collect();
    let root = BitMapBackend::new(
        path,
        (1000, (1000.0 * h_m / w_m).clamp(300.0, 1400.0) as u32 + 80),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..w_m / 1000.0, 0.0..h_m / 1000.0)
        .map_err(|e| fig_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("east [km]")
        .y_desc("north [km]")
        .disable_mesh()
        .draw()
        .map_err(|e| fig_err(path, e))?;
    let cell_km = f * terrain.cell_size_m() / 1000.0;
    chart
        .draw_series(cells.iter().map(|&(i, j, col)| {
            let x = j as f64 * cell_km;
            let y = (terrain.rows() as f64 - 1.0 - i as f64 * f) * terrain.cell_size_m() / 1000.0;
            Rectangle::new([(x, y - cell_km), (x + cell_km, y)], col.filled())
        }))
        .map_err(|e| fig_err(path, e))?;
    let to_km = |r: f64, c: f64| {
        let m = g.to_map(crate::geo::GridPoint { r, c });
        (m.x_m / 1000.0, m.y_m / 1000.0)
    };
    for route in routes {
        chart
            .draw_series(LineSeries::new(
                route.iter().map(|&(x, y)| (x / 1000.0, y / 1000.0)),
                ShapeStyle::from(&BLUE.mix(0.6)).stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?;
    }
    if let Some(rp) = reference {
        chart
            .draw_series(LineSeries::new(
                rp.points.iter().map(|p| to_km(p.r, p.c)),
                ShapeStyle::from(&GREEN).stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?
            .label("Risk-A* reference")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GREEN.stroke_width(2)));
    }
    let palette = [
        BLACK,
        MAGENTA,
        CYAN,
        RGBColor(255, 140, 0),
        RGBColor(120, 60, 200),
        RGBColor(0, 110, 0),
    ];
    for (k, (name, ex)) in executed.iter().enumerate() {
        let col = palette[k % palette.len()];
        chart
            .draw_series(LineSeries::new(
                ex.iter().map(|s| to_km(s.state.r, s.state.c)),
                ShapeStyle::from(&col).stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    chart
        .draw_series(sites.iter().map(|s| {
            let (x, y) = to_km(s.r, s.c);
            TriangleMarker::new((x, y), 9, BLUE.filled())
        }))
        .map_err(|e| fig_err(path, e))?
        .label("radar (t = 0)")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLUE.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| fig_err(path, e))?;
    root.present().map_err(|e| fig_err(path, e))?;
    Ok(())
}

/// 3-D view of the terrain surface (decimated) with a trajectory.
pub fn plot_terrain_3d(
    path: &Path,
    title: &str,
    terrain: &Terrain,
    trajectory: &[Sample],
) -> Result<(), FigureError> {
    register_font();
    let g = terrain.geometry();
    let (w_m, h_m) = g.extent_m();
    let f = (terrain.cols().max(terrain.rows()) / 60).max(1);
    let root = BitMapBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let (zmin, zmax) = (terrain.min_elevation_m(), terrain.max_elevation_m() + 300.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .build_cartesian_3d(0.0..w_m / 1000.0, zmin..zmax, 0.0..h_m / 1000.0)
        .map_err(|e| fig_err(path, e))?;
    chart.with_projection(|mut p| {
        p.pitch = 0.6;
        p.yaw = 0.7;
        p.scale = 0.9;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .draw()
        .map_err(|e| fig_err(path, e))?;
    let xs: Vec<f64> = (0..terrain.cols())
        .step_by(f)
        .map(|c| c as f64 * terrain.cell_size_m() / 1000.0)
        .collect();
    let ys: Vec<f64> = (0..terrain.rows())
        .step_by(f)
        .map(|r| r as f64 * terrain.cell_size_m() / 1000.0)
        .collect();
    let s = terrain.cell_size_m();
    let rows = terrain.rows();
    chart
        .draw_series(
            SurfaceSeries::xoz(xs.into_iter(), ys.into_iter(), |x, y| {
                let c = x * 1000.0 / s;
                let r = rows as f64 - 1.0 - y * 1000.0 / s;
                terrain.elevation(r, c)
            })
            .style_func(&|&z| {
                let t = ((z - zmin) / (zmax - zmin)).clamp(0.0, 1.0);
                RGBColor(
                    (90.0 + 120.0 * t) as u8,
                    (140.0 + 60.0 * t) as u8,
                    (80.0 + 100.0 * t) as u8,
                )
                .mix(0.85)
                .filled()
            }),
        )
        .map_err(|e| fig_err(path, e))?;
    chart
        .draw_series(LineSeries::new(
            trajectory.iter().step_by(5).map(|p| {
                let m = g.to_map(crate::geo::GridPoint {
                    r: p.state.r,
                    c: p.state.c,
                });
                (m.x_m / 1000.0, p.state.h_asl_m, m.y_m / 1000.0)
            }),
            ShapeStyle::from(&RED).stroke_width(3),
        ))
        .map_err(|e| fig_err(path, e))?;
    root.present().map_err(|e| fig_err(path, e))?;
    Ok(())
}

/// A time-series figure: each `(name, values)` against `t_s`, with an optional horizontal line.
pub fn plot_series(
    path: &Path,
    title: &str,
    y_desc: &str,
    t_s: &[f64],
    series: &[(&str, &[f64])],
    hline: Option<(&str, f64)>,
) -> Result<(), FigureError> {
    register_font();
    let root = BitMapBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let t_max = t_s.last().copied().unwrap_or(1.0).max(1.0);
    let mut y_max = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(0.0f64, f64::max);
    if let Some((_, h)) = hline {
        y_max = y_max.max(h * 1.2);
    }
    let y_max = if y_max > 0.0 { y_max * 1.05 } else { 1.0 };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..y_max)
        .map_err(|e| fig_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .draw()
        .map_err(|e| fig_err(path, e))?;
    let colours = [BLUE, BLACK, MAGENTA, CYAN];
    for (k, (name, v)) in series.iter().enumerate() {
        let col = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(
                t_s.iter().copied().zip(v.iter().copied()),
                col.stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    if let Some((name, h)) = hline {
        chart
            .draw_series(LineSeries::new([(0.0, h), (t_max, h)], RED.stroke_width(2)))
            .map_err(|e| fig_err(path, e))?
            .label(name)
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| fig_err(path, e))?;
    root.present().map_err(|e| fig_err(path, e))?;
    Ok(())
}

/// Box plots of one quantity per group (e.g. T or LOS-visible time per method).
pub fn plot_boxplots(
    path: &Path,
    title: &str,
    y_desc: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<(), FigureError> {
    register_font();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let vals: Vec<f64> = groups
        .iter()
        .flat_map(|g| g.1.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = vals
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if vals.is_empty() {
        (0.0, 1.0)
    } else {
        (lo - 0.05 * (hi - lo + 1.0), hi + 0.05 * (hi - lo + 1.0))
    };
    let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(labels.into_segmented(), (lo as f32)..(hi as f32))
        .map_err(|e| fig_err(path, e))?;
    chart
        .configure_mesh()
        .y_desc(y_desc)
        .draw()
        .map_err(|e| fig_err(path, e))?;
    chart
        .draw_series(
            groups
                .iter()
                .filter(|g| g.1.iter().any(|v| v.is_finite()))
                .map(|(name, v)| {
                    let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
                    Boxplot::new_vertical(SegmentValue::CenterOf(name), &Quartiles::new(&finite))
                }),
        )
        .map_err(|e| fig_err(path, e))?;
    root.present().map_err(|e| fig_err(path, e))?;
    Ok(())
}
