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
//! observations, rewards and lane-change commands (the [`Highway`] agent kind); the env
//! itself, with the slots, the field and the step, is the shared [`SlotEnv`].

use pherl_pheromone::{Field, PerceptionTable};
use pherl_traffic::{
    Blockage, Demand, Departure, LaneChange, LaneChangeModel, Network, SimConfig, Simulation,
    VehicleId,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::agents::{AgentSlots, Event};
use crate::api::{BoxSpace, EnvSpec, StepOut};
use crate::common::{SEED_BLOCKAGE, SEED_LANES, SEED_SIM, feature_set, sub_seed, vehicle_type};
use crate::config::{
    BlockageAnchor, BlockageConfig, Control, DepartLanes, FeatureKind, HighwayConfig,
};
use crate::error::EnvError;
use crate::obs::{
    LEFT, RIGHT, STAY, highway_action_pheromone, highway_obs, highway_obs_dim, highway_reward,
};
use crate::slot_env::{AgentKind, SlotEnv};
use crate::world::World;
use crate::zones::{HighwayZones, ZoneInfo};

/// Features deposited on the highway (§6.4.1): speed and acceleration.
pub const HIGHWAY_FEATURES: [FeatureKind; 2] = [FeatureKind::Speed, FeatureKind::Acceleration];

/// The highway as a [`MultiAgentEnv`](crate::MultiAgentEnv), over pherl's simulator by default or over any
/// other [`World`] ([`SlotEnv::with_world`]).
pub type HighwayEnv<W = Simulation> = SlotEnv<Highway, W>;

/// The highway's agents (the [`AgentKind`] of [`HighwayEnv`]): its config, network,
/// zones and perception, and each slot's lane.
#[derive(Debug, Clone)]
pub struct Highway {
    cfg: HighwayConfig,
    net: Network,
    zones: HighwayZones,
    perception: PerceptionTable<3>,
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
        let core = AgentSlots::new(
            &spec,
            nv,
            zones.len(),
            field,
            features,
            feature_kinds,
            cfg.control,
        );
        let kind = Highway {
            zones,
            perception,
            lane: vec![0; n],
            net,
            cfg: cfg.clone(),
        };
        // The first episode's simulation, built here so that a config it refuses is an
        // error, not the panic of a validated config's reset.
        let sim = Highway::build_sim(cfg, &kind.net, cfg.control, 0)?;
        Ok(SlotEnv::from_parts(spec, core, kind, sim))
    }
}

impl Highway {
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
}

impl<W: World> HighwayEnv<W> {
    /// The validated configuration.
    pub fn config(&self) -> &HighwayConfig {
        &self.kind.cfg
    }
    /// The zones: ids, labels, lane and segment bounds.
    pub fn zones(&self) -> &[ZoneInfo] {
        self.kind.zones.info()
    }
    /// The episode's blockages.
    pub fn blockages(&self) -> &[Blockage] {
        self.sim.blockages()
    }
    /// Earliest blockage start time (s), if any blockage.
    pub fn blockage_start_time(&self) -> Option<f64> {
        self.sim.blockages().iter().map(|b| b.from).reduce(f64::min)
    }
}

impl AgentKind for Highway {
    fn episode(&self, control: Control, seed: u64) -> Simulation {
        Self::build_sim(&self.cfg, &self.net, control, seed)
            .expect("scenario validated at construction")
    }

    fn apply_actions<W: World>(&mut self, sim: &mut W, core: &mut AgentSlots, actions: &[u32]) {
        for (s, &a) in actions.iter().enumerate().take(core.n_vehicles) {
            let dir = match core.checked_action::<3>(s, a, STAY) {
                Some(LEFT) => LaneChange::Left,
                Some(RIGHT) => LaneChange::Right,
                _ => continue,
            };
            if sim.command_lane_change(VehicleId(s as u32), dir).is_err() {
                core.stats.refused_lane_changes += 1;
            }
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
        let (zones, lane) = (&self.zones, &mut self.lane);
        let truncating = core.read_sim(sim, update_field, out, |s, v| {
            lane[s] = v.lane_index;
            zones.zone_of(v.lane_index, v.position)
        });
        let d = spec.observation.dim();
        let lanes = self.cfg.lanes;
        let with_ph = self.cfg.pheromone.in_observation;
        let (beta, mad_term) = (self.cfg.pheromone.beta, self.cfg.pheromone.in_reward);
        self.perception.load(core.field.values());
        for s in 0..core.n_vehicles {
            let Some(ev) = core.report(s, truncating) else {
                continue;
            };
            let p = self.perception.read(core.zone[s]);
            let lane = self.lane[s];
            highway_obs(&p, lane, with_ph, &mut out.obs[s * d..(s + 1) * d]);
            if ev != Event::Inserted {
                out.reward[s] = highway_reward(
                    &p,
                    beta,
                    mad_term,
                    ev == Event::Arrived,
                    core.illegal[s],
                    &self.cfg.reward,
                );
            }
            if !core.settle(s, ev, truncating, out) {
                continue;
            }
            // Built in a local (no byte-store / word-load round trip through memory).
            let mut m = [true, lane + 1 < lanes, lane > 0];
            if self.cfg.mask_unsafe_lane_changes {
                let id = VehicleId(s as u32);
                m[LEFT as usize] &= sim.can_change_lane(id, LaneChange::Left);
                m[RIGHT as usize] &= sim.can_change_lane(id, LaneChange::Right);
            }
            debug_assert_eq!(STAY, 0);
            core.set_mask(s, &m, out);
            out.action_pheromone[s * 3..s * 3 + 3].copy_from_slice(&highway_action_pheromone(&p));
        }
    }
}
