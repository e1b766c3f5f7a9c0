//! Demand (vehicle types, routes, the departure schedule) and the insertion phase: a due
//! vehicle is inserted at its depart lane and position only if it is safe there at its
//! depart speed (Krauss safe speed to the leader, and the follower can still brake
//! comfortably); otherwise it waits and is counted as waiting to depart. Vehicles of one
//! depart lane are inserted first-come first-served.

use serde::{Deserialize, Serialize};

use crate::error::TrafficError;
use crate::network::{EdgeId, Network};
use crate::sim::VehicleId;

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
    /// Dawdling σ in [0, 1]; `None` uses the simulation's `sigma`.
    pub sigma: Option<f64>,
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

/// One scheduled vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Departure {
    /// Earliest insertion time (s), >= 0.
    pub time: f64,
    /// Route.
    pub route: RouteId,
    /// Lane index on the route's first edge (0 = rightmost).
    #[serde(default)]
    pub lane: u32,
    /// Speed at insertion (m/s), at most the vehicle's and the lane's maximum.
    #[serde(default)]
    pub speed: f64,
    /// Front position at insertion (m); `None` = back at the lane start (SUMO `base`).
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
                .lane_id(e, d.lane)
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
            } else if t.length > l.length {
                return Err(TrafficError::InvalidValue {
                    field: format!("departure {i} vehicle length"),
                    value: t.length,
                    expected: "<= length of the depart lane",
                });
            }
        }
        Ok(())
    }
}

use crate::krauss;
use crate::sim::Simulation;
use crate::vehicles::{NONE, VehicleStatus};

impl Simulation {
    /// Insertion phase: moves due departures into the waiting list and inserts those
    /// that find room, first-come first-served per depart lane.
    pub(crate) fn insertion_phase(&mut self) {
        let t = self.time;
        while self.next_depart < self.depart_order.len() {
            let v = self.depart_order[self.next_depart];
            if self.v.depart_time[v as usize] > t + 1e-9 {
                break;
            }
            self.waiting.push(v);
            self.next_depart += 1;
        }
        if self.waiting.is_empty() {
            return;
        }
        let mut w = std::mem::take(&mut self.waiting);
        w.retain(|&v| {
            let lane = self.dep_lane[v as usize] as usize;
            if self.lane_fail[lane] {
                return true;
            }
            if self.try_insert(v as usize) {
                false
            } else {
                self.lane_fail[lane] = true;
                true
            }
        });
        for &v in &w {
            self.lane_fail[self.dep_lane[v as usize] as usize] = false;
        }
        self.waiting = w;
    }

    /// Whether follower `f` may have a vehicle at speed `s` (comfortable deceleration
    /// `b_l`) `gap` m (net of `f`'s min gap) ahead: the gap is SUMO's secure gap
    /// ([`krauss::secure_gap`]) and `f` need not brake harder than its `decel` (Krauss).
    pub(crate) fn follower_ok(&self, f: usize, gap: f64, s: f64, b_l: f64) -> bool {
        let (vf, bf, tf, dt) = (self.v.speed[f], self.v.decel[f], self.v.tau[f], self.dt);
        gap >= 0.0
            && gap >= krauss::secure_gap(vf, s, bf, b_l, tf, dt) - 1e-9
            && krauss::safe_speed(gap, s, bf, b_l, tf, dt) >= vf - bf * dt - 1e-9
    }

    /// Whether a vehicle standing on `lane` with its back at `back`, speed `s` and
    /// deceleration `b_l` leaves the vehicles coming from the internal lanes feeding
    /// `lane` their secure gap ([`Self::follower_ok`]).
    pub(crate) fn upstream_ok(&self, lane: u32, back: f64, s: f64, b_l: f64) -> bool {
        let (st, n) = self.net.lanes[lane as usize].inn;
        for &c in &self.net.lane_in[st as usize..(st + n) as usize] {
            let cn = &self.net.connections[c as usize];
            let via = cn.via.0 as usize;
            let (f, extra) = match self.lane_q[via].front() {
                Some(&f) => (f as usize, self.net.lanes[via].length),
                None => match self.lane_q[cn.from_lane.0 as usize].front() {
                    Some(&f) if self.v.res[f as usize] == c => (
                        f as usize,
                        self.net.lanes[via].length + self.net.lanes[cn.from_lane.0 as usize].length,
                    ),
                    _ => continue,
                },
            };
            let gap = back + extra - self.v.pos[f] - self.v.min_gap[f];
            if !self.follower_ok(f, gap, s, b_l) {
                return false;
            }
        }
        true
    }

    /// Whether vehicle `v` (of length `len`, speed `s`) fits at front position `p` on
    /// `lane`: leader gap (Krauss safe speed >= `min_speed`; with `secure_leader` also
    /// SUMO's secure gap to a leading vehicle, as for a lane change), blockages, and the
    /// follower's secure gap ([`Self::follower_ok`]). `Err(true)`: the leader side
    /// fails, `Err(false)`: the follower side.
    pub(crate) fn fits_at(
        &self,
        v: usize,
        lane: u32,
        p: f64,
        s: f64,
        min_speed: f64,
        secure_leader: bool,
    ) -> Result<(), bool> {
        let (len, mg, b, tau, dt) = (
            self.v.length[v],
            self.v.min_gap[v],
            self.v.decel[v],
            self.v.tau[v],
            self.dt,
        );
        let t = self.time;
        let back = p - len;
        if self
            .active_blockages_on(lane, t)
            .any(|bl| bl.start < p + mg && bl.end() > back)
        {
            return Err(true);
        }
        let q = &self.lane_q[lane as usize];
        let i = self.split_index(lane, p);
        let i = if i > 0 && q[i - 1] as usize == v {
            i - 1
        } else {
            i
        };
        let secure = |l: usize, gap: f64| {
            !secure_leader
                || gap >= krauss::secure_gap(s, self.v.speed[l], b, self.v.decel[l], tau, dt) - 1e-9
        };
        let mut vs;
        if i > 0 {
            let l = q[i - 1] as usize;
            let d = self.v.pos[l] - self.v.length[l] - p;
            if d - mg < 0.0 || !secure(l, d - mg) {
                return Err(true);
            }
            vs = krauss::safe_speed(d - mg, self.v.speed[l], b, self.v.decel[l], tau, dt);
        } else {
            let nc = self.nc_for(v, lane, self.v.ridx[v]);
            let hz = krauss::horizon(s.max(min_speed) + self.v.accel[v] * dt, b, tau, dt, mg);
            let hz = if secure_leader {
                hz.max(krauss::brake_gap(s, b, tau, dt) + mg)
            } else {
                hz
            };
            let ah = self.look_ahead(v, lane, p, nc, hz, f64::INFINITY);
            if ah.hard < 0.0 || (ah.leader != NONE && !secure(ah.leader as usize, ah.hard - mg)) {
                return Err(true);
            }
            vs = ah.vs;
        }
        if let Some(st) = self.blockage_ahead(lane, p, t) {
            vs = vs.min(krauss::stop_speed(st - p - mg, b, dt));
        }
        if vs < min_speed - 1e-9 {
            return Err(true);
        }
        let j = if q.get(i).is_some_and(|&x| x as usize == v) {
            i + 1
        } else {
            i
        };
        if let Some(&f) = q.get(j) {
            let f = f as usize;
            let gap = back - self.v.pos[f] - self.v.min_gap[f];
            if !self.follower_ok(f, gap, s, b) {
                return Err(false);
            }
        } else if !self.upstream_ok(lane, back, s, b) {
            return Err(false);
        }
        Ok(())
    }

    fn try_insert(&mut self, v: usize) -> bool {
        let lane = self.dep_lane[v];
        let p = if self.dep_pos[v].is_nan() {
            self.v.length[v]
        } else {
            self.dep_pos[v]
        };
        let s = self.dep_speed[v];
        if self.fits_at(v, lane, p, s, s, false).is_err() {
            return false;
        }
        self.v.status[v] = VehicleStatus::Running;
        self.v.lane[v] = lane;
        self.v.ridx[v] = 0;
        self.v.nc[v] = self.nc_for(v, lane, 0);
        self.v.pos[v] = p;
        self.v.speed[v] = s;
        self.v.acc[v] = 0.0;
        self.v.depart[v] = self.time;
        self.insert_sorted(lane, v as u32);
        self.inserted += 1;
        self.stats.inserted += 1;
        true
    }
}
