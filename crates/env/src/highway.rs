//! The highway scenario (§6.4.1): a straight multilane road, vehicles inserted at its
//! start, one random blockage per episode (Table 6.4); agents choose `stay`, `left` or
//! `right` while the simulator's Krauss model drives them longitudinally.
//!
//! Slots: slot `i` is vehicle `i` of the demand (`max_agents` slots; vehicle `i`
//! departs on lane `i mod lanes` at `(i div lanes) · headway`). Masks (§5.4.3): `stay`
//! is always legal; `left` is illegal on the leftmost lane and `right` on the rightmost
//! (lane 0) — lane changes into a wall — and, by default (`mask_unsafe_lane_changes`),
//! changes the simulator's safety check refuses (no gap, blockage beside), as §5.4.3
//! masks every action the simulator cannot execute. An illegal action is executed as
//! `stay` and penalised by `reward.illegal_penalty` (eq. 6.6's −0.1). With
//! `mask_unsafe_lane_changes: false` an unsafe change is silently not executed instead
//! (collision avoidance left to the rule-based safety layer of §4.5).
//!
//! Blockages (Table 6.4, read as documented on [`BlockageConfig`]):
//! per blockage, from the episode's seed, in this order: lane `U{0..lanes}`, size
//! `U[length_min, length_max)`, location `U[position_min, position_max)`, start time
//! `U[start_time_min, start_time_max)`, duration `U[duration_min, duration_max or
//! T_end − start)`. With the default `anchor: end` the blockage spans
//! `[location − size, location]` (clipped at 0).
//!
//! Owns the highway's network, demand, blockages, zones of a lane position, masks,
//! observations, rewards and lane-change commands; the slot / event / deposit / field
//! bookkeeping it shares with the junctions is `agents::AgentSlots` (crate-private).

use pherl_pheromone::{Field, PerceptionTable};
use pherl_traffic::{
    Blockage, Demand, Departure, LaneChange, LaneChangeModel, Network, SimConfig, Simulation,
    VehicleId,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::agents::{AgentSlots, Event, agent_slot_accessors};
use crate::api::{BoxSpace, EnvSpec, MultiAgentEnv, StepOut};
use crate::common::{SEED_BLOCKAGE, SEED_LANES, SEED_SIM, feature_set, sub_seed, vehicle_type};
use crate::config::{
    BlockageAnchor, BlockageConfig, Control, DepartLanes, FeatureKind, HighwayConfig,
};
use crate::error::EnvError;
use crate::obs::{
    LEFT, RIGHT, STAY, highway_action_pheromone, highway_obs, highway_obs_dim, highway_reward,
};
use crate::world::World;
use crate::zones::{HighwayZones, ZoneInfo};

/// Features deposited on the highway (§6.4.1): speed and acceleration.
pub const HIGHWAY_FEATURES: [FeatureKind; 2] = [FeatureKind::Speed, FeatureKind::Acceleration];

/// The highway as a [`MultiAgentEnv`], over pherl's simulator by default or over any
/// other [`World`] ([`HighwayEnv::with_world`]).
#[derive(Debug, Clone)]
pub struct HighwayEnv<W = Simulation> {
    cfg: HighwayConfig,
    spec: EnvSpec,
    net: Network,
    zones: HighwayZones,
    perception: PerceptionTable<3>,
    /// The world: pherl's simulator, or another that runs the same episode.
    sim: W,
    /// Slots, events, deposits, field and episode counters.
    core: AgentSlots,
    /// Per slot: lane index of its vehicle after the last step.
    lane: Vec<u32>,
}

/// The blockages of an episode of `cfg` drawn from `seed` (see the module doc).
pub fn draw_blockages(cfg: &HighwayConfig, net: &Network, seed: u64) -> Vec<Blockage> {
    let b: &BlockageConfig = &cfg.blockage;
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, SEED_BLOCKAGE));
    let u = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| {
        if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        }
    };
    let road = net.builtin_routes()[0][0];
    let l = cfg.length;
    let t_end = f64::from(cfg.max_steps) * cfg.step_length;
    (0..b.count)
        .map(|_| {
            let lane = rng.random_range(0..cfg.lanes);
            let size = u(&mut rng, b.length_min, b.length_max);
            let loc = u(&mut rng, b.position_min, b.position_max);
            let from = u(&mut rng, b.start_time_min, b.start_time_max);
            let d_max = b.duration_max.unwrap_or(t_end - from);
            let dur = u(&mut rng, b.duration_min, d_max);
            let (start, end) = match b.anchor {
                BlockageAnchor::End => ((loc - size).max(0.0), loc),
                BlockageAnchor::Start => {
                    let s = loc.min(l - 1.0).max(0.0);
                    (s, (loc + size).min(l))
                }
            };
            let end = end.max(start + 1e-3).min(l);
            let until = if b.duration_max.is_none() && from + dur >= t_end {
                None
            } else {
                Some(from + dur)
            };
            Blockage {
                lane: net
                    .lane_id(road, lane)
                    .expect("lane index below the lane count"),
                start,
                length: end - start,
                from,
                until,
            }
        })
        .collect()
}

impl HighwayEnv {
    /// Builds the environment (validating `cfg`) and resets it with seed 0.
    pub fn new(cfg: &HighwayConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let net = Network::straight_road(cfg.lanes, cfg.length, cfg.vehicle.max_speed)?;
        let zones = HighwayZones::new(cfg.lanes, cfg.zones_per_lane, cfg.length);
        let graph = zones.graph()?;
        let perception = PerceptionTable::new(&zones.perception(&graph, cfg.pheromone.pad)?);
        let field = Field::new(graph, cfg.pheromone.field_config(), 0)?;
        let feature_kinds = cfg
            .pheromone
            .features
            .clone()
            .unwrap_or_else(|| HIGHWAY_FEATURES.to_vec());
        let features = feature_set(&feature_kinds, &cfg.vehicle, cfg.pheromone.waiting_time_max)?;
        let with_ph = cfg.pheromone.in_observation;
        let mut low = Vec::new();
        let mut high = Vec::new();
        let mut names = Vec::new();
        if with_ph {
            for n in ["pheromone_left", "pheromone_own", "pheromone_right"] {
                low.push(-1.0);
                high.push(1.0);
                names.push(n.to_string());
            }
        }
        for l in 0..cfg.lanes {
            low.push(0.0);
            high.push(1.0);
            names.push(format!("lane_{l}"));
        }
        debug_assert_eq!(names.len(), highway_obs_dim(cfg.lanes, with_ph));
        let spec = EnvSpec {
            observation: BoxSpace { low, high, names },
            action_count: 3,
            action_names: vec!["stay".into(), "left".into(), "right".into()],
            neutral_action: STAY,
            num_slots: cfg.max_agents as usize,
            max_steps: cfg.max_steps,
        };
        let n = spec.num_slots;
        let nv = cfg.demand.vehicles as usize;
        let sim = Self::build_sim(cfg, &net, cfg.control, 0)?;
        let core = AgentSlots::new(
            &spec,
            nv,
            zones.len(),
            field,
            features,
            feature_kinds,
            cfg.control,
        );
        let mut env = HighwayEnv {
            spec,
            zones,
            perception,
            sim,
            core,
            lane: vec![0; n],
            net,
            cfg: cfg.clone(),
        };
        let mut out = StepOut::new(&env.spec);
        env.reset(0, &mut out);
        Ok(env)
    }

    /// The simulator (trip records, time, statistics, vehicles).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The same env over another world `world` (e.g. SUMO over TraCI), not yet reset:
    /// call `reset` before the first `step` (it hands the episode to the world).
    pub fn with_world<W: World>(self, world: W) -> HighwayEnv<W> {
        HighwayEnv {
            cfg: self.cfg,
            spec: self.spec,
            net: self.net,
            zones: self.zones,
            perception: self.perception,
            sim: world,
            core: self.core,
            lane: self.lane,
        }
    }
}

impl<W: World> HighwayEnv<W> {
    fn demand(cfg: &HighwayConfig, net: &Network, seed: u64) -> Demand {
        let mut d = Demand::new();
        d.types[0] = vehicle_type(&cfg.vehicle);
        let route = d.add_route(net.builtin_routes()[0].clone());
        let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, SEED_LANES));
        let lanes = cfg.lanes;
        for i in 0..cfg.demand.vehicles {
            let lane = match cfg.demand.depart_lanes {
                DepartLanes::RoundRobin => i % lanes,
                DepartLanes::Random => rng.random_range(0..lanes),
            };
            d.add_departure(Departure {
                lane,
                speed: cfg.demand.depart_speed,
                ..Departure::new(f64::from(i / lanes) * cfg.demand.headway, route)
            });
        }
        d
    }

    fn build_sim(
        cfg: &HighwayConfig,
        net: &Network,
        control: Control,
        seed: u64,
    ) -> Result<Simulation, EnvError> {
        let sc = SimConfig {
            step_length: cfg.step_length,
            sigma: cfg.vehicle.sigma,
            seed: sub_seed(seed, SEED_SIM),
            lane_change_model: match control {
                Control::Agents => LaneChangeModel::Commanded,
                Control::Builtin => LaneChangeModel::Builtin,
            },
            blockages: draw_blockages(cfg, net, seed),
            ..SimConfig::default()
        };
        Ok(Simulation::new(
            net.clone(),
            Self::demand(cfg, net, seed),
            sc,
        )?)
    }

    agent_slot_accessors!();

    /// The validated configuration.
    pub fn config(&self) -> &HighwayConfig {
        &self.cfg
    }
    /// The zones: ids, labels, lane and segment bounds.
    pub fn zones(&self) -> &[ZoneInfo] {
        self.zones.info()
    }
    /// The world (trip records, time, vehicles).
    pub fn world(&self) -> &W {
        &self.sim
    }
    /// The episode's blockages.
    pub fn blockages(&self) -> &[Blockage] {
        self.sim.blockages()
    }
    /// Earliest blockage start time (s), if any blockage.
    pub fn blockage_start_time(&self) -> Option<f64> {
        self.sim.blockages().iter().map(|b| b.from).reduce(f64::min)
    }

    fn apply_actions(&mut self, actions: &[u32]) {
        for (s, &a) in actions.iter().enumerate().take(self.core.n_vehicles) {
            let dir = match self.core.checked_action::<3>(s, a, STAY) {
                Some(LEFT) => LaneChange::Left,
                Some(RIGHT) => LaneChange::Right,
                _ => continue,
            };
            if self
                .sim
                .command_lane_change(VehicleId(s as u32), dir)
                .is_err()
            {
                self.core.stats.refused_lane_changes += 1;
            }
        }
    }

    /// Reads the simulator after a step (or at reset), updates the field, fills `out`.
    fn observe(&mut self, update_field: bool, out: &mut StepOut) {
        let (zones, lane) = (&self.zones, &mut self.lane);
        let truncating = self.core.read_sim(&self.sim, update_field, out, |s, v| {
            lane[s] = v.lane_index;
            zones.zone_of(v.lane_index, v.position)
        });
        let d = self.spec.observation.dim();
        let lanes = self.cfg.lanes;
        let with_ph = self.cfg.pheromone.in_observation;
        let (beta, mad_term) = (self.cfg.pheromone.beta, self.cfg.pheromone.in_reward);
        self.perception.load(self.core.field.values());
        for s in 0..self.core.n_vehicles {
            let Some(ev) = self.core.report(s, truncating) else {
                continue;
            };
            let p = self.perception.read(self.core.zone[s]);
            let lane = self.lane[s];
            highway_obs(&p, lane, with_ph, &mut out.obs[s * d..(s + 1) * d]);
            if ev != Event::Inserted {
                out.reward[s] = highway_reward(
                    &p,
                    beta,
                    mad_term,
                    ev == Event::Arrived,
                    self.core.illegal[s],
                    &self.cfg.reward,
                );
            }
            if !self.core.settle(s, ev, truncating, out) {
                continue;
            }
            // Built in a local (no byte-store / word-load round trip through memory).
            let mut m = [true, lane + 1 < lanes, lane > 0];
            if self.cfg.mask_unsafe_lane_changes {
                let id = VehicleId(s as u32);
                m[LEFT as usize] &= self.sim.can_change_lane(id, LaneChange::Left);
                m[RIGHT as usize] &= self.sim.can_change_lane(id, LaneChange::Right);
            }
            debug_assert_eq!(STAY, 0);
            self.core.set_mask(s, &m, out);
            out.action_pheromone[s * 3..s * 3 + 3].copy_from_slice(&highway_action_pheromone(&p));
        }
    }
}

impl<W: World> MultiAgentEnv for HighwayEnv<W> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, out: &mut StepOut) {
        let episode = Self::build_sim(&self.cfg, &self.net, self.core.control, seed)
            .expect("scenario validated at construction");
        self.sim.begin(episode);
        self.core.reset(seed);
        self.observe(false, out);
    }

    // Generic, so instantiated in the caller's crate: kept out of the caller's loop as
    // it was when the env was not generic (inlined there, the junction env ran ~25 %
    // slower in `pherl bench env`).
    #[inline(never)]
    fn step(&mut self, actions: &[u32], out: &mut StepOut) {
        assert_eq!(actions.len(), self.spec.num_slots, "one action per slot");
        if self.core.finished(out) {
            return;
        }
        self.apply_actions(actions);
        self.sim.advance();
        self.core.stats.steps += 1;
        self.observe(true, out);
    }

    /// One pheromone value per zone (the field after the latest update), for
    /// centralised critics.
    fn state_space(&self) -> Option<&BoxSpace> {
        Some(&self.core.state_space)
    }

    fn state(&self, out: &mut [f32]) {
        self.core.state(out);
    }
}
