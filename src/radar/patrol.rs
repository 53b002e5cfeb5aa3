//! Waypoint patrols of moving ground radars, their seeded per-trial realizations, and the
//! planners' position prediction (MODEL §5). Positions are ENU `map` metres.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geo::MapPoint;

/// How a route is traversed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PatrolMode {
    /// Last waypoint back to the first, and around again.
    Loop,
    /// Forth to the last waypoint and back the same way.
    PingPong,
}

/// A closed polyline with cumulative arc lengths (a ping-pong route is unfolded into a loop).
#[derive(Debug, Clone, PartialEq)]
pub struct PatrolPath {
    pts: Vec<MapPoint>,
    cum: Vec<f64>,
}

impl PatrolPath {
    /// Builds the traversal loop of `waypoints` under `mode` (at least 2 distinct waypoints).
    pub fn new(waypoints: &[MapPoint], mode: PatrolMode) -> Self {
        let mut pts: Vec<MapPoint> = waypoints.to_vec();
        match mode {
            PatrolMode::Loop => pts.push(waypoints[0]),
            PatrolMode::PingPong => pts.extend(waypoints.iter().rev().skip(1).copied()),
        }
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            let d = ((w[1].x_m - w[0].x_m).powi(2) + (w[1].y_m - w[0].y_m).powi(2)).sqrt();
            cum.push(cum.last().unwrap() + d);
        }
        PatrolPath { pts, cum }
    }
    /// Length of one full traversal [m].
    pub fn length_m(&self) -> f64 {
        *self.cum.last().unwrap()
    }
    /// The loop's vertices (first repeated at the end).
    pub fn points(&self) -> &[MapPoint] {
        &self.pts
    }
    /// Position and unit tangent at arc length `s` [m] (wrapped around the loop).
    pub fn at(&self, s: f64) -> (MapPoint, (f64, f64)) {
        let len = self.length_m();
        if len <= 0.0 {
            return (self.pts[0], (0.0, 0.0));
        }
        let s = s.rem_euclid(len);
        let i = match self.cum.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(i) => i.min(self.pts.len() - 2),
            Err(i) => i - 1,
        };
        let seg = self.cum[i + 1] - self.cum[i];
        let (a, b) = (self.pts[i], self.pts[i + 1]);
        let f = if seg > 0.0 {
            (s - self.cum[i]) / seg
        } else {
            0.0
        };
        let t = if seg > 0.0 {
            ((b.x_m - a.x_m) / seg, (b.y_m - a.y_m) / seg)
        } else {
            (0.0, 0.0)
        };
        (
            MapPoint {
                x_m: a.x_m + f * (b.x_m - a.x_m),
                y_m: a.y_m + f * (b.y_m - a.y_m),
            },
            t,
        )
    }
    /// Arc length of the point of the loop closest to `p`, preferring segments whose direction
    /// agrees with `velocity` (so the two legs of a ping-pong route are told apart).
    pub fn project(&self, p: MapPoint, velocity: (f64, f64)) -> f64 {
        let speed = (velocity.0 * velocity.0 + velocity.1 * velocity.1).sqrt();
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..self.pts.len() - 1 {
            let (a, b) = (self.pts[i], self.pts[i + 1]);
            let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
            let seg2 = dx * dx + dy * dy;
            if seg2 <= 0.0 {
                continue;
            }
            let f = (((p.x_m - a.x_m) * dx + (p.y_m - a.y_m) * dy) / seg2).clamp(0.0, 1.0);
            let (qx, qy) = (a.x_m + f * dx, a.y_m + f * dy);
            let dist = ((p.x_m - qx).powi(2) + (p.y_m - qy).powi(2)).sqrt();
            let agree = if speed > 0.1 {
                (velocity.0 * dx + velocity.1 * dy) / (speed * seg2.sqrt())
            } else {
                0.0
            };
            // A wrong-direction leg costs 100 m: legs closer than that are told apart by direction.
            let score = dist + 50.0 * (1.0 - agree);
            if score < best.0 {
                best = (score, self.cum[i] + f * seg2.sqrt());
            }
        }
        best.1
    }
}

/// Per-trial randomization of a nominal patrol (inferred; MODEL §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PatrolRandomization {
    /// Each waypoint is moved uniformly inside a disc of this radius [m].
    pub waypoint_jitter_m: f64,
    /// A dwell uniform in `[0, dwell_max_s]` at each waypoint [s].
    pub dwell_max_s: f64,
    /// Start-phase offset uniform in `[0, start_phase_max_m]` along the route [m].
    pub start_phase_max_m: f64,
}

impl Default for PatrolRandomization {
    fn default() -> Self {
        PatrolRandomization {
            waypoint_jitter_m: 300.0,
            dwell_max_s: 20.0,
            start_phase_max_m: 2000.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Leg {
    t0: f64,
    t1: f64,
    a: MapPoint,
    b: MapPoint,
}

/// A radar's true motion in one trial: legs (moves and dwells) repeated with a period.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarTrajectory {
    legs: Vec<Leg>,
    period_s: f64,
    t_offset_s: f64,
}

impl RadarTrajectory {
    /// The nominal motion: no jitter and no dwell, starting `start_offset_m` along the route.
    pub fn nominal(path: &PatrolPath, speed_mps: f64, start_offset_m: f64) -> Self {
        Self::build(
            path.points(),
            &vec![0.0; path.points().len()],
            speed_mps,
            start_offset_m,
        )
    }

    /// A seeded realization of the nominal route (`waypoints`, `mode`): jittered waypoints,
    /// random dwells and start phase. `map_max` clamps jittered waypoints to the map.
    #[allow(clippy::too_many_arguments)]
    pub fn realize(
        waypoints: &[MapPoint],
        mode: PatrolMode,
        speed_mps: f64,
        start_offset_m: f64,
        rnd: &PatrolRandomization,
        seed: u64,
        map_max: (f64, f64),
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let jittered: Vec<MapPoint> = waypoints
            .iter()
            .map(|w| {
                let rad = rnd.waypoint_jitter_m * rng.random::<f64>().sqrt();
                let ang = std::f64::consts::TAU * rng.random::<f64>();
                MapPoint {
                    x_m: (w.x_m + rad * ang.cos()).clamp(0.0, map_max.0),
                    y_m: (w.y_m + rad * ang.sin()).clamp(0.0, map_max.1),
                }
            })
            .collect();
        let path = PatrolPath::new(&jittered, mode);
        let dwell: Vec<f64> = (0..path.points().len())
            .map(|_| rnd.dwell_max_s * rng.random::<f64>())
            .collect();
        let phase = rnd.start_phase_max_m * rng.random::<f64>();
        Self::build(path.points(), &dwell, speed_mps, start_offset_m + phase)
    }

    fn build(pts: &[MapPoint], dwell: &[f64], speed_mps: f64, start_offset_m: f64) -> Self {
        let mut legs = Vec::new();
        let mut t = 0.0;
        for i in 0..pts.len() - 1 {
            if dwell[i] > 0.0 {
                legs.push(Leg {
                    t0: t,
                    t1: t + dwell[i],
                    a: pts[i],
                    b: pts[i],
                });
                t += dwell[i];
            }
            let d = ((pts[i + 1].x_m - pts[i].x_m).powi(2) + (pts[i + 1].y_m - pts[i].y_m).powi(2))
                .sqrt();
            let dt = d / speed_mps;
            legs.push(Leg {
                t0: t,
                t1: t + dt,
                a: pts[i],
                b: pts[i + 1],
            });
            t += dt;
        }
        RadarTrajectory {
            legs,
            period_s: t.max(1e-9),
            t_offset_s: start_offset_m / speed_mps,
        }
    }

    /// Position [m] and velocity [m/s] at time `t_s`.
    pub fn state_at(&self, t_s: f64) -> (MapPoint, (f64, f64)) {
        let t = (t_s + self.t_offset_s).rem_euclid(self.period_s);
        let i = self
            .legs
            .partition_point(|l| l.t1 <= t)
            .min(self.legs.len() - 1);
        let l = &self.legs[i];
        let dur = l.t1 - l.t0;
        let f = if dur > 0.0 {
            ((t - l.t0) / dur).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = MapPoint {
            x_m: l.a.x_m + f * (l.b.x_m - l.a.x_m),
            y_m: l.a.y_m + f * (l.b.y_m - l.a.y_m),
        };
        let v = if dur > 0.0 {
            ((l.b.x_m - l.a.x_m) / dur, (l.b.y_m - l.a.y_m) / dur)
        } else {
            (0.0, 0.0)
        };
        (p, v)
    }
}

/// Confidence multiplier of a track's standard deviations: uncertainty radii are this many σ.
pub const TRACK_CONFIDENCE_SIGMAS: f64 = 3.0;

/// What is known of a track's accuracy and of the radar's mobility. All zero / `None`: an exact
/// point track (the paper).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackUncertainty {
    /// 1-σ horizontal position error at the observation [m] (√ of the largest eigenvalue of the
    /// horizontal position covariance).
    pub position_sigma_m: f64,
    /// 1-σ horizontal velocity error [m/s] (likewise).
    pub velocity_sigma_m_s: f64,
    /// The radar's maximum ground speed [m/s]; `None`: unknown. When known, the prediction's
    /// speed is capped at it and the uncertainty grows with it (see
    /// [`RadarTrack::uncertainty_m`]).
    pub max_speed_m_s: Option<f64>,
    /// Beyond this age [s] the track is no longer extrapolated: the prediction stays where it
    /// was at `t_obs + drop_after_s` while the uncertainty keeps growing. `None`: never.
    pub drop_after_s: Option<f64>,
}

/// What a planner knows of a radar: an observation and, if known, its nominal route.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarTrack {
    /// Observation time [s].
    pub t_obs_s: f64,
    /// Observed position [m].
    pub position: MapPoint,
    /// Observed velocity [m/s].
    pub velocity_mps: (f64, f64),
    /// Antenna height above ground `h_R` [m].
    pub antenna_agl_m: f64,
    /// Nominal route and speed [m/s], when the patrol is known (prior intelligence).
    pub route: Option<(PatrolPath, f64)>,
    /// Per-radar range gate [m] (`None` = the model's).
    pub r_max_m: Option<f64>,
    /// Per-radar calibration RCS [m²] (`None` = the model's).
    pub sigma_ref_m2: Option<f64>,
    /// Accuracy and mobility (default: an exact point track).
    pub uncertainty: TrackUncertainty,
}

impl RadarTrack {
    /// The observed velocity, scaled down to the maximum speed when one is known [m/s].
    fn capped_velocity(&self) -> (f64, f64) {
        let (vx, vy) = self.velocity_mps;
        match self.uncertainty.max_speed_m_s {
            Some(vmax) if vx.hypot(vy) > vmax => {
                let f = vmax / vx.hypot(vy);
                (vx * f, vy * f)
            }
            _ => (vx, vy),
        }
    }

    /// Radius [m] around [`RadarTrack::predict`] within which the radar is at `t_s`:
    /// `k σ_p + g · age` with `k` = [`TRACK_CONFIDENCE_SIGMAS`], `age = |t − t_obs|` and `g`
    /// the growth rate — with a known maximum speed `v_max + |v̂|` (any motion at up to `v_max`
    /// since the observation stays that close to a prediction moving at `|v̂| ≤ v_max`: a hard
    /// bound, also after the track is dropped), else `k σ_v` (the velocity error alone). Zero
    /// for an exact point track.
    pub fn uncertainty_m(&self, t_s: f64) -> f64 {
        let age = (t_s - self.t_obs_s).abs();
        TRACK_CONFIDENCE_SIGMAS * self.uncertainty.position_sigma_m
            + self.uncertainty_growth_m_s() * age
    }

    /// How fast [`RadarTrack::uncertainty_m`] grows with the track's age [m/s].
    pub fn uncertainty_growth_m_s(&self) -> f64 {
        let u = &self.uncertainty;
        let k = TRACK_CONFIDENCE_SIGMAS;
        match u.max_speed_m_s {
            Some(vmax) => {
                let (vx, vy) = self.capped_velocity();
                let v_pred = match &self.route {
                    Some((_, speed)) => speed.abs().min(vmax),
                    None => vx.hypot(vy),
                };
                vmax + v_pred
            }
            None => k * u.velocity_sigma_m_s,
        }
    }

    /// Predicted position at `t_s`: along the nominal route from the projected observation at
    /// the nominal speed, or at constant velocity when no route is known (both capped at the
    /// maximum speed when it is known; held once the track is older than its drop age).
    pub fn predict(&self, t_s: f64) -> MapPoint {
        let t_s = match self.uncertainty.drop_after_s {
            Some(d) => t_s.clamp(self.t_obs_s - d, self.t_obs_s + d),
            None => t_s,
        };
        let dt = t_s - self.t_obs_s;
        let (vx, vy) = self.capped_velocity();
        match &self.route {
            Some((path, speed)) => {
                let speed = match self.uncertainty.max_speed_m_s {
                    Some(vmax) => speed.clamp(-vmax, vmax),
                    None => *speed,
                };
                let s0 = path.project(self.position, self.velocity_mps);
                let (p0, _) = path.at(s0);
                let (p, _) = path.at(s0 + speed * dt);
                // Keep the observed offset from the route (it decays over 60 s).
                let w = (1.0 - dt.abs() / 60.0).max(0.0);
                MapPoint {
                    x_m: p.x_m + w * (self.position.x_m - p0.x_m),
                    y_m: p.y_m + w * (self.position.y_m - p0.y_m),
                }
            }
            None => MapPoint {
                x_m: self.position.x_m + vx * dt,
                y_m: self.position.y_m + vy * dt,
            },
        }
    }

    /// A bound of the speed of [`RadarTrack::predict`] [m/s]: the route speed plus the decay
    /// rate of the observed offset (`|offset| / 60 s`), or the observed speed.
    pub fn speed_bound_m_s(&self) -> f64 {
        let (vx, vy) = self.capped_velocity();
        match &self.route {
            Some((path, speed)) => {
                let speed = match self.uncertainty.max_speed_m_s {
                    Some(vmax) => speed.abs().min(vmax),
                    None => speed.abs(),
                };
                let s0 = path.project(self.position, self.velocity_mps);
                let (p0, _) = path.at(s0);
                let off = (self.position.x_m - p0.x_m).hypot(self.position.y_m - p0.y_m);
                (speed + off / 60.0) * (1.0 + 1e-9)
            }
            None => vx.hypot(vy) * (1.0 + 1e-9),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<MapPoint> {
        vec![
            MapPoint { x_m: 0.0, y_m: 0.0 },
            MapPoint {
                x_m: 1000.0,
                y_m: 0.0,
            },
            MapPoint {
                x_m: 1000.0,
                y_m: 1000.0,
            },
        ]
    }

    #[test]
    fn nominal_motion_and_wrap() {
        let path = PatrolPath::new(&square(), PatrolMode::PingPong);
        assert!((path.length_m() - 4000.0).abs() < 1e-9);
        let tr = RadarTrajectory::nominal(&path, 10.0, 0.0);
        let (p, v) = tr.state_at(150.0);
        assert!(
            (p.x_m - 1000.0).abs() < 1e-9
                && (p.y_m - 500.0).abs() < 1e-9
                && (v.1 - 10.0).abs() < 1e-9
        );
        // Coming back: at 250 s it is 500 m back along the second leg.
        let (p, v) = tr.state_at(250.0);
        assert!((p.y_m - 500.0).abs() < 1e-9 && (v.1 + 10.0).abs() < 1e-9);
        // Periodic.
        assert_eq!(tr.state_at(50.0), tr.state_at(450.0));
    }

    #[test]
    fn realization_is_seeded_and_prediction_follows_route() {
        let r = PatrolRandomization::default();
        let realize = |seed| {
            RadarTrajectory::realize(
                &square(),
                PatrolMode::Loop,
                8.0,
                0.0,
                &r,
                seed,
                (5000.0, 5000.0),
            )
        };
        let (a, b, c) = (realize(42), realize(42), realize(43));
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Prediction on a ping-pong route: observed going back down the second leg.
        let path = PatrolPath::new(&square(), PatrolMode::PingPong);
        let track = RadarTrack {
            t_obs_s: 10.0,
            position: MapPoint {
                x_m: 1000.0,
                y_m: 500.0,
            },
            velocity_mps: (0.0, -10.0),
            antenna_agl_m: 15.0,
            route: Some((path, 10.0)),
            r_max_m: None,
            sigma_ref_m2: None,
            uncertainty: Default::default(),
        };
        let p = track.predict(70.0);
        assert!(
            (p.y_m - 0.0).abs() < 1e-6 && (p.x_m - 900.0).abs() < 1e-6,
            "{p:?}"
        );
        // Without a route: constant velocity.
        let cv = RadarTrack {
            route: None,
            ..track
        };
        let p = cv.predict(20.0);
        assert!((p.y_m - 400.0).abs() < 1e-9);
    }

    #[test]
    fn uncertainty_grows_with_age_and_predictions_respect_the_max_speed() {
        let exact = RadarTrack {
            t_obs_s: 10.0,
            position: MapPoint { x_m: 0.0, y_m: 0.0 },
            velocity_mps: (30.0, 40.0),
            antenna_agl_m: 15.0,
            route: None,
            r_max_m: None,
            sigma_ref_m2: None,
            uncertainty: TrackUncertainty::default(),
        };
        // A point track: no radius, the observed 50 m/s.
        assert_eq!(exact.uncertainty_m(100.0), 0.0);
        assert!((exact.predict(12.0).x_m - 60.0).abs() < 1e-9);
        // Covariance only: 3σ_p + 3σ_v · age.
        let noisy = RadarTrack {
            uncertainty: TrackUncertainty {
                position_sigma_m: 10.0,
                velocity_sigma_m_s: 2.0,
                ..TrackUncertainty::default()
            },
            ..exact.clone()
        };
        assert!((noisy.uncertainty_m(15.0) - (30.0 + 6.0 * 5.0)).abs() < 1e-9);
        assert!((noisy.uncertainty_m(5.0) - (30.0 + 6.0 * 5.0)).abs() < 1e-9);
        // A maximum speed of 20 m/s: the prediction moves at 20 m/s along the observed
        // direction and the radius grows at v_max + |v̂| = 40 m/s (a hard bound).
        let fast = RadarTrack {
            uncertainty: TrackUncertainty {
                max_speed_m_s: Some(20.0),
                drop_after_s: Some(30.0),
                ..noisy.uncertainty
            },
            ..exact.clone()
        };
        let p = fast.predict(20.0);
        assert!(
            (p.x_m - 120.0).abs() < 1e-9 && (p.y_m - 160.0).abs() < 1e-9,
            "{p:?}"
        );
        assert!((fast.uncertainty_m(20.0) - (30.0 + 40.0 * 10.0)).abs() < 1e-9);
        assert!(fast.speed_bound_m_s() <= 20.0 * (1.0 + 1e-6));
        // Dropped after 30 s: held where it was predicted at that age, the radius still growing.
        assert_eq!(fast.predict(100.0), fast.predict(40.0));
        assert!((fast.uncertainty_m(100.0) - (30.0 + 40.0 * 90.0)).abs() < 1e-9);
        // Every position reachable at up to 20 m/s from the observation lies within the radius
        // of the prediction.
        for k in 0..16 {
            let a = std::f64::consts::TAU * k as f64 / 16.0;
            let (t, age) = (25.0, 15.0);
            let reach = MapPoint {
                x_m: 20.0 * age * a.cos(),
                y_m: 20.0 * age * a.sin(),
            };
            let p = fast.predict(t);
            let d = (reach.x_m - p.x_m).hypot(reach.y_m - p.y_m);
            assert!(
                d <= fast.uncertainty_m(t) + 1e-9,
                "{d} > {}",
                fast.uncertainty_m(t)
            );
        }
    }
}
