//! Link states and traffic lights, in SUMO's vocabulary: the state of a link (a
//! connection through a junction) says whether it has priority, must yield, stop first,
//! or is closed by a red light ([`LinkState`]); a static traffic-light program
//! ([`TrafficLightDesc`], SUMO's `<tlLogic type="static">`) cycles through phases, each a
//! string with one state character per controlled link (`G g y r R u s o O`).
//!
//! This file owns the descriptions, their validation and the pure evaluation of a
//! program at a time ([`Program::phase_at`]); the simulation's stage that applies the
//! states each step is `sim/signals.rs`, and the right-of-way stage reads them
//! (`sim/right_of_way.rs`).
//!
//! SUMO's semantics (`MSLink::opened`, `MSVehicle::planMoveInternal`, SUMO 1.28):
//! - a link with priority (`M`, `G`, `O`) is open whenever the road behind it has room;
//! - a minor link (`m`, `g`, `o`, `=`, `Z`) yields to the links of its `response` (the
//!   junction's `<request>` row) that have an approaching vehicle which will pass; a foe
//!   behind a red light does not count;
//! - `s` (stop sign, or right-on-red) and `w` (all-way stop): the vehicle first halts at
//!   the line, then yields as a minor link (all-way stops: each to every foe, the one
//!   that waited longest first);
//! - red (`r`, `R`, and `u`, red-yellow) is closed; yellow (`y`, `Y`) is closed for a
//!   vehicle that can still brake to a stop before the line at its comfortable
//!   deceleration, and open (as a major link) for one that cannot.
//!
//! Program position (SUMO's `NLJunctionControlBuilder::closeTrafficLightLogic`): a
//! positive `offset` delays every phase by that many seconds, so at time `t` the program
//! is `(t - offset) mod cycle` seconds into its first phase.

use serde::{Deserialize, Serialize};

use crate::error::TrafficError;

/// The state of a link: static for links of unsignalized junctions (the net's
/// `<connection state>`), or the current character of its traffic light's phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LinkState {
    /// Priority (`M`, a light's `G`, or `O`: a light switched off without signal).
    #[serde(rename = "M")]
    Major,
    /// Must yield to the links of its response (`m`, a light's `g`, or `o`: blinking).
    #[serde(rename = "m")]
    Minor,
    /// Right before left between equal roads (`=`): yields like a minor link.
    #[serde(rename = "=")]
    Equal,
    /// Stop first, then yield (`s`: a stop sign, or a light's right turn on red).
    #[serde(rename = "s")]
    Stop,
    /// All-way stop (`w`): stop first; among waiting vehicles the one that waited longest.
    #[serde(rename = "w")]
    AllwayStop,
    /// Zipper merge (`Z`): vehicles of the merging links go in turn.
    #[serde(rename = "Z")]
    Zipper,
    /// Closed by a red (or red-yellow) light (`r`, `R`, `u`).
    #[serde(rename = "r")]
    Red,
    /// Yellow (`y`, `Y`): stop if still possible.
    #[serde(rename = "y")]
    Yellow,
}

impl LinkState {
    /// The state of one character of a traffic-light phase, if it is one SUMO defines.
    pub fn from_signal_char(c: char) -> Option<LinkState> {
        Some(match c {
            'G' | 'O' => LinkState::Major,
            'g' | 'o' => LinkState::Minor,
            'r' | 'R' | 'u' => LinkState::Red,
            'y' | 'Y' => LinkState::Yellow,
            's' => LinkState::Stop,
            _ => return None,
        })
    }

    /// Whether the link has priority (it yields to nobody).
    #[inline]
    pub fn is_major(self) -> bool {
        self == LinkState::Major
    }

    /// Whether vehicles must halt at the line before they may enter.
    #[inline]
    pub fn must_stop_first(self) -> bool {
        matches!(self, LinkState::Stop | LinkState::AllwayStop)
    }

    /// Whether a vehicle of this link will pass (foes behind red or yellow do not count
    /// for the links that yield to them).
    #[inline]
    pub fn may_pass(self) -> bool {
        !matches!(self, LinkState::Red | LinkState::Yellow)
    }
}

/// The traffic light (and its link index) that controls a connection.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalLink {
    /// Id of the traffic light ([`TrafficLightDesc::id`]).
    pub tl: String,
    /// Index of the link in the light's phase states (SUMO's `linkIndex`).
    pub index: u32,
}

/// One phase of a static program.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseDesc {
    /// Duration (s), > 0.
    pub duration: f64,
    /// One state character per link index (`G g y r R u s o O`).
    pub state: String,
}

/// A static traffic-light program (SUMO's `<tlLogic type="static">`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrafficLightDesc {
    /// Unique id.
    pub id: String,
    /// Time offset (s): a positive offset delays every phase (default 0).
    #[serde(default)]
    pub offset: f64,
    /// The phases in order, repeated cyclically.
    pub phases: Vec<PhaseDesc>,
}

/// A validated program.
#[derive(Clone, Debug)]
pub struct Program {
    /// Id from the description.
    pub name: String,
    /// Offset (s).
    pub offset: f64,
    /// Sum of the phase durations (s).
    pub cycle: f64,
    /// Start of each phase within the cycle (s).
    pub starts: Vec<f64>,
    /// Per phase: the state of each link index.
    pub states: Vec<Vec<LinkState>>,
    /// The connections each link index controls, as `(link index, connection index)`.
    pub links: Vec<(u32, u32)>,
}

impl Program {
    /// Builds and validates a program from its description.
    pub fn from_desc(d: &TrafficLightDesc) -> Result<Program, TrafficError> {
        let field = |what: &str| format!("traffic light '{}'.{what}", d.id);
        if !d.offset.is_finite() {
            return Err(TrafficError::InvalidValue {
                field: field("offset"),
                value: d.offset,
                expected: "a finite number of seconds",
            });
        }
        if d.phases.is_empty() {
            return Err(TrafficError::InvalidSignal {
                field: field("phases"),
                message: "a program needs at least one phase".into(),
            });
        }
        let width = d.phases[0].state.chars().count();
        let mut starts = Vec::with_capacity(d.phases.len());
        let mut states = Vec::with_capacity(d.phases.len());
        let mut t = 0.0;
        for (i, p) in d.phases.iter().enumerate() {
            if !(p.duration.is_finite() && p.duration > 0.0) {
                return Err(TrafficError::InvalidValue {
                    field: field(&format!("phases[{i}].duration")),
                    value: p.duration,
                    expected: "> 0 s",
                });
            }
            if p.state.chars().count() != width {
                return Err(TrafficError::InvalidSignal {
                    field: field(&format!("phases[{i}].state")),
                    message: format!(
                        "\"{}\" has {} links, phase 0 has {width}",
                        p.state,
                        p.state.chars().count()
                    ),
                });
            }
            let s = p
                .state
                .chars()
                .map(|c| {
                    LinkState::from_signal_char(c).ok_or_else(|| TrafficError::InvalidSignal {
                        field: field(&format!("phases[{i}].state")),
                        message: format!(
                            "'{c}' is not a signal state (allowed: G g y Y r R u s o O)"
                        ),
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            starts.push(t);
            states.push(s);
            t += p.duration;
        }
        Ok(Program {
            name: d.id.clone(),
            offset: d.offset,
            cycle: t,
            starts,
            states,
            links: vec![],
        })
    }

    /// Number of link indices of the program.
    pub fn width(&self) -> usize {
        self.states[0].len()
    }

    /// The phase at time `t` and the time (s) at which it ends.
    pub fn phase_at(&self, t: f64) -> (usize, f64) {
        let pos = (t - self.offset).rem_euclid(self.cycle);
        // `partition_point` counts the phases that started at or before `pos`.
        let k = self.starts.partition_point(|&s| s <= pos).max(1) - 1;
        let end = self.starts.get(k + 1).copied().unwrap_or(self.cycle);
        (k, t + (end - pos))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prog(offset: f64) -> Program {
        Program::from_desc(&TrafficLightDesc {
            id: "A".into(),
            offset,
            phases: vec![
                PhaseDesc {
                    duration: 30.0,
                    state: "Gr".into(),
                },
                PhaseDesc {
                    duration: 3.0,
                    state: "yr".into(),
                },
                PhaseDesc {
                    duration: 27.0,
                    state: "rG".into(),
                },
            ],
        })
        .unwrap()
    }

    #[test]
    fn phases_cycle_and_offset_delays() {
        let p = prog(0.0);
        assert_eq!(p.cycle, 60.0);
        assert_eq!(p.phase_at(0.0), (0, 30.0));
        assert_eq!(p.phase_at(29.5), (0, 30.0));
        assert_eq!(p.phase_at(30.0), (1, 33.0));
        assert_eq!(p.phase_at(33.0), (2, 60.0));
        assert_eq!(p.phase_at(61.0), (0, 90.0));
        // A positive offset delays: at t = 10 the program is at its start.
        let p = prog(10.0);
        assert_eq!(p.phase_at(10.0), (0, 40.0));
        assert_eq!(p.phase_at(5.0), (2, 10.0));
    }

    #[test]
    fn bad_programs_are_refused_by_field() {
        let mut d = TrafficLightDesc {
            id: "A".into(),
            offset: 0.0,
            phases: vec![PhaseDesc {
                duration: 5.0,
                state: "Gx".into(),
            }],
        };
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("phases[0].state") && e.contains("'x'"), "{e}");
        d.phases[0].state = "Gr".into();
        d.phases.push(PhaseDesc {
            duration: 0.0,
            state: "rG".into(),
        });
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("phases[1].duration"), "{e}");
        d.phases[1] = PhaseDesc {
            duration: 2.0,
            state: "r".into(),
        };
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("has 1 links, phase 0 has 2"), "{e}");
        d.phases.clear();
        assert!(Program::from_desc(&d).is_err());
    }
}
