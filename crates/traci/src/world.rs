//! SUMO as a [`World`] of pherl's env: [`SumoWorld`] runs the episode the env hands it
//! in SUMO over TraCI and mirrors every vehicle's state into pherl's [`VehicleView`]s
//! each step, so that the env's observation, mask, reward and pheromone-field code runs
//! unchanged on SUMO's states; [`sumo_env`] puts a scenario over it.
//!
//! # One step
//!
//! [`World::begin`] exports the episode (`pherl_sumo::export`: network, demand with its
//! exact departure schedule, blockages as lane closures), builds the net with
//! `netconvert` and starts SUMO on a free loopback port ([`Sumo::start`]). Each
//! [`World::advance`] sends the commands of the step, one `simulationStep`, and reads the
//! departed and arrived lists and every running vehicle's subscribed state (lane,
//! lane position, speed, edge): one round trip per step, plus one per departure (its
//! subscription) and one per command.
//!
//! # Mirrored states, by pherl's definitions
//!
//! - id: SUMO's vehicle id is pherl's vehicle index (the export's);
//! - lane and position: SUMO's edge pieces (an edge split at a blockage, see
//!   [`pherl_sumo::export::Layout`]) map back to pherl's edge, the position adding the
//!   piece's start; on the 0.01 m link between two pieces the vehicle keeps its edge and
//!   lane, at the piece's end;
//! - acceleration: the speed difference over the step (SUMO's own definition);
//! - waiting time, stops: time and transitions below 0.1 m/s (SUMO's halting speed);
//! - depart: the start of the step whose departed list holds the vehicle; arrival: the
//!   end of the step whose arrived list holds it (pherl's convention, so travel times
//!   compare);
//! - lane changes: a new lane index on the same pherl edge (crossing a piece is not one);
//! - time loss and emergency brakes as pherl counts them (`v < v_max`, a deceleration
//!   beyond the type's `decel`).
//!
//! # Commands
//!
//! Under `control: builtin` (the episode's lane-change model `Builtin`) no command is
//! sent: SUMO's own LC2013 model drives. Under agent control every vehicle gets
//! `setLaneChangeMode 512` when it departs (no change of its own; a commanded change
//! respects the gaps of others), and a legal `left` / `right` is sent as `changeLane` to
//! the neighbouring lane index for one step. The mask is pherl's rule on SUMO's state:
//! the target lane exists, no active blockage beside the vehicle, and the Krauss secure
//! gap `v_f·τ + (v_f² − v_l²)/(2b)` holds to the new leader and from the new follower
//! (pherl's own simulator also checks the speeds of the coming step; this check sees
//! only the mirrored state). A change SUMO still refuses is not executed (as a refused
//! change in pherl).
//!
//! # Junctions
//!
//! A vehicle on an internal lane of one of pherl's junctions (SUMO's `:node_…` edges) is
//! `in_junction`, on the internal lane of its movement, with the edge it came from; the
//! movement (pherl's connection) is the one from its edge to the next edge of its route.
//! [`World::junction_approach`] gives the junction, movement, distance to the stop line
//! and whether it is inside; [`World::nearest_foe`] is pherl's rule on the mirrored
//! states: over the movement's foes (pherl's foe lists), a vehicle inside a foe movement
//! (distance 0), else the first vehicle on the foe's incoming lane heading for it. SUMO's
//! right-of-way grants are not mirrored: the approach's `has_right_of_way` is "inside",
//! its `nearest_foe` is left empty (the env asks `nearest_foe` itself), and the filter
//! `NotGranted` counts as `Any`.
//!
//! # Scope
//!
//! The highway under every `control` and policy; the intersection and grid under
//! `control: builtin` (SUMO's own right of way; observations, rewards and the field
//! computed from its states). `yield` / `go` are not sent over TraCI yet: [`sumo_env`]
//! refuses agent control at junctions with that reason.
//!
//! # Failures
//!
//! SUMO missing, failing to start, dying or timing out: [`World::failure`] says why (SUMO
//! missing: how to install it), the env ends the episode, and the caller reports it as an
//! error. SUMO never outlives the world (it is killed when the world is dropped, and on
//! pherl's death, see [`crate::process`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use pherl_env::{Control, ScenarioConfig, ScenarioEnv, World, make_env};
use pherl_sumo::Episode;
use pherl_sumo::export::{Layout, build_net, export};
use pherl_traffic::records::HALTING_SPEED;
use pherl_traffic::{
    Blockage, ConnectionId, EdgeId, FoeFilter, JunctionApproach, JunctionCommand, JunctionRefused,
    LaneChange, LaneChangeModel, LaneChangeRefused, LaneId, Network, Simulation, TripRecord,
    VehicleId, VehicleStatus, VehicleView,
};

use crate::client::VehicleState;
use crate::error::{Result, TraciError};
use crate::process::{Sumo, SumoOptions};
use crate::wire::{Value, id};

/// SUMO's lane-change mode under agent control: no change of its own, commanded changes
/// respect the speed and brake gaps of others.
pub const AGENT_LANE_CHANGE_MODE: i32 = 512;

/// How a [`SumoWorld`] runs SUMO.
#[derive(Clone, Debug, Default)]
pub struct WorldOptions {
    /// `sumo` (a file or a folder; `None`: `PATH`, then `$SUMO_HOME/bin`).
    pub sumo: Option<PathBuf>,
    /// `netconvert` (`None`: beside `sumo`, else found likewise).
    pub netconvert: Option<PathBuf>,
    /// Where each episode's export goes (a fresh folder under it per episode, removed
    /// when the episode ends unless `keep`); `None`: the system's temporary folder.
    pub dir: Option<PathBuf>,
    /// Keep the exported files and SUMO's outputs of each episode.
    pub keep: bool,
    /// The episode's step limit (the exported config's end time; the env truncates).
    pub max_steps: u64,
}

/// One vehicle as mirrored.
#[derive(Clone, Debug)]
struct Mirror {
    view: VehicleView,
    halting: bool,
    /// The movement of the junction ahead (or the one it crosses), if any.
    conn: Option<ConnectionId>,
}

/// SUMO over TraCI as the world of a pherl env (see the module doc).
#[derive(Debug)]
pub struct SumoWorld {
    opts: WorldOptions,
    /// The episode as pherl built it (at time 0; never stepped): network, demand,
    /// blockages, step length.
    episode: Option<Simulation>,
    sumo: Option<Sumo>,
    dir: Option<PathBuf>,
    failure: Option<String>,
    steps: u64,
    dt: f64,
    /// SUMO edge id → (pherl edge, start of the piece on it).
    pieces: HashMap<String, (EdgeId, f64)>,
    /// Ids as strings, by vehicle index.
    names: Vec<String>,
    /// Each vehicle's route (pherl edges).
    routes: Vec<Vec<EdgeId>>,
    /// (from edge, to edge) → the connection between them.
    movements: HashMap<(u32, u32), ConnectionId>,
    status: Vec<VehicleStatus>,
    mirror: Vec<Option<Mirror>>,
    trips: Vec<TripRecord>,
    /// Per pherl lane: running vehicles on it.
    on_lane: Vec<Vec<u32>>,
    arrived: usize,
    commanded: bool,
    /// (vehicle, lane index) changes to send before the next step.
    pending: Vec<(u32, u8)>,
    /// The changes sent in the last step, to see which SUMO executed.
    sent: Vec<(u32, u8)>,
    /// Commanded changes sent and executed by SUMO in the episode.
    changes: (u64, u64),
    vehicle_steps: u64,
}

static EPISODES: AtomicU64 = AtomicU64::new(0);

impl SumoWorld {
    /// A world that has not begun an episode (the env's `reset` begins one).
    pub fn new(opts: WorldOptions) -> SumoWorld {
        SumoWorld {
            opts,
            episode: None,
            sumo: None,
            dir: None,
            failure: Some("no episode begun (reset the env first)".into()),
            steps: 0,
            dt: 1.0,
            pieces: HashMap::new(),
            names: Vec::new(),
            routes: Vec::new(),
            movements: HashMap::new(),
            status: Vec::new(),
            mirror: Vec::new(),
            trips: Vec::new(),
            on_lane: Vec::new(),
            arrived: 0,
            commanded: false,
            pending: Vec::new(),
            sent: Vec::new(),
            changes: (0, 0),
            vehicle_steps: 0,
        }
    }

    /// SUMO's version string, while an episode runs.
    pub fn sumo_version(&self) -> Option<&str> {
        self.sumo.as_ref().map(|s| s.version())
    }

    /// The process id of the current episode's SUMO, while it runs.
    pub fn sumo_pid(&self) -> Option<u32> {
        self.sumo.as_ref().map(|s| s.pid())
    }

    /// Commanded lane changes of the current episode: sent over TraCI, and executed by
    /// SUMO in the step they were sent for (the rest SUMO's own gap check refused).
    pub fn commanded_lane_changes(&self) -> (u64, u64) {
        self.changes
    }

    /// Vehicle-steps mirrored in the current episode.
    pub fn vehicle_steps(&self) -> u64 {
        self.vehicle_steps
    }

    /// The folder of the current episode's export (removed at its end unless `keep`).
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    fn ep(&self) -> &Simulation {
        self.episode
            .as_ref()
            .expect("queried only after `begin` (the env resets first)")
    }

    /// Closes SUMO and removes the episode's folder (unless kept).
    fn end_episode(&mut self) {
        if let Some(s) = self.sumo.take() {
            let _ = s.close();
        }
        if let Some(d) = self.dir.take()
            && !self.opts.keep
        {
            let _ = std::fs::remove_dir_all(d);
        }
    }

    fn start(&mut self, ep: &Simulation) -> Result<()> {
        let root = self.opts.dir.clone().unwrap_or_else(std::env::temp_dir);
        let n = EPISODES.fetch_add(1, Ordering::Relaxed);
        let dir = root.join(format!("pherl-sumo-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| TraciError::Start {
            command: "export".into(),
            detail: format!("{}: {e}", dir.display()),
        })?;
        self.dir = Some(dir.clone());
        let episode = Episode {
            name: "episode".into(),
            seed: ep.config().seed,
            network: ep.network().clone(),
            demand: ep.demand().clone(),
            config: ep.config().clone(),
            max_steps: self.opts.max_steps.max(1),
        };
        let sumo_err = |e: pherl_sumo::SumoError| match e {
            pherl_sumo::SumoError::ToolMissing { .. } => TraciError::SumoMissing(e.to_string()),
            e => TraciError::Start {
                command: "export".into(),
                detail: e.to_string(),
            },
        };
        let files = export(&episode, &dir, &episode.name).map_err(sumo_err)?;
        let netconvert = match &self.opts.netconvert {
            Some(n) => pherl_sumo::tools::find("netconvert", Some(n)),
            None => pherl_sumo::tools::find_netconvert(self.opts.sumo.as_deref()),
        }
        .map_err(sumo_err)?;
        build_net(&files, &netconvert).map_err(sumo_err)?;
        let layout = Layout::of(&episode);
        self.pieces.clear();
        for (e, ps) in layout.pieces.iter().enumerate() {
            for p in ps {
                self.pieces
                    .insert(p.name.clone(), (EdgeId(e as u32), p.start));
            }
        }
        let mut so = SumoOptions::new(files.path("sumocfg"));
        so.sumo = self.opts.sumo.clone();
        so.seed = episode.config.seed;
        let mut sumo = Sumo::start(&so)?;
        sumo.subscribe_departed_arrived()?;
        self.sumo = Some(sumo);
        Ok(())
    }

    fn fail(&mut self, e: TraciError) {
        if self.failure.is_none() {
            self.failure = Some(e.to_string());
        }
        self.end_episode();
    }

    /// The mirrored view of SUMO state `st` of vehicle `v` (`prev`: its last view).
    fn view_of(&self, v: u32, st: &VehicleState, prev: Option<&Mirror>) -> VehicleView {
        let ep = self.ep();
        let net = ep.network();
        let mut inside = None;
        let (edge, pos, idx) = match self.pieces.get(&st.road_id) {
            Some(&(e, start)) => (e, start + st.lane_position, st.lane_index.max(0) as u32),
            // Inside a junction of pherl's network: on the internal lane of its movement.
            None if prev.is_some_and(|p| p.conn.is_some() && !self.piece_link(&st.road_id)) => {
                let p = prev.expect("checked");
                inside = p.conn;
                (p.view.edge, st.lane_position, 0)
            }
            // On the link between two pieces of an edge: where it was.
            None => match prev {
                Some(p) => (p.view.edge, p.view.position, p.view.lane_index),
                None => (EdgeId(0), st.lane_position, st.lane_index.max(0) as u32),
            },
        };
        let lane = match inside {
            Some(c) => net.connection(c).via,
            None => net.lane_id(edge, idx).unwrap_or(LaneId(0)),
        };
        let prev = prev.map(|p| &p.view);
        let acceleration = match prev {
            Some(p) => (st.speed - p.speed) / self.dt,
            None => 0.0,
        };
        let halting = st.speed < HALTING_SPEED;
        let (wait, cur) = match prev {
            Some(p) => (p.waiting_time, p.current_waiting_time),
            None => (0.0, 0.0),
        };
        let route_index = prev.map_or(0, |p| {
            if p.edge == edge {
                p.route_index
            } else {
                p.route_index + 1
            }
        });
        VehicleView {
            id: VehicleId(v),
            lane,
            edge,
            lane_index: idx,
            in_junction: inside.is_some(),
            position: pos,
            speed: st.speed,
            acceleration,
            waiting_time: wait + if halting { self.dt } else { 0.0 },
            current_waiting_time: if halting { cur + self.dt } else { 0.0 },
            route_index,
        }
    }

    fn record(&mut self, v: u32, view: VehicleView, prev: Option<&Mirror>) {
        let i = v as usize;
        let ep = self.episode.as_ref().expect("running");
        let ty = &ep.demand().types[0];
        let halting = view.speed < HALTING_SPEED;
        let t = &mut self.trips[i];
        if halting && prev.is_none_or(|p| !p.halting) {
            t.stops += 1;
        }
        if let Some(p) = prev {
            if p.view.edge == view.edge && p.view.lane_index != view.lane_index {
                t.lane_changes += 1;
            }
            if (p.view.speed - view.speed) / self.dt > ty.decel + 1e-9 {
                t.emergency_brakes += 1;
            }
        }
        let vmax = ty.max_speed.min(ep.network().edge(view.edge).speed);
        if vmax > 0.0 {
            t.time_loss += self.dt * (vmax - view.speed).max(0.0) / vmax;
        }
        t.waiting_time = view.waiting_time;
        let conn = if view.in_junction {
            prev.and_then(|p| p.conn)
        } else {
            let route = &self.routes[i];
            route
                .get(view.route_index as usize + 1)
                .and_then(|next| self.movements.get(&(view.edge.0, next.0)).copied())
        };
        self.mirror[i] = Some(Mirror {
            view,
            halting,
            conn,
        });
    }

    /// Whether SUMO edge `road` is the link between two pieces of one pherl edge (an
    /// internal edge `:edge#k_…` of a node the export put at a blockage).
    fn piece_link(&self, road: &str) -> bool {
        road.strip_prefix(':')
            .and_then(|r| r.rsplit_once('_'))
            .is_some_and(|(node, _)| self.pieces.contains_key(node))
    }

    fn step_sumo(&mut self) -> Result<()> {
        let Some(sumo) = self.sumo.as_mut() else {
            return Err(TraciError::Closed {
                command: "simulationStep".into(),
                detail: String::new(),
            });
        };
        self.sent.clear();
        for (v, lane) in self.pending.drain(..) {
            sumo.change_lane(&self.names[v as usize], lane, self.dt)?;
            self.sent.push((v, lane));
        }
        self.changes.0 += self.sent.len() as u64;
        let subs = sumo.simulation_step(0.0)?;
        self.steps += 1;
        let now = self.steps as f64 * self.dt;
        let mut departed = Vec::new();
        let mut states: Vec<(u32, VehicleState)> = Vec::with_capacity(subs.len());
        for s in &subs {
            if s.response == id::CMD_SUBSCRIBE_SIM_VARIABLE + id::RESPONSE_OFFSET {
                departed = strings(s.get(id::VAR_DEPARTED_VEHICLES_IDS), "departed")?;
                for name in strings(s.get(id::VAR_ARRIVED_VEHICLES_IDS), "arrived")? {
                    let Some(v) = self.index(&name) else { continue };
                    if self.status[v as usize] == VehicleStatus::Running {
                        self.status[v as usize] = VehicleStatus::Arrived;
                        self.trips[v as usize].arrival = Some(now);
                        self.mirror[v as usize] = None;
                        self.arrived += 1;
                    }
                }
                continue;
            }
            let Some(v) = self.index(&s.object) else {
                continue;
            };
            if self.status[v as usize] == VehicleStatus::Running {
                states.push((v, VehicleState::from_subscription(s)?));
            }
        }
        for (v, st) in states {
            let prev = self.mirror[v as usize].take();
            let view = self.view_of(v, &st, prev.as_ref());
            self.record(v, view, prev.as_ref());
            self.vehicle_steps += 1;
        }
        for name in departed {
            let Some(v) = self.index(&name) else {
                continue;
            };
            let sumo = self.sumo.as_mut().expect("checked above");
            let st = sumo.subscribe_vehicle_state(&name, 0.0)?;
            if self.commanded {
                sumo.set_lane_change_mode(&name, AGENT_LANE_CHANGE_MODE)?;
            }
            self.status[v as usize] = VehicleStatus::Running;
            self.trips[v as usize].depart = Some(now - self.dt);
            let view = self.view_of(v, &st, None);
            self.record(v, view, None);
            self.vehicle_steps += 1;
        }
        for &(v, lane) in &self.sent {
            if self.mirror[v as usize]
                .as_ref()
                .is_none_or(|m| m.view.lane_index == u32::from(lane))
            {
                self.changes.1 += 1;
            }
        }
        for q in &mut self.on_lane {
            q.clear();
        }
        for (v, m) in self.mirror.iter().enumerate() {
            if let Some(m) = m {
                self.on_lane[m.view.lane.0 as usize].push(v as u32);
            }
        }
        Ok(())
    }

    fn index(&self, name: &str) -> Option<u32> {
        let v: u32 = name.parse().ok()?;
        ((v as usize) < self.status.len()).then_some(v)
    }

    /// The lane index a change in `dir` leads to, if the lane exists and the vehicle runs.
    fn target(&self, id: VehicleId, dir: LaneChange) -> Result<(u32, u32), LaneChangeRefused> {
        let m = self
            .mirror
            .get(id.0 as usize)
            .and_then(Option::as_ref)
            .ok_or(LaneChangeRefused::NotRunning)?;
        let lanes = self.ep().network().lane_count(m.view.edge);
        let idx = match dir {
            LaneChange::Stay => m.view.lane_index,
            LaneChange::Left => m.view.lane_index + 1,
            LaneChange::Right => m
                .view
                .lane_index
                .checked_sub(1)
                .ok_or(LaneChangeRefused::NoSuchLane)?,
        };
        if idx >= lanes {
            return Err(LaneChangeRefused::NoSuchLane);
        }
        Ok((m.view.lane_index, idx))
    }

    /// The safety check of the mask (module doc): blockage beside, secure gaps.
    fn check_change(&self, id: VehicleId, dir: LaneChange) -> Result<u32, LaneChangeRefused> {
        let (_, idx) = self.target(id, dir)?;
        if dir == LaneChange::Stay {
            return Ok(idx);
        }
        let ep = self.ep();
        let me = &self.mirror[id.0 as usize]
            .as_ref()
            .expect("target checked")
            .view;
        let ty = &ep.demand().types[0];
        let tl = ep
            .network()
            .lane_id(me.edge, idx)
            .ok_or(LaneChangeRefused::NoSuchLane)?;
        let (p, back) = (me.position, me.position - ty.length);
        let t = self.time();
        if ep
            .blockages()
            .iter()
            .any(|b| b.lane == tl && b.active_at(t) && b.start < p + ty.min_gap && b.end() > back)
        {
            return Err(LaneChangeRefused::Blocked);
        }
        let secure =
            |vf: f64, vl: f64| (vf * ty.tau + (vf * vf - vl * vl) / (2.0 * ty.decel)).max(0.0);
        let (mut leader, mut follower): (Option<&VehicleView>, Option<&VehicleView>) = (None, None);
        for &w in &self.on_lane[tl.0 as usize] {
            let o = &self.mirror[w as usize].as_ref().expect("on a lane").view;
            if o.position >= p {
                if leader.is_none_or(|l| o.position < l.position) {
                    leader = Some(o);
                }
            } else if follower.is_none_or(|f| o.position > f.position) {
                follower = Some(o);
            }
        }
        if let Some(l) = leader {
            let gap = l.position - ty.length - p - ty.min_gap;
            if gap < secure(me.speed, l.speed) {
                return Err(LaneChangeRefused::UnsafeLeader);
            }
        }
        if let Some(f) = follower {
            let gap = back - f.position - ty.min_gap;
            if gap < secure(f.speed, me.speed) {
                return Err(LaneChangeRefused::UnsafeFollower);
            }
        }
        Ok(idx)
    }
}

impl Drop for SumoWorld {
    fn drop(&mut self) {
        self.end_episode();
    }
}

fn strings(v: Option<&Value>, what: &str) -> Result<Vec<String>> {
    match v {
        Some(Value::StrList(l)) => Ok(l.clone()),
        other => Err(TraciError::Protocol {
            command: "simulationStep".into(),
            detail: format!("{what}: {other:?} instead of a string list"),
        }),
    }
}

impl World for SumoWorld {
    fn begin(&mut self, episode: Simulation) {
        self.end_episode();
        let n = episode.vehicle_count();
        self.dt = episode.step_length();
        self.steps = 0;
        self.arrived = 0;
        self.vehicle_steps = 0;
        self.failure = None;
        self.pending.clear();
        self.sent.clear();
        self.changes = (0, 0);
        self.commanded = episode.config().lane_change_model == LaneChangeModel::Commanded;
        self.names = (0..n).map(|i| i.to_string()).collect();
        let d = episode.demand();
        self.routes = d
            .departures
            .iter()
            .map(|dep| d.routes[dep.route.0 as usize].clone())
            .collect();
        let net = episode.network();
        self.movements = net
            .connections()
            .iter()
            .enumerate()
            .filter_map(|(c, cn)| {
                let from = net.lane(cn.from_lane).edge?;
                let to = net.lane(cn.to_lane).edge?;
                Some(((from.0, to.0), ConnectionId(c as u32)))
            })
            .collect();
        self.status = vec![VehicleStatus::Pending; n];
        self.mirror = vec![None; n];
        self.trips = (0..n as u32)
            .map(|i| {
                let mut t = episode.trip(VehicleId(i)).expect("vehicle of the demand");
                t.depart = None;
                t.arrival = None;
                t
            })
            .collect();
        self.on_lane = vec![Vec::new(); episode.network().lane_count_total()];
        let r = self.start(&episode);
        self.episode = Some(episode);
        if let Err(e) = r {
            self.fail(e);
        }
    }

    fn advance(&mut self) {
        if self.failure.is_some() {
            return;
        }
        if let Err(e) = self.step_sumo() {
            self.fail(e);
        } else if self.arrived == self.status.len() {
            self.end_episode();
        }
    }

    fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    fn status(&self, id: VehicleId) -> Option<VehicleStatus> {
        self.status.get(id.0 as usize).copied()
    }

    fn vehicle(&self, id: VehicleId) -> Option<VehicleView> {
        self.mirror
            .get(id.0 as usize)
            .and_then(Option::as_ref)
            .map(|m| m.view)
    }

    fn has_arrived(&self, id: VehicleId) -> bool {
        self.status(id) == Some(VehicleStatus::Arrived)
    }

    fn all_arrived(&self) -> bool {
        self.arrived == self.status.len()
    }

    fn vehicle_count(&self) -> usize {
        self.status.len()
    }

    fn trip(&self, id: VehicleId) -> Option<TripRecord> {
        self.trips.get(id.0 as usize).cloned()
    }

    fn network(&self) -> &Network {
        self.ep().network()
    }

    fn blockages(&self) -> &[Blockage] {
        self.ep().blockages()
    }

    fn time(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    fn step_length(&self) -> f64 {
        self.dt
    }

    fn can_change_lane(&self, id: VehicleId, dir: LaneChange) -> bool {
        self.check_change(id, dir).is_ok()
    }

    fn command_lane_change(
        &mut self,
        id: VehicleId,
        dir: LaneChange,
    ) -> Result<(), LaneChangeRefused> {
        if !self.commanded {
            return Err(LaneChangeRefused::NotCommanded);
        }
        let idx = self.check_change(id, dir)?;
        if dir != LaneChange::Stay {
            let idx = u8::try_from(idx).map_err(|_| LaneChangeRefused::NoSuchLane)?;
            self.pending.push((id.0, idx));
        }
        Ok(())
    }

    fn junction_approach(&self, id: VehicleId) -> Option<JunctionApproach> {
        let m = self.mirror.get(id.0 as usize)?.as_ref()?;
        let c = m.conn?;
        let net = self.ep().network();
        let cn = net.connection(c);
        let inside = m.view.in_junction;
        let distance = if inside {
            0.0
        } else {
            (net.lane(m.view.lane).length - m.view.position).max(0.0)
        };
        // Right of way and the approach's own foe are not mirrored (module doc): the env
        // reads `nearest_foe`.
        Some(JunctionApproach {
            junction: cn.junction,
            incoming_edge: m.view.edge,
            connection: c,
            distance,
            inside,
            has_right_of_way: inside,
            command: None,
            nearest_foe: None,
            foe_command: None,
        })
    }

    fn nearest_foe(
        &self,
        id: VehicleId,
        range: f64,
        _filter: FoeFilter,
    ) -> Option<(VehicleId, f64)> {
        let c = self.mirror.get(id.0 as usize)?.as_ref()?.conn?;
        let net = self.ep().network();
        let mut nearest: Option<(VehicleId, f64)> = None;
        for f in net.foes(c) {
            let fc = net.connection(f);
            let inside = self.on_lane[fc.via.0 as usize].first().map(|&w| (w, 0.0));
            let cand = inside.or_else(|| {
                let len = net.lane(fc.from_lane).length;
                self.on_lane[fc.from_lane.0 as usize]
                    .iter()
                    .filter_map(|&w| {
                        let m = self.mirror[w as usize].as_ref()?;
                        (m.conn == Some(f)).then_some((w, len - m.view.position))
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
            });
            if let Some((w, d)) = cand
                && d <= range
                && nearest.is_none_or(|(_, nd)| d < nd)
            {
                nearest = Some((VehicleId(w), d));
            }
        }
        nearest
    }

    // Junction commands are not sent over TraCI yet: `sumo_env` refuses agent control at
    // junctions, so these are never reached from the env.
    fn can_command_junction(&self, _id: VehicleId, _cmd: JunctionCommand) -> bool {
        false
    }

    fn command_junction(
        &mut self,
        _id: VehicleId,
        _cmd: JunctionCommand,
    ) -> Result<(), JunctionRefused> {
        Err(JunctionRefused::NotCommanded)
    }

    fn clear_junction_command(&mut self, _id: VehicleId) {}

    fn connection_occupancy(&self, c: ConnectionId) -> u32 {
        let via = self.ep().network().connection(c).via;
        self.on_lane[via.0 as usize].len() as u32
    }
}

/// Scenario `cfg` over SUMO ([`SumoWorld`] with `opts`, its step limit the scenario's),
/// not yet reset. Agent control at junctions is refused with an error that says so
/// (module doc).
pub fn sumo_env(cfg: &ScenarioConfig, opts: &WorldOptions) -> Result<ScenarioEnv<SumoWorld>> {
    let env = make_env(cfg).map_err(|e| TraciError::Start {
        command: "scenario".into(),
        detail: e.to_string(),
    })?;
    if !matches!(env, ScenarioEnv::Highway(_)) && cfg.control() == Control::Agents {
        return Err(TraciError::Start {
            command: "scenario".into(),
            detail: format!(
                "the SUMO backend runs agents on the highway only for now; at `{}`'s junctions \
                 only `control: builtin` (--policy builtin): yield / go are not sent over TraCI yet",
                cfg.kind()
            ),
        });
    }
    let mut opts = opts.clone();
    opts.max_steps = u64::from(pherl_env::MultiAgentEnv::spec(&env).max_steps);
    Ok(env.with_world(SumoWorld::new(opts)))
}
