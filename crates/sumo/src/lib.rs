//! pherl-sumo: pherl speaks SUMO.
//!
//! - [`export`]: a scenario episode as SUMO plain XML (`.nod.xml`, `.edg.xml`,
//!   `.con.xml`) for `netconvert`, plus the demand (`.rou.xml`), the blockages as lane
//!   closures (`.add.xml`) and a `.sumocfg`;
//! - [`import`]: a SUMO `.net.xml` (and `.rou.xml`) as pherl's network description
//!   ([`netfile::NetworkFile`], YAML);
//! - [`routes`]: SUMO demand (`.rou.xml`) into that description;
//! - [`sumocfg`]: a `.sumocfg`'s input files and time frame;
//! - [`fcd`]: SUMO's `fcd-export` XML written from a pherl run (and read back);
//! - [`tripinfo`]: SUMO's `tripinfo` XML, written from a pherl run and read from SUMO's;
//! - [`run`]: a pherl run of an [`Episode`] with those outputs and the counters the
//!   comparison needs;
//! - [`compare`]: real SUMO and pherl's built-in driver on the same episode, side by side;
//! - [`tools`]: finding and running `sumo` and `netconvert`.
//!
//! Nothing here links SUMO: it writes files, runs the programs and reads their output.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod compare;
pub mod error;
pub mod export;
pub mod fcd;
pub mod import;
pub mod netfile;
pub mod routes;
pub mod run;
pub mod sumocfg;
pub mod tools;
pub mod tripinfo;
pub mod xml;

pub use error::{Result, SumoError};

use pherl_env::{Control, MultiAgentEnv, ScenarioConfig, StepOut, make_env};
use pherl_traffic::{Demand, Network, RightOfWay, SimConfig, Simulation};

/// One episode, everything a simulator needs to run it: the network, the demand (types,
/// routes, the exact departure schedule), the simulation config (step length, σ, seed,
/// lane-change model, right-of-way rule, blockages) and its length.
#[derive(Clone, Debug)]
pub struct Episode {
    /// A short name (the scenario kind, or the network file's stem).
    pub name: String,
    /// The episode seed it was drawn with (blockages, depart lanes, simulator seed).
    pub seed: u64,
    /// The network.
    pub network: Network,
    /// Types, routes, departures.
    pub demand: Demand,
    /// The simulator's config.
    pub config: SimConfig,
    /// Steps after which the episode is cut off.
    pub max_steps: u64,
}

impl Episode {
    /// The episode of scenario `cfg` with seed `seed` under the simulator's built-in
    /// driver (the `builtin` control: what `pherl eval --policy builtin` runs).
    pub fn from_scenario(cfg: &ScenarioConfig, seed: u64) -> Result<Episode> {
        let mut cfg = cfg.clone();
        cfg.set_control(Control::Builtin);
        let mut env = make_env(&cfg)?;
        let mut out = StepOut::new(env.spec());
        env.reset(seed, &mut out);
        let max_steps = u64::from(env.spec().max_steps);
        let sim = env.sim();
        Ok(Episode {
            name: cfg.kind().to_string(),
            seed,
            network: sim.network().clone(),
            demand: sim.demand().clone(),
            config: sim.config().clone(),
            max_steps,
        })
    }

    /// A fresh simulation of the episode at time 0.
    pub fn simulation(&self) -> Result<Simulation> {
        Ok(Simulation::new(
            self.network.clone(),
            self.demand.clone(),
            self.config.clone(),
        )?)
    }

    /// The right-of-way rule of the episode's built-in junction behaviour.
    pub fn right_of_way(&self) -> RightOfWay {
        match self.config.junction_control {
            pherl_traffic::JunctionControl::Builtin(r) => r,
            pherl_traffic::JunctionControl::Commanded { fallback } => fallback,
        }
    }

    /// Simulated time at which the episode is cut off (s).
    pub fn end_time(&self) -> f64 {
        self.config.begin + self.max_steps as f64 * self.config.step_length
    }
}

/// The SUMO lane id of lane `index` of edge `edge` (`edge_index`).
pub fn lane_name(edge: &str, index: u32) -> String {
    format!("{edge}_{index}")
}

/// SUMO's name of any pherl lane, the one tripinfo and FCD give it: `edge_i` for a road
/// lane, with `i` the source network's index (an imported edge's lanes closed to cars
/// counted, [`pherl_traffic::Edge::source_lane_offset`]); for the internal lane of
/// connection `c`, the source's id of its first internal lane (an imported
/// connection's `via`), else `:node_c_0` (pherl's connection index, not netconvert's
/// numbering). `pherl sumo export` writes pherl's own lanes, numbered from 0.
pub fn pherl_lane_name(net: &Network, lane: pherl_traffic::LaneId) -> String {
    let l = net.lane(lane);
    match (l.edge, l.connection) {
        (Some(e), _) => {
            let edge = net.edge(e);
            lane_name(&edge.name, l.index + edge.source_lane_offset)
        }
        (None, Some(c)) => {
            let conn = net.connection(c);
            match &conn.via_name {
                Some(via) => via.clone(),
                None => format!(":{}_{}_0", net.nodes()[conn.junction.0 as usize].name, c.0),
            }
        }
        (None, None) => format!(":lane{}", lane.0),
    }
}
