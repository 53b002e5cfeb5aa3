//! Link supervision: the autopilot's heartbeats, its mode, and what the bridge may send.
//!
//! Times are seconds on the bridge's monotonic (wall) clock — a radio link is lost in real
//! time, whatever the simulation clock does.

use super::{AutopilotKind, in_command_mode};

/// The link as the bridge sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No heartbeat from the autopilot yet.
    Waiting,
    /// Heartbeats arrive.
    Up,
    /// No heartbeat for longer than the timeout.
    Lost,
}

/// A change worth one log line.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// First heartbeat, or heartbeats again after a loss (`after_s` = outage length).
    Up {
        /// Outage length [s] (0 for the first heartbeat).
        after_s: f64,
    },
    /// Heartbeats stopped.
    Lost {
        /// Age of the last heartbeat [s].
        silent_s: f64,
    },
    /// The autopilot entered or left the mode the bridge commands in.
    Mode {
        /// Whether commands are accepted now.
        commandable: bool,
        /// `HEARTBEAT.custom_mode`.
        custom_mode: u32,
    },
}

/// Heartbeat supervision.
#[derive(Debug, Clone)]
pub struct LinkMonitor {
    kind: AutopilotKind,
    timeout_s: f64,
    last_heartbeat_s: Option<f64>,
    lost_since_s: Option<f64>,
    state: LinkState,
    custom_mode: Option<u32>,
    losses: u32,
}

impl LinkMonitor {
    /// A monitor that declares the link lost after `timeout_s` without a heartbeat.
    pub fn new(kind: AutopilotKind, timeout_s: f64) -> Self {
        LinkMonitor {
            kind,
            timeout_s,
            last_heartbeat_s: None,
            lost_since_s: None,
            state: LinkState::Waiting,
            custom_mode: None,
            losses: 0,
        }
    }

    /// Changes the timeout (a run-time parameter change); applies from the next check.
    pub fn set_timeout(&mut self, timeout_s: f64) {
        self.timeout_s = timeout_s;
    }

    /// An autopilot heartbeat at `now_s`.
    pub fn on_heartbeat(&mut self, now_s: f64, custom_mode: u32) -> Vec<LinkEvent> {
        let mut ev = Vec::new();
        if self.state != LinkState::Up {
            let after_s = self.lost_since_s.map(|t| now_s - t).unwrap_or(0.0);
            ev.push(LinkEvent::Up { after_s });
            self.state = LinkState::Up;
            self.lost_since_s = None;
        }
        let was = self.custom_mode.map(|m| in_command_mode(self.kind, m));
        let now = in_command_mode(self.kind, custom_mode);
        let changed_while_idle = !now && self.custom_mode.is_some_and(|m| m != custom_mode);
        if was != Some(now) || changed_while_idle {
            ev.push(LinkEvent::Mode {
                commandable: now,
                custom_mode,
            });
        }
        self.custom_mode = Some(custom_mode);
        self.last_heartbeat_s = Some(now_s);
        ev
    }

    /// Advances the clock; reports a loss once.
    pub fn tick(&mut self, now_s: f64) -> Option<LinkEvent> {
        let last = self.last_heartbeat_s?;
        if self.state == LinkState::Up && now_s - last > self.timeout_s {
            self.state = LinkState::Lost;
            self.lost_since_s = Some(last);
            self.losses += 1;
            return Some(LinkEvent::Lost {
                silent_s: now_s - last,
            });
        }
        None
    }

    /// The link state.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// Seconds since the last heartbeat (None before the first).
    pub fn heartbeat_age_s(&self, now_s: f64) -> Option<f64> {
        self.last_heartbeat_s.map(|t| now_s - t)
    }

    /// The last reported `custom_mode`.
    pub fn custom_mode(&self) -> Option<u32> {
        self.custom_mode
    }

    /// How many times the link was lost.
    pub fn losses(&self) -> u32 {
        self.losses
    }

    /// Whether setpoints may be sent: the link is up and the autopilot is in its command mode
    /// (GUIDED / Offboard). PX4 enters Offboard only while setpoints already stream, so for PX4
    /// the stream runs whenever the link is up.
    pub fn may_command(&self) -> bool {
        self.state == LinkState::Up
            && match self.kind {
                AutopilotKind::Ardupilot => self
                    .custom_mode
                    .is_some_and(|m| in_command_mode(self.kind, m)),
                AutopilotKind::Px4 => true,
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::ARDUPLANE_MODE_GUIDED;

    #[test]
    fn loss_and_recovery_are_reported_once() {
        let mut m = LinkMonitor::new(AutopilotKind::Ardupilot, 3.0);
        assert_eq!(m.tick(10.0), None);
        assert!(!m.may_command());
        let ev = m.on_heartbeat(0.0, 0);
        assert_eq!(ev[0], LinkEvent::Up { after_s: 0.0 });
        assert!(!m.may_command(), "not in GUIDED");
        let ev = m.on_heartbeat(1.0, ARDUPLANE_MODE_GUIDED);
        assert_eq!(
            ev,
            vec![LinkEvent::Mode {
                commandable: true,
                custom_mode: ARDUPLANE_MODE_GUIDED
            }]
        );
        assert!(m.may_command());
        assert_eq!(m.tick(3.9), None);
        assert_eq!(m.tick(4.5), Some(LinkEvent::Lost { silent_s: 3.5 }));
        assert_eq!(m.tick(5.0), None);
        assert!(!m.may_command());
        let ev = m.on_heartbeat(30.0, ARDUPLANE_MODE_GUIDED);
        assert_eq!(ev, vec![LinkEvent::Up { after_s: 29.0 }]);
        assert!(m.may_command());
        assert_eq!(m.losses(), 1);
    }
}
