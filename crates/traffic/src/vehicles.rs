//! Vehicle state as a structure of arrays, indexed by `VehicleId` (= index in demand
//! order). Static parameters (copied from the vehicle type), dynamic state, junction and
//! lane-change control state, and per-trip counters live in parallel `Vec`s allocated once.

use crate::ids::JunctionCommand;
use crate::insertion::Demand;
use crate::models::car_following::CarFollowModel;
use crate::models::idm::Idm;

/// Sentinel: no connection / reservation.
pub(crate) const NONE: u32 = u32::MAX;
/// `nc` sentinel: the route ends on the current lane (the vehicle leaves at its end).
pub(crate) const EXIT: u32 = u32::MAX - 1;
/// `nc` sentinel: the current lane has no connection to the route's next edge.
pub(crate) const DEAD: u32 = u32::MAX - 2;

/// Life-cycle status of a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VehicleStatus {
    /// Not yet inserted (departure time not reached, or no room yet).
    Pending,
    /// On the network.
    Running,
    /// Reached the end of its route.
    Arrived,
    /// Taken off the network after standing still for `time_to_teleport` s, moving
    /// along its route until it finds room (SUMO's teleport).
    Teleporting,
}

/// Lane-change model of a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneChangeModel {
    /// Built-in rule model (LC2013-like): strategic, speed gain, keep right.
    Builtin,
    /// Only commanded lane changes.
    Commanded,
    /// Never changes lanes.
    None,
}

/// A vehicle's static parameters in one place (a copy of the columns of the same name
/// in [`VehicleStore`]; `sigma` lives only here), for the planning loop and the models:
/// one bounds check and one cache line per vehicle instead of eight.
pub(crate) use crate::models::vehicle_type::TypeParams as Params;

#[derive(Clone, Debug)]
pub(crate) struct VehicleStore {
    /// Static parameters, packed (the same values as the columns below).
    pub params: Vec<Params>,
    // static
    pub route: Vec<u32>,
    pub depart_time: Vec<f64>,
    pub length: Vec<f64>,
    pub min_gap: Vec<f64>,
    pub vmax: Vec<f64>,
    pub accel: Vec<f64>,
    pub decel: Vec<f64>,
    /// `1 / decel` (for [`crate::krauss::safe_speed_r`]).
    pub inv_decel: Vec<f64>,
    pub tau: Vec<f64>,
    /// The IDM parameters of a vehicle following IDM, `None` for Krauss.
    pub idm: Vec<Option<Idm>>,
    /// Whether any vehicle follows IDM.
    pub any_idm: bool,
    // dynamic
    pub status: Vec<VehicleStatus>,
    pub lane: Vec<u32>,
    pub ridx: Vec<u32>,
    pub nc: Vec<u32>,
    pub pos: Vec<f64>,
    pub speed: Vec<f64>,
    pub acc: Vec<f64>,
    pub emergency: Vec<bool>,
    /// Step mark (`steps + 1`) of the step whose speed plan is in `next_speed`.
    pub planned: Vec<u64>,
    /// Blockage the vehicle may pass (it switched on too close ahead), `NONE` if none.
    pub pass_blk: Vec<u32>,
    // junction control
    pub res: Vec<u32>,
    /// The reservation the vehicle's back still holds while its front asks for the next
    /// junction (a lane shorter than the vehicle: its back is still in the junction
    /// before), `NONE` if none.
    pub res_tail: Vec<u32>,
    /// `res` covers only the way in to its connection's internal junction
    /// (`sim/internal_junction.rs`), not the crossing.
    pub entry_only: Vec<bool>,
    pub pend: Vec<bool>,
    pub jcmd: Vec<Option<JunctionCommand>>,
    pub jcommanded: Vec<bool>,
    // lane changing
    pub lc_model: Vec<LaneChangeModel>,
    pub last_lc: Vec<f64>,
    /// LC2013's state (speed-gain and keep-right wishes, look-ahead speed).
    pub lc_state: Vec<crate::models::lc2013::State>,
    /// Speed advice from lane changing for the next step (`INFINITY`: none).
    pub lc_advice: Vec<f64>,
    /// LC2013 `LCA_AMBLOCKINGLEADER` for the next step: speed up (halve the dawdling)
    /// to let a blocked changer fall in behind.
    pub lc_hurry: Vec<bool>,
    /// LC2013 `LCA_AMBLOCKINGFOLLOWER` with the direction of the blocked change
    /// (−1 right, +1 left, 0 none): set in this lane-change phase, read by the vehicle's
    /// own decision later in it (`amBlockingFollowerPlusNB`).
    pub lc_coop: Vec<i8>,
    // records
    pub depart: Vec<f64>,
    pub arrival: Vec<f64>,
    pub wait_total: Vec<f64>,
    /// SUMO's timeLoss: the sum over steps of `Δt·(v_max − v)/v_max` (s).
    pub time_loss: Vec<f64>,
    pub wait_cur: Vec<f64>,
    pub halting: Vec<bool>,
    pub stops: Vec<u32>,
    pub lane_changes: Vec<u32>,
    pub emergencies: Vec<u32>,
}

impl VehicleStore {
    pub fn new(d: &Demand, default_sigma: f64, lc: LaneChangeModel, jcommanded: bool) -> Self {
        let n = d.departures.len();
        let ty = |i: usize| &d.types[d.departures[i].vtype.0 as usize];
        let col = |f: &dyn Fn(usize) -> f64| (0..n).map(f).collect::<Vec<f64>>();
        let (length, min_gap, vmax) = (
            col(&|i| ty(i).length),
            col(&|i| ty(i).min_gap),
            col(&|i| ty(i).max_speed),
        );
        let (accel, decel, inv_decel) = (
            col(&|i| ty(i).accel),
            col(&|i| ty(i).decel),
            col(&|i| 1.0 / ty(i).decel),
        );
        let idm: Vec<Option<Idm>> = (0..n)
            .map(|i| {
                let t = ty(i);
                match t.car_follow {
                    CarFollowModel::Krauss => None,
                    CarFollowModel::Idm { delta, stepping } => Some(Idm::new(
                        t.accel, t.decel, t.tau, t.min_gap, delta, stepping,
                    )),
                }
            })
            .collect();
        // IDM does not dawdle.
        let (tau, sigma) = (
            col(&|i| ty(i).tau),
            col(&|i| {
                if idm[i].is_some() {
                    0.0
                } else {
                    ty(i).sigma.unwrap_or(default_sigma)
                }
            }),
        );
        let params = (0..n)
            .map(|i| Params {
                length: length[i],
                min_gap: min_gap[i],
                vmax: vmax[i],
                accel: accel[i],
                decel: decel[i],
                inv_decel: inv_decel[i],
                tau: tau[i],
                sigma: sigma[i],
            })
            .collect();
        VehicleStore {
            params,
            route: d.departures.iter().map(|x| x.route.0).collect(),
            depart_time: col(&|i| d.departures[i].time),
            length,
            min_gap,
            vmax,
            accel,
            decel,
            inv_decel,
            tau,
            any_idm: idm.iter().any(Option::is_some),
            idm,
            status: vec![VehicleStatus::Pending; n],
            lane: vec![NONE; n],
            ridx: vec![0; n],
            nc: vec![NONE; n],
            pos: vec![0.0; n],
            speed: vec![0.0; n],
            acc: vec![0.0; n],
            emergency: vec![false; n],
            planned: vec![0; n],
            pass_blk: vec![NONE; n],
            res: vec![NONE; n],
            res_tail: vec![NONE; n],
            entry_only: vec![false; n],
            pend: vec![false; n],
            jcmd: vec![None; n],
            jcommanded: vec![jcommanded; n],
            lc_model: vec![lc; n],
            last_lc: vec![f64::NEG_INFINITY; n],
            lc_state: vec![Default::default(); n],
            lc_advice: vec![f64::INFINITY; n],
            lc_hurry: vec![false; n],
            lc_coop: vec![0; n],
            depart: vec![f64::NAN; n],
            arrival: vec![f64::NAN; n],
            wait_total: vec![0.0; n],
            time_loss: vec![0.0; n],
            wait_cur: vec![0.0; n],
            halting: vec![false; n],
            stops: vec![0; n],
            lane_changes: vec![0; n],
            emergencies: vec![0; n],
        }
    }

    /// Vehicle `v`'s IDM parameters, `None` for Krauss (read only in runs with IDM).
    #[inline(always)]
    pub fn idm_of(&self, v: usize) -> Option<Idm> {
        if self.any_idm { self.idm[v] } else { None }
    }

    pub fn len(&self) -> usize {
        self.status.len()
    }
}
