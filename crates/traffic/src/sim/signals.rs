//! Phase 1b, signals: each traffic light's program is advanced to the step's time and
//! the state of every link it controls is set ([`SignalState::link`]); a link no light
//! controls keeps its static state. The foe visibility of a signalized link follows its
//! state (a minor `g` link approaches slowly, a major `G` link does not). Reads the
//! network and the clock; writes [`SignalState`] and the per-connection visibility.
//!
//! A static program is evaluated at the time (`Program::phase_at`). An actuated or
//! delay-based program starts as SUMO's does (in the phase at its offset's position in
//! the phases' `duration`s, tried first after that phase's `minDur`) and from then on is
//! asked by its controller
//! (`crate::signals::actuated`, `crate::signals::delay_based`) at each try, with a
//! read-only view of its detectors. The detectors are run after the step's movement
//! ([`detect`], reading the vehicles, writing only the detectors' state):
//!
//! - an induction loop (SUMO's `MSInductLoop::notifyMove`) notes a vehicle from the time
//!   its front reaches the loop until its back leaves the loop's end, both interpolated
//!   within the step (`MSCFModel::passingTime` under Euler: `(x − x_old) / v`); a vehicle
//!   that changes lanes off the loop, arrives or teleports leaves at the step's end
//!   (`notifyLeave`); one that changes onto it over the loop enters at the step's start;
//! - a lane-area detector notes the vehicles whose front is on its stretch, and those
//!   whose front has entered the junction while their back is still on the lane (at a
//!   negative distance, as SUMO's `MSE2Collector`), each with the time loss it accrued
//!   since it came on.

use crate::network::{LaneId, Network};
use crate::signals::actuated::{self, LoopReading, PhaseClock, ms};
use crate::signals::coordination::{self, History};
use crate::signals::delay_based::{self, AreaView};
use crate::signals::external::External;
use crate::signals::{Detectors, LinkState, Program, ProgramKind};
use crate::vehicles::{VehicleStatus, VehicleStore};

use super::road::LaneQueues;

/// An induction loop's state (SUMO's `myVehiclesOnDet`, `myLastLeaveTime`).
#[derive(Clone, Debug)]
pub(crate) struct LoopTrack {
    lane: LaneId,
    pos: f64,
    end: f64,
    /// Vehicles on the loop: (vehicle, entry time (s), front position in the loop lane's
    /// coordinates (m), carried on past the lane's end).
    on: Vec<(u32, f64, f64)>,
    last_leave: f64,
}

/// A lane-area detector's state: the vehicles on it with their time loss when they came on.
#[derive(Clone, Debug)]
pub(crate) struct AreaTrack {
    /// `(lane, start (m), distance from the lane's end to the stop line (m))`.
    segments: Vec<(LaneId, f64, f64)>,
    on: Vec<(u32, f64)>,
    scratch: Vec<(u32, f64)>,
}

/// The current state of every link and the position of every program.
#[derive(Clone, Debug)]
pub(crate) struct SignalState {
    /// Per connection: its state now.
    pub link: Vec<LinkState>,
    /// Per program: its current phase.
    pub phase: Vec<u32>,
    /// Per program: the time at which its current phase ends (s).
    pub next_switch: Vec<f64>,
    /// Per connection: its foe visibility (m) while it is minor.
    pub vis: Vec<f64>,
    /// Per program: its controller's clock and next try (ms) (actuated, delay-based).
    clock: Vec<(PhaseClock, i64)>,
    /// Per program: when each phase last started and ended (actuated, delay-based).
    hist: Vec<History>,
    /// Per program: `(start, count)` of its detectors in `loops` or `areas`.
    det: Vec<(u32, u32)>,
    loops: Vec<LoopTrack>,
    areas: Vec<AreaTrack>,
    /// Per area: the view's `(start, count)` into `entries`, and the entries.
    ranges: Vec<(u32, u32)>,
    entries: Vec<(f64, f64)>,
    readings: Vec<LoopReading>,
    /// The lights an external controller holds (`crate::signals::external`).
    pub external: External,
}

impl SignalState {
    /// Every link in its static state; programs not started (the first step sets them).
    pub fn new(net: &Network, vis: Vec<f64>) -> Self {
        let (mut loops, mut areas, mut det) = (Vec::new(), Vec::new(), Vec::new());
        for p in &net.programs {
            match &p.detectors {
                Detectors::None => det.push((0, 0)),
                Detectors::Loops(l) => {
                    det.push((loops.len() as u32, l.loops.len() as u32));
                    loops.extend(l.loops.iter().map(|x| LoopTrack {
                        lane: x.lane,
                        pos: x.pos,
                        end: x.end,
                        on: Vec::new(),
                        last_leave: -3600.0,
                    }));
                }
                Detectors::Areas(a) => {
                    det.push((areas.len() as u32, a.areas.len() as u32));
                    areas.extend(a.areas.iter().map(|x| AreaTrack {
                        segments: x.segments.clone(),
                        on: Vec::new(),
                        scratch: Vec::new(),
                    }));
                }
            }
        }
        SignalState {
            link: net.connections.iter().map(|c| c.state).collect(),
            phase: vec![0; net.programs.len()],
            next_switch: vec![f64::NEG_INFINITY; net.programs.len()],
            vis,
            clock: vec![(PhaseClock::default(), i64::MIN); net.programs.len()],
            hist: net
                .programs
                .iter()
                .map(|p| History::start(p.states.len(), 0, 0))
                .collect(),
            det,
            ranges: vec![(0, 0); areas.len()],
            readings: vec![LoopReading::IDLE; loops.len()],
            loops,
            areas,
            entries: Vec::new(),
            external: External::new(&net.programs),
        }
    }

    /// Hands program `p` back to its own controller: a static program resumes at its
    /// clock's position, an actuated or delay-based one restarts as at the first step.
    pub fn release(&mut self, p: usize) {
        if std::mem::take(&mut self.external.held[p]) {
            self.external.pending[p] = false;
            self.next_switch[p] = f64::NEG_INFINITY;
            self.clock[p].1 = i64::MIN;
        }
    }

    /// Whether some program has detectors to run after the movement.
    pub fn has_detectors(&self) -> bool {
        !self.loops.is_empty() || !self.areas.is_empty()
    }
}

/// Sets the links of every program whose phase ended by `time`, and their visibility
/// (`minor_vis`: the visibility where the link is minor, else negative).
pub(crate) fn run(net: &Network, time: f64, st: &mut SignalState, minor_vis: &mut [f64]) {
    for (p, prog) in net.programs.iter().enumerate() {
        if st.external.held[p] {
            // Externally controlled: the state set last, in place of the program.
            if std::mem::take(&mut st.external.pending[p]) {
                let states = &st.external.states[p];
                apply(prog, |i| states[i], &mut st.link, &st.vis, minor_vis);
            }
            continue;
        }
        let k = if prog.kind == ProgramKind::Static {
            // A small tolerance: phase ends are sums of step lengths (0.1 s steps).
            if time + 1e-9 < st.next_switch[p] {
                continue;
            }
            let (k, end) = prog.phase_at(time + 1e-9);
            st.next_switch[p] = end;
            k
        } else {
            let now = ms(time);
            let (mut clock, next) = st.clock[p];
            if next == i64::MIN {
                // SUMO's start (`NLJunctionControlBuilder::closeTrafficLightLogic`): the
                // phase at the offset's position in the phases' durations, started now
                // (`myLastSwitch = SIMSTEP`), first tried after its minDur.
                let (k, _) = prog.phase_at(time + 1e-9);
                clock = PhaseClock {
                    phase: k,
                    started: now,
                };
                st.hist[p] = History::start(prog.states.len(), k, now);
                // The constructor's reschedule to the earliest end, if that is later.
                let first = now
                    + ms(prog.min_dur[k]).max(coordination::earliest(
                        prog,
                        &clock,
                        &st.hist[p],
                        now,
                        coordination::UNSPECIFIED,
                    ));
                st.clock[p] = (clock, first);
                st.next_switch[p] = first as f64 / 1000.0;
            } else {
                if now < next {
                    continue;
                }
                let before = clock.phase;
                // SUMO's SwitchCommand: a try that returns 0 is repeated at once (a
                // phase of minDur 0 is skipped); bounded by the phases' number.
                let mut d = 0;
                for _ in 0..=prog.states.len() {
                    d = try_switch(net, p, &mut clock, now, st);
                    if d > 0 {
                        break;
                    }
                }
                let d = d.max(1);
                st.clock[p] = (clock, now + d);
                st.next_switch[p] = (now + d) as f64 / 1000.0;
                if clock.phase == before && st.phase[p] as usize == before {
                    continue;
                }
            }
            clock.phase
        };
        st.phase[p] = k as u32;
        let states = &prog.states[k];
        apply(prog, |i| states[i], &mut st.link, &st.vis, minor_vis);
    }
}

/// Sets the state of every link `prog` controls (`state(link index)`) and its foe
/// visibility (a minor link's `vis`, negative for a major one).
#[inline]
fn apply(
    prog: &Program,
    state: impl Fn(usize) -> LinkState,
    link: &mut [LinkState],
    vis: &[f64],
    minor_vis: &mut [f64],
) {
    for &(idx, c) in &prog.links {
        let s = state(idx as usize);
        link[c as usize] = s;
        minor_vis[c as usize] = if s.is_major() { -1.0 } else { vis[c as usize] };
    }
}

/// One try of program `p`'s controller, with the readings of its detectors at `now`.
fn try_switch(
    net: &Network,
    p: usize,
    clock: &mut PhaseClock,
    now: i64,
    st: &mut SignalState,
) -> i64 {
    let prog = &net.programs[p];
    let (s, n) = st.det[p];
    let (s, n) = (s as usize, n as usize);
    let t = now as f64 / 1000.0;
    match &prog.detectors {
        Detectors::Loops(l) => {
            for (r, tr) in st.readings[s..s + n].iter_mut().zip(&st.loops[s..s + n]) {
                *r = if tr.on.is_empty() {
                    LoopReading {
                        time_since_detection: t - tr.last_leave,
                        occupancy_time: 0.0,
                    }
                } else {
                    LoopReading {
                        time_since_detection: 0.0,
                        occupancy_time: t - tr.on.iter().map(|e| e.1).fold(f64::INFINITY, f64::min),
                    }
                };
            }
            actuated::try_switch(prog, l, clock, &mut st.hist[p], now, &st.readings[s..s + n])
        }
        Detectors::Areas(a) => {
            let view = AreaView {
                entries: &st.entries,
                ranges: &st.ranges[s..s + n],
            };
            delay_based::try_switch(prog, net, a, clock, &mut st.hist[p], now, &view)
        }
        // A static program has no controller; its phase follows the clock (not reached).
        Detectors::None => {
            clock.phase = (clock.phase + 1) % prog.states.len();
            ms(prog.durations[clock.phase])
        }
    }
}

/// SUMO's `MSCFModel::passingTime` under the Euler update: the time (s, in `[0, dt]`)
/// after the step's start at which a point moving at `speed` from `old` passes `at`.
fn passing(old: f64, at: f64, speed: f64, dt: f64) -> f64 {
    if speed <= 0.0 {
        dt
    } else {
        ((at - old) / speed).clamp(0.0, dt)
    }
}

/// Runs every detector over the step that ended at `time` (after the movement and the
/// lane changes; `dt`: the step's length).
pub(crate) fn detect(
    net: &Network,
    v: &VehicleStore,
    lanes: &LaneQueues,
    time: f64,
    dt: f64,
    st: &mut SignalState,
) {
    let t0 = time - dt;
    for tr in &mut st.loops {
        let edge = net.lane(tr.lane).edge;
        let mut k = 0;
        while k < tr.on.len() {
            let (w, _, old_front) = tr.on[k];
            let wu = w as usize;
            let here = v.lane[wu];
            let front = if v.status[wu] != VehicleStatus::Running {
                None
            } else if here == tr.lane.0 {
                Some(v.pos[wu])
            } else if net.lanes[here as usize].edge.is_some()
                && net.lanes[here as usize].edge == edge
            {
                None // changed lanes off the loop
            } else {
                Some(old_front + v.speed[wu] * dt)
            };
            match front {
                None => {
                    tr.last_leave = time;
                    tr.on.swap_remove(k);
                }
                Some(f) => {
                    let back = f - v.length[wu];
                    if back > tr.end {
                        let s = v.speed[wu];
                        tr.last_leave = t0 + passing(back - s * dt, tr.end, s, dt);
                        tr.on.swap_remove(k);
                    } else {
                        tr.on[k].2 = f;
                        k += 1;
                    }
                }
            }
        }
        for &w in &lanes[tr.lane.0 as usize] {
            let wu = w as usize;
            let f = v.pos[wu];
            if f < tr.pos {
                break;
            }
            if tr.on.iter().any(|e| e.0 == w) {
                continue;
            }
            let s = v.speed[wu];
            let old = f - s * dt;
            let by_move = old < tr.pos;
            let back = f - v.length[wu];
            if back > tr.end {
                // Passed the whole loop within the step.
                if by_move && back - s * dt <= tr.end {
                    tr.last_leave = t0 + passing(back - s * dt, tr.end, s, dt);
                }
                continue;
            }
            let entry = if by_move {
                t0 + passing(old, tr.pos, s, dt)
            } else {
                t0
            };
            tr.on.push((w, entry, f));
        }
        // A fixed order (by vehicle) whatever the order of arrival on the loop.
        tr.on.sort_unstable_by_key(|e| e.0);
    }
    if st.areas.is_empty() {
        return;
    }
    st.entries.clear();
    for (a, tr) in st.areas.iter_mut().enumerate() {
        let start = st.entries.len() as u32;
        tr.scratch.clear();
        for &(lane, from, off) in &tr.segments {
            let len = net.lane(lane).length;
            for &w in &lanes[lane.0 as usize] {
                let f = v.pos[w as usize];
                if f <= from {
                    break;
                }
                let base = tr
                    .on
                    .iter()
                    .find(|e| e.0 == w)
                    .map_or(v.time_loss[w as usize], |e| e.1);
                tr.scratch.push((w, base));
                st.entries
                    .push((off + len - f, v.time_loss[w as usize] - base));
            }
        }
        // A vehicle whose front has entered the junction is on the detector until its
        // back has left the lane (SUMO's E2 collector), at a negative distance.
        let (serves, _, _) = tr.segments[0];
        let (s, n) = net.lanes[serves.0 as usize].out;
        for &c in &net.lane_out[s as usize..(s + n) as usize] {
            let via = net.connections[c as usize].via;
            for &w in lanes[via.0 as usize].iter().rev() {
                let f = v.pos[w as usize];
                if f >= v.length[w as usize] {
                    break;
                }
                let base = tr
                    .on
                    .iter()
                    .find(|e| e.0 == w)
                    .map_or(v.time_loss[w as usize], |e| e.1);
                tr.scratch.push((w, base));
                st.entries.push((-f, v.time_loss[w as usize] - base));
            }
        }
        std::mem::swap(&mut tr.on, &mut tr.scratch);
        st.ranges[a] = (start, st.entries.len() as u32 - start);
    }
}

/// External control of traffic lights (`crate::signals::external`), as TraCI offers it.
impl super::Simulation {
    /// Takes traffic light `tl` (index in [`Network::traffic_lights`]) over and sets its
    /// links to `state` (one character per link index, `G g y Y r R u s o O`: TraCI's
    /// `setRedYellowGreenState`): from the next step on the light shows it and its own
    /// program no longer runs. An error for an unknown light or a state that does not
    /// fit it (length, characters), naming the light; the light is then unchanged.
    pub fn set_signal_state(&mut self, tl: usize, state: &str) -> Result<(), crate::TrafficError> {
        self.signal_program(tl)?;
        let prog = &self.net.programs[tl];
        let ext = &mut self.sig.external;
        let n = prog.width();
        crate::signals::external::parse_state(prog, state, &mut ext.scratch[..n])?;
        ext.states[tl].copy_from_slice(&ext.scratch[..n]);
        ext.held[tl] = true;
        ext.pending[tl] = true;
        Ok(())
    }

    /// [`Self::set_signal_state`] with the states given per link index (`states.len()`
    /// must be the light's link count): the allocation- and parse-free form for a
    /// controller that prepared its phases.
    pub fn set_signal_links(
        &mut self,
        tl: usize,
        states: &[LinkState],
    ) -> Result<(), crate::TrafficError> {
        let prog = self.signal_program(tl)?;
        if states.len() != prog.width() {
            return Err(crate::TrafficError::InvalidSignal {
                field: format!("traffic light '{}'.state", prog.name),
                message: format!(
                    "{} link states, the light controls {}",
                    states.len(),
                    prog.width()
                ),
            });
        }
        self.sig.external.states[tl].copy_from_slice(states);
        self.sig.external.held[tl] = true;
        self.sig.external.pending[tl] = true;
        Ok(())
    }

    /// Hands light `tl` back to its own program (no-op if it was not held; an unknown
    /// light is ignored).
    pub fn release_signal(&mut self, tl: usize) {
        if tl < self.net.programs.len() {
            self.sig.release(tl);
        }
    }

    /// Whether light `tl` is externally controlled.
    pub fn signal_is_external(&self, tl: usize) -> bool {
        self.sig.external.held.get(tl).copied().unwrap_or(false)
    }

    /// The state shown now by each link index of light `tl` (`None` for an unknown
    /// light): a link index that controls no connection of pherl's network (a lane
    /// closed to cars was left out) reads as its program or external state.
    pub fn signal_links(&self, tl: usize) -> Option<Vec<LinkState>> {
        let prog = self.net.programs.get(tl)?;
        let mut out = if self.sig.external.held[tl] {
            self.sig.external.states[tl].clone()
        } else {
            prog.states[self.sig.phase[tl] as usize].clone()
        };
        for &(idx, c) in &prog.links {
            out[idx as usize] = self.sig.link[c as usize];
        }
        Some(out)
    }

    fn signal_program(&self, tl: usize) -> Result<&Program, crate::TrafficError> {
        self.net
            .programs
            .get(tl)
            .ok_or_else(|| crate::TrafficError::InvalidSignal {
                field: "traffic light".into(),
                message: format!(
                    "index {tl}: the network has {} traffic lights",
                    self.net.programs.len()
                ),
            })
    }
}
