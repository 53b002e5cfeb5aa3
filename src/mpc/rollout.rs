//! Propagating one rollout segment with sub-step checks and cost accumulation.

use serde::Serialize;

use super::cost::{CostBreakdown, CostWeights};
use crate::kinematics::{AltitudeModel, Integration, UavLimits, UavState, advance_horizontal};
use crate::radar::{DetectionModel, LosMemo, RadarSite};
use crate::terrain::{GridPoint3, Terrain};

/// Why a rollout was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// A checked point left the map.
    OutOfMap,
    /// AGL below `h_min` (strict altitude model).
    AglBelowMin,
    /// AGL above `h_max` (strict altitude model).
    AglAboveMax,
    /// `M ≥ η` at a checked point.
    Detected,
}

/// The first violation of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reject {
    /// Reason.
    pub reason: RejectReason,
    /// Control step (1-based) in which it happened.
    pub step: usize,
    /// Sub-step (1..=n_sub; n_sub is the control instant).
    pub substep: usize,
}

/// Evaluation of one candidate rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RolloutEval {
    /// First-segment control pair index.
    pub first: usize,
    /// Second-segment control pair index.
    pub second: usize,
    /// Feasible (no violation at any check).
    pub feasible: bool,
    /// First violation, if any.
    pub reject: Option<Reject>,
    /// Cost terms (feasible rollouts; partial up to the rejection otherwise).
    pub cost: CostBreakdown,
    /// Minimum `η − M` over the control instants checked.
    pub min_margin: f64,
    /// Peak `M/η` over every check (only in full evaluation, for the fallback).
    pub peak_ratio: f64,
    /// Number of violating checks (only in full evaluation).
    pub violations: usize,
    /// Of those, terrain (map or AGL) violations.
    pub terrain_violations: usize,
}

impl RolloutEval {
    /// An empty evaluation.
    pub fn empty() -> Self {
        RolloutEval {
            first: 0,
            second: 0,
            feasible: false,
            reject: None,
            cost: CostBreakdown::default(),
            min_margin: f64::INFINITY,
            peak_ratio: 0.0,
            violations: 0,
            terrain_violations: 0,
        }
    }
}

/// Read-only context of one MPC update, shared by all rollouts.
pub(crate) struct UpdateCtx<'a> {
    pub terrain: &'a Terrain,
    pub det: &'a DetectionModel,
    pub limits: UavLimits,
    pub altitude_model: AltitudeModel,
    pub integration: Integration,
    pub dt: f64,
    pub n_sub: usize,
    /// Radar sites per check: index `(step − 1) · n_sub + (substep − 1)`.
    pub sites: &'a [Vec<RadarSite>],
    /// Tracking reference `(r, c)` per step (index `step − 1`).
    pub refs: &'a [(f64, f64)],
    pub lookahead: (f64, f64),
    pub p0: (f64, f64),
    pub h_ref_agl_m: f64,
    pub weights: CostWeights,
    pub kappa: f64,
    pub eta: f64,
    /// Hard threshold (`hard_fraction · η`).
    pub hard: f64,
    pub stall_radius_m: f64,
    /// Margin inside `[h_min, h_max]` required at checks under `strict` [m].
    pub agl_margin_m: f64,
    /// LOS memo entries per check (the most sites at any check).
    pub memo_stride: usize,
}

/// Result of propagating one segment.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SegOut {
    pub end: UavState,
    pub reject: Option<Reject>,
    pub cost: CostBreakdown,
    pub min_margin: f64,
    pub peak_ratio: f64,
    pub violations: usize,
    pub terrain_violations: usize,
}

impl UpdateCtx<'_> {
    /// Propagates `n_steps` steps of control `u` from `start` (steps `first_step+1 ..`),
    /// with `u_prev` the control before the segment. With `full == false` it stops at the
    /// first violation; with `full == true` it evaluates every check (fallback ranking).
    /// `states`, when given, receives the state at every control instant. `memo`, when given,
    /// shares LOS answers between calls that fly the same horizontal track (same start
    /// position and heading, same heading rates): `memo_stride` entries per check, indexed like
    /// `sites`; it changes no answer.
    #[allow(clippy::too_many_arguments)]
    pub fn propagate(
        &self,
        start: &UavState,
        first_step: usize,
        n_steps: usize,
        u: (f64, f64),
        u_prev: (f64, f64),
        terminal: bool,
        full: bool,
        mut states: Option<&mut Vec<UavState>>,
        mut memo: Option<&mut [LosMemo]>,
    ) -> SegOut {
        let s = self.terrain.cell_size_m();
        let speed_px = self.limits.speed_mps / s;
        let w = &self.weights;
        let mut out = SegOut {
            end: *start,
            reject: None,
            cost: CostBreakdown::default(),
            min_margin: f64::INFINITY,
            peak_ratio: 0.0,
            violations: 0,
            terrain_violations: 0,
        };
        let mut st = *start;
        let (omega, vz) = u;
        for k in 0..n_steps {
            let step = first_step + k + 1;
            let mut agl_end = 0.0;
            let mut metric_end = 0.0;
            // Under `clip` the altitude is clipped sub-step by sub-step, as the plant does.
            let mut h_seq = st.h_asl_m;
            for sub in 1..=self.n_sub {
                let tau = self.dt * sub as f64 / self.n_sub as f64;
                let (r, c, psi) = advance_horizontal(&st, omega, speed_px, tau, self.integration);
                let mut violation = None;
                if !self.terrain.contains(r, c) {
                    violation = Some(RejectReason::OutOfMap);
                }
                let z = self.terrain.elevation(r, c);
                let raw = st.h_asl_m + vz * tau;
                let (h, agl) = match self.altitude_model {
                    AltitudeModel::Clip => {
                        let agl = (h_seq + vz * self.dt / self.n_sub as f64 - z)
                            .clamp(self.limits.h_min_agl_m, self.limits.h_max_agl_m);
                        h_seq = z + agl;
                        (z + agl, agl)
                    }
                    AltitudeModel::Strict => {
                        let agl = raw - z;
                        if violation.is_none() && agl < self.limits.h_min_agl_m + self.agl_margin_m
                        {
                            violation = Some(RejectReason::AglBelowMin);
                        } else if violation.is_none()
                            && agl > self.limits.h_max_agl_m - self.agl_margin_m
                        {
                            violation = Some(RejectReason::AglAboveMax);
                        }
                        (raw, agl)
                    }
                };
                let check = (step - 1) * self.n_sub + (sub - 1);
                let sites = &self.sites[check];
                let p = GridPoint3 { r, c, h_asl_m: h };
                let instant = sub == self.n_sub;
                let mut mm = memo
                    .as_deref_mut()
                    .map(|m| &mut m[check * self.memo_stride..(check + 1) * self.memo_stride]);
                if full || instant {
                    let m = match mm.as_deref_mut() {
                        Some(m) => self
                            .det
                            .max_metric_memo(self.terrain, p, Some(psi), sites, m),
                        None => self.det.max_metric(self.terrain, p, Some(psi), sites),
                    };
                    out.peak_ratio = out.peak_ratio.max(m / self.eta);
                    if violation.is_none() && m >= self.hard {
                        violation = Some(RejectReason::Detected);
                    }
                    if instant {
                        metric_end = m;
                    }
                } else if violation.is_none()
                    && match mm {
                        Some(m) => self.det.exceeds_memo(self.terrain, p, Some(psi), sites, m),
                        None => self.det.exceeds(self.terrain, p, Some(psi), sites),
                    }
                {
                    violation = Some(RejectReason::Detected);
                }
                if let Some(reason) = violation {
                    out.violations += 1;
                    if reason != RejectReason::Detected {
                        out.terrain_violations += 1;
                    }
                    if out.reject.is_none() {
                        out.reject = Some(Reject {
                            reason,
                            step,
                            substep: sub,
                        });
                    }
                    if !full {
                        return out;
                    }
                }
                if instant {
                    st = UavState {
                        r,
                        c,
                        psi_rad: psi,
                        h_asl_m: h,
                    };
                    agl_end = agl;
                }
            }
            // Cost at the control instant.
            let (rr, rc) = self.refs[step - 1];
            let d2 = ((st.r - rr).powi(2) + (st.c - rc).powi(2)) * s * s;
            out.cost.tracking += w.tracking * d2;
            out.cost.altitude += w.altitude * (agl_end - self.h_ref_agl_m).powi(2);
            out.cost.smoothing += w.omega * omega * omega + w.climb * vz * vz;
            if k == 0 {
                out.cost.smoothing += w.delta_omega * (omega - u_prev.0).powi(2)
                    + w.delta_climb * (vz - u_prev.1).powi(2);
            }
            let margin = self.eta - metric_end;
            out.min_margin = out.min_margin.min(margin);
            out.cost.risk += w.risk * (-(margin.max(0.0)) / self.kappa).exp();
            if let Some(v) = states.as_deref_mut() {
                v.push(st);
            }
        }
        if terminal {
            let (lr, lc) = self.lookahead;
            out.cost.terminal += w.terminal * ((st.r - lr).powi(2) + (st.c - lc).powi(2)) * s * s;
            let moved = ((st.r - self.p0.0).powi(2) + (st.c - self.p0.1).powi(2)).sqrt() * s;
            if moved < self.stall_radius_m {
                out.cost.terminal += w.stall;
            }
        }
        out.end = st;
        out
    }
}
