//! Stall detection: no net progress along the reference over recent updates.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Stall detector parameters (inferred; MODEL §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StallParams {
    /// Updates in the progress window.
    pub window_updates: usize,
    /// Stall when progress over the window is below this fraction of `window · v · Δt`.
    pub min_progress_fraction: f64,
}

impl Default for StallParams {
    fn default() -> Self {
        StallParams {
            window_updates: 4,
            min_progress_fraction: 0.25,
        }
    }
}

/// Progress history along the reference.
#[derive(Debug, Clone, Default)]
pub(crate) struct StallDetector {
    history: VecDeque<f64>,
}

impl StallDetector {
    /// Records the arc length `s_m` reached at this update; returns true when stalled.
    pub fn update(&mut self, s_m: f64, p: &StallParams, step_m: f64, remaining_m: f64) -> bool {
        self.history.push_back(s_m);
        while self.history.len() > p.window_updates + 1 {
            self.history.pop_front();
        }
        if self.history.len() <= p.window_updates || remaining_m < 2.0 * step_m {
            return false;
        }
        let progress = self.history.back().unwrap() - self.history.front().unwrap();
        progress < p.min_progress_fraction * p.window_updates as f64 * step_m
    }
    /// Forgets the history (new reference).
    pub fn reset(&mut self) {
        self.history.clear();
    }
}
