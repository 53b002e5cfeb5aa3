//! Whether a reference planned because the MPC lost its cover is worth flying (MODEL §8).
//!
//! When an update certifies no rollout for every position the uncertain radars may reach and
//! flies one certified for their predicted positions only, the planner replans from the
//! current state. The update is then solved again on the new reference. The new reference is
//! adopted when that second solve is covered, or when it is not much longer than what was left
//! of the previous one; otherwise the previous reference and the first solve's command stay.
//! Without the length bound, a replan on the unseen RMNP terrain (session 23, seed 4) turned a
//! 28 km route into a 100.6 km detour on which no rollout stayed feasible; without the
//! covered-or-short rule, Big Tujunga soak seed 1106 kept a reference that led into view.

use super::{MpcMode, MpcOutput};

/// Why a cover-lost replan's reference was not adopted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discarded {
    /// The new reference's length [m].
    pub new_length_m: f64,
    /// What was left of the previous reference from the aircraft's position [m].
    pub remaining_m: f64,
    /// The mode of the update solved on the new reference.
    pub retry_mode: MpcMode,
    /// Whether that update was certified for the radars' predicted positions only.
    pub retry_uncovered: bool,
}

impl std::fmt::Display for Discarded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the replanned reference ({:.0} m, against {:.0} m left of the current one) was not \
             adopted: the update on it was {}",
            self.new_length_m,
            self.remaining_m,
            if self.retry_mode == MpcMode::Fallback {
                "without a feasible rollout"
            } else {
                "not certified for every position the radars may reach either"
            }
        )
    }
}

/// Decides a cover-lost replan: `retry` is the update solved again on the new reference of
/// `new_length_m`, `remaining_m` what was left of the previous reference, `max_detour` the
/// largest ratio of the two adopted without a covered `retry` (≥ 1).
pub fn adopt_cover_replan(
    retry: &MpcOutput,
    new_length_m: f64,
    remaining_m: f64,
    max_detour: f64,
) -> Result<(), Discarded> {
    let covered = retry.status.mode != MpcMode::Fallback && !retry.status.uncertainty_uncovered;
    if covered || new_length_m <= max_detour * remaining_m.max(0.0) {
        Ok(())
    } else {
        Err(Discarded {
            new_length_m,
            remaining_m,
            retry_mode: retry.status.mode,
            retry_uncovered: retry.status.uncertainty_uncovered,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::{Control, MpcStatus};

    fn output(mode: MpcMode, uncovered: bool) -> MpcOutput {
        MpcOutput {
            control: Control::default(),
            feasible: mode != MpcMode::Fallback,
            predicted: Vec::new(),
            status: MpcStatus {
                candidates: 2025,
                feasible_count: 1,
                best_cost: 0.0,
                min_margin: 1.0,
                mode,
                solve_time_s: 0.0,
                reason: None,
                progress_m: 0.0,
                min_agl_bound_m: 50.0,
                terrain_safe: true,
                uncertified: 0,
                uncertainty_uncovered: uncovered,
            },
        }
    }

    #[test]
    fn covered_retries_and_short_detours_are_adopted_long_uncovered_ones_are_not() {
        let covered = output(MpcMode::Normal, false);
        let stall = output(MpcMode::Stall, false);
        let uncovered = output(MpcMode::Normal, true);
        let fallback = output(MpcMode::Fallback, true);
        // Covered: adopted whatever the length.
        assert!(adopt_cover_replan(&covered, 100_000.0, 10_000.0, 2.0).is_ok());
        assert!(adopt_cover_replan(&stall, 100_000.0, 10_000.0, 2.0).is_ok());
        // Not covered: adopted up to the bound, inclusive.
        assert!(adopt_cover_replan(&uncovered, 20_000.0, 10_000.0, 2.0).is_ok());
        assert!(adopt_cover_replan(&fallback, 15_000.0, 10_000.0, 2.0).is_ok());
        let d = adopt_cover_replan(&uncovered, 20_001.0, 10_000.0, 2.0).unwrap_err();
        assert_eq!((d.new_length_m, d.remaining_m), (20_001.0, 10_000.0));
        assert!(d.to_string().contains("not certified"), "{d}");
        let d = adopt_cover_replan(&fallback, 30_000.0, 10_000.0, 2.0).unwrap_err();
        assert!(d.to_string().contains("without a feasible rollout"), "{d}");
        // Past the previous reference's end: only a covered retry is adopted.
        assert!(adopt_cover_replan(&uncovered, 1.0, -5.0, 2.0).is_err());
    }
}
