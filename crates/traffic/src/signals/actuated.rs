//! The actuated traffic-light controller (SUMO's `<tlLogic type="actuated">`,
//! `MSActuatedTrafficLightLogic`, SUMO 1.28): where its induction loops lie
//! ([`place`]), which loops may extend which phase, and the phase decision
//! ([`try_switch`]), a pure function of the program, its clock and a read-only view of
//! the loops ([`LoopReading`]). The simulation keeps the loops' state and calls it
//! (`sim/signals.rs`). Times in the decision are integer milliseconds, as SUMO's
//! `SUMOTime`, so that its roundings are reproduced exactly.
//!
//! The rules, with the SUMO function each comes from:
//!
//! **Loop position** (`MSActuatedTrafficLightLogic::init`). One loop per incoming lane
//! of the program that is green (`G` or `g`) in some actuated phase (`minDur <
//! maxDur`), unless the lane's parameter says `NO_DETECTOR`. With `minDur` the shortest
//! `minDur` of those phases, `v` the lane's speed limit:
//!
//! ```text
//! d     = min(detector-gap · v, (minDur / passing-time + 0.5) · 7.5 m)   (distance to the stop line)
//! pos   = length(lane) − d
//! while pos < 0 and the lane has exactly one incoming connection, not signalized:
//!     lane = that connection's lane before;  pos += length(lane)
//! pos   = max(pos, 0);  end = pos + detector-length
//! ```
//!
//! **Loops of a phase** (same function, checks 1a–1f and 2). In an actuated phase a link
//! `i` counts as green if its state is `G`, or `g` and one of: (1a/1d) it is never `G` in
//! any phase or all its connections are turnarounds, and another link from one of its
//! lanes is `G` in this phase (1b); (1c) one of its lanes is the only lane of its edge;
//! (1e/1f) none of its connections conflicts with a connection of another green link
//! from another edge. A lane's loop extends the phase only if every link from that lane
//! is green (1), or, with a jam threshold > 0, at least one is green or `g`; and (2,
//! without a jam threshold) if no link from a lane its connections lead to (turnarounds
//! aside) that has a loop of this program is not green.
//!
//! **Gap control** (`gapControl`, `trySwitch`, `duration`). At each try (the first
//! after the first phase's `minDur`, SUMO's start; then as returned):
//!
//! ```text
//! a = now − start of the phase
//! gap = min over the phase's loops with  t_since_detection < max-gap  and not jammed
//!       (jammed: jam-threshold > 0 and occupied for >= jam-threshold)
//! if the phase is green (some G/g, no y/Y), a < maxDur, latest > 0 and such a loop exists:
//!     keep it for  δ = max(minDur − a, detector-gap − gap, 1 ms),
//!     rounded up so that a + δ is a whole second (when δ is not), then
//!     δ = min(δ, maxDur − a, latest)
//! else: go to the next phase (cyclically; SUMO's choice for a plain cycle) and try
//!     again after  max(minDur(next), earliest(previous start of next))
//!     (0: switch on at once, SUMO's SwitchCommand)
//! latest, earliest: the bounds of `earliestEnd`/`latestEnd` (`coordination`).
//! ```
//!
//! Not modelled (the importer refuses them): `next` (several successor phases and
//! SUMO's priority choice among them), custom conditions and `linkMinDur`/`linkMaxDur`,
//! custom detectors from additional files, `vTypes`.

use std::collections::BTreeSet;

use super::coordination::{self, History};
use super::{Program, ProgramKind};
use crate::error::TrafficError;
use crate::network::{ConnectionId, LaneId, Network};

/// SUMO's default `max-gap` (s).
pub const DEFAULT_MAX_GAP: f64 = 3.0;
/// SUMO's default `passing-time` (s).
pub const DEFAULT_PASSING_TIME: f64 = 1.9;
/// SUMO's default `detector-gap` (s).
pub const DEFAULT_DETECTOR_GAP: f64 = 2.0;
/// SUMO's default `jam-threshold` (s; `tls.actuated.jam-threshold`, off).
pub const DEFAULT_JAM_THRESHOLD: f64 = -1.0;
/// SUMO's default `detector-length` (m; `tls.actuated.detector-length`).
pub const DEFAULT_DETECTOR_LENGTH: f64 = 0.0;
/// SUMO's `DEFAULT_LENGTH_WITH_GAP` (m): a car and its gap, for the loop distance.
pub const LENGTH_WITH_GAP: f64 = 7.5;

/// One induction loop.
#[derive(Clone, Debug, PartialEq)]
pub struct InductionLoop {
    /// The lane it lies on (the incoming lane, or one before it when that is short).
    pub lane: LaneId,
    /// Start of the loop (m from the lane's start).
    pub pos: f64,
    /// End of the loop (m; `pos` + `detector-length`).
    pub end: f64,
    /// The incoming lane it serves.
    pub serves: LaneId,
    /// Its `max-gap` (s).
    pub max_gap: f64,
    /// Its `jam-threshold` (s; <= 0: off).
    pub jam_threshold: f64,
}

/// An actuated program's loops and which of them extend each phase.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loops {
    /// The loops, in SUMO's order (by link index, then lane).
    pub loops: Vec<InductionLoop>,
    /// Per phase: the loops that may extend it (indices into `loops`).
    pub by_phase: Vec<Vec<u32>>,
    /// `detector-gap` (s).
    pub detector_gap: f64,
}

/// What the controller reads of a loop (SUMO's `MSInductLoop` getters) at a try.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopReading {
    /// `getTimeSinceLastDetection`: 0 while a vehicle is on the loop, else the time since
    /// the last one left it (s).
    pub time_since_detection: f64,
    /// `getOccupancyTime`: how long the loop has been occupied without a break (s; 0 if free).
    pub occupancy_time: f64,
}

impl LoopReading {
    /// A loop that never saw a vehicle (SUMO starts `myLastLeaveTime` at −3600 s).
    pub const IDLE: LoopReading = LoopReading {
        time_since_detection: f64::INFINITY,
        occupancy_time: 0.0,
    };
}

/// Where a program is in its phases: SUMO's `myStep` and the current phase's
/// `myLastSwitch` (ms).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PhaseClock {
    /// The current phase.
    pub phase: usize,
    /// When it started (ms).
    pub started: i64,
}

/// SUMO's `TIME2STEPS` (s to ms, rounded half away from zero).
#[inline]
pub fn ms(t: f64) -> i64 {
    (t * 1000.0 + if t >= 0.0 { 0.5 } else { -0.5 }) as i64
}

impl Program {
    /// Whether phase `k` is a "pure green" phase (SUMO's `isGreenPhase`): some `G` or
    /// `g`, no `y` or `Y`.
    pub fn is_green_phase(&self, k: usize) -> bool {
        let s = &self.chars[k];
        s.iter().any(|&c| c == b'G' || c == b'g') && !s.iter().any(|&c| c == b'y' || c == b'Y')
    }

    /// Whether phase `k` is actuated (SUMO's `isActuated`: `minDur != maxDur`).
    pub fn is_actuated_phase(&self, k: usize) -> bool {
        self.kind != ProgramKind::Static && self.min_dur[k] != self.max_dur[k]
    }

    /// The connections of link index `i`.
    pub fn connections_at(&self, i: usize) -> impl Iterator<Item = ConnectionId> + '_ {
        let lo = self.links.partition_point(|&(x, _)| (x as usize) < i);
        self.links[lo..]
            .iter()
            .take_while(move |&&(x, _)| x as usize == i)
            .map(|&(_, c)| ConnectionId(c))
    }

    /// The incoming lanes of link index `i` (SUMO's `getLanesAt`), without repeats.
    pub fn lanes_at(&self, net: &Network, i: usize) -> Vec<LaneId> {
        let mut out: Vec<LaneId> = Vec::new();
        for c in self.connections_at(i) {
            let l = net.connection(c).from_lane;
            if !out.contains(&l) {
                out.push(l);
            }
        }
        out
    }

    /// The lane named `EDGE_INDEX` of a per-lane parameter, or an error naming it.
    pub(crate) fn param_lane(&self, net: &Network, key: &str) -> Result<LaneId, TrafficError> {
        key.rsplit_once('_')
            .and_then(|(e, i)| net.lane_id(net.edge_by_name(e)?, i.parse().ok()?))
            .ok_or_else(|| TrafficError::InvalidSignal {
                field: format!("traffic light '{}'.params.lanes.{key}", self.name),
                message: "names no lane of the network (expected EDGE_INDEX)".into(),
            })
    }
}

/// Whether connection `c` is a turnaround (SUMO's `dir="t"`: it leads back to the
/// node its incoming edge came from).
pub(crate) fn is_turnaround(net: &Network, c: ConnectionId) -> bool {
    let cn = net.connection(c);
    let edge = |l: LaneId| net.lane(l).edge.map(|e| net.edge(e));
    match (edge(cn.from_lane), edge(cn.to_lane)) {
        (Some(a), Some(b)) => b.to == a.from,
        _ => false,
    }
}

/// Places the loops of actuated program `prog` of `net` and assigns them to its phases
/// (the rules of the module doc).
pub fn place(net: &Network, prog: &Program) -> Result<Loops, TrafficError> {
    let p = &prog.params;
    let max_gap = p.max_gap.unwrap_or(DEFAULT_MAX_GAP);
    let passing = p.passing_time.unwrap_or(DEFAULT_PASSING_TIME);
    let det_gap = p.detector_gap.unwrap_or(DEFAULT_DETECTOR_GAP);
    let jam = p.jam_threshold.unwrap_or(DEFAULT_JAM_THRESHOLD);
    let det_len = p.detector_length.unwrap_or(DEFAULT_DETECTOR_LENGTH);
    let mut lane_params = Vec::new();
    for (key, lp) in &p.lanes {
        lane_params.push((prog.param_lane(net, key)?, lp));
    }
    let lp = |l: LaneId| lane_params.iter().find(|x| x.0 == l).map(|x| x.1);
    let width = prog.width();
    let n = prog.states.len();
    let lanes_at: Vec<Vec<LaneId>> = (0..width).map(|i| prog.lanes_at(net, i)).collect();
    let green = |k: usize, i: usize| matches!(prog.chars[k][i], b'G' | b'g');
    let mut loops: Vec<InductionLoop> = Vec::new();
    for lanes in &lanes_at {
        for &lane in lanes {
            if loops.iter().any(|l| l.serves == lane) || lp(lane).is_some_and(|x| x.no_detector) {
                continue;
            }
            // getMinimumMinDuration: the shortest minDur of the actuated phases that
            // give this lane green.
            let min_dur = (0..n)
                .filter(|&k| prog.is_actuated_phase(k))
                .filter(|&k| (0..width).any(|i| green(k, i) && lanes_at[i].contains(&lane)))
                .map(|k| prog.min_dur[k])
                .fold(f64::INFINITY, f64::min);
            if min_dur == f64::INFINITY {
                continue;
            }
            let l = net.lane(lane);
            let dist = (det_gap * l.speed).min((min_dur / passing + 0.5) * LENGTH_WITH_GAP);
            let mut pos = l.length - dist;
            let mut on = lane;
            while pos < 0.0 {
                let (s, c) = net.lanes[on.0 as usize].inn;
                if c != 1 {
                    break;
                }
                let cn = &net.connections[net.lane_in[s as usize] as usize];
                if cn.signal.is_some() {
                    break;
                }
                on = cn.from_lane;
                pos += net.lane(on).length;
            }
            let pos = pos.max(0.0);
            let len = lp(lane).and_then(|x| x.detector_length).unwrap_or(det_len);
            loops.push(InductionLoop {
                lane: on,
                pos,
                end: (pos + len).min(net.lane(on).length),
                serves: lane,
                max_gap: lp(lane).and_then(|x| x.max_gap).unwrap_or(max_gap),
                jam_threshold: lp(lane).and_then(|x| x.jam_threshold).unwrap_or(jam),
            });
        }
    }
    let loop_of = |lane: LaneId| loops.iter().position(|l| l.serves == lane);
    // Per link: never `G`, a one-lane edge among its lanes, only turnarounds.
    let never_major: Vec<bool> = (0..width)
        .map(|i| (0..n).all(|k| prog.chars[k][i] != b'G'))
        .collect();
    let one_lane: Vec<bool> = lanes_at
        .iter()
        .map(|ls| {
            ls.iter()
                .any(|&l| net.lane(l).edge.is_some_and(|e| net.lane_count(e) == 1))
        })
        .collect();
    let turnaround: Vec<bool> = (0..width)
        .map(|i| prog.connections_at(i).all(|c| is_turnaround(net, c)))
        .collect();
    let from_edge = |c: ConnectionId| net.lane(net.connection(c).from_lane).edge;
    // check1e/1f: no conflict with a connection of another green link from another edge.
    let weak_conflict = |k: usize, i: usize| {
        prog.connections_at(i).all(|c| {
            (0..width).filter(|&j| j != i && green(k, j)).all(|j| {
                prog.connections_at(j).all(|f| {
                    net.connection(f).junction != net.connection(c).junction
                        || !net.foes(c).any(|x| x == f)
                        || from_edge(f) == from_edge(c)
                })
            })
        })
    };
    let has_major = |k: usize, i: usize| {
        (0..width).any(|j| {
            prog.chars[k][j] == b'G' && lanes_at[j].iter().any(|l| lanes_at[i].contains(l))
        })
    };
    let mut by_phase = Vec::with_capacity(n);
    for k in 0..n {
        let mut use_: BTreeSet<u32> = BTreeSet::new();
        if prog.is_actuated_phase(k) {
            let mut green_links = vec![false; width];
            let mut permissive = vec![false; width];
            for i in 0..width {
                match prog.chars[k][i] {
                    b'G' => green_links[i] = true,
                    b'g' => {
                        if ((never_major[i] || turnaround[i]) && has_major(k, i))
                            || one_lane[i]
                            || weak_conflict(k, i)
                        {
                            green_links[i] = true;
                        } else {
                            permissive[i] = true;
                        }
                    }
                    _ => {}
                }
            }
            // Per loop: the links from its lane.
            let links_of = |li: usize| -> Vec<usize> {
                (0..width)
                    .filter(|&i| lanes_at[i].contains(&loops[li].serves))
                    .collect()
            };
            for (li, lo) in loops.iter().enumerate() {
                let links = links_of(li);
                if links.is_empty() {
                    continue;
                }
                let jam = lo.jam_threshold > 0.0;
                let ok = |j: usize| green_links[j] || (jam && permissive[j]);
                let mut usable = links.iter().all(|&j| ok(j));
                if !usable && jam && links.iter().any(|&j| ok(j)) {
                    usable = true;
                }
                if usable && !jam {
                    let l = net.lane(lo.serves);
                    let (s, c) = l.out;
                    for &ci in &net.lane_out[s as usize..(s + c) as usize] {
                        if is_turnaround(net, ConnectionId(ci)) {
                            continue;
                        }
                        let next = net.connections[ci as usize].to_lane;
                        if let Some(nl) = loop_of(next)
                            && links_of(nl).iter().any(|&j| !green_links[j])
                        {
                            usable = false;
                        }
                    }
                }
                if usable {
                    use_.insert(li as u32);
                }
            }
        }
        by_phase.push(use_.into_iter().collect());
    }
    Ok(Loops {
        loops,
        by_phase,
        detector_gap: det_gap,
    })
}

/// SUMO's `gapControl`: the smallest time since a detection among the current phase's
/// loops that still extend it, or none (the phase may end).
pub fn gap_control(
    prog: &Program,
    loops: &Loops,
    clock: &PhaseClock,
    hist: &History,
    now: i64,
    readings: &[LoopReading],
) -> Option<f64> {
    let k = clock.phase;
    if !prog.is_green_phase(k)
        || now - clock.started >= ms(prog.max_dur[k])
        || coordination::latest(prog, clock, hist, now) == 0
    {
        return None;
    }
    let mut gap: Option<f64> = None;
    for &li in &loops.by_phase[k] {
        let lo = &loops.loops[li as usize];
        let r = readings[li as usize];
        let jammed = lo.jam_threshold > 0.0 && r.occupancy_time >= lo.jam_threshold;
        if r.time_since_detection < lo.max_gap && !jammed {
            gap = Some(gap.map_or(r.time_since_detection, |g| g.min(r.time_since_detection)));
        }
    }
    gap
}

/// SUMO's `duration`: how long (ms) a green phase is kept after a detection `gap` s ago.
pub fn extension(
    prog: &Program,
    loops: &Loops,
    clock: &PhaseClock,
    hist: &History,
    now: i64,
    gap: f64,
) -> i64 {
    let k = clock.phase;
    let act = now - clock.started;
    let mut d = (ms(prog.min_dur[k]) - act)
        .max(ms(loops.detector_gap - gap))
        .max(1);
    if d % 1000 != 0 {
        let total = d + act;
        d = (total / 1000 + 1) * 1000 - act;
    }
    d.min(ms(prog.max_dur[k]) - act)
        .min(coordination::latest(prog, clock, hist, now))
}

/// SUMO's `trySwitch` for a plain cycle: keeps the phase (returns the time, ms, to the
/// next try) or moves `clock` (and `hist`) to the next phase (returns its `minDur`, or
/// what its `earliestEnd` asks, possibly 0: try again at once).
pub fn try_switch(
    prog: &Program,
    loops: &Loops,
    clock: &mut PhaseClock,
    hist: &mut History,
    now: i64,
    readings: &[LoopReading],
) -> i64 {
    if let Some(gap) = gap_control(prog, loops, clock, hist, now, readings) {
        return extension(prog, loops, clock, hist, now, gap);
    }
    let next = (clock.phase + 1) % prog.states.len();
    let changed = next != clock.phase;
    let prev_start = hist.last_switch[next];
    let act = if changed {
        hist.last_end[clock.phase] = now;
        hist.last_switch[next] = now;
        clock.phase = next;
        clock.started = now;
        0
    } else {
        now - clock.started
    };
    let min_retry = if changed { 0 } else { 1000 };
    min_retry
        .max(ms(prog.min_dur[next]) - act)
        .max(coordination::earliest(prog, clock, hist, now, prev_start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::{PhaseDesc, TrafficLightDesc};

    /// A two-phase actuated program (green 0 / yellow / green 1 / yellow) with one loop
    /// per green phase; `min`/`max` of the greens.
    fn prog(min: f64, max: f64) -> (Program, Loops) {
        let ph = |d: f64, s: &str, a: bool| PhaseDesc {
            duration: d,
            state: s.into(),
            min_dur: a.then_some(min),
            max_dur: a.then_some(max),
            ..PhaseDesc::default()
        };
        let p = Program::from_desc(&TrafficLightDesc {
            id: "C".into(),
            kind: ProgramKind::Actuated,
            phases: vec![
                ph(30.0, "Gr", true),
                ph(3.0, "yr", false),
                ph(30.0, "rG", true),
                ph(3.0, "ry", false),
            ],
            ..TrafficLightDesc::default()
        })
        .unwrap();
        let lo = |l: u32| InductionLoop {
            lane: LaneId(l),
            pos: 80.0,
            end: 80.0,
            serves: LaneId(l),
            max_gap: 3.0,
            jam_threshold: -1.0,
        };
        let loops = Loops {
            loops: vec![lo(0), lo(1)],
            by_phase: vec![vec![0], vec![], vec![1], vec![]],
            detector_gap: 2.0,
        };
        (p, loops)
    }

    /// [`try_switch`] at `now` (ms) with a fresh history.
    fn switch(p: &Program, l: &Loops, c: &mut PhaseClock, now: i64, r: &[LoopReading]) -> i64 {
        try_switch(p, l, c, &mut History::start(4, 0, 0), now, r)
    }

    fn reading(gap: f64) -> LoopReading {
        LoopReading {
            time_since_detection: gap,
            occupancy_time: 0.0,
        }
    }

    #[test]
    fn green_ends_at_min_dur_without_traffic() {
        let (p, l) = prog(5.0, 50.0);
        let mut c = PhaseClock {
            phase: 0,
            started: 0,
        };
        let idle = [LoopReading::IDLE; 2];
        // At minDur with no vehicle seen: on to yellow, kept for its 3 s.
        assert_eq!(switch(&p, &l, &mut c, 5000, &idle), 3000);
        assert_eq!(
            c,
            PhaseClock {
                phase: 1,
                started: 5000
            }
        );
        // Yellow is not green: it ends when its time is up; the next green runs minDur.
        assert_eq!(switch(&p, &l, &mut c, 8000, &idle), 5000);
        assert_eq!(c.phase, 2);
    }

    #[test]
    fn a_gap_below_max_gap_extends_to_whole_seconds() {
        let (p, l) = prog(5.0, 50.0);
        let mut c = PhaseClock::default();
        // A vehicle left the loop 0.4 s ago: keep max(0, 2 - 0.4 = 1.6 s), rounded up to
        // end on a whole second (5 + 1.6 -> 7 s).
        let r = [reading(0.4), LoopReading::IDLE];
        assert_eq!(switch(&p, &l, &mut c, 5000, &r), 2000);
        assert_eq!(c.phase, 0);
        // On the loop now (gap 0): 2 s more.
        assert_eq!(
            switch(&p, &l, &mut c, 7000, &[reading(0.0), LoopReading::IDLE]),
            2000
        );
        // A gap of 2.5 s (< max-gap 3): keep 1 ms, rounded up to the next whole second.
        assert_eq!(
            switch(&p, &l, &mut c, 9000, &[reading(2.5), LoopReading::IDLE]),
            1000
        );
        // A gap of 3 s (= max-gap): the phase ends.
        assert_eq!(
            switch(&p, &l, &mut c, 10000, &[reading(3.0), LoopReading::IDLE]),
            3000
        );
        assert_eq!(c.phase, 1);
    }

    #[test]
    fn max_dur_caps_the_extension_and_other_loops_do_not_count() {
        let (p, l) = prog(5.0, 10.0);
        let mut c = PhaseClock::default();
        let busy = [reading(0.0), LoopReading::IDLE];
        // At 9 s a detection asks 2 s, but maxDur 10 allows 1.
        assert_eq!(switch(&p, &l, &mut c, 9000, &busy), 1000);
        // At maxDur the phase ends however busy its loop is.
        assert_eq!(switch(&p, &l, &mut c, 10000, &busy), 3000);
        // Only phase 2's loop (1) extends phase 2; loop 0 being busy does not.
        let mut c = PhaseClock {
            phase: 2,
            started: 0,
        };
        assert_eq!(switch(&p, &l, &mut c, 5000, &busy), 3000);
        assert_eq!(c.phase, 3);
    }

    #[test]
    fn a_jammed_loop_extends_nothing() {
        let (p, mut l) = prog(5.0, 50.0);
        l.loops[0].jam_threshold = 30.0;
        let mut c = PhaseClock::default();
        let jammed = [
            LoopReading {
                time_since_detection: 0.0,
                occupancy_time: 30.0,
            },
            LoopReading::IDLE,
        ];
        assert_eq!(switch(&p, &l, &mut c, 6000, &jammed), 3000);
        assert_eq!(c.phase, 1);
    }

    #[test]
    fn a_single_phase_program_retries_every_second() {
        let p = Program::from_desc(&TrafficLightDesc {
            id: "A".into(),
            kind: ProgramKind::Actuated,
            phases: vec![PhaseDesc {
                duration: 90.0,
                state: "GG".into(),
                min_dur: Some(10.0),
                max_dur: Some(100.0),
                ..PhaseDesc::default()
            }],
            ..TrafficLightDesc::default()
        })
        .unwrap();
        let l = Loops {
            loops: vec![],
            by_phase: vec![vec![]],
            detector_gap: 2.0,
        };
        let mut c = PhaseClock {
            phase: 0,
            started: 0,
        };
        // No loop extends it: the "next" phase is itself, kept for max(1 s, minDur − a).
        assert_eq!(switch(&p, &l, &mut c, 90_000, &[]), 1000);
        assert_eq!(
            c,
            PhaseClock {
                phase: 0,
                started: 0
            }
        );
    }

    #[test]
    fn time2steps_rounds_half_away_from_zero() {
        assert_eq!(ms(1.9), 1900);
        assert_eq!(ms(0.0005), 1);
        assert_eq!(ms(-0.0005), -1);
    }
}
