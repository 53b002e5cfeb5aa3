//! Whether a reference replanned from the current state is worth flying (MODEL §8).
//!
//! The MPC loop replans when a radar deviates from what the reference assumed, when the
//! aircraft falls behind the reference's schedule, and when an update certifies no rollout for
//! every position the uncertain radars may reach ("the cover is lost"). The update is then
//! solved again on the new reference. It is adopted when it is at most `max_detour` times as
//! long as what is left of the current one, or when it restores a lost cover (the update on
//! the current reference not covered, the one on the new reference covered); otherwise the
//! current reference and the first solve's command stay.
//! On the unseen RMNP terrain (sessions 23 and 24) replans turned what was left of a route into
//! long detours (100.6 km where about 27 km were left, after a lost cover; 137.4 km where
//! 17.6 km were left, after a schedule lag), on which the aircraft was seen or ran out of time;
//! without the "restores a cover" clause, Big Tujunga soak seed 1106 kept a reference that led
//! into view.

use super::{Mpc, MpcInput, MpcMode, MpcOutput, PlanMemory};

/// Why a replanned reference was not adopted ([`adopt_replan`]).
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
    /// Whether the update on the current reference was covered (then no longer reference is
    /// adopted).
    pub first_covered: bool,
}

impl std::fmt::Display for Discarded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the replanned reference ({:.0} m, against {:.0} m left of the current one) was not \
             adopted: {}",
            self.new_length_m,
            self.remaining_m,
            if self.first_covered {
                "the current one is covered"
            } else if self.retry_mode == MpcMode::Fallback {
                "the update on it was without a feasible rollout"
            } else {
                "the update on it was not certified for every position the radars may reach either"
            }
        )
    }
}

fn covered(o: &MpcOutput) -> bool {
    o.status.mode != MpcMode::Fallback && !o.status.uncertainty_uncovered
}

/// Decides a replan from the current state: `first` is the update solved on the current
/// reference, `retry` the same update solved again on the new reference of `new_length_m`,
/// `remaining_m` what is left of the current reference, `max_detour` the largest ratio of the
/// two adopted unconditionally (≥ 1). A longer reference is adopted only when it restores a
/// cover the current one has lost: `first` not covered (uncovered or a fallback), `retry`
/// covered.
pub fn adopt_replan(
    first: &MpcOutput,
    retry: &MpcOutput,
    new_length_m: f64,
    remaining_m: f64,
    max_detour: f64,
) -> Result<(), Discarded> {
    let restores = !covered(first) && covered(retry);
    if restores || new_length_m <= max_detour * remaining_m.max(0.0) {
        Ok(())
    } else {
        Err(Discarded {
            new_length_m,
            remaining_m,
            retry_mode: retry.status.mode,
            retry_uncovered: retry.status.uncertainty_uncovered,
            first_covered: covered(first),
        })
    }
}

/// Solves the update that gave `first` again on a replanned reference (`input.reference`),
/// from the plan memory `before` the first solve had (tracking reset), and decides it by
/// [`adopt_replan`] (`remaining_m`: what is left of the current reference), or takes it
/// without condition when `unconditional`. Returns the output to fly (the second solve's if
/// adopted, else `first`, with `mpc` put back to its memory after `first`), its solve time
/// both solves', and the verdict.
pub fn retry_replan(
    mpc: &mut Mpc,
    before: PlanMemory,
    first: MpcOutput,
    input: &MpcInput,
    remaining_m: f64,
    max_detour: f64,
    unconditional: bool,
) -> (MpcOutput, Result<(), Discarded>) {
    let after_first = mpc.memory();
    mpc.reset_tracking();
    mpc.restore_plan(before);
    let retry = mpc.update(input);
    let both_s = first.status.solve_time_s + retry.status.solve_time_s;
    let verdict = if unconditional {
        Ok(())
    } else {
        adopt_replan(
            &first,
            &retry,
            input.reference.length_m(),
            remaining_m,
            max_detour,
        )
    };
    let mut out = if verdict.is_ok() {
        retry
    } else {
        mpc.restore(after_first);
        first
    };
    out.status.solve_time_s = both_s;
    (out, verdict)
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
    fn short_replans_and_restored_covers_are_adopted_long_detours_otherwise_not() {
        let covered = output(MpcMode::Normal, false);
        let stall = output(MpcMode::Stall, false);
        let uncovered = output(MpcMode::Normal, true);
        let fallback = output(MpcMode::Fallback, true);
        // Within the bound (inclusive): adopted whatever the two updates were.
        for first in [&covered, &uncovered, &fallback] {
            for retry in [&covered, &stall, &uncovered, &fallback] {
                assert!(adopt_replan(first, retry, 20_000.0, 10_000.0, 2.0).is_ok());
            }
        }
        // Longer: only when it restores a lost cover.
        for first in [&uncovered, &fallback] {
            assert!(adopt_replan(first, &covered, 100_000.0, 10_000.0, 2.0).is_ok());
            assert!(adopt_replan(first, &stall, 100_000.0, 10_000.0, 2.0).is_ok());
        }
        let d = adopt_replan(&covered, &covered, 20_001.0, 10_000.0, 2.0).unwrap_err();
        assert_eq!((d.new_length_m, d.remaining_m), (20_001.0, 10_000.0));
        assert!(d.to_string().contains("current one is covered"), "{d}");
        let d = adopt_replan(&uncovered, &uncovered, 30_000.0, 10_000.0, 2.0).unwrap_err();
        assert!(d.to_string().contains("not certified"), "{d}");
        let d = adopt_replan(&uncovered, &fallback, 30_000.0, 10_000.0, 2.0).unwrap_err();
        assert!(d.to_string().contains("without a feasible rollout"), "{d}");
        // Past the current reference's end: only a restored cover is adopted.
        assert!(adopt_replan(&uncovered, &uncovered, 1.0, -5.0, 2.0).is_err());
        assert!(adopt_replan(&uncovered, &covered, 1.0, -5.0, 2.0).is_ok());
    }
}
