//! Radar intelligence that arrives late and noisy: the tracks the planners see in a trial when
//! reports come every `interval_s`, each already `delay` old on arrival and with a position
//! (and velocity) error — instead of every radar observed exactly at every control update.
//!
//! Report `k` of every radar is observed at `t_k = k · interval_s − delay` and delivered at
//! `k · interval_s`; at time `t` the planners hold report `⌊t / interval_s⌋` (age
//! `delay … interval_s + delay`). The delay and the position error's σ are drawn once per
//! trial, uniformly in `[0, delay_max_s]` and `[0, position_noise_m]`; each report's errors
//! are Gaussian, per axis, drawn from a generator seeded by (trial seed, report, radar) — so
//! the point-track and the uncertainty-aware runs of a trial receive the very same reports.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::Scenario;
use crate::geo::MapPoint;
use crate::radar::{RadarTrack, RadarTrajectory, TrackUncertainty};

/// How radar reports reach the planners (`sim.intel`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntelDelivery {
    /// A report of every radar every this many seconds [s].
    pub interval_s: f64,
    /// The per-trial delivery delay is uniform in `[0, delay_max_s]` [s].
    pub delay_max_s: f64,
    /// The trial's 1-σ error of a reported position, per axis, is uniform in
    /// `[0, position_noise_m]` [m].
    pub position_noise_m: f64,
    /// 1-σ error of a reported velocity, per axis [m/s].
    pub velocity_noise_m_s: f64,
    /// Whether the tracks carry each report's accuracy and the radar's maximum speed (its
    /// nominal patrol speed, which the truth never exceeds).
    pub constraint: IntelConstraint,
}

/// What the hard constraint knows of the reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntelConstraint {
    /// Reports taken as exact points (the paper).
    Point,
    /// Tracks with their accuracy and the radars' maximum speed: the continuous check covers
    /// every position a radar may hold over each layer's `uncertain_horizon_s` (MODEL §7b).
    Aware,
}

impl IntelConstraint {
    /// Short label.
    pub fn label(&self) -> &'static str {
        match self {
            IntelConstraint::Point => "point tracks",
            IntelConstraint::Aware => "uncertainty-aware",
        }
    }
}

impl Default for IntelDelivery {
    fn default() -> Self {
        IntelDelivery {
            interval_s: 10.0,
            delay_max_s: 5.0,
            position_noise_m: 100.0,
            velocity_noise_m_s: 0.5,
            constraint: IntelConstraint::Aware,
        }
    }
}

/// SplitMix64 finaliser: decorrelates the seeds of neighbouring (trial, report, radar) triples.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One trial's intelligence: which report is held when, and what it says.
pub struct IntelFeed<'a> {
    sc: &'a Scenario,
    truth: &'a [RadarTrajectory],
    delivery: IntelDelivery,
    seed: u64,
    /// This trial's delivery delay [s].
    pub delay_s: f64,
    /// This trial's 1-σ position error per axis [m].
    pub position_sigma_m: f64,
}

impl<'a> IntelFeed<'a> {
    /// The feed of the trial with seed `seed` against `truth`.
    pub fn new(
        sc: &'a Scenario,
        truth: &'a [RadarTrajectory],
        delivery: IntelDelivery,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ 0x1A7E_D0C5));
        let mut draw = |hi: f64| {
            if hi > 0.0 {
                rng.random_range(0.0..=hi)
            } else {
                0.0
            }
        };
        let delay_s = draw(delivery.delay_max_s);
        let position_sigma_m = draw(delivery.position_noise_m);
        IntelFeed {
            sc,
            truth,
            delivery,
            seed,
            delay_s,
            position_sigma_m,
        }
    }

    /// Index of the report held at `t_s` (delivered at `index · interval_s ≤ t_s`).
    pub fn report_index(&self, t_s: f64) -> u64 {
        (t_s.max(0.0) / self.delivery.interval_s).floor() as u64
    }

    /// The tracks the planners hold at `t_s`.
    pub fn tracks_at(&self, t_s: f64) -> Vec<RadarTrack> {
        let k = self.report_index(t_s);
        let t_obs = k as f64 * self.delivery.interval_s - self.delay_s;
        let d = &self.delivery;
        let pos = Normal::new(0.0, self.position_sigma_m).expect("validated noise");
        let vel = Normal::new(0.0, d.velocity_noise_m_s).expect("validated noise");
        self.sc
            .radars
            .iter()
            .zip(self.truth)
            .enumerate()
            .map(|(i, (spec, tr))| {
                let mut rng = ChaCha8Rng::seed_from_u64(mix(mix(self.seed)
                    .wrapping_add(mix(k))
                    .wrapping_add(i as u64)));
                let (p, v) = tr.state_at(t_obs);
                let uncertainty = if d.constraint != IntelConstraint::Point {
                    TrackUncertainty {
                        position_sigma_m: self.position_sigma_m,
                        velocity_sigma_m_s: d.velocity_noise_m_s,
                        max_speed_m_s: Some(spec.speed_mps),
                        drop_after_s: None,
                    }
                } else {
                    TrackUncertainty::default()
                };
                RadarTrack {
                    t_obs_s: t_obs,
                    position: MapPoint {
                        x_m: p.x_m + pos.sample(&mut rng),
                        y_m: p.y_m + pos.sample(&mut rng),
                    },
                    velocity_mps: (v.0 + vel.sample(&mut rng), v.1 + vel.sample(&mut rng)),
                    antenna_agl_m: spec.antenna_agl_m,
                    route: Some((spec.path.clone(), spec.speed_mps)),
                    r_max_m: None,
                    sigma_ref_m2: None,
                    uncertainty,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::radar_truth;

    fn scenario() -> Scenario {
        Scenario::embedded_default().unwrap()
    }

    #[test]
    fn reports_are_held_between_deliveries_and_are_as_old_as_stated() {
        let sc = scenario();
        let truth = radar_truth(&sc, 4);
        let d = IntelDelivery {
            interval_s: 10.0,
            delay_max_s: 5.0,
            position_noise_m: 0.0,
            velocity_noise_m_s: 0.0,
            constraint: IntelConstraint::Point,
        };
        let feed = IntelFeed::new(&sc, &truth, d, 4);
        assert!((0.0..=5.0).contains(&feed.delay_s));
        // Held from 20 s to just before 30 s, observed `delay` before 20 s, exactly (no noise).
        let a = feed.tracks_at(20.0);
        let b = feed.tracks_at(29.9);
        assert_eq!(a, b);
        let c = feed.tracks_at(30.0);
        assert_ne!(a, c);
        for (t, tr) in a.iter().zip(&truth) {
            assert!((t.t_obs_s - (20.0 - feed.delay_s)).abs() < 1e-12);
            let (p, _) = tr.state_at(t.t_obs_s);
            assert_eq!(t.position, p);
            assert_eq!(t.uncertainty, TrackUncertainty::default());
        }
    }

    #[test]
    fn both_constraints_receive_the_same_noisy_reports() {
        let sc = scenario();
        let truth = radar_truth(&sc, 9);
        let aware = IntelDelivery::default();
        let point = IntelDelivery {
            constraint: IntelConstraint::Point,
            ..aware
        };

        let (fa, fp) = (
            IntelFeed::new(&sc, &truth, aware, 9),
            IntelFeed::new(&sc, &truth, point, 9),
        );
        assert_eq!(fa.delay_s, fp.delay_s);
        let mut err2 = 0.0;
        let mut n = 0;
        for t in [0.0, 15.0, 120.0, 333.0] {
            let (a, p) = (fa.tracks_at(t), fp.tracks_at(t));
            for ((ta, tp), tr) in a.iter().zip(&p).zip(&truth) {
                assert_eq!(ta.position, tp.position);
                assert_eq!(ta.velocity_mps, tp.velocity_mps);
                assert_eq!(tp.uncertainty, TrackUncertainty::default());
                assert_eq!(ta.uncertainty.position_sigma_m, fa.position_sigma_m);
                let (q, _) = tr.state_at(ta.t_obs_s);
                err2 += (ta.position.x_m - q.x_m).powi(2) + (ta.position.y_m - q.y_m).powi(2);
                n += 2;
            }
        }
        // The errors are there and of the trial's size (loose: a few dozen draws).
        assert!((0.0..=aware.position_noise_m).contains(&fa.position_sigma_m));
        let rms = (err2 / n as f64).sqrt();
        let s = fa.position_sigma_m;
        assert!(rms > 0.3 * s && rms < 3.0 * s, "rms {rms}, sigma {s}");
        // Another trial gets other reports.
        let other = IntelFeed::new(&sc, &truth, aware, 10).tracks_at(15.0);
        assert_ne!(other[0].position, fa.tracks_at(15.0)[0].position);
    }

    #[test]
    fn the_truth_never_exceeds_the_speed_the_aware_constraint_assumes() {
        // The uncertainty-aware tracks take the nominal patrol speed as the radars' maximum
        // speed: a hard bound only if every realization moves no faster.
        let sc = scenario();
        for seed in 0..5 {
            let truth = radar_truth(&sc, seed);
            for (spec, tr) in sc.radars.iter().zip(&truth) {
                for k in 0..2000 {
                    let (_, v) = tr.state_at(k as f64 * 0.7);
                    assert!(v.0.hypot(v.1) <= spec.speed_mps * (1.0 + 1e-9));
                }
            }
        }
    }
}
