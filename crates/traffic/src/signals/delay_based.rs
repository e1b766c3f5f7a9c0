//! The delay-based traffic-light controller (SUMO's `<tlLogic type="delay_based">`,
//! `MSDelayBasedTrafficLightLogic`, SUMO 1.28): its lane-area detectors ([`place`]) and
//! the phase decision ([`try_switch`]), a pure function of the program, its clock and a
//! read-only view of the vehicles on the detectors ([`AreaView`]). The simulation keeps
//! the detectors' state and calls it (`sim/signals.rs`). Times in the decision are
//! integer milliseconds, as SUMO's `SUMOTime`.
//!
//! The rules, with the SUMO function each comes from:
//!
//! **Detectors** (`MSDelayBasedTrafficLightLogic::init`). One lane-area detector per
//! incoming lane of the program, ending at the stop line and reaching `detectorRange`
//! back (100 m), over the lanes before it while the lane is shorter and has exactly one
//! incoming connection, not signalized, from a lane with no other way out.
//!
//! **Decision** (`trySwitch`, `proposeProlongation`), at each try, `a` = time in phase
//! (`earliestEnd`/`latestEnd` as in `coordination`: a vehicle extends only while the
//! latest end is ahead, and the next phase runs at least to its earliest end):
//!
//! ```text
//! if the phase is green (some G/g, no y/Y):
//!     p = max over vehicles on the detectors of its green links with
//!         timeLoss on the detector > minTimeloss and front before the stop line (d > 0)
//!         of  TIME2STEPS(d / speed limit of the lane), where a + that <= maxDur;
//!     others_empty = no vehicle on the detector of any lane of a non-green link
//!         (and if there is one while a >= maxDur: p = 0);
//!     p = max(p, minDur − a, 0);
//!     p = others_empty ? max(p, 1 s) : min(p, max(maxDur − a, 0));
//!     unless extendMaxDur: p = min(p, max(maxDur − a, 0));
//!     if p > 0: keep the phase, try again after p.
//! go to the next phase (cyclically) and try again after its minDur.
//! ```
//!
//! A vehicle's time loss on the detector is its tripinfo time loss (`Δt·(v_max − v)/v_max`
//! per step) accrued since it entered the detector.

use super::Program;
use super::actuated::{PhaseClock, ms};
use super::coordination::{self, History};
use crate::error::TrafficError;
use crate::network::{LaneId, Network};

/// SUMO's default `detectorRange` (m; `tls.delay_based.detector-range`).
pub const DEFAULT_DETECTOR_RANGE: f64 = 100.0;
/// SUMO's default `minTimeloss` (s).
pub const DEFAULT_MIN_TIME_LOSS: f64 = 1.0;

/// One lane-area detector: a stretch of lanes ending at a stop line.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneArea {
    /// The incoming lane whose stop line it ends at.
    pub serves: LaneId,
    /// The lanes it covers, from the stop line back: `(lane, start of the stretch on it
    /// (m), distance from the lane's end to the stop line (m))`.
    pub segments: Vec<(LaneId, f64, f64)>,
}

/// A delay-based program's detectors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Areas {
    /// The detectors, by link index then lane.
    pub areas: Vec<LaneArea>,
    /// Per link index: the detectors of its lanes (indices into `areas`).
    pub by_link: Vec<Vec<u32>>,
    /// `minTimeloss` (s).
    pub min_time_loss: f64,
    /// `extendMaxDur`.
    pub extend_max_dur: bool,
}

/// The vehicles on each detector at a try: `(distance of the front to the stop line
/// (m), time lost on the detector (s))`.
#[derive(Clone, Copy, Debug)]
pub struct AreaView<'a> {
    /// All detectors' vehicles, one detector after the other.
    pub entries: &'a [(f64, f64)],
    /// Per detector: `(start, count)` into `entries`.
    pub ranges: &'a [(u32, u32)],
}

impl AreaView<'_> {
    /// The vehicles on detector `k`.
    pub fn vehicles(&self, k: usize) -> &[(f64, f64)] {
        let (s, n) = self.ranges[k];
        &self.entries[s as usize..(s + n) as usize]
    }
}

/// Places the detectors of delay-based program `prog` of `net`.
pub fn place(net: &Network, prog: &Program) -> Result<Areas, TrafficError> {
    let range = prog.params.detector_range.unwrap_or(DEFAULT_DETECTOR_RANGE);
    let mut areas: Vec<LaneArea> = Vec::new();
    let mut by_link = Vec::with_capacity(prog.width());
    for i in 0..prog.width() {
        let mut mine = Vec::new();
        for lane in prog.lanes_at(net, i) {
            let k = match areas.iter().position(|a| a.serves == lane) {
                Some(k) => k,
                None => {
                    let l = net.lane(lane);
                    let mut segments = vec![(lane, (l.length - range).max(0.0), 0.0)];
                    let mut length = l.length;
                    let mut first = lane;
                    while length < range {
                        let (s, c) = net.lanes[first.0 as usize].inn;
                        if c != 1 {
                            break;
                        }
                        let cn = &net.connections[net.lane_in[s as usize] as usize];
                        if cn.signal.is_some() {
                            break;
                        }
                        first = cn.from_lane;
                        if net.lanes[first.0 as usize].out.1 > 1 {
                            break;
                        }
                        let fl = net.lane(first).length;
                        let downstream = length + cn.length;
                        segments.push((first, (fl - (range - length)).max(0.0), downstream));
                        length += fl;
                    }
                    areas.push(LaneArea {
                        serves: lane,
                        segments,
                    });
                    areas.len() - 1
                }
            };
            mine.push(k as u32);
        }
        by_link.push(mine);
    }
    Ok(Areas {
        areas,
        by_link,
        min_time_loss: prog.params.min_time_loss.unwrap_or(DEFAULT_MIN_TIME_LOSS),
        extend_max_dur: prog.params.extend_max_dur.unwrap_or(false),
    })
}

/// SUMO's `proposeProlongation`: the extension (ms) the vehicles on green lanes ask
/// for, and whether every non-green lane's detector is empty.
pub fn propose_prolongation(
    prog: &Program,
    net: &Network,
    areas: &Areas,
    clock: &PhaseClock,
    hist: &History,
    now: i64,
    view: &AreaView,
) -> (i64, bool) {
    let latest_ok = coordination::latest(prog, clock, hist, now) > 0;
    let k = clock.phase;
    let act = now - clock.started;
    let max = ms(prog.max_dur[k]);
    let mut prolong = 0;
    let mut others_empty = true;
    for (i, dets) in areas.by_link.iter().enumerate() {
        let green = matches!(prog.chars[k][i], b'G' | b'g');
        for &a in dets {
            let vehicles = view.vehicles(a as usize);
            if green {
                let speed = net.lane(areas.areas[a as usize].serves).speed;
                for &(dist, loss) in vehicles {
                    if loss > areas.min_time_loss && dist > 0.0 {
                        let t = ms(dist / speed);
                        if act + t <= max && latest_ok {
                            prolong = prolong.max(t);
                        }
                    }
                }
            } else if !vehicles.is_empty() {
                others_empty = false;
                if act >= max {
                    return (0, false);
                }
                break;
            }
        }
    }
    (prolong, others_empty)
}

/// SUMO's `trySwitch` of a delay-based program: keeps the phase (returns the time, ms,
/// to the next try) or moves `clock` (and `hist`) to the next phase (returns its
/// `minDur`, or what its `earliestEnd` asks).
pub fn try_switch(
    prog: &Program,
    net: &Network,
    areas: &Areas,
    clock: &mut PhaseClock,
    hist: &mut History,
    now: i64,
    view: &AreaView,
) -> i64 {
    let k = clock.phase;
    let act = now - clock.started;
    if prog.is_green_phase(k) {
        let (p, others_empty) = propose_prolongation(prog, net, areas, clock, hist, now, view);
        let max_left = (ms(prog.max_dur[k]) - act).max(0);
        let mut p = p.max(ms(prog.min_dur[k]) - act).max(0);
        p = if others_empty {
            p.max(1000)
        } else {
            p.min(max_left)
        };
        if !areas.extend_max_dur {
            p = p.min(max_left);
        }
        if p > 0 {
            return p;
        }
    }
    // SUMO takes the start of the phase it leaves as `prevStart` here, and records no
    // phase end.
    let prev_start = hist.last_switch[k];
    clock.phase = (k + 1) % prog.states.len();
    clock.started = now;
    hist.last_switch[clock.phase] = now;
    ms(prog.min_dur[clock.phase]).max(coordination::earliest(prog, clock, hist, now, prev_start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::{PhaseDesc, ProgramKind, TrafficLightDesc};

    /// The two-leg intersection under a delay-based program: green west (link 0), then
    /// green south (link 1), 3 s yellows; greens min 5, max 30.
    fn setup() -> (Network, Areas) {
        let mut desc = Network::intersection_desc(200.0, 10.0);
        let ph = |d: f64, s: &str, a: bool| PhaseDesc {
            duration: d,
            state: s.into(),
            min_dur: a.then_some(5.0),
            max_dur: a.then_some(30.0),
            ..PhaseDesc::default()
        };
        desc.traffic_lights = vec![TrafficLightDesc {
            id: "C".into(),
            kind: ProgramKind::DelayBased,
            phases: vec![
                ph(20.0, "Gr", true),
                ph(3.0, "yr", false),
                ph(20.0, "rG", true),
                ph(3.0, "ry", false),
            ],
            ..TrafficLightDesc::default()
        }];
        for (k, c) in desc.connections.iter_mut().enumerate() {
            c.signal = Some(crate::signals::SignalLink {
                tl: "C".into(),
                index: k as u32,
            });
        }
        let net = Network::from_desc(&desc).unwrap();
        let areas = match &net.traffic_lights()[0].detectors {
            crate::signals::Detectors::Areas(a) => a.clone(),
            d => panic!("{d:?}"),
        };
        (net, areas)
    }

    #[test]
    fn detectors_end_at_the_stop_line_and_reach_the_range_back() {
        let (net, areas) = setup();
        assert_eq!(areas.areas.len(), 2);
        for a in &areas.areas {
            assert_eq!(a.segments.len(), 1);
            let (lane, start, off) = a.segments[0];
            assert_eq!(lane, a.serves);
            assert_eq!((start, off), (net.lane(lane).length - 100.0, 0.0));
        }
        assert_eq!(areas.by_link, vec![vec![0], vec![1]]);
    }

    /// [`try_switch`] of the setup's program at `now` (ms) from `clock`, with a fresh
    /// history, the detectors seeing `entries` (`(distance, time loss)`) by `ranges`.
    fn switch(
        (net, areas): (&Network, &Areas),
        clock: &mut PhaseClock,
        now: i64,
        entries: &[(f64, f64)],
        ranges: &[(u32, u32)],
    ) -> i64 {
        let view = AreaView { entries, ranges };
        let p = &net.traffic_lights()[0];
        try_switch(
            p,
            net,
            areas,
            clock,
            &mut History::start(4, 0, 0),
            now,
            &view,
        )
    }

    #[test]
    fn delayed_vehicles_extend_green_until_max_dur() {
        let (net, areas) = setup();
        let s = (&net, &areas);
        let mut c = PhaseClock::default();
        // A vehicle 40 m before the line that lost 2 s, none on the red approach: keep
        // 40 / 10 = 4 s.
        assert_eq!(
            switch(s, &mut c, 6000, &[(40.0, 2.0)], &[(0, 1), (1, 0)]),
            4000
        );
        // Losing only 0.5 s (<= minTimeloss): no extension, but the red approach is
        // empty: SUMO keeps the green 1 s at a time.
        assert_eq!(
            switch(s, &mut c, 6000, &[(40.0, 0.5)], &[(0, 1), (1, 0)]),
            1000
        );
        // A vehicle waiting on red: the green ends after minDur when nobody asks more.
        assert_eq!(
            switch(s, &mut c, 6000, &[(5.0, 9.0)], &[(0, 0), (0, 1)]),
            3000
        );
        assert_eq!(
            c,
            PhaseClock {
                phase: 1,
                started: 6000
            }
        );
        // With someone waiting on red, only a vehicle that can reach the line by maxDur
        // extends (15 m: 1.5 s; 40 m would need 4 s of the 2 left), and at maxDur the
        // green ends however delayed the green approach is.
        let mut c = PhaseClock::default();
        let e4 = [(15.0, 9.0), (5.0, 9.0)];
        let both = [(0, 1), (1, 1)];
        assert_eq!(switch(s, &mut c, 28_000, &e4, &both), 1500);
        let mut c5 = PhaseClock::default();
        assert_eq!(
            switch(s, &mut c5, 28_000, &[(40.0, 9.0), (5.0, 9.0)], &both),
            3000
        );
        assert_eq!(switch(s, &mut c, 30_000, &e4, &both), 3000);
        assert_eq!(c.phase, 1);
    }

    #[test]
    fn no_vehicle_beyond_max_dur_keeps_the_green_only_with_extend_max_dur() {
        let (net, mut areas) = setup();
        let none = [(0, 0), (0, 0)];
        let mut c = PhaseClock::default();
        assert_eq!(switch((&net, &areas), &mut c, 30_000, &[], &none), 3000);
        areas.extend_max_dur = true;
        let mut c = PhaseClock::default();
        assert_eq!(switch((&net, &areas), &mut c, 30_000, &[], &none), 1000);
        assert_eq!(c.phase, 0);
    }
}
