//! The `signals` scenario: every traffic light of a SUMO network (or those of
//! `ts_ids`) is an agent that picks the next green phase every `delta_time` seconds, as
//! in sumo-rl 1.4.5 (`sumo_rl/environment/env.py`, `traffic_signal.py`). It owns the env
//! ([`SignalsEnv`]): agents and their lanes, the observation, mask and reward of each
//! light, and the episode loop; the greens, yellows and the per-light state machine are
//! in [`phases`], the config in [`config`]. The simulator is pherl's; the lights are
//! driven through its external control (`Simulation::set_signal_links`), as sumo-rl
//! drives SUMO's through TraCI's `setRedYellowGreenState`.
//!
//! # Agents, spaces, episode
//!
//! - Slot `i` is the `i`-th light of `ts_ids` (default: every light, sorted by id, as
//!   SUMO's `trafficlight.getIDList`); [`SignalsEnv::agent_ids`] names them. Every slot
//!   is active from `reset` to the end of the episode, which comes after `num_seconds`
//!   (truncation; sumo-rl has no termination).
//! - Observation of a light (sumo-rl's `DefaultObservationFunction`):
//!   `[phase one-hot (n_green), min_green, density per incoming lane, queue per incoming
//!   lane]`, `n_green + 1 + 2 × lanes` values in `[0, 1]`: `min_green` is 1 once
//!   `time_since_last_phase_change >= min_green + yellow_time`; the incoming lanes are
//!   the light's controlled lanes in link-index order, each once (`getControlledLanes`
//!   deduplicated); `density = min(1, n / (length / (2.5 + mean vehicle length)))` and
//!   `queue` the same with the halting vehicles (`get_lanes_density`,
//!   `get_lanes_queue`; 2.5 m is sumo-rl's `MIN_GAP`). The env's observation space is
//!   the largest light's; a smaller light's row is padded with zeros
//!   ([`SignalsEnv::agent_obs_dim`] gives its own size). On RESCO grid4x4 every light
//!   has 8 greens and 12 lanes: 33 values, sumo-rl's formula.
//! - Action: the next green phase, `0..n_green` (the env's action count is the largest
//!   light's; actions past a light's own count are masked).
//! - Mask (pherl's choice; sumo-rl has none and ignores an action taken before
//!   `min_green` has passed): before `yellow_time + min_green` s since the last change
//!   only the current green is legal (what sumo-rl would execute anyway), after it every
//!   green; with `enforce_max_green`, keeping a green that lasted `max_green` is masked
//!   (sumo-rl switches to the next). An illegal action is executed as sumo-rl executes
//!   it — keep the current green, or the next one past an enforced max green — without
//!   a penalty, and counted ([`SignalsStats::illegal_actions`]). So a learner that
//!   masks and one that does not meet the same dynamics. The spec's `neutral_action`
//!   (0) is therefore not always legal ([`MultiAgentEnv::neutral_always_legal`] is
//!   false).
//! - Reward, after each decision interval ([`SignalReward`]): `diff-waiting-time` (the
//!   drop of the light's accumulated waiting time / 100, each vehicle's waiting
//!   attributed lane by lane as sumo-rl's `get_accumulated_waiting_time_per_lane` does;
//!   pherl counts a vehicle's whole waiting time, SUMO's last 1000 s — the same on
//!   episodes where nobody waits longer), `pressure`, `queue`, `average-speed` (speed
//!   / the lane's limit).
//! - One step: each light decides (sumo-rl's `set_next_phase`: a change shows the yellow
//!   at once), then `delta_time` simulation steps, each followed by every light's
//!   `update` (a yellow ends after `yellow_time`), then observations and rewards.
//! - Fixed time ([`SignalsEnv::set_fixed_time`], sumo-rl's `fixed_ts`): the network's
//!   own programs run untouched and actions are ignored; the phase one-hot shows the
//!   program's current green (its last one during a yellow).
//! - Seeds: the episode seed seeds the simulator (its dawdling); the demand is the one
//!   the env was built with.

pub mod config;
pub mod phases;

use pherl_traffic::{Demand, LaneId, Network, SimConfig, Simulation, TripRecord, VehicleId};

use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use crate::error::EnvError;

pub use config::{SignalReward, SignalsConfig};
pub use phases::{Controller, Shown, SignalPhases, Timing};

/// sumo-rl's `TrafficSignal.MIN_GAP` (m), in its density and queue.
pub const MIN_GAP: f64 = 2.5;

/// One light that is an agent.
#[derive(Debug, Clone)]
pub struct SignalAgent {
    /// Its tlLogic id.
    pub id: String,
    /// Its index among the network's traffic lights.
    pub tl: usize,
    /// Its greens and yellows.
    pub phases: SignalPhases,
    /// Incoming lanes, in link-index order, each once (indices into the env's lane table).
    pub lanes: Vec<u32>,
    /// Outgoing lanes, each once.
    pub out_lanes: Vec<u32>,
    /// Per green: the `(incoming, outgoing)` lane-table pairs of its green links (for
    /// max pressure), each once.
    pub green_moves: Vec<Vec<(u32, u32)>>,
    /// Its state machine.
    pub ctl: Controller,
    last_wait: f64,
}

impl SignalAgent {
    /// Its observation size: `n_green + 1 + 2 × lanes`.
    pub fn obs_dim(&self) -> usize {
        self.phases.count() + 1 + 2 * self.lanes.len()
    }
}

/// Counters of the current episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SignalsStats {
    /// Decisions made (one per light per step).
    pub decisions: u64,
    /// Of those, masked actions (executed as sumo-rl would).
    pub illegal_actions: u64,
    /// Changes of green (yellows shown).
    pub phase_changes: u64,
}

/// Per lane of the lane table, after the last decision interval.
#[derive(Debug, Clone, Copy, Default)]
struct LaneNow {
    vehicles: u32,
    halting: u32,
    len_sum: f64,
    /// Accumulated waiting attributed to the lane (incoming lanes only).
    wait: f64,
    /// Sum of speed / lane speed of its vehicles.
    speed_ratio: f64,
}

/// The signals scenario over pherl's simulator.
#[derive(Debug, Clone)]
pub struct SignalsEnv {
    /// What each episode's simulation is built from (a clone would lose the buffers'
    /// capacities, which `Simulation::new` sizes up front so that steps allocate nothing).
    network: Network,
    demand: Demand,
    sim_config: SimConfig,
    sim: Simulation,
    agents: Vec<SignalAgent>,
    /// The lane table: every incoming and outgoing lane of some agent.
    lane_ids: Vec<LaneId>,
    lane_len: Vec<f64>,
    lane_speed: Vec<f64>,
    lane_in: Vec<bool>,
    now: Vec<LaneNow>,
    timing: Timing,
    reward: SignalReward,
    spec: EnvSpec,
    fixed: bool,
    /// Per vehicle: the lane its waiting is attributed to now (`u32::MAX`: none), the
    /// waiting attributed there, and the sum attributed to other lanes before.
    att_lane: Vec<u32>,
    att_cur: Vec<f64>,
    att_other: Vec<f64>,
    step: u32,
    seed: u64,
    done: bool,
    stats: SignalsStats,
}

impl SignalsEnv {
    /// The env of `cfg` over the network, demand and simulation config the caller read
    /// (from `cfg.net`; `default_seconds`: the episode length when `cfg.num_seconds` is
    /// not given), reset with seed 0. Errors name the config key: a network without
    /// traffic lights (`signals.net`), a `ts_ids` entry that is no tlLogic or a light
    /// without green phase (`signals.ts_ids[i]`, or `signals.net` for every light).
    pub fn new(
        cfg: &SignalsConfig,
        network: Network,
        demand: Demand,
        mut sim_config: SimConfig,
        default_seconds: f64,
    ) -> Result<SignalsEnv, EnvError> {
        cfg.validate()?;
        let progs = network.traffic_lights();
        if progs.is_empty() {
            return Err(EnvError::invalid(
                "signals.net",
                "a network with traffic lights (<tlLogic>)",
                format!("{} without any", cfg.net),
            ));
        }
        // Which lights, and under which key their errors go.
        let chosen: Vec<(usize, String)> = match &cfg.ts_ids {
            Some(ids) => ids
                .iter()
                .enumerate()
                .map(|(i, id)| {
                    progs
                        .iter()
                        .position(|p| &p.name == id)
                        .map(|tl| (tl, format!("signals.ts_ids[{i}]")))
                        .ok_or_else(|| {
                            let mut known: Vec<&str> =
                                progs.iter().map(|p| p.name.as_str()).collect();
                            known.sort_unstable();
                            let more = if known.len() > 8 { ", ..." } else { "" };
                            known.truncate(8);
                            EnvError::invalid(
                                format!("signals.ts_ids[{i}]"),
                                format!(
                                    "the id of a tlLogic of {} ({}{more})",
                                    cfg.net,
                                    known.join(", ")
                                ),
                                format!("'{id}'"),
                            )
                        })
                })
                .collect::<Result<_, _>>()?,
            None => {
                let mut all: Vec<usize> = (0..progs.len()).collect();
                all.sort_by(|&a, &b| progs[a].name.cmp(&progs[b].name));
                all.into_iter()
                    .map(|tl| (tl, "signals.net".to_string()))
                    .collect()
            }
        };
        sim_config.time_to_teleport = cfg.time_to_teleport;
        let timing = cfg.timing(sim_config.step_length)?;
        let num_seconds = cfg.num_seconds.unwrap_or(default_seconds);
        if !(num_seconds.is_finite() && num_seconds > 0.0) {
            return Err(EnvError::invalid(
                "signals.num_seconds",
                "> 0 s",
                num_seconds,
            ));
        }
        let mut lane_ids: Vec<LaneId> = Vec::new();
        let mut lane_in: Vec<bool> = Vec::new();
        let mut table = std::collections::HashMap::new();
        let mut index = |l: LaneId, incoming: bool, lane_ids: &mut Vec<LaneId>| -> u32 {
            let k = *table.entry(l).or_insert_with(|| {
                lane_ids.push(l);
                lane_in.push(false);
                lane_ids.len() as u32 - 1
            });
            lane_in[k as usize] |= incoming;
            k
        };
        let mut agents = Vec::with_capacity(chosen.len());
        for (tl, key) in chosen {
            let prog = &progs[tl];
            let phases = SignalPhases::from_program(prog).ok_or_else(|| EnvError::Invalid {
                key: key.clone(),
                message: format!(
                    "tlLogic '{}' has no green phase (one without 'y' that is not all 'r'/'s'): it cannot be an agent{}",
                    prog.name,
                    if key == "signals.net" {
                        "; list the others in signals.ts_ids"
                    } else {
                        ""
                    }
                ),
            })?;
            let (mut lanes, mut out_lanes) = (Vec::new(), Vec::new());
            let mut green_moves = vec![Vec::new(); phases.count()];
            for &(idx, c) in &prog.links {
                let conn = network.connection(pherl_traffic::ConnectionId(c));
                let i = index(conn.from_lane, true, &mut lane_ids);
                let o = index(conn.to_lane, false, &mut lane_ids);
                if !lanes.contains(&i) {
                    lanes.push(i);
                }
                if !out_lanes.contains(&o) {
                    out_lanes.push(o);
                }
                for (g, links) in phases.green_links.iter().enumerate() {
                    if links[idx as usize].may_pass()
                        && links[idx as usize] != pherl_traffic::LinkState::Stop
                        && !green_moves[g].contains(&(i, o))
                    {
                        green_moves[g].push((i, o));
                    }
                }
            }
            agents.push(SignalAgent {
                id: prog.name.clone(),
                tl,
                phases,
                lanes,
                out_lanes,
                green_moves,
                ctl: Controller::default(),
                last_wait: 0.0,
            });
        }
        let sim = Simulation::new(network.clone(), demand.clone(), sim_config.clone())?;
        let net = sim.network();
        let lane_len = lane_ids.iter().map(|&l| net.lane(l).length).collect();
        let lane_speed = lane_ids.iter().map(|&l| net.lane(l).speed).collect();
        let dim = agents.iter().map(SignalAgent::obs_dim).max().unwrap_or(1);
        let actions = agents.iter().map(|a| a.phases.count()).max().unwrap_or(1);
        let names = obs_names(&agents, dim, net, &lane_ids);
        let steps = (num_seconds / cfg.delta_time)
            .ceil()
            .clamp(1.0, u32::MAX as f64) as u32;
        let spec = EnvSpec {
            observation: BoxSpace {
                low: vec![0.0; dim],
                high: vec![1.0; dim],
                names,
            },
            action_count: actions,
            action_names: (0..actions).map(|g| format!("green_{g}")).collect(),
            neutral_action: 0,
            num_slots: agents.len(),
            max_steps: steps,
        };
        let n = sim.vehicle_count();
        let mut env = SignalsEnv {
            sim,
            network,
            demand,
            sim_config,
            now: vec![LaneNow::default(); lane_ids.len()],
            lane_ids,
            lane_len,
            lane_speed,
            lane_in,
            agents,
            timing,
            reward: cfg.reward,
            spec,
            fixed: false,
            att_lane: vec![u32::MAX; n],
            att_cur: vec![0.0; n],
            att_other: vec![0.0; n],
            step: 0,
            seed: 0,
            done: false,
            stats: SignalsStats::default(),
        };
        let mut out = StepOut::new(&env.spec);
        env.reset(0, &mut out);
        Ok(env)
    }

    /// The simulator of the current episode.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }
    /// The agents, slot by slot.
    pub fn agents(&self) -> &[SignalAgent] {
        &self.agents
    }
    /// The agents' tlLogic ids, slot by slot (sumo-rl's `ts_ids`).
    pub fn agent_ids(&self) -> impl Iterator<Item = &str> {
        self.agents.iter().map(|a| a.id.as_str())
    }
    /// The observation size of slot `s`'s own light (its row is padded to the spec's).
    pub fn agent_obs_dim(&self, s: usize) -> usize {
        self.agents[s].obs_dim()
    }
    /// The green phases of slot `s`'s light (its own action count).
    pub fn agent_action_count(&self, s: usize) -> usize {
        self.agents[s].phases.count()
    }
    /// The timing in simulation steps.
    pub fn timing(&self) -> Timing {
        self.timing
    }
    /// Counters of the current episode.
    pub fn stats(&self) -> &SignalsStats {
        &self.stats
    }
    /// The seed of the current episode.
    pub fn episode_seed(&self) -> u64 {
        self.seed
    }
    /// Whether the network's own programs run (sumo-rl's `fixed_ts`); takes effect at the
    /// next `reset`.
    pub fn set_fixed_time(&mut self, fixed: bool) {
        self.fixed = fixed;
    }
    /// Whether the network's own programs run.
    pub fn fixed_time(&self) -> bool {
        self.fixed
    }
    /// Trip records of every vehicle of the current episode.
    pub fn trip_records(&self) -> impl Iterator<Item = TripRecord> + '_ {
        (0..self.sim.vehicle_count() as u32).filter_map(|i| self.sim.trip(VehicleId(i)))
    }
    /// Max pressure of each green of slot `s` after the last step into `out` (its first
    /// `agent_action_count(s)` entries): the sum over the green's links, each
    /// `(incoming, outgoing)` lane pair once, of the vehicles on the incoming lane minus
    /// those on the outgoing lane (Varaiya's pressure with lane vehicle counts).
    pub fn green_pressures(&self, s: usize, out: &mut [f32]) {
        for (g, moves) in self.agents[s].green_moves.iter().enumerate() {
            out[g] = moves
                .iter()
                .map(|&(i, o)| {
                    self.now[i as usize].vehicles as f32 - self.now[o as usize].vehicles as f32
                })
                .sum();
        }
    }

    /// Whether action `act` is legal for slot `s` now (the mask of the module doc).
    pub fn legal(&self, s: usize, act: usize) -> bool {
        let a = &self.agents[s];
        let (n, green) = (a.phases.count(), a.ctl.green);
        if self.fixed || !a.ctl.min_green_passed(&self.timing) {
            act == green
        } else if a.ctl.max_green_reached(&self.timing) && n > 1 {
            act < n && act != green
        } else {
            act < n
        }
    }

    fn show(&mut self, s: usize, shown: Shown) {
        let a = &self.agents[s];
        // The light and its width come from the network, so this cannot fail.
        let _ = self.sim.set_signal_links(a.tl, a.phases.links(shown));
    }

    /// Fills the lane table from the simulator (and attributes waiting times).
    fn measure(&mut self) {
        for (k, &lane) in self.lane_ids.iter().enumerate() {
            let (vehicles, halting, len_sum) = self.sim.lane_counts(lane);
            let mut now = LaneNow {
                vehicles,
                halting,
                len_sum,
                ..LaneNow::default()
            };
            if self.lane_in[k] && vehicles > 0 {
                let speed = self.lane_speed[k].max(1e-9);
                for v in self.sim.lane_vehicles(lane) {
                    let Some(view) = self.sim.vehicle(v) else {
                        continue;
                    };
                    let w = v.0 as usize;
                    // sumo-rl: vehicles[veh][lane] = acc - sum(other lanes' entries).
                    if self.att_lane[w] != k as u32 {
                        if self.att_lane[w] != u32::MAX {
                            self.att_other[w] += self.att_cur[w];
                        }
                        self.att_lane[w] = k as u32;
                    }
                    self.att_cur[w] = view.waiting_time - self.att_other[w];
                    now.wait += self.att_cur[w];
                    now.speed_ratio += view.speed / speed;
                }
            }
            self.now[k] = now;
        }
    }

    fn write_obs(&self, s: usize, row: &mut [f32]) {
        let a = &self.agents[s];
        row.fill(0.0);
        let n = a.phases.count();
        row[a.ctl.green.min(n - 1)] = 1.0;
        row[n] = f32::from(u8::from(a.ctl.min_green_passed(&self.timing)));
        let m = a.lanes.len();
        for (j, &l) in a.lanes.iter().enumerate() {
            let x = &self.now[l as usize];
            let len = self.lane_len[l as usize].max(1e-9);
            let (density, queue) = if x.vehicles == 0 {
                (0.0, 0.0)
            } else {
                let per = MIN_GAP + x.len_sum / f64::from(x.vehicles);
                (
                    (f64::from(x.vehicles) * per / len).min(1.0),
                    (f64::from(x.halting) * per / len).min(1.0),
                )
            };
            row[n + 1 + j] = density as f32;
            row[n + 1 + m + j] = queue as f32;
        }
    }

    fn reward_of(&mut self, s: usize) -> f32 {
        let a = &self.agents[s];
        let r = match self.reward {
            SignalReward::DiffWaitingTime => {
                let wait: f64 = a
                    .lanes
                    .iter()
                    .map(|&l| self.now[l as usize].wait)
                    .sum::<f64>()
                    / 100.0;
                let r = a.last_wait - wait;
                self.agents[s].last_wait = wait;
                r
            }
            SignalReward::Pressure => {
                let out: u32 = a
                    .out_lanes
                    .iter()
                    .map(|&l| self.now[l as usize].vehicles)
                    .sum();
                let inn: u32 = a.lanes.iter().map(|&l| self.now[l as usize].vehicles).sum();
                f64::from(out) - f64::from(inn)
            }
            SignalReward::Queue => -f64::from(
                a.lanes
                    .iter()
                    .map(|&l| self.now[l as usize].halting)
                    .sum::<u32>(),
            ),
            SignalReward::AverageSpeed => {
                let n: u32 = a.lanes.iter().map(|&l| self.now[l as usize].vehicles).sum();
                if n == 0 {
                    1.0
                } else {
                    a.lanes
                        .iter()
                        .map(|&l| self.now[l as usize].speed_ratio)
                        .sum::<f64>()
                        / f64::from(n)
                }
            }
        };
        r as f32
    }

    /// Fixed time: the program's current green as the agent's (its last one in a yellow).
    fn follow_programs(&mut self) {
        for a in &mut self.agents {
            let Some(k) = self.sim.signal_phase(a.tl) else {
                continue;
            };
            a.ctl.since += self.timing.delta;
            if let Some(g) = a.phases.program_phase.iter().position(|&p| p == k)
                && g != a.ctl.green
            {
                a.ctl.green = g;
                a.ctl.since = 0;
            }
        }
    }

    fn observe(&mut self, out: &mut StepOut, rewards: bool) {
        self.measure();
        let dim = self.spec.observation.dim();
        let an = self.spec.action_count;
        for s in 0..self.agents.len() {
            self.write_obs(s, &mut out.obs[s * dim..(s + 1) * dim]);
            out.reward[s] = if rewards { self.reward_of(s) } else { 0.0 };
            let an_row = s * an;
            for k in 0..an {
                out.action_mask[an_row + k] = self.legal(s, k);
            }
        }
    }
}

/// Observation names: the layout of the first light when every light has it (e.g.
/// `phase_3`, `min_green`, `density_A0B0_1`), else `obs_{i}`.
fn obs_names(agents: &[SignalAgent], dim: usize, net: &Network, lanes: &[LaneId]) -> Vec<String> {
    let same = agents
        .iter()
        .all(|a| a.obs_dim() == dim && a.phases.count() == agents[0].phases.count());
    if !same || agents.is_empty() {
        return (0..dim).map(|i| format!("obs_{i}")).collect();
    }
    let a = &agents[0];
    let lane = |l: u32| {
        let lane = net.lane(lanes[l as usize]);
        match lane.edge {
            Some(e) => format!("{}_{}", net.edge(e).name, lane.index),
            None => format!("lane{l}"),
        }
    };
    let mut v: Vec<String> = (0..a.phases.count())
        .map(|g| format!("phase_{g}"))
        .collect();
    v.push("min_green".into());
    v.extend(a.lanes.iter().map(|&l| format!("density_{}", lane(l))));
    v.extend(a.lanes.iter().map(|&l| format!("queue_{}", lane(l))));
    v
}

impl MultiAgentEnv for SignalsEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        let cfg = SimConfig {
            seed,
            ..self.sim_config.clone()
        };
        // `new` accepted the same network, demand and config (but the seed) when the env
        // was built, so it cannot fail here; if it did, the last episode's simulation
        // would be kept rather than panic.
        if let Ok(sim) = Simulation::new(self.network.clone(), self.demand.clone(), cfg) {
            self.sim = sim;
        }
        self.seed = seed;
        self.step = 0;
        self.done = false;
        self.stats = SignalsStats::default();
        self.att_lane.fill(u32::MAX);
        self.att_cur.fill(0.0);
        self.att_other.fill(0.0);
        for s in 0..self.agents.len() {
            let a = &mut self.agents[s];
            a.ctl = Controller::default();
            a.last_wait = 0.0;
            if !self.fixed {
                // sumo-rl's `_build_phases`: the light starts in its first green.
                self.show(s, Shown::Green(0));
            }
        }
        out.clear();
        out.active[..self.agents.len()].fill(true);
        self.observe(out, false);
    }

    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        if self.done {
            out.episode_done = true;
            return;
        }
        out.terminated.fill(false);
        out.truncated.fill(false);
        if !self.fixed {
            for s in 0..self.agents.len() {
                let n = self.agents[s].phases.count();
                let act = actions.get(s).map_or(usize::MAX, |&x| x as usize);
                let legal = self.legal(s, act);
                self.stats.decisions += 1;
                self.stats.illegal_actions += u64::from(!legal);
                let shown = self.agents[s].ctl.decide(act, n, &self.timing);
                if matches!(shown, Shown::Yellow { .. }) {
                    self.stats.phase_changes += 1;
                }
                self.show(s, shown);
            }
            for _ in 0..self.timing.delta {
                self.sim.step();
                for s in 0..self.agents.len() {
                    if let Some(shown) = self.agents[s].ctl.tick(&self.timing) {
                        self.show(s, shown);
                    }
                }
            }
        } else {
            for _ in 0..self.timing.delta {
                self.sim.step();
            }
            self.follow_programs();
        }
        self.step += 1;
        out.step = self.step;
        self.observe(out, true);
        if self.step >= self.spec.max_steps {
            self.done = true;
            out.episode_done = true;
            for s in 0..self.agents.len() {
                out.active[s] = false;
                out.truncated[s] = true;
            }
            out.action_mask.fill(false);
        }
    }

    fn neutral_always_legal(&self) -> bool {
        false
    }
}
