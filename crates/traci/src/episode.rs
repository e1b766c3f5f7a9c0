//! A pherl [`Episode`] run in SUMO over TraCI under SUMO's own models (what `control:
//! builtin` means in pherl): exported with `pherl-sumo`, built by `netconvert`, stepped
//! one `step_length` at a time, every vehicle subscribed to its state from the step it
//! departs ([`VehicleState`]: position, lane, lane position, speed, leader, edge). The
//! trips are computed in pherl from those mirrored states, by SUMO's definitions:
//!
//! - depart and arrival: the simulation time at the start of the step whose departed /
//!   arrived list holds the vehicle (SUMO inserts and moves at time `t`, then the clock
//!   reads `t + step_length`);
//! - waiting time: `step_length` per step ending below 0.1 m/s
//!   ([`pherl_traffic::records::HALTING_SPEED`], SUMO's halting threshold);
//! - stops: transitions into that state (SUMO's `waitingCount`);
//! - lane changes: a new lane index on the same edge (a change in the very step that
//!   also crosses onto the next piece of an edge split at a blockage is not seen).
//!
//! The client decides the end: under TraCI, SUMO 1.28 steps on past the config's `end`
//! time (checked), so the run stops when every vehicle arrived or at the episode's
//! `max_steps`.
//!
//! This is the data path a SUMO backend of the env reads (the state of every vehicle each
//! step); the tests check it against SUMO's own tripinfo and lane-change outputs of the
//! same run. It does not drive the vehicles: no command is sent.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use pherl_sumo::Episode;
use pherl_sumo::export::{build_net, export};
use pherl_traffic::records::HALTING_SPEED;

use crate::client::VehicleState;
use crate::error::{Result, TraciError};
use crate::process::{Sumo, SumoOptions};
use crate::wire::{Value, id};

/// One vehicle's trip as mirrored through TraCI.
#[derive(Clone, Debug, PartialEq)]
pub struct MirroredTrip {
    /// SUMO's vehicle id (pherl's vehicle index).
    pub id: String,
    /// Departure time (s).
    pub depart: f64,
    /// Arrival time (s), if it arrived.
    pub arrival: Option<f64>,
    /// Time below the halting speed (s).
    pub waiting_time: f64,
    /// Transitions into standstill.
    pub stops: u32,
    /// Lane changes.
    pub lane_changes: u32,
}

/// A run of an episode through TraCI.
#[derive(Clone, Debug)]
pub struct TraciRun {
    /// Trips of the vehicles that departed, in departure order.
    pub trips: Vec<MirroredTrip>,
    /// Steps run.
    pub steps: u64,
    /// Vehicle-steps mirrored (states read).
    pub vehicle_steps: u64,
    /// Wall time of the stepping loop (start-up and close excluded).
    pub wall: Duration,
    /// SUMO's version string.
    pub sumo_version: String,
    /// The folder of the export and of SUMO's outputs.
    pub dir: PathBuf,
}

/// Where the programs are (`None`: found as `pherl-sumo`'s tools find them).
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// `sumo` (a file or a folder).
    pub sumo: Option<PathBuf>,
    /// `netconvert` (default: beside `sumo`, else found).
    pub netconvert: Option<PathBuf>,
}

struct Live {
    trip: usize,
    last: VehicleState,
    halting: bool,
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

/// Exports `ep` into `dir`, runs it in SUMO through TraCI until every vehicle arrived or
/// the episode's step limit, and closes SUMO (its outputs are written into `dir`).
pub fn run_builtin(ep: &Episode, dir: &Path, opts: &RunOptions) -> Result<TraciRun> {
    let sumo_err = |e: pherl_sumo::SumoError| match e {
        pherl_sumo::SumoError::ToolMissing { .. } => TraciError::SumoMissing(e.to_string()),
        e => TraciError::Start {
            command: "export".into(),
            detail: e.to_string(),
        },
    };
    let files = export(ep, dir, &ep.name).map_err(sumo_err)?;
    let netconvert = match &opts.netconvert {
        Some(n) => pherl_sumo::tools::find("netconvert", Some(n)),
        None => pherl_sumo::tools::find_netconvert(opts.sumo.as_deref()),
    }
    .map_err(sumo_err)?;
    build_net(&files, &netconvert).map_err(sumo_err)?;
    let mut so = SumoOptions::new(files.path("sumocfg"));
    so.sumo = opts.sumo.clone();
    so.seed = ep.config.seed;
    let mut sumo = Sumo::start(&so)?;
    sumo.subscribe_departed_arrived()?;
    let dt = ep.config.step_length;
    let total = ep.demand.departures.len();
    let mut trips: Vec<MirroredTrip> = Vec::with_capacity(total);
    let mut live: BTreeMap<String, Live> = BTreeMap::new();
    let (mut steps, mut vehicle_steps, mut arrived) = (0u64, 0u64, 0usize);
    let t0 = Instant::now();
    while steps < ep.max_steps && arrived < total {
        let subs = sumo.simulation_step(0.0)?;
        steps += 1;
        let now = steps as f64 * dt;
        let mut departed = Vec::new();
        for s in &subs {
            if s.response == id::CMD_SUBSCRIBE_SIM_VARIABLE + id::RESPONSE_OFFSET {
                departed = strings(s.get(id::VAR_DEPARTED_VEHICLES_IDS), "departed")?;
                for v in strings(s.get(id::VAR_ARRIVED_VEHICLES_IDS), "arrived")? {
                    if let Some(l) = live.remove(&v) {
                        trips[l.trip].arrival = Some(now - dt);
                        arrived += 1;
                    }
                }
                continue;
            }
            let Some(l) = live.get_mut(&s.object) else {
                continue;
            };
            let st = VehicleState::from_subscription(s)?;
            vehicle_steps += 1;
            let t = &mut trips[l.trip];
            let halting = st.speed < HALTING_SPEED;
            if halting {
                t.waiting_time += dt;
                if !l.halting {
                    t.stops += 1;
                }
            }
            l.halting = halting;
            if st.road_id == l.last.road_id && st.lane_index != l.last.lane_index {
                t.lane_changes += 1;
            }
            l.last = st;
        }
        for v in departed {
            let st = sumo.subscribe_vehicle_state(&v, 0.0)?;
            vehicle_steps += 1;
            let halting = st.speed < HALTING_SPEED;
            trips.push(MirroredTrip {
                id: v.clone(),
                depart: now - dt,
                arrival: None,
                waiting_time: if halting { dt } else { 0.0 },
                stops: u32::from(halting),
                lane_changes: 0,
            });
            live.insert(
                v,
                Live {
                    trip: trips.len() - 1,
                    last: st,
                    halting,
                },
            );
        }
    }
    let wall = t0.elapsed();
    let sumo_version = sumo.version().to_string();
    sumo.close()?;
    Ok(TraciRun {
        trips,
        steps,
        vehicle_steps,
        wall,
        sumo_version,
        dir: dir.to_path_buf(),
    })
}
