//! Link states and traffic lights, in SUMO's vocabulary: the state of a link (a
//! connection through a junction) says whether it has priority, must yield, stop first,
//! or is closed by a red light ([`LinkState`]); a traffic-light program
//! ([`TrafficLightDesc`], SUMO's `<tlLogic>`) runs through phases, each a string with
//! one state character per controlled link (`G g y r R u s o O`). A static program
//! (`type="static"`) cycles through them by their durations; an actuated one
//! (`type="actuated"`, [`actuated`]) extends a green phase between its `minDur` and
//! `maxDur` while the induction loops of its green lanes see vehicles; a delay-based one
//! (`type="delay_based"`, [`delay_based`]) while vehicles that lost time approach on
//! them.
//!
//! Any light may instead be driven from outside the simulator, state by state, as
//! TraCI's `setRedYellowGreenState` does ([`external`]).
//!
//! This file owns the descriptions, their validation and the pure evaluation of a
//! static program at a time ([`Program::phase_at`]); the controllers of the other two
//! kinds are pure functions of a read-only view of their detectors (`signals/`); the
//! simulation's stage that runs the detectors and applies the states each step is
//! `sim/signals.rs`, and the right-of-way stage reads them (`sim/right_of_way.rs`).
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

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::TrafficError;

pub mod actuated;
pub mod coordination;
pub mod delay_based;
pub mod external;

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

/// One phase of a program.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseDesc {
    /// Duration (s), > 0: a static program's; an actuated or delay-based program uses
    /// the durations only to find the phase its offset starts it in (as SUMO does).
    pub duration: f64,
    /// One state character per link index (`G g y r R u s o O`).
    pub state: String,
    /// Shortest duration (s, >= 0) of an actuated or delay-based phase (SUMO's
    /// `minDur`); none: `duration`. Static programs refuse it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_dur: Option<f64>,
    /// Longest duration (s, >= `min_dur`) of an actuated or delay-based phase (SUMO's
    /// `maxDur`); none: `duration`. A phase with `min_dur < max_dur` is actuated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_dur: Option<f64>,
    /// Earliest end of an actuated or delay-based phase, in cycle time (s, >= 0;
    /// SUMO's `earliestEnd`, for coordination).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub earliest_end: Option<f64>,
    /// Latest end of an actuated or delay-based phase, in cycle time (s, >= 0; SUMO's
    /// `latestEnd`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latest_end: Option<f64>,
}

/// What decides a program's phase changes (SUMO's `<tlLogic type>`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProgramKind {
    /// Fixed durations, cyclically (`static`).
    #[default]
    Static,
    /// Gap-based extension by induction loops (`actuated`, [`actuated`]).
    Actuated,
    /// Extension by the time loss of approaching vehicles (`delay_based`, [`delay_based`]).
    DelayBased,
}

impl ProgramKind {
    fn is_static(&self) -> bool {
        *self == ProgramKind::Static
    }
}

/// Per-lane overrides of an actuated program (SUMO's `<param key="max-gap:LANE">` etc.).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaneSignalParams {
    /// `max-gap:LANE` (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_gap: Option<f64>,
    /// `jam-threshold:LANE` (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jam_threshold: Option<f64>,
    /// `detector-length:LANE` (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector_length: Option<f64>,
    /// `<param key="LANE" value="NO_DETECTOR">`: no detector on this lane.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub no_detector: bool,
}

/// The parameters of an actuated or delay-based program (SUMO's `<param>`s); none:
/// SUMO 1.28's default (given beside each). Static programs refuse them.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SignalParams {
    /// Actuated: `max-gap` (s, > 0; 3): the longest time between two vehicles at a
    /// loop for which a green phase is extended.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_gap: Option<f64>,
    /// Actuated: `passing-time` (s, > 0; 1.9): the headway a loop's distance to the stop
    /// line is sized by.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub passing_time: Option<f64>,
    /// Actuated: `detector-gap` (s, >= 0; 2): a loop lies this many seconds of driving
    /// at the lane's speed before the stop line (at most).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector_gap: Option<f64>,
    /// Actuated: `jam-threshold` (s; -1: off): a loop occupied this long is jammed and
    /// extends nothing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jam_threshold: Option<f64>,
    /// Actuated: `detector-length` (m, >= 0; 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector_length: Option<f64>,
    /// Actuated: per lane (`EDGE_INDEX`, pherl's lane index): overrides.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub lanes: BTreeMap<String, LaneSignalParams>,
    /// Delay-based: `detectorRange` (m, > 0; 100): how far before the stop line the
    /// lane-area detectors reach.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector_range: Option<f64>,
    /// Delay-based: `minTimeloss` (s; 1): a vehicle that lost at most this much on the
    /// detector does not extend its green.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_time_loss: Option<f64>,
    /// Delay-based: `extendMaxDur` (false): whether a green phase may run past its
    /// `maxDur` while no vehicle waits elsewhere.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extend_max_dur: Option<bool>,
    /// Both: `coordinated` (false): cycle time counts from the offset rather than from
    /// the last start of phase 0 (for `earliest_end`/`latest_end`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coordinated: Option<bool>,
    /// Both: `cycleTime` (s, > 0; the sum of the durations): the cycle that
    /// `earliest_end`/`latest_end` count in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cycle_time: Option<f64>,
}

impl SignalParams {
    fn is_default(&self) -> bool {
        *self == SignalParams::default()
    }
}

/// A traffic-light program (SUMO's `<tlLogic>` of type `static`, `actuated` or
/// `delay_based`).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrafficLightDesc {
    /// Unique id.
    pub id: String,
    /// Time offset (s): a positive offset delays every phase (default 0).
    #[serde(default)]
    pub offset: f64,
    /// The phases in order, repeated cyclically.
    pub phases: Vec<PhaseDesc>,
    /// The kind of program (default `static`).
    #[serde(default, skip_serializing_if = "ProgramKind::is_static")]
    pub kind: ProgramKind,
    /// Parameters of an actuated or delay-based program.
    #[serde(default, skip_serializing_if = "SignalParams::is_default")]
    pub params: SignalParams,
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
    /// The kind of program.
    pub kind: ProgramKind,
    /// Per phase: its duration (s).
    pub durations: Vec<f64>,
    /// Per phase: its shortest duration (s; `duration` unless given).
    pub min_dur: Vec<f64>,
    /// Per phase: its longest duration (s; `duration` unless given).
    pub max_dur: Vec<f64>,
    /// Per phase: its earliest end in cycle time (ms), if given.
    pub earliest_end: Vec<Option<i64>>,
    /// Per phase: its latest end in cycle time (ms), if given.
    pub latest_end: Vec<Option<i64>>,
    /// The cycle time (ms) of `earliest_end`/`latest_end` (`cycleTime`, else the sum of
    /// the durations).
    pub cycle_ms: i64,
    /// Per phase: its state characters as given (`G` and `g` matter to the actuated
    /// rules, which [`LinkState`] merges with `O` and `o`).
    pub chars: Vec<Vec<u8>>,
    /// The parameters of an actuated or delay-based program.
    pub params: SignalParams,
    /// The detectors and their use by phase (built with the network).
    pub detectors: Detectors,
}

/// The detectors of a program, placed where SUMO places them.
#[derive(Clone, Debug, Default)]
pub enum Detectors {
    /// A static program has none.
    #[default]
    None,
    /// An actuated program's induction loops.
    Loops(actuated::Loops),
    /// A delay-based program's lane-area detectors.
    Areas(delay_based::Areas),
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
        let (mut min_dur, mut max_dur) = (Vec::new(), Vec::new());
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
            if d.kind == ProgramKind::Static
                && (p.min_dur.is_some()
                    || p.max_dur.is_some()
                    || p.earliest_end.is_some()
                    || p.latest_end.is_some())
            {
                return Err(TrafficError::InvalidSignal {
                    field: field(&format!("phases[{i}].min_dur")),
                    message: "min_dur, max_dur, earliest_end and latest_end belong to actuated and delay_based programs (kind), not static ones".into(),
                });
            }
            for (name, v) in [
                ("earliest_end", p.earliest_end),
                ("latest_end", p.latest_end),
            ] {
                if let Some(x) = v
                    && !(x.is_finite() && x >= 0.0)
                {
                    return Err(TrafficError::InvalidValue {
                        field: field(&format!("phases[{i}].{name}")),
                        value: x,
                        expected: ">= 0 s (a time in the cycle)",
                    });
                }
            }
            let lo = p.min_dur.unwrap_or(p.duration);
            let hi = p.max_dur.unwrap_or(p.duration);
            if !(lo.is_finite() && lo >= 0.0) {
                return Err(TrafficError::InvalidValue {
                    field: field(&format!("phases[{i}].min_dur")),
                    value: lo,
                    expected: ">= 0 s",
                });
            }
            if !(hi.is_finite() && hi >= lo) {
                return Err(TrafficError::InvalidValue {
                    field: field(&format!("phases[{i}].max_dur")),
                    value: hi,
                    expected: ">= min_dur s",
                });
            }
            min_dur.push(lo);
            max_dur.push(hi);
            starts.push(t);
            states.push(s);
            t += p.duration;
        }
        check_params(d, &field)?;
        Ok(Program {
            name: d.id.clone(),
            offset: d.offset,
            cycle: t,
            starts,
            states,
            links: vec![],
            kind: d.kind,
            durations: d.phases.iter().map(|p| p.duration).collect(),
            min_dur,
            max_dur,
            earliest_end: d
                .phases
                .iter()
                .map(|p| p.earliest_end.map(actuated::ms))
                .collect(),
            latest_end: d
                .phases
                .iter()
                .map(|p| p.latest_end.map(actuated::ms))
                .collect(),
            cycle_ms: actuated::ms(d.params.cycle_time.unwrap_or(t)),
            chars: d.phases.iter().map(|p| p.state.bytes().collect()).collect(),
            params: d.params.clone(),
            detectors: Detectors::None,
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

/// Checks the parameters of `d` against its kind and their ranges.
fn check_params(d: &TrafficLightDesc, field: &dyn Fn(&str) -> String) -> Result<(), TrafficError> {
    let p = &d.params;
    let actuated_only = p.max_gap.is_some()
        || p.passing_time.is_some()
        || p.detector_gap.is_some()
        || p.jam_threshold.is_some()
        || p.detector_length.is_some()
        || !p.lanes.is_empty();
    let delay_only =
        p.detector_range.is_some() || p.min_time_loss.is_some() || p.extend_max_dur.is_some();
    let both = p.coordinated.is_some() || p.cycle_time.is_some();
    let wrong = match d.kind {
        ProgramKind::Static => (actuated_only || delay_only || both).then_some("static"),
        ProgramKind::Actuated => delay_only.then_some("actuated"),
        ProgramKind::DelayBased => actuated_only.then_some("delay_based"),
    };
    if let Some(k) = wrong {
        return Err(TrafficError::InvalidSignal {
            field: field("params"),
            message: format!(
                "a {k} program takes none of these parameters (actuated: max_gap, passing_time, detector_gap, jam_threshold, detector_length, lanes; delay_based: detector_range, min_time_loss, extend_max_dur; both: coordinated, cycle_time)"
            ),
        });
    }
    let num = |name: &str, v: Option<f64>, ok: fn(f64) -> bool, expected: &'static str| match v {
        Some(x) if !(x.is_finite() && ok(x)) => Err(TrafficError::InvalidValue {
            field: field(&format!("params.{name}")),
            value: x,
            expected,
        }),
        _ => Ok(()),
    };
    num("max_gap", p.max_gap, |x| x > 0.0, "> 0 s")?;
    num("passing_time", p.passing_time, |x| x > 0.0, "> 0 s")?;
    num("detector_gap", p.detector_gap, |x| x >= 0.0, ">= 0 s")?;
    num(
        "jam_threshold",
        p.jam_threshold,
        |_| true,
        "a finite number of seconds (<= 0: off)",
    )?;
    num("detector_length", p.detector_length, |x| x >= 0.0, ">= 0 m")?;
    num("detector_range", p.detector_range, |x| x > 0.0, "> 0 m")?;
    num(
        "min_time_loss",
        p.min_time_loss,
        |_| true,
        "a finite number of seconds",
    )?;
    for (lane, l) in &p.lanes {
        num(
            &format!("lanes.{lane}.max_gap"),
            l.max_gap,
            |x| x > 0.0,
            "> 0 s",
        )?;
        num(
            &format!("lanes.{lane}.jam_threshold"),
            l.jam_threshold,
            |_| true,
            "a finite number of seconds (<= 0: off)",
        )?;
        num(
            &format!("lanes.{lane}.detector_length"),
            l.detector_length,
            |x| x >= 0.0,
            ">= 0 m",
        )?;
    }
    Ok(())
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
                    ..PhaseDesc::default()
                },
                PhaseDesc {
                    duration: 3.0,
                    state: "yr".into(),
                    ..PhaseDesc::default()
                },
                PhaseDesc {
                    duration: 27.0,
                    state: "rG".into(),
                    ..PhaseDesc::default()
                },
            ],
            ..TrafficLightDesc::default()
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
                ..PhaseDesc::default()
            }],
            ..TrafficLightDesc::default()
        };
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("phases[0].state") && e.contains("'x'"), "{e}");
        d.phases[0].state = "Gr".into();
        d.phases.push(PhaseDesc {
            duration: 0.0,
            state: "rG".into(),
            ..PhaseDesc::default()
        });
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("phases[1].duration"), "{e}");
        d.phases[1] = PhaseDesc {
            duration: 2.0,
            state: "r".into(),
            ..PhaseDesc::default()
        };
        let e = Program::from_desc(&d).unwrap_err().to_string();
        assert!(e.contains("has 1 links, phase 0 has 2"), "{e}");
        d.phases.clear();
        assert!(Program::from_desc(&d).is_err());
    }
}
