//! RViz markers (`visualization_msgs/MarkerArray`) of what the nodes know and decide, in the map
//! frame (z = altitude ASL [m]). Each array starts with a `DELETEALL`, so a display shows the
//! latest state only.
//!
//! Planner (`plan_markers`, latched): `reference` — the reference path as a line strip coloured
//! by detection margin ([`margin_color`]: green unseen, yellow → orange LOS-visible below the
//! threshold, red detected); `radar` / `radar_label` — each track's current predicted position;
//! `radar_gate` — its range gate `R_max` (a flat cylinder); `radar_uncertainty` — the radius
//! the radar may be in now (track uncertainty grown with age, when non-zero);
//! `radar_forecast` — its predicted positions over the plan's duration; `plan_status` — the
//! failure message at the goal when the last plan failed (the infeasible-region hint of the
//! planner).
//!
//! MPC (`mpc_markers`, every update): `first_step` — the end of the first control step of every
//! first-segment candidate, green when some rollout starting with it is feasible and red when
//! none is (where the constraints bite: the infeasible directions); `radar_sites` — the radar
//! positions at each predicted instant; `mpc_status` — mode and reason above the aircraft.

use crate::geo::{GridPoint, MapPoint};
use crate::radar::RadarSite;
use crate::sim::Scenario;
use crate::terrain::Terrain;

use super::convert::{IdTrack, header};
use super::{ColorRGBA, Marker, MarkerArray, Point, Pose, ReferencePath};

/// Colour of a detection margin `η − M` (`η` when unseen): green at `η`, yellow → orange
/// for `0 < margin < η` (visible, not detected), red at `≤ 0` (detected).
pub fn margin_color(margin: f64, eta: f64) -> ColorRGBA {
    if !margin.is_finite() || margin <= 0.0 {
        return ColorRGBA {
            r: 1.0,
            g: 0.0,
            b: 0.0,
            a: 1.0,
        };
    }
    if margin >= eta * (1.0 - 1e-9) {
        return ColorRGBA {
            r: 0.1,
            g: 0.8,
            b: 0.2,
            a: 1.0,
        };
    }
    let f = (margin / eta).clamp(0.0, 1.0) as f32;
    ColorRGBA {
        r: 1.0,
        g: 0.45 + 0.5 * f,
        b: 0.0,
        a: 1.0,
    }
}

fn rgba(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

fn marker(stamp_s: f64, frame: &str, ns: &str, id: i32, ty: i32) -> Marker {
    Marker {
        header: header(stamp_s, frame),
        ns: ns.to_string(),
        id,
        r#type: ty,
        action: Marker::ADD,
        pose: Pose::default(),
        ..Marker::default()
    }
}

fn delete_all(stamp_s: f64, frame: &str) -> Marker {
    Marker {
        action: Marker::DELETEALL,
        ..marker(stamp_s, frame, "", 0, 0)
    }
}

/// The terrain elevation under a map point (clamped onto the map) [m].
fn ground(terrain: &Terrain, p: MapPoint) -> f64 {
    let g = terrain.geometry();
    let q = g.to_grid(p);
    terrain.elevation(
        q.r.clamp(0.0, (g.rows - 1) as f64),
        q.c.clamp(0.0, (g.cols - 1) as f64),
    )
}

/// A line width that reads at the map's scale [m].
fn line_width(terrain: &Terrain) -> f64 {
    let g = terrain.geometry();
    let extent = (g.rows.max(g.cols) as f64) * terrain.cell_size_m();
    (extent * 0.002).max(2.0 * terrain.cell_size_m()).max(10.0)
}

/// The planner's markers at `now_s` (see the module docs). `failed`: the last plan's failure
/// message (shown at `goal`).
pub fn planner_markers(
    now_s: f64,
    frame: &str,
    model: &Scenario,
    reference: Option<&ReferencePath>,
    tracks: &[IdTrack],
    failed: Option<(&str, MapPoint)>,
) -> MarkerArray {
    let t = &model.terrain;
    let w = line_width(t);
    let eta = model.detection.eta();
    let mut out = vec![delete_all(now_s, frame)];
    if let Some(path) = reference {
        let mut m = marker(now_s, frame, "reference", 0, Marker::LINE_STRIP);
        m.pose.orientation.w = 1.0;
        m.scale.x = w;
        m.color = rgba(1.0, 1.0, 1.0, 1.0);
        for p in &path.waypoints {
            m.points.push(p.position);
            m.colors.push(margin_color(p.detection_margin, eta));
        }
        out.push(m);
    }
    let horizon_s = reference
        .and_then(|p| p.waypoints.last().map(|l| l.eta_s - now_s))
        .filter(|d| d.is_finite() && *d > 0.0)
        .unwrap_or(600.0)
        .min(7200.0);
    for (i, tr) in tracks.iter().enumerate() {
        let id = i as i32;
        let k = &tr.track;
        let p = k.predict(now_s);
        let z = ground(t, p) + k.antenna_agl_m;
        let at = |x: f64, y: f64, z: f64| Pose {
            position: Point { x, y, z },
            ..Pose::default()
        };
        let mut s = marker(now_s, frame, "radar", id, Marker::SPHERE);
        s.pose = at(p.x_m, p.y_m, z);
        (s.scale.x, s.scale.y, s.scale.z) = (4.0 * w, 4.0 * w, 4.0 * w);
        s.color = rgba(0.9, 0.1, 0.1, 1.0);
        out.push(s);
        let mut l = marker(now_s, frame, "radar_label", id, Marker::TEXT_VIEW_FACING);
        l.pose = at(p.x_m, p.y_m, z + 8.0 * w);
        l.scale.z = 6.0 * w;
        l.color = rgba(1.0, 1.0, 1.0, 1.0);
        l.text = tr.id.clone();
        out.push(l);
        let r_max = k.r_max_m.unwrap_or(model.detection.equation.r_max_m);
        let mut g = marker(now_s, frame, "radar_gate", id, Marker::CYLINDER);
        g.pose = at(p.x_m, p.y_m, z);
        (g.scale.x, g.scale.y, g.scale.z) = (2.0 * r_max, 2.0 * r_max, w);
        g.color = rgba(0.9, 0.1, 0.1, 0.12);
        out.push(g);
        let u = k.uncertainty_m(now_s);
        if u > 0.0 && u.is_finite() {
            let mut c = marker(now_s, frame, "radar_uncertainty", id, Marker::CYLINDER);
            c.pose = at(p.x_m, p.y_m, z);
            (c.scale.x, c.scale.y, c.scale.z) = (2.0 * u, 2.0 * u, 2.0 * w);
            c.color = rgba(1.0, 0.6, 0.0, 0.35);
            out.push(c);
        }
        let mut f = marker(now_s, frame, "radar_forecast", id, Marker::LINE_STRIP);
        f.pose.orientation.w = 1.0;
        f.scale.x = 0.5 * w;
        f.color = rgba(0.9, 0.3, 0.3, 0.8);
        let n = 60;
        for j in 0..=n {
            let q = k.predict(now_s + horizon_s * j as f64 / n as f64);
            f.points.push(Point {
                x: q.x_m,
                y: q.y_m,
                z: ground(t, q) + k.antenna_agl_m,
            });
        }
        out.push(f);
    }
    if let Some((text, goal)) = failed {
        let mut m = marker(now_s, frame, "plan_status", 0, Marker::TEXT_VIEW_FACING);
        m.pose = Pose {
            position: Point {
                x: goal.x_m,
                y: goal.y_m,
                z: ground(t, goal) + 12.0 * w,
            },
            ..Pose::default()
        };
        m.scale.z = 6.0 * w;
        m.color = rgba(1.0, 0.2, 0.2, 1.0);
        m.text = text.to_string();
        out.push(m);
    }
    MarkerArray { markers: out }
}

/// The end of one first-segment candidate's first control step (map frame) and whether any
/// rollout starting with it was feasible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FanRay {
    /// Where the first step ends [m] (z = altitude ASL).
    pub end: Point,
    /// Some rollout starting with this candidate is feasible.
    pub feasible: bool,
}

/// The MPC's markers of one update (see the module docs).
pub fn mpc_markers(
    now_s: f64,
    frame: &str,
    terrain: &Terrain,
    aircraft: Point,
    fan: &[FanRay],
    sites: &[Vec<RadarSite>],
    status: &str,
) -> MarkerArray {
    let w = line_width(terrain);
    let g = terrain.geometry();
    let mut out = vec![delete_all(now_s, frame)];
    let mut p = marker(now_s, frame, "first_step", 0, Marker::POINTS);
    p.pose.orientation.w = 1.0;
    (p.scale.x, p.scale.y) = (1.5 * w, 1.5 * w);
    for r in fan {
        p.points.push(r.end);
        p.colors.push(if r.feasible {
            rgba(0.1, 0.8, 0.2, 1.0)
        } else {
            rgba(1.0, 0.0, 0.0, 1.0)
        });
    }
    out.push(p);
    let mut s = marker(now_s, frame, "radar_sites", 0, Marker::SPHERE_LIST);
    s.pose.orientation.w = 1.0;
    (s.scale.x, s.scale.y, s.scale.z) = (2.0 * w, 2.0 * w, 2.0 * w);
    s.color = rgba(0.9, 0.2, 0.2, 0.6);
    for instant in sites {
        for site in instant {
            let m = g.to_map(GridPoint {
                r: site.r,
                c: site.c,
            });
            s.points.push(Point {
                x: m.x_m,
                y: m.y_m,
                z: site.antenna_asl_m,
            });
        }
    }
    out.push(s);
    let mut t = marker(now_s, frame, "mpc_status", 0, Marker::TEXT_VIEW_FACING);
    t.pose = Pose {
        position: Point {
            z: aircraft.z + 10.0 * w,
            ..aircraft
        },
        ..Pose::default()
    };
    t.scale.z = 5.0 * w;
    t.color = rgba(1.0, 1.0, 1.0, 1.0);
    t.text = status.to_string();
    out.push(t);
    MarkerArray { markers: out }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margin_colours() {
        let eta = 7132.0;
        assert_eq!(margin_color(eta, eta).g, 0.8);
        assert_eq!(margin_color(0.0, eta).r, 1.0);
        assert_eq!(margin_color(0.0, eta).g, 0.0);
        assert_eq!(margin_color(-5.0, eta).g, 0.0);
        assert_eq!(margin_color(f64::NAN, eta).g, 0.0);
        let mid = margin_color(eta / 2.0, eta);
        assert!(mid.r == 1.0 && mid.g > 0.45 && mid.g < 0.95 && mid.b == 0.0);
    }
}
