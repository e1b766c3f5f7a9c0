//! Coordinated phase ends of actuated and delay-based programs (SUMO's `earliestEnd` and
//! `latestEnd`, `MSSimpleTrafficLightLogic::getEarliest`, `getLatest` and
//! `mapTimeInCycle`, SUMO 1.28): pure functions of the program, its clock and its phase
//! history, in integer milliseconds as SUMO's `SUMOTime`.
//!
//! ```text
//! c   = time in cycle = coordinated ? (now − offset) mod C : (now − last start of phase 0) mod C
//!       (C: `cycleTime`, else the sum of the durations; mod truncates, as C++'s %)
//! latest (no latestEnd: unbounded):
//!     if latestEnd < earliestEnd and the phase started less than c ago: unbounded
//!     if latestEnd == C and c == 0: 0
//!     else max(0, latestEnd − c)
//! earliest(prev) (no earliestEnd: 0), prev = the previous start of the phase:
//!     e = earliestEnd
//!     if prev >= now − c and prev < the phase's last end: e += C   (it ran this cycle)
//!     else, with latestEnd: m = c + minDur − (now − start)
//!         if latestEnd > e and latestEnd < m: e += C
//!         if latestEnd < e and latestEnd >= m: e −= C
//!     min(e − c, maxDur − (now − start))
//! ```

use super::Program;
use super::actuated::{PhaseClock, ms};

/// SUMO's `MSPhaseDefinition::UNSPECIFIED_DURATION`: a phase not yet started or ended.
pub const UNSPECIFIED: i64 = -1;

/// When each phase last started and ended (ms; SUMO's `myLastSwitch`, `myLastEnd`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct History {
    /// Per phase: its last start.
    pub last_switch: Vec<i64>,
    /// Per phase: its last end.
    pub last_end: Vec<i64>,
}

impl History {
    /// A program of `n` phases whose phase `k` starts `now`.
    pub fn start(n: usize, k: usize, now: i64) -> History {
        let mut h = History {
            last_switch: vec![UNSPECIFIED; n],
            last_end: vec![UNSPECIFIED; n],
        };
        h.last_switch[k] = now;
        h
    }
}

/// SUMO's `getTimeInCycle` (ms).
pub fn time_in_cycle(prog: &Program, hist: &History, now: i64) -> i64 {
    let c = prog.cycle_ms.max(1);
    if prog.params.coordinated.unwrap_or(false) {
        (now - ms(prog.offset)) % c
    } else {
        (now - hist.last_switch[0]) % c
    }
}

/// SUMO's `getLatest`: how long (ms) the current phase may still run by its
/// `latestEnd` (`i64::MAX`: no bound).
pub fn latest(prog: &Program, clock: &PhaseClock, hist: &History, now: i64) -> i64 {
    let k = clock.phase;
    let Some(latest) = prog.latest_end[k] else {
        return i64::MAX;
    };
    let c = time_in_cycle(prog, hist, now);
    if let Some(e) = prog.earliest_end[k]
        && latest < e
        && now - clock.started < c
    {
        return i64::MAX;
    }
    if latest == prog.cycle_ms && c == 0 {
        return 0;
    }
    (latest - c).max(0)
}

/// SUMO's `getEarliest(prevStart)`: the least time (ms) the current phase must still
/// run by its `earliestEnd`.
pub fn earliest(
    prog: &Program,
    clock: &PhaseClock,
    hist: &History,
    now: i64,
    prev_start: i64,
) -> i64 {
    let k = clock.phase;
    let Some(mut e) = prog.earliest_end[k] else {
        return 0;
    };
    let c = time_in_cycle(prog, hist, now);
    let running = now - clock.started;
    if prev_start >= now - c && prev_start < hist.last_end[k] {
        e += prog.cycle_ms;
    } else if let Some(latest) = prog.latest_end[k] {
        let min_end = c + ms(prog.min_dur[k]) - running;
        if latest > e && latest < min_end {
            e += prog.cycle_ms;
        } else if latest < e && latest >= min_end {
            e -= prog.cycle_ms;
        }
    }
    (e - c).min(ms(prog.max_dur[k]) - running)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::{PhaseDesc, ProgramKind, SignalParams, TrafficLightDesc};

    /// Two greens of 5–40 s and two 3 s yellows in a coordinated 60 s cycle; phase 0 may
    /// end from 20 s into the cycle and must by 30 s.
    fn prog() -> Program {
        let ph = |d: f64, s: &str, a: bool, e: Option<f64>, l: Option<f64>| PhaseDesc {
            duration: d,
            state: s.into(),
            min_dur: a.then_some(5.0),
            max_dur: a.then_some(40.0),
            earliest_end: e,
            latest_end: l,
        };
        Program::from_desc(&TrafficLightDesc {
            id: "C".into(),
            kind: ProgramKind::Actuated,
            phases: vec![
                ph(27.0, "Gr", true, Some(20.0), Some(30.0)),
                ph(3.0, "yr", false, None, None),
                ph(27.0, "rG", true, None, None),
                ph(3.0, "ry", false, None, None),
            ],
            params: SignalParams {
                coordinated: Some(true),
                ..SignalParams::default()
            },
            ..TrafficLightDesc::default()
        })
        .unwrap()
    }

    #[test]
    fn earliest_and_latest_count_in_the_cycle() {
        let p = prog();
        let clock = PhaseClock {
            phase: 0,
            started: 62_000,
        };
        let h = History::start(4, 0, 62_000);
        // 2 s into the cycle (offset 0, 60 s cycle): may end in 18 s, must in 28.
        assert_eq!(time_in_cycle(&p, &h, 62_000), 2000);
        assert_eq!(earliest(&p, &clock, &h, 62_000, UNSPECIFIED), 18_000);
        assert_eq!(latest(&p, &clock, &h, 62_000), 28_000);
        // At 31 s into the cycle the latest end has passed: end now.
        assert_eq!(latest(&p, &clock, &h, 91_000), 0);
        // Phases without them: no bound either way.
        let c2 = PhaseClock {
            phase: 2,
            started: 62_000,
        };
        assert_eq!(earliest(&p, &c2, &h, 62_000, UNSPECIFIED), 0);
        assert_eq!(latest(&p, &c2, &h, 62_000), i64::MAX);
    }

    #[test]
    fn a_phase_that_already_ended_this_cycle_waits_for_the_next() {
        let p = prog();
        let mut h = History::start(4, 0, 65_000);
        // Phase 0 started at 62 s and ended at 64 s of this cycle (which began at 60 s):
        // restarted at 65 s, its earliest end moves one cycle on (capped by maxDur 40 s).
        h.last_end[0] = 64_000;
        let clock = PhaseClock {
            phase: 0,
            started: 65_000,
        };
        assert_eq!(earliest(&p, &clock, &h, 65_000, 62_000), 40_000);
    }
}
