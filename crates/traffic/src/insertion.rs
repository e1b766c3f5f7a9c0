//! Demand (vehicle types, routes, the departure schedule) and the insertion rules (the
//! phase itself is `sim/insert.rs`): a due vehicle is inserted at its depart lane and position only if it is safe there at its
//! depart speed (Krauss safe speed to the leader, and the follower can still brake
//! comfortably); otherwise it waits and is counted as waiting to depart. Vehicles of one
//! depart lane are inserted first-come first-served.

use serde::{Deserialize, Serialize};

use crate::error::TrafficError;
use crate::ids::VehicleId;
use crate::models::car_following::CarFollowModel;
use crate::network::{EdgeId, Network};

/// A vehicle type (SUMO's defaults for a passenger car except where the thesis fixes them).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleType {
    /// Length (m), > 0 (default 5).
    pub length: f64,
    /// Minimum standstill gap to the leader (m), >= 0 (default 2.5).
    pub min_gap: f64,
    /// Maximum speed (m/s), > 0 (default 20, Table 6.2).
    pub max_speed: f64,
    /// Maximum acceleration (m/s²), > 0 (default 4, Table 6.2).
    pub accel: f64,
    /// Comfortable deceleration (m/s²), > 0 (default 4, Table 6.2).
    pub decel: f64,
    /// Driver reaction time τ (s), > 0 (default 1).
    pub tau: f64,
    /// Dawdling σ in [0, 1]; `None` uses the simulation's `sigma` (Krauss only: IDM does
    /// not dawdle).
    pub sigma: Option<f64>,
    /// Car-following model (default Krauss).
    pub car_follow: CarFollowModel,
}

impl Default for VehicleType {
    fn default() -> Self {
        VehicleType {
            length: 5.0,
            min_gap: 2.5,
            max_speed: 20.0,
            accel: 4.0,
            decel: 4.0,
            tau: 1.0,
            sigma: None,
            car_follow: CarFollowModel::Krauss,
        }
    }
}

impl VehicleType {
    fn validate(&self, i: usize) -> Result<(), TrafficError> {
        let f = |n: &str| format!("vehicle type {i}.{n}");
        let pos = |n: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(TrafficError::InvalidValue {
                    field: f(n),
                    value: v,
                    expected: "> 0",
                })
            }
        };
        pos("length", self.length)?;
        pos("max_speed", self.max_speed)?;
        pos("accel", self.accel)?;
        pos("decel", self.decel)?;
        pos("tau", self.tau)?;
        if !(self.min_gap.is_finite() && self.min_gap >= 0.0) {
            return Err(TrafficError::InvalidValue {
                field: f("min_gap"),
                value: self.min_gap,
                expected: ">= 0 m",
            });
        }
        if let CarFollowModel::Idm { delta, stepping } = self.car_follow {
            if !(delta.is_finite() && delta > 0.0) {
                return Err(TrafficError::InvalidValue {
                    field: f("car_follow.delta"),
                    value: delta,
                    expected: "> 0 (IDM's acceleration exponent, SUMO default 4)",
                });
            }
            if !(stepping.is_finite() && stepping > 0.0) {
                return Err(TrafficError::InvalidValue {
                    field: f("car_follow.stepping"),
                    value: stepping,
                    expected: "> 0 s (IDM's internal step, SUMO default 0.25)",
                });
            }
        }
        if let Some(s) = self.sigma {
            if !(0.0..=1.0).contains(&s) {
                return Err(TrafficError::InvalidValue {
                    field: f("sigma"),
                    value: s,
                    expected: "in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

/// Index of a vehicle type in [`Demand::types`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct VehicleTypeId(pub u16);
/// Index of a route in [`Demand::routes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RouteId(pub u32);

/// [`Departure::lane`]: of the lanes of the route's first edge that lead farthest along
/// the route without a lane change, the one with the most room behind its last vehicle
/// at insertion (SUMO's `departLane="best"`, its default for vehicles without one:
/// `MSEdge::getDepartLane`, `getFreeLane`).
pub const BEST_LANE: u32 = u32::MAX;

/// One scheduled vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Departure {
    /// Earliest insertion time (s), >= 0.
    pub time: f64,
    /// Route.
    pub route: RouteId,
    /// Lane index on the route's first edge (0 = rightmost), or [`BEST_LANE`].
    #[serde(default)]
    pub lane: u32,
    /// Speed at insertion (m/s), at most the vehicle's and the lane's maximum.
    #[serde(default)]
    pub speed: f64,
    /// Front position at insertion (m); `None` = back at the lane start, or on a lane
    /// shorter than the vehicle the front at its end (SUMO `base`).
    #[serde(default)]
    pub pos: Option<f64>,
    /// Vehicle type.
    #[serde(default)]
    pub vtype: VehicleTypeId,
}

impl Departure {
    /// A departure at `time` on `route`, lane 0, speed 0, base position, type 0.
    pub fn new(time: f64, route: RouteId) -> Self {
        Departure {
            time,
            route,
            lane: 0,
            speed: 0.0,
            pos: None,
            vtype: VehicleTypeId(0),
        }
    }
}

/// Vehicle types, routes and the departure schedule. `VehicleId(i)` is the `i`-th
/// departure in the order they were added.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demand {
    /// Vehicle types (index 0 exists by default: [`VehicleType::default`]).
    pub types: Vec<VehicleType>,
    /// Routes (edge sequences).
    pub routes: Vec<Vec<EdgeId>>,
    /// Departures, in vehicle id order.
    pub departures: Vec<Departure>,
}

impl Default for Demand {
    fn default() -> Self {
        Demand {
            types: vec![VehicleType::default()],
            routes: vec![],
            departures: vec![],
        }
    }
}

impl Demand {
    /// An empty demand with the default vehicle type.
    pub fn new() -> Self {
        Self::default()
    }
    /// Adds a vehicle type.
    pub fn add_type(&mut self, t: VehicleType) -> VehicleTypeId {
        self.types.push(t);
        VehicleTypeId((self.types.len() - 1) as u16)
    }
    /// Adds a route.
    pub fn add_route(&mut self, edges: Vec<EdgeId>) -> RouteId {
        self.routes.push(edges);
        RouteId((self.routes.len() - 1) as u32)
    }
    /// Adds one departure; returns its vehicle id.
    pub fn add_departure(&mut self, d: Departure) -> VehicleId {
        self.departures.push(d);
        VehicleId((self.departures.len() - 1) as u32)
    }
    /// Adds `count` vehicles like `template`, the `k`-th departing at
    /// `template.time + k·headway` (a flow at rate `1/headway` veh/s). Returns their ids.
    pub fn add_flow(
        &mut self,
        template: Departure,
        count: u32,
        headway: f64,
    ) -> std::ops::Range<u32> {
        let s = self.departures.len() as u32;
        for k in 0..count {
            self.departures.push(Departure {
                time: template.time + k as f64 * headway,
                ..template
            });
        }
        s..s + count
    }
    /// Number of vehicles.
    pub fn len(&self) -> usize {
        self.departures.len()
    }
    /// Whether there are no vehicles.
    pub fn is_empty(&self) -> bool {
        self.departures.is_empty()
    }

    /// Validates the demand against a network.
    pub fn validate(&self, net: &Network) -> Result<(), TrafficError> {
        if self.types.len() > u16::MAX as usize {
            return Err(TrafficError::TooMany {
                what: "vehicle types",
                count: self.types.len(),
                max: u16::MAX as usize,
            });
        }
        if self.departures.len() >= (u32::MAX / 2) as usize {
            return Err(TrafficError::TooMany {
                what: "vehicles",
                count: self.departures.len(),
                max: (u32::MAX / 2) as usize,
            });
        }
        for (i, t) in self.types.iter().enumerate() {
            t.validate(i)?;
        }
        for (i, r) in self.routes.iter().enumerate() {
            net.validate_route(r, i)?;
        }
        for (i, d) in self.departures.iter().enumerate() {
            let ctx = || format!("departure {i}");
            let route =
                self.routes
                    .get(d.route.0 as usize)
                    .ok_or_else(|| TrafficError::UnknownRoute {
                        context: ctx(),
                        route: d.route.0 as usize,
                    })?;
            let t = self.types.get(d.vtype.0 as usize).ok_or_else(|| {
                TrafficError::UnknownVehicleType {
                    context: ctx(),
                    vtype: d.vtype.0 as usize,
                }
            })?;
            if !(d.time.is_finite() && d.time >= 0.0) {
                return Err(TrafficError::InvalidValue {
                    field: format!("departure {i}.time"),
                    value: d.time,
                    expected: ">= 0 s",
                });
            }
            let e = route[0];
            let lane = net
                .lane_id(e, if d.lane == BEST_LANE { 0 } else { d.lane })
                .ok_or_else(|| TrafficError::LaneOutOfRange {
                    context: format!("departure {i}.lane"),
                    lane: d.lane,
                    lanes: net.lane_count(e),
                })?;
            let l = net.lane(lane);
            let vmax = t.max_speed.min(l.speed);
            if !(d.speed.is_finite() && d.speed >= 0.0 && d.speed <= vmax + 1e-9) {
                return Err(TrafficError::InvalidValue {
                    field: format!("departure {i}.speed"),
                    value: d.speed,
                    expected: "in [0, min(vehicle max speed, lane speed)]",
                });
            }
            if let Some(p) = d.pos {
                if !(p.is_finite() && p >= 0.0 && p <= l.length) {
                    return Err(TrafficError::InvalidValue {
                        field: format!("departure {i}.pos"),
                        value: p,
                        expected: "within [0, lane length]",
                    });
                }
            }
        }
        Ok(())
    }
}
