//! pherl's network description file (YAML): a network ([`NetworkDesc`]), the junctions'
//! right-of-way rule, and optionally a demand (vehicle types, named routes, vehicles and
//! flows). `pherl sumo import` writes it, `pherl sim` runs it.
//!
//! ```yaml
//! right_of_way: priority          # or right_before_left (one rule for every junction)
//! network:
//!   nodes: [{id: A, x: 0, y: 0}, {id: B, x: 100, y: 0}]
//!   edges: [{id: e, from: A, to: B, length: 100, speed: 13.9, lanes: 1, priority: 0}]
//!   connections: []
//! vehicle_types: [{id: car, accel: 2.6, decel: 4.5, sigma: 0.5}]
//! routes: [{id: r, edges: [e]}]
//! vehicles: [{id: v0, depart: 0, route: r, type: car}]
//! flows: [{id: f, begin: 0, number: 10, period: 2, route: r, lane: 0, speed: 10}]
//! ```

use std::collections::HashMap;

use pherl_traffic::{
    CarFollowModel, Demand, Departure, EdgeId, Network, NetworkDesc, RightOfWay, VehicleType,
    VehicleTypeId,
};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SumoError};

/// A vehicle type (SUMO's passenger-car defaults where not given: accel 2.6, decel 4.5,
/// sigma 0.5, tau 1, length 5, minGap 2.5, maxSpeed 55.56).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TypeDesc {
    /// Name.
    pub id: String,
    /// Length (m).
    #[serde(default = "d_length")]
    pub length: f64,
    /// Standstill gap (m).
    #[serde(default = "d_min_gap")]
    pub min_gap: f64,
    /// Maximum speed (m/s).
    #[serde(default = "d_max_speed")]
    pub max_speed: f64,
    /// Maximum acceleration (m/s²).
    #[serde(default = "d_accel")]
    pub accel: f64,
    /// Comfortable deceleration (m/s²).
    #[serde(default = "d_decel")]
    pub decel: f64,
    /// Reaction time τ (s).
    #[serde(default = "d_tau")]
    pub tau: f64,
    /// Krauss dawdling σ.
    #[serde(default = "d_sigma")]
    pub sigma: f64,
    /// Car-following model (Krauss unless given).
    #[serde(default, skip_serializing_if = "is_krauss")]
    pub car_follow: CarFollowModel,
}
fn is_krauss(m: &CarFollowModel) -> bool {
    *m == CarFollowModel::Krauss
}
fn d_length() -> f64 {
    5.0
}
fn d_min_gap() -> f64 {
    2.5
}
fn d_max_speed() -> f64 {
    55.56
}
fn d_accel() -> f64 {
    2.6
}
fn d_decel() -> f64 {
    4.5
}
fn d_tau() -> f64 {
    1.0
}
fn d_sigma() -> f64 {
    0.5
}

impl TypeDesc {
    /// SUMO's default passenger car under `id`.
    pub fn sumo_default(id: &str) -> Self {
        TypeDesc {
            id: id.into(),
            length: d_length(),
            min_gap: d_min_gap(),
            max_speed: d_max_speed(),
            accel: d_accel(),
            decel: d_decel(),
            tau: d_tau(),
            sigma: d_sigma(),
            car_follow: CarFollowModel::Krauss,
        }
    }
    fn to_type(&self) -> VehicleType {
        VehicleType {
            length: self.length,
            min_gap: self.min_gap,
            max_speed: self.max_speed,
            accel: self.accel,
            decel: self.decel,
            tau: self.tau,
            sigma: Some(self.sigma),
            car_follow: self.car_follow,
        }
    }
}

/// A named route.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteDesc {
    /// Name.
    pub id: String,
    /// Edge names in driving order.
    pub edges: Vec<String>,
}

/// One vehicle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleDesc {
    /// Name.
    pub id: String,
    /// Departure time (s).
    pub depart: f64,
    /// Route name.
    pub route: String,
    /// Vehicle type name (default: the first type, or SUMO's default car).
    #[serde(default, rename = "type")]
    pub vtype: Option<String>,
    /// Depart lane index (default 0), or `pherl_traffic::BEST_LANE` (4294967295).
    #[serde(default)]
    pub lane: u32,
    /// Depart speed (m/s, default 0).
    #[serde(default)]
    pub speed: f64,
    /// Depart front position (m); none = back at the lane start (SUMO's `base`).
    #[serde(default)]
    pub pos: Option<f64>,
}

/// `number` vehicles departing every `period` s from `begin`, named `ID.0`, `ID.1`, …
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowDesc {
    /// Name.
    pub id: String,
    /// First departure (s).
    pub begin: f64,
    /// Vehicles.
    pub number: u32,
    /// Time between departures (s).
    pub period: f64,
    /// Route name.
    pub route: String,
    /// Vehicle type name.
    #[serde(default, rename = "type")]
    pub vtype: Option<String>,
    /// Depart lane index, or `pherl_traffic::BEST_LANE` (4294967295).
    #[serde(default)]
    pub lane: u32,
    /// Depart speed (m/s).
    #[serde(default)]
    pub speed: f64,
    /// Depart front position (m).
    #[serde(default)]
    pub pos: Option<f64>,
}

/// `text` with each `PREFIX N` (`vehicle type 1`, `departure 2`, `route 0`: the
/// simulator's indices) replaced by `WORD \`NAME\`` with the file's name of that index.
fn name_indices(text: &str, kinds: &[(&str, &str, &[&str])]) -> String {
    let mut out = text.to_string();
    for (prefix, word, names) in kinds {
        let mut done = String::with_capacity(out.len());
        let mut rest = out.as_str();
        while let Some(at) = rest.find(prefix) {
            let after = &rest[at + prefix.len()..];
            let digits = after
                .find(|c: char| !c.is_ascii_digit())
                .unwrap_or(after.len());
            let named = after[..digits]
                .parse::<usize>()
                .ok()
                .and_then(|i| names.get(i));
            done.push_str(&rest[..at]);
            match named {
                Some(n) => done.push_str(&format!("{word} `{n}`")),
                None => done.push_str(&rest[at..at + prefix.len() + digits]),
            }
            rest = &after[digits..];
        }
        done.push_str(rest);
        out = done;
    }
    out
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkFile {
    /// The right-of-way rule of every junction.
    #[serde(default)]
    pub right_of_way: RightOfWay,
    /// Nodes, edges, connections.
    pub network: NetworkDesc,
    /// Vehicle types.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicle_types: Vec<TypeDesc>,
    /// Routes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub routes: Vec<RouteDesc>,
    /// Vehicles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicles: Vec<VehicleDesc>,
    /// Flows.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flows: Vec<FlowDesc>,
}

/// Most vehicles a file may hold (vehicles plus flows' vehicles).
pub const MAX_VEHICLES: u64 = 10_000_000;

/// A built network file: the network, the demand and the vehicles' names.
#[derive(Clone, Debug)]
pub struct Built {
    /// The network.
    pub network: Network,
    /// Types, routes, departures (vehicles first, then flows, in file order).
    pub demand: Demand,
    /// Name of each departure (`VehicleId` order).
    pub vehicle_names: Vec<String>,
}

impl NetworkFile {
    /// Parses the YAML text of `file`.
    ///
    /// A city's description holds millions of YAML nodes, over the parser's default budget
    /// (250,000 nodes, 1,000,000 events: right for a config). Every node and event but an
    /// alias's costs at least one byte of text, so a budget of the text's length in each
    /// holds any network written out and still bounds the work; aliases (the way to blow
    /// a small text up) keep the default budget.
    pub fn from_yaml(file: &str, text: &str) -> Result<Self> {
        let mut options = pherl_env::yaml_options();
        let mut budget = options.budget.clone().unwrap_or_default();
        budget.max_nodes = budget.max_nodes.max(text.len());
        budget.max_events = budget.max_events.max(text.len());
        options.budget = Some(budget);
        serde_saphyr::from_str_with_options(text, options).map_err(|e| SumoError::Yaml {
            file: file.into(),
            message: e.to_string(),
        })
    }

    /// The file as YAML, with a comment line on top.
    pub fn to_yaml(&self, comment: &str) -> Result<String> {
        let body = serde_saphyr::to_string(self).map_err(|e| SumoError::Other(e.to_string()))?;
        let mut s = String::new();
        for line in comment.lines() {
            s.push_str("# ");
            s.push_str(line);
            s.push('\n');
        }
        s.push_str(&body);
        Ok(s)
    }

    /// Builds the network and the demand (validated).
    pub fn build(&self) -> Result<Built> {
        let network = Network::from_desc(&self.network)?;
        let mut demand = Demand::new();
        let mut types: HashMap<&str, VehicleTypeId> = HashMap::new();
        if self.vehicle_types.is_empty() {
            demand.types[0] = TypeDesc::sumo_default("DEFAULT_VEHTYPE").to_type();
        } else {
            demand.types.clear();
        }
        for t in &self.vehicle_types {
            if types.contains_key(t.id.as_str()) {
                return Err(SumoError::Other(format!(
                    "duplicate vehicle type `{}`",
                    t.id
                )));
            }
            types.insert(&t.id, demand.add_type(t.to_type()));
        }
        let mut routes = HashMap::new();
        for r in &self.routes {
            let edges = r
                .edges
                .iter()
                .map(|e| {
                    network.edge_by_name(e).ok_or_else(|| {
                        SumoError::Other(format!("route `{}`: unknown edge `{e}`", r.id))
                    })
                })
                .collect::<Result<Vec<EdgeId>>>()?;
            if routes
                .insert(r.id.as_str(), demand.add_route(edges))
                .is_some()
            {
                return Err(SumoError::Other(format!("duplicate route `{}`", r.id)));
            }
        }
        let ty = |t: &Option<String>, who: &str| -> Result<VehicleTypeId> {
            match t {
                None => Ok(VehicleTypeId(0)),
                Some(n) => types
                    .get(n.as_str())
                    .copied()
                    .ok_or_else(|| SumoError::Other(format!("{who}: unknown vehicle type `{n}`"))),
            }
        };
        let route = |r: &str, who: &str| {
            routes
                .get(r)
                .copied()
                .ok_or_else(|| SumoError::Other(format!("{who}: unknown route `{r}`")))
        };
        let total = self.vehicles.len() as u64
            + self.flows.iter().map(|f| u64::from(f.number)).sum::<u64>();
        if total > MAX_VEHICLES {
            return Err(SumoError::Other(format!(
                "{total} vehicles: at most {MAX_VEHICLES} per file"
            )));
        }
        let mut names = Vec::new();
        for v in &self.vehicles {
            let who = format!("vehicle `{}`", v.id);
            demand.add_departure(Departure {
                time: v.depart,
                route: route(&v.route, &who)?,
                lane: v.lane,
                speed: v.speed,
                pos: v.pos,
                vtype: ty(&v.vtype, &who)?,
            });
            names.push(v.id.clone());
        }
        for f in &self.flows {
            let who = format!("flow `{}`", f.id);
            if !(f.period.is_finite() && f.period >= 0.0) {
                return Err(SumoError::Other(format!("{who}: period must be >= 0")));
            }
            let r = route(&f.route, &who)?;
            let t = ty(&f.vtype, &who)?;
            for k in 0..f.number {
                demand.add_departure(Departure {
                    time: f.begin + f64::from(k) * f.period,
                    route: r,
                    lane: f.lane,
                    speed: f.speed,
                    pos: f.pos,
                    vtype: t,
                });
                names.push(format!("{}.{k}", f.id));
            }
        }
        // Vehicle names are ids in tripinfo and FCD output: SUMO refuses a repeated one
        // (a vehicle `f.0` beside a flow `f` included).
        let mut seen = std::collections::HashSet::with_capacity(names.len());
        if let Some(dup) = names.iter().find(|n| !seen.insert(n.as_str())) {
            return Err(SumoError::Other(format!(
                "duplicate vehicle id `{dup}` (each vehicle, and each flow's `ID.k`, needs its own)"
            )));
        }
        if let Err(e) = demand.validate(&network) {
            // The simulator counts types, routes and departures; this file names them.
            let types: Vec<&str> = if self.vehicle_types.is_empty() {
                vec!["DEFAULT_VEHTYPE"]
            } else {
                self.vehicle_types.iter().map(|t| t.id.as_str()).collect()
            };
            let routes: Vec<&str> = self.routes.iter().map(|r| r.id.as_str()).collect();
            let vehicles: Vec<&str> = names.iter().map(String::as_str).collect();
            return Err(SumoError::Other(format!(
                "traffic simulator: {}",
                name_indices(
                    &e.to_string(),
                    &[
                        ("vehicle type ", "vehicle type", &types),
                        ("departure ", "vehicle", &vehicles),
                        ("route ", "route", &routes),
                    ],
                )
            )));
        }
        Ok(Built {
            network,
            demand,
            vehicle_names: names,
        })
    }
}
