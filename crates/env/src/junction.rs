//! The junction scenarios: the single intersection (§6.4.2) and grids of intersections
//! (§6.4.3). Unilane legs, straight flows only; agents choose `yield` or `go` for the
//! junction ahead while the simulator's Krauss model drives them.
//!
//! Slots: slot `i` is vehicle `i` of the demand; flows (one per route of the network,
//! in the network's route order) are numbered contiguously, `vehicles_per_flow` each,
//! and the env has `flows × max_agents_per_flow` slots.
//!
//! Masks (§5.4.3, §5.4.4): `go` is always legal (it is the neutral action). `yield` is
//! legal only for a vehicle approaching a junction that can still stop at its stop line
//! with its comfortable deceleration; it is illegal while crossing ("in the middle of
//! crossing an intersection when it decides to yield") and on an exit leg (no junction
//! ahead, §4.2.3: decisions belong to vehicles on incoming legs).
//!
//! Joint illegal actions (§5.4.4, "the vehicles from conflicting flows both yield or
//! assert right of way simultaneously"): two agents are *conflicting* when each is the
//! other's nearest foe (see [`JunctionFlags`]), both
//! approach the junction (not inside) and both had a real choice (yield legal for both).
//! If both choose `go`, or both choose `yield` while no vehicle occupies or is committed
//! to any movement of that junction (an empty junction, i.e. a deadlock), both actions
//! are illegal: both are penalised and neither is executed.
//!
//! Executing `go` commands the simulator's `Go` (take right of way; held only while a
//! conflicting movement is occupied), `yield` commands `Yield` (stop at the stop line,
//! release right of way already granted). Commands persist until the vehicle enters the
//! junction; each step re-commands every approaching agent. An **illegal** action (masked,
//! or one of a clashing pair) is masked as §5.4.3 and §6.4.1 define it: "the prevention of
//! execution of such actions ... executing a neutral action (no-action)". At a junction
//! the thesis's no-action is calling neither of its `yield_way()` / `right_of_way()`
//! helpers (§5.4.4), i.e. SUMO's own right of way; here that is clearing the vehicle's
//! command, so the simulator's built-in rule (`priority`) decides for it this step.
//! (Executing the clash as `go`, as before, carried out the illegal both-`go` unchanged
//! and turned a both-`yield` into a both-`go`.) The neutral *action index* stays `go`:
//! it is what inactive slots send and what an agent without a choice takes.
//!
//! Owns the junction networks and flows, the booleans, foes, masks, joint rules,
//! observations, rewards and junction commands; the slot / event / deposit / field
//! bookkeeping it shares with the highway is `agents::AgentSlots` (crate-private).

use pherl_pheromone::{Field, PerceptionTable};
use pherl_traffic::{
    ConnectionId, Demand, Departure, EdgeId, FoeFilter, JunctionCommand, JunctionControl,
    JunctionId, Network, RightOfWay, SimConfig, Simulation, VehicleId, records::HALTING_SPEED,
};

use crate::agents::{AgentSlots, Event, Slot};
use crate::api::{BoxSpace, EnvSpec, StepOut};
use crate::common::{SEED_SIM, feature_set, sub_seed, vehicle_type};
use crate::config::{
    Control, FeatureKind, GridConfig, IntersectionConfig, JunctionDemandConfig, JunctionParts,
    JunctionRewardConfig, ScenarioConfig,
};
use crate::error::EnvError;
use crate::obs::{
    GO, JunctionFlags, YIELD, junction_action_pheromone, junction_obs, junction_obs_dim,
    junction_reward,
};
use crate::slot_env::{AgentKind, SlotEnv};
use crate::world::World;
use crate::zones::{LegDiffusion, LegZones, ZoneInfo};

/// Features deposited at junctions (§6.4.2): speed, acceleration, waiting time.
pub const JUNCTION_FEATURES: [FeatureKind; 3] = [
    FeatureKind::Speed,
    FeatureKind::Acceleration,
    FeatureKind::WaitingTime,
];

/// A junction scenario as a [`MultiAgentEnv`](crate::MultiAgentEnv), over pherl's simulator by default or over
/// any other [`World`] ([`SlotEnv::with_world`]).
pub type JunctionEnv<W = Simulation> = SlotEnv<Junctions, W>;

/// The junctions' agents (the [`AgentKind`] of [`JunctionEnv`]): the scenario's config,
/// network, routes and legs, the parameters the step reads, and each slot's state.
#[derive(Debug, Clone)]
pub struct Junctions {
    config: ScenarioConfig,
    net: Network,
    /// One route per flow, in flow order.
    routes: Vec<Vec<EdgeId>>,
    zones: LegZones,
    /// Per zone: whether the leg enters a junction.
    enters: Vec<bool>,
    /// Per junction (node index): its connections.
    junction_conns: Vec<Vec<ConnectionId>>,
    perception: PerceptionTable<4>,
    // copied parameters
    step_length: f64,
    foe_range: f64,
    with_ph: bool,
    mad_term: bool,
    beta: f32,
    reward: JunctionRewardConfig,
    demand_cfg: JunctionDemandConfig,
    vehicle: crate::config::VehicleConfig,
    // per slot
    speed: Vec<f32>,
    flags: Vec<JunctionFlags>,
    /// Junction ahead (node index), `u32::MAX` if none or inside.
    ahead: Vec<u32>,
    /// Nearest foe within range (slot), `u32::MAX` if none.
    foe: Vec<u32>,
    chosen: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl JunctionEnv {
    /// The single intersection of `cfg` (validated), reset with seed 0.
    pub fn intersection(cfg: &IntersectionConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let net = Network::intersection(cfg.leg_length, cfg.vehicle.max_speed)?;
        let routes = net.builtin_routes().to_vec();
        Self::build(
            ScenarioConfig::Intersection(cfg.clone()),
            net,
            routes,
            &cfg.parts(),
            cfg.control,
            LegDiffusion::IncomingToOutgoing,
        )
    }

    /// The grid of `cfg` (validated), reset with seed 0.
    pub fn grid(cfg: &GridConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let net = Network::grid(cfg.rows, cfg.cols, cfg.leg_length, cfg.vehicle.max_speed)?;
        let routes = net.builtin_routes().to_vec();
        Self::build(
            ScenarioConfig::Grid(cfg.clone()),
            net,
            routes,
            &cfg.parts(),
            cfg.control,
            LegDiffusion::OthersToIncoming,
        )
    }

    /// A junction scenario on `net` (unilane legs, one flow per route of `routes`) with
    /// the parameters `p` of `config` (validated by the caller), reset with seed 0. The
    /// intersection, the grid and any scenario on other junction networks (`merge`) are
    /// built by it.
    pub(crate) fn build(
        config: ScenarioConfig,
        net: Network,
        routes: Vec<Vec<EdgeId>>,
        p: &JunctionParts,
        control: Control,
        mode: LegDiffusion,
    ) -> Result<Self, EnvError> {
        let zones = LegZones::new(&net);
        let graph = zones.graph(&net, mode)?;
        let perception = PerceptionTable::new(&zones.perception(&graph, p.pheromone.pad)?);
        let field = Field::new(graph, p.pheromone.field_config(), 0)?;
        let feature_kinds = p
            .pheromone
            .features
            .clone()
            .unwrap_or_else(|| JUNCTION_FEATURES.to_vec());
        let features = feature_set(&feature_kinds, p.vehicle, p.pheromone.waiting_time_max)?;
        let with_ph = p.pheromone.in_observation;
        let mut low = Vec::new();
        let mut high = Vec::new();
        let mut names: Vec<String> = Vec::new();
        if with_ph {
            for n in [
                "pheromone_own",
                "pheromone_other_in",
                "pheromone_out_next",
                "pheromone_out_other",
            ] {
                low.push(-1.0);
                high.push(1.0);
                names.push(n.into());
            }
        }
        for n in [
            "at_intersection",
            "decided_to_yield",
            "has_foes",
            "is_stopped",
            "foe_yielded",
        ] {
            low.push(0.0);
            high.push(1.0);
            names.push(n.into());
        }
        debug_assert_eq!(names.len(), junction_obs_dim(with_ph));
        let flows = routes.len();
        let spec = EnvSpec {
            observation: BoxSpace { low, high, names },
            action_count: 2,
            action_names: vec!["yield".into(), "go".into()],
            neutral_action: GO,
            num_slots: flows * p.max_agents_per_flow as usize,
            max_steps: p.max_steps,
        };
        let n = spec.num_slots;
        let nv = flows * p.demand.vehicles_per_flow as usize;
        let mut junction_conns = vec![Vec::new(); net.nodes().len()];
        for j in net.junctions() {
            junction_conns[j.0 as usize] = net.junction_connections(j).to_vec();
        }
        let enters = (0..zones.len() as u32)
            .map(|z| zones.enters_junction(z))
            .collect();
        // The first episode's simulation, built here so that a config it refuses is an
        // error, not the panic of a validated config's reset.
        let sim = Junctions::build_sim(
            &net,
            &routes,
            p.demand,
            p.vehicle,
            p.step_length,
            control,
            0,
        )?;
        let core = AgentSlots::new(
            &spec,
            nv,
            zones.len(),
            field,
            features,
            feature_kinds,
            control,
        );
        let kind = Junctions {
            config,
            routes,
            zones,
            enters,
            junction_conns,
            perception,
            step_length: p.step_length,
            foe_range: p.junction.foe_range,
            with_ph,
            mad_term: p.pheromone.in_reward,
            beta: p.pheromone.beta,
            reward: p.reward.clone(),
            demand_cfg: p.demand.clone(),
            vehicle: p.vehicle.clone(),
            speed: vec![0.0; n],
            flags: vec![JunctionFlags::default(); n],
            ahead: vec![NONE; n],
            foe: vec![NONE; n],
            chosen: vec![GO; n],
            net,
        };
        Ok(SlotEnv::from_parts(spec, core, kind, sim))
    }
}

impl Junctions {
    fn build_sim(
        net: &Network,
        routes: &[Vec<EdgeId>],
        demand: &JunctionDemandConfig,
        vehicle: &crate::config::VehicleConfig,
        step_length: f64,
        control: Control,
        seed: u64,
    ) -> Result<Simulation, EnvError> {
        let mut d = Demand::new();
        d.types[0] = vehicle_type(vehicle);
        for r in routes {
            let route = d.add_route(r.clone());
            d.add_flow(
                Departure {
                    speed: demand.depart_speed,
                    ..Departure::new(0.0, route)
                },
                demand.vehicles_per_flow,
                demand.headway,
            );
        }
        let sc = SimConfig {
            step_length,
            sigma: vehicle.sigma,
            seed: sub_seed(seed, SEED_SIM),
            junction_control: match control {
                Control::Agents => JunctionControl::Commanded {
                    fallback: RightOfWay::Priority,
                },
                Control::Builtin => JunctionControl::Builtin(RightOfWay::Priority),
            },
            ..SimConfig::default()
        };
        Ok(Simulation::new(net.clone(), d, sc)?)
    }

    fn junction_empty<W: World>(&self, sim: &W, j: u32) -> bool {
        self.junction_conns[j as usize]
            .iter()
            .all(|&c| sim.connection_occupancy(c) == 0)
    }

    /// The nearest foe of vehicle `id` within `foe_range`, with its standing junction
    /// command: a vehicle inside a conflicting movement (distance 0), else the first
    /// vehicle approaching one — including one that already holds right of way
    /// ([`FoeFilter::Any`]; the simulator's `JunctionApproach::nearest_foe` skips those).
    fn nearest_foe<W: World>(
        &self,
        sim: &W,
        id: VehicleId,
    ) -> Option<(VehicleId, Option<JunctionCommand>)> {
        let (w, _) = sim.nearest_foe(id, self.foe_range, FoeFilter::Any)?;
        Some((w, sim.junction_approach(w).and_then(|a| a.command)))
    }
}

impl<W: World> JunctionEnv<W> {
    /// The scenario's configuration.
    pub fn config(&self) -> &ScenarioConfig {
        &self.kind.config
    }
    /// The zones (legs): ids, labels, edges, junctions entered / left.
    pub fn zones(&self) -> &[ZoneInfo] {
        self.kind.zones.info()
    }
    /// The booleans of Table 6.8 of a slot after the last step.
    pub fn flags(&self, slot: usize) -> Option<JunctionFlags> {
        self.kind.flags.get(slot).copied()
    }

    /// The junction a slot's vehicle approaches (not inside), if any.
    pub fn junction_ahead(&self, slot: usize) -> Option<JunctionId> {
        self.kind
            .ahead
            .get(slot)
            .and_then(|&j| (j != NONE).then_some(JunctionId(j)))
    }
}

impl AgentKind for Junctions {
    fn episode(&self, control: Control, seed: u64) -> Simulation {
        Self::build_sim(
            &self.net,
            &self.routes,
            &self.demand_cfg,
            &self.vehicle,
            self.step_length,
            control,
            seed,
        )
        .expect("scenario validated at construction")
    }

    fn reset(&mut self) {
        self.ahead.fill(NONE);
        self.foe.fill(NONE);
        self.flags.fill(JunctionFlags::default());
    }

    fn apply_actions<W: World>(&mut self, sim: &mut W, core: &mut AgentSlots, actions: &[u32]) {
        let n = core.n_vehicles;
        for (s, &a) in actions.iter().enumerate().take(n) {
            if let Some(a) = core.checked_action::<2>(s, a, GO) {
                self.chosen[s] = a;
            }
        }
        if core.control == Control::Builtin {
            return;
        }
        // Joint rules of §5.4.4, each conflicting pair once (lower slot first); with an
        // ego, the only agent, there are no pairs.
        for s in 0..n {
            if core.ego.is_some() {
                break;
            }
            let w = self.foe[s];
            if core.slot[s] != Slot::Active || w == NONE || (w as usize) <= s {
                continue;
            }
            let w = w as usize;
            let real_choice =
                |x: usize| self.ahead[x] != NONE && core.allowed::<2>(x, YIELD) && !core.illegal[x];
            if core.slot[w] != Slot::Active
                || self.foe[w] as usize != s
                || !real_choice(s)
                || !real_choice(w)
            {
                continue;
            }
            let (a, b) = (self.chosen[s], self.chosen[w]);
            let clash = (a == GO && b == GO)
                || (a == YIELD && b == YIELD && self.junction_empty(sim, self.ahead[s]));
            if clash {
                for x in [s, w] {
                    core.illegal[x] = true;
                    self.chosen[x] = GO;
                }
                core.stats.illegal_actions += 2;
                core.stats.joint_illegal_actions += 2;
            }
        }
        for s in 0..n {
            if core.slot[s] != Slot::Active || self.ahead[s] == NONE || !core.drives(s) {
                continue;
            }
            if core.illegal[s] {
                // Masked: no action, the built-in right of way decides (module doc).
                sim.clear_junction_command(VehicleId(s as u32));
                continue;
            }
            let cmd = if self.chosen[s] == YIELD {
                JunctionCommand::Yield
            } else {
                JunctionCommand::Go
            };
            // Legal by the mask; a refusal (cannot happen on an unchanged state) keeps the
            // previous command.
            let _ = sim.command_junction(VehicleId(s as u32), cmd);
        }
    }

    fn observe<W: World>(
        &mut self,
        sim: &W,
        core: &mut AgentSlots,
        spec: &EnvSpec,
        update_field: bool,
        out: &mut StepOut,
    ) {
        let speed = &mut self.speed;
        let truncating = core.read_sim(sim, update_field, out, |s, v| {
            speed[s] = v.speed as f32;
            v.edge.0
        });
        let d = spec.observation.dim();
        let commanded = core.control == Control::Agents;
        self.perception.load(core.field.values());
        for s in 0..core.n_vehicles {
            let Some(ev) = core.report(s, truncating) else {
                continue;
            };
            let z = core.zone[s];
            let p = self.perception.read(z);
            let running = ev != Event::Arrived;
            let mut f = JunctionFlags::default();
            self.ahead[s] = NONE;
            self.foe[s] = NONE;
            let mut can_yield = false;
            if running {
                let id = VehicleId(s as u32);
                f.is_stopped = f64::from(self.speed[s]) < HALTING_SPEED;
                if let Some(a) = sim.junction_approach(id) {
                    f.at_intersection = a.inside;
                    f.decided_to_yield = !a.inside && a.command == Some(JunctionCommand::Yield);
                    if let Some((w, cmd)) = self.nearest_foe(sim, id) {
                        f.has_foes = true;
                        f.foe_yielded = cmd == Some(JunctionCommand::Yield);
                        self.foe[s] = w.0;
                    }
                    if !a.inside {
                        self.ahead[s] = a.junction.0;
                        can_yield = if commanded {
                            sim.can_command_junction(id, JunctionCommand::Yield)
                        } else {
                            true
                        };
                    }
                }
            }
            self.flags[s] = f;
            junction_obs(&p, f, self.with_ph, &mut out.obs[s * d..(s + 1) * d]);
            if ev != Event::Inserted {
                out.reward[s] = junction_reward(
                    &p,
                    self.beta,
                    self.mad_term,
                    !running,
                    self.speed[s],
                    core.illegal[s],
                    &self.reward,
                );
            }
            if !core.settle(s, ev, truncating, out) {
                continue;
            }
            let m = [can_yield, true]; // [yield, go]
            core.set_mask(s, &m, out);
            out.action_pheromone[s * 2..s * 2 + 2]
                .copy_from_slice(&junction_action_pheromone(&p, self.enters[z as usize]));
        }
    }
}
