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

/// One entry of a figure's key.
enum KeyEntry<'a> {
    /// A line of this colour.
    Line(&'a str, RGBColor),
    /// A filled square of this colour.
    Swatch(&'a str, RGBColor),
    /// A triangle marker of this colour.
    Triangle(&'a str, RGBColor),
    /// A line of text without a symbol.
    Note(&'a str),
}

/// Width of the key panel beside a chart [px].
const KEY_W: u32 = 250;

/// Draws `entries` top-down in `area` (the panel beside the chart, so the key never covers
/// data).
fn draw_key(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    entries: &[KeyEntry],
    path: &Path,
) -> Result<(), FigureError> {
    let font = ("sans-serif", 15).into_font();
    let x0 = 12;
    let mut y = 60;
    for e in entries {
        let (label, dx) = match e {
            KeyEntry::Line(l, c) => {
                area.draw(&PathElement::new(
                    [(x0, y), (x0 + 24, y)],
                    c.stroke_width(3),
                ))
                .map_err(|e| fig_err(path, e))?;
                (*l, 32)
            }
            KeyEntry::Swatch(l, c) => {
                area.draw(&Rectangle::new([(x0, y - 7), (x0 + 24, y + 7)], c.filled()))
                    .map_err(|e| fig_err(path, e))?;
                area.draw(&Rectangle::new([(x0, y - 7), (x0 + 24, y + 7)], BLACK))
                    .map_err(|e| fig_err(path, e))?;
                (*l, 32)
            }
            KeyEntry::Triangle(l, c) => {
                area.draw(&TriangleMarker::new((x0 + 12, y), 7, c.filled()))
                    .map_err(|e| fig_err(path, e))?;
                (*l, 32)
            }
            KeyEntry::Note(l) => (*l, 0),
        };
        area.draw(&Text::new(
            label.to_string(),
            (x0 + dx, y - 8),
            font.clone(),
        ))
        .map_err(|e| fig_err(path, e))?;
        y += 26;
    }
    Ok(())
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
        (
            1000 + KEY_W,
            (1000.0 * h_m / w_m).clamp(300.0, 1400.0) as u32 + 80,
        ),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let (plot_area, key_area) = root.split_horizontally(1000);
    let mut chart = ChartBuilder::on(&plot_area)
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
            .map_err(|e| fig_err(path, e))?;
    }
    let palette = [
        BLACK,
        MAGENTA,
        CYAN,
        RGBColor(255, 140, 0),
        RGBColor(120, 60, 200),
        RGBColor(0, 110, 0),
    ];
    for (k, (_, ex)) in executed.iter().enumerate() {
        let col = palette[k % palette.len()];
        chart
            .draw_series(LineSeries::new(
                ex.iter().map(|s| to_km(s.state.r, s.state.c)),
                ShapeStyle::from(&col).stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?;
    }
    chart
        .draw_series(sites.iter().map(|s| {
            let (x, y) = to_km(s.r, s.c);
            TriangleMarker::new((x, y), 9, BLUE.filled())
        }))
        .map_err(|e| fig_err(path, e))?;
    let at = format!("risk at {agl_m:.0} m AGL:");
    let mut key = vec![
        KeyEntry::Note(&at),
        KeyEntry::Swatch("detected (M >= eta)", heat_colour(1.0, 0.5)),
        KeyEntry::Swatch("visible, M/eta = 0.1", heat_colour(0.1, 0.5)),
        KeyEntry::Swatch("visible, M/eta = 0.001", heat_colour(1e-3, 0.5)),
        KeyEntry::Swatch("unseen, low ground", heat_colour(0.0, 0.0)),
        KeyEntry::Swatch("unseen, high ground", heat_colour(0.0, 1.0)),
        KeyEntry::Note(""),
    ];
    if reference.is_some() {
        key.push(KeyEntry::Line("Risk-A* reference", GREEN));
    }
    for (k, (name, _)) in executed.iter().enumerate() {
        key.push(KeyEntry::Line(name, palette[k % palette.len()]));
    }
    key.push(KeyEntry::Triangle("radar at t = 0", BLUE));
    key.push(KeyEntry::Line(
        "radar patrol route",
        RGBColor(100, 100, 255),
    ));
    draw_key(&key_area, &key, path)?;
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
    let root = BitMapBackend::new(path, (1000, 860)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    // The title and the axis key sit in a band of their own: the projected axes reach the top
    // of the chart area and would run into a caption.
    let (head, body) = root.split_vertically(70);
    head.draw(&Text::new(
        title.to_string(),
        (20, 10),
        ("sans-serif", 22).into_font(),
    ))
    .map_err(|e| fig_err(path, e))?;
    head.draw(&Text::new(
        "axes: east [km], north [km], altitude [m ASL]; red: executed trajectory".to_string(),
        (20, 42),
        ("sans-serif", 15).into_font(),
    ))
    .map_err(|e| fig_err(path, e))?;
    let (zmin, zmax) = (terrain.min_elevation_m(), terrain.max_elevation_m() + 300.0);
    let mut chart = ChartBuilder::on(&body)
        .margin(20)
        .build_cartesian_3d(0.0..w_m / 1000.0, zmin..zmax, 0.0..h_m / 1000.0)
        .map_err(|e| fig_err(path, e))?;
    chart.with_projection(|mut p| {
        p.pitch = 0.6;
        p.yaw = 0.7;
        p.scale = 0.8;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .x_formatter(&|x| format!("{x:.0} km E"))
        .y_formatter(&|z| format!("{z:.0} m"))
        .z_formatter(&|y| format!("{y:.0} km N"))
        .x_labels(5)
        .z_labels(5)
        .label_style(("sans-serif", 13))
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

/// The value axis of a time-series figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YScale {
    /// Linear from 0.
    Linear,
    /// Decades (log10) from `floor`; values below it are drawn at it.
    Log10 {
        /// Lowest value shown (> 0).
        floor: f64,
    },
}

/// A time-series figure: each `(name, values)` against `t_s`, with an optional horizontal
/// line; the key sits beside the chart.
pub fn plot_series(
    path: &Path,
    title: &str,
    y_desc: &str,
    t_s: &[f64],
    series: &[(&str, &[f64])],
    hline: Option<(&str, f64)>,
    scale: YScale,
) -> Result<(), FigureError> {
    register_font();
    let root = BitMapBackend::new(path, (1000 + KEY_W, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fig_err(path, e))?;
    let (plot_area, key_area) = root.split_horizontally(1000);
    // Values as drawn: linear, or log10 clamped at the floor.
    let y_of = |v: f64| match scale {
        YScale::Linear => v,
        YScale::Log10 { floor } => v.max(floor).log10(),
    };
    let t_max = t_s.last().copied().unwrap_or(1.0).max(1.0);
    let mut y_max = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|v| v.is_finite())
        .map(y_of)
        .fold(f64::NEG_INFINITY, f64::max);
    if let Some((_, h)) = hline {
        y_max = y_max.max(match scale {
            YScale::Linear => h * 1.2,
            YScale::Log10 { .. } => y_of(h) + 1.0,
        });
    }
    let (y_lo, y_hi) = match scale {
        YScale::Linear => {
            // From 0, or below it when a series goes negative (a height under the terrain).
            let y_min = series
                .iter()
                .flat_map(|(_, v)| v.iter().copied())
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::min);
            let hi = if y_max > 0.0 { y_max * 1.05 } else { 1.0 };
            (y_min - 0.05 * (hi - y_min) * (y_min < 0.0) as u8 as f64, hi)
        }
        YScale::Log10 { floor } => (floor.log10(), y_max.max(floor.log10() + 1.0).ceil()),
    };
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, y_lo..y_hi)
        .map_err(|e| fig_err(path, e))?;
    let decade = |y: &f64| {
        if (y - y.round()).abs() < 1e-9 {
            format!("1e{}", y.round() as i32)
        } else {
            format!("{:.2e}", 10f64.powf(*y))
        }
    };
    let digits = if y_hi - y_lo >= 20.0 {
        0
    } else if y_hi - y_lo >= 2.0 {
        1
    } else {
        2
    };
    let linear = |y: &f64| format!("{y:.digits$}");
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("t [s]").y_desc(y_desc);
    if let YScale::Log10 { .. } = scale {
        mesh.y_labels((y_hi - y_lo) as usize + 1)
            .y_label_formatter(&decade);
    } else {
        mesh.y_label_formatter(&linear);
    }
    mesh.draw().map_err(|e| fig_err(path, e))?;
    let colours = [BLUE, BLACK, MAGENTA, CYAN];
    let mut key = Vec::new();
    for (k, (name, v)) in series.iter().enumerate() {
        let col = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(
                t_s.iter().copied().zip(v.iter().map(|&x| y_of(x))),
                col.stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?;
        key.push(KeyEntry::Line(name, col));
    }
    if let Some((name, h)) = hline {
        chart
            .draw_series(LineSeries::new(
                [(0.0, y_of(h)), (t_max, y_of(h))],
                RED.stroke_width(2),
            ))
            .map_err(|e| fig_err(path, e))?;
        key.push(KeyEntry::Line(name, RED));
    }
    draw_key(&key_area, &key, path)?;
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
    let label = |v: &SegmentValue<&String>| match v {
        SegmentValue::CenterOf(name) | SegmentValue::Exact(name) => {
            let n = groups
                .iter()
                .find(|g| &&g.0 == name)
                .map_or(0, |g| g.1.iter().filter(|x| x.is_finite()).count());
            format!("{name} (n = {n})")
        }
        SegmentValue::Last => String::new(),
    };
    chart
        .configure_mesh()
        .x_desc("method (each dot one trial; box: quartiles, whiskers: range)")
        .y_desc(y_desc)
        .x_label_formatter(&label)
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
                        .width(40)
                }),
        )
        .map_err(|e| fig_err(path, e))?;
    chart
        .draw_series(groups.iter().flat_map(|(name, v)| {
            v.iter().filter(|x| x.is_finite()).map(move |&x| {
                Circle::new(
                    (SegmentValue::CenterOf(name), x as f32),
                    3,
                    BLUE.mix(0.5).filled(),
                )
            })
        }))
        .map_err(|e| fig_err(path, e))?;
    root.present().map_err(|e| fig_err(path, e))?;
    Ok(())
}
