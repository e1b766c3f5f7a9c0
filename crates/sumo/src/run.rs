//! A pherl run of an [`Episode`] under its own config (the built-in driver for exported
//! scenarios), with SUMO-style outputs (tripinfo, FCD) and the counters the comparison
//! needs, measured the way they are measured on SUMO's side:
//!
//! - hard decelerations: vehicle-steps whose speed dropped by more than
//!   `(decel + DECEL_TOLERANCE)·Δt` (a vehicle's first step counts from its depart speed,
//!   like SUMO's FCD, which shows a vehicle at its depart speed when inserted);
//! - collisions: pairs of vehicles that overlap on a lane at the end of a step (each pair
//!   once);
//! - lane changes: the simulator's per-vehicle counters.

use std::collections::BTreeSet;
use std::io::Write;

use pherl_traffic::{EdgeId, Network, Simulation, VehicleId};

use crate::Episode;
use crate::error::{Result, SumoError};
use crate::fcd::{DECEL_TOLERANCE, FcdWriter};
use crate::tripinfo::TripInfo;

/// What a run produced.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// One trip per inserted vehicle, in vehicle id order.
    pub trips: Vec<TripInfo>,
    /// Vehicles in the demand.
    pub vehicles: usize,
    /// Lane changes of all vehicles.
    pub lane_changes: u64,
    /// Vehicle-steps braking harder than `decel`.
    pub hard_decelerations: u64,
    /// Largest deceleration seen (m/s²).
    pub worst_deceleration: f64,
    /// Overlapping vehicle pairs.
    pub collisions: u64,
    /// Teleports (SUMO's `time-to-teleport`).
    pub teleports: u64,
    /// Steps made.
    pub steps: u64,
    /// Simulated time at the end (s).
    pub end_time: f64,
}

/// The length (m) of `route` from the front at `depart_pos` on its first edge to the
/// end of its last: its edges and the internal lanes between them.
fn route_length(net: &Network, route: &[EdgeId], depart_pos: f64) -> f64 {
    let mut len = 0.0;
    for (k, &e) in route.iter().enumerate() {
        let ed = net.edge(e);
        len += if k == 0 {
            (ed.length - depart_pos).max(0.0)
        } else {
            ed.length
        };
        if let Some(&next) = route.get(k + 1) {
            let through = (0..net.lane_count(e))
                .filter_map(|i| net.lane_id(e, i))
                .flat_map(|l| net.lane_connections(l))
                .find(|&c| net.lane(net.connection(c).to_lane).edge == Some(next));
            if let Some(c) = through {
                len += net.connection(c).length;
            }
        }
    }
    len
}

/// Runs `ep` until every vehicle arrived or `max_steps`, writing FCD to `fcd` if given.
/// `names` are the vehicles' ids for the outputs (default: their index).
pub fn run_episode(
    ep: &Episode,
    names: Option<&[String]>,
    fcd: Option<&mut dyn Write>,
) -> Result<RunResult> {
    let mut sim = ep.simulation()?;
    run_simulation(&mut sim, ep.max_steps, names, fcd)
}

/// Runs `sim` (see [`run_episode`]).
pub fn run_simulation(
    sim: &mut Simulation,
    max_steps: u64,
    names: Option<&[String]>,
    fcd: Option<&mut dyn Write>,
) -> Result<RunResult> {
    let io = |e: std::io::Error| SumoError::io("FCD output", e);
    let n = sim.vehicle_count();
    let demand = sim.demand().clone();
    let ty = |v: usize| &demand.types[demand.departures[v].vtype.0 as usize];
    let mut writer = match fcd {
        Some(w) => Some(FcdWriter::new(w, sim, names).map_err(io)?),
        None => None,
    };
    let mut prev: Vec<Option<f64>> = vec![None; n];
    let mut last: Vec<(u32, f64, f64)> = vec![(0, 0.0, 0.0); n];
    // The lane each vehicle was first seen on, at the end of its insertion step (its
    // `departLane`: the demand's may be "best", chosen at insertion).
    let mut first_lane: Vec<Option<u32>> = vec![None; n];
    let mut hard = 0u64;
    let mut worst = 0.0f64;
    let mut pairs: BTreeSet<(u32, u32)> = BTreeSet::new();
    let dt = sim.step_length();
    // One pass over the lanes after each step serves both counters: a running vehicle
    // is in exactly one lane's queue (its front's lane), so the speed before the next
    // step is recorded here too — a scan of the whole demand per step was most of a
    // large network's run time.
    while !sim.all_arrived() && sim.steps() < max_steps {
        sim.step();
        for lane in sim.occupied_lanes() {
            let mut lead_back: Option<(u32, f64)> = None;
            for f in sim.lane_vehicles(lane) {
                let Some(view) = sim.vehicle(f) else {
                    continue;
                };
                let v = f.0 as usize;
                if view.lane == lane {
                    let p = prev[v].unwrap_or(demand.departures[v].speed);
                    let d = (p - view.speed) / dt;
                    worst = worst.max(d);
                    if d > ty(v).decel + DECEL_TOLERANCE {
                        hard += 1;
                    }
                    last[v] = (view.lane.0, view.position, view.speed);
                    first_lane[v].get_or_insert(view.lane.0);
                    prev[v] = Some(view.speed);
                }
                if let Some((lead, back)) = lead_back
                    && view.position > back + 1e-6
                {
                    pairs.insert((lead, f.0));
                }
                lead_back = Some((f.0, view.position - ty(v).length));
            }
        }
        if let Some(w) = writer.as_mut() {
            w.timestep(sim).map_err(io)?;
        }
    }
    if let Some(w) = writer {
        w.finish().map_err(io)?;
    }
    let net = sim.network();
    let end = sim.time();
    let mut trips = Vec::new();
    let mut lane_changes = 0u64;
    for r in sim.trip_records() {
        lane_changes += u64::from(r.lane_changes);
        let Some(depart) = r.depart else { continue };
        let v = r.vehicle.0 as usize;
        let dep = &demand.departures[v];
        let t = ty(v);
        let route = &demand.routes[dep.route.0 as usize];
        let depart_pos = dep.pos.unwrap_or(t.length);
        let route_length = route_length(net, route, depart_pos);
        let (ll, lp, ls) = last[v];
        let lane_id = pherl_traffic::LaneId(ll);
        let duration = r.arrival.unwrap_or(end) - depart;
        trips.push(TripInfo {
            id: match names {
                Some(n) => n.get(v).cloned().unwrap_or_else(|| v.to_string()),
                None => v.to_string(),
            },
            vtype: crate::export::type_name(dep.vtype.0 as usize),
            depart,
            depart_lane: match first_lane[v] {
                Some(l) => crate::pherl_lane_name(net, pherl_traffic::LaneId(l)),
                None => {
                    let e = net.edge(route[0]);
                    let index = if dep.lane == pherl_traffic::BEST_LANE {
                        0
                    } else {
                        dep.lane
                    };
                    crate::lane_name(&e.name, index.saturating_add(e.source_lane_offset))
                }
            },
            depart_pos,
            depart_speed: dep.speed,
            depart_delay: depart - r.scheduled_depart,
            arrival: r.arrival,
            arrival_lane: crate::pherl_lane_name(net, lane_id),
            arrival_pos: if r.arrival.is_some() {
                net.lane(lane_id).length
            } else {
                lp
            },
            arrival_speed: ls,
            duration,
            route_length,
            waiting_time: r.waiting_time,
            waiting_count: r.stops,
            time_loss: r.time_loss,
        });
    }
    Ok(RunResult {
        trips,
        vehicles: n,
        lane_changes,
        hard_decelerations: hard,
        worst_deceleration: worst,
        collisions: pairs.len() as u64,
        teleports: sim.teleports(),
        steps: sim.steps(),
        end_time: end,
    })
}

/// The vehicle id used in outputs for pherl vehicle `id`.
pub fn vehicle_name(names: Option<&[String]>, id: VehicleId) -> String {
    names
        .and_then(|n| n.get(id.0 as usize).cloned())
        .unwrap_or_else(|| id.0.to_string())
}
