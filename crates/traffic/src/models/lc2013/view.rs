//! What LC2013 reads and returns: the deciding vehicle ([`Own`]), its surroundings
//! ([`Neighbourhood`], built by the lane changer) and its [`Decision`].

use crate::error::LaneChangeRefused;
use crate::ids::LaneChange;
use crate::models::idm::Idm;
use crate::models::vehicle_type::TypeParams;

/// A vehicle as the model sees it: its state and its type's parameters (borrowed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Car<'a> {
    /// Its id (index in the demand).
    pub id: u32,
    /// Front position on its lane (m).
    pub pos: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Acceleration in the last step (m/s²).
    pub acc: f64,
    /// Length, min gap, decelerations, τ, maximum speed.
    pub ty: &'a TypeParams,
    /// Its IDM when it drives with IDM (`None`: Krauss).
    pub idm: Option<&'a Idm>,
}

/// A vehicle's LC2013 state from step to step (`MSLCM_LC2013`'s members of the same
/// names); all zero at insertion and after each change (`changed()`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// `mySpeedGainProbability`: the wish to change for speed (left > 0, right < 0).
    pub speed_gain: f64,
    /// `myKeepRightProbability`: the wish to keep right (< 0).
    pub keep_right: f64,
    /// `myLookAheadSpeed` (m/s).
    pub look_ahead_speed: f64,
}

/// The deciding vehicle: itself, its place on its edge and its LC2013 state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Own<'a> {
    /// The vehicle.
    pub car: Car<'a>,
    /// Index of its lane on the edge (0 = rightmost).
    pub lane: u32,
    /// Lanes of the edge.
    pub lanes: u32,
    /// Speed limit of its lane (m/s).
    pub lane_speed: f64,
    /// Length of its lane (m).
    pub lane_length: f64,
    /// Its LC2013 state.
    pub state: State,
    /// Speed advice for the next step so far (`INFINITY`: none).
    pub advice: f64,
    /// Asked to make room for a blocked changer in this direction (−1 right, +1 left,
    /// 0 none; `LCA_AMBLOCKINGFOLLOWER`).
    pub coop: i8,
    /// Step length Δt (s).
    pub dt: f64,
    /// The per-step decay factors `0.5^Δt`, `0.8^Δt` of the speed-gain wish.
    pub decay: [f64; 2],
}

/// What the model reads about a vehicle's surroundings on its edge; lanes are indices
/// on the edge. Read-only: a decision changes nothing until the changer applies it.
pub trait Neighbourhood {
    /// The deciding vehicle.
    fn own(&self) -> &Own<'_>;
    /// Usable distance (m) of lane `k` from its start (SUMO's best lanes, `preb`): to the
    /// first closure ahead or the end of the route's reach on it.
    fn usable(&self, k: u32) -> f64;
    /// Speed limit of lane `k` (m/s).
    fn lane_speed(&self, k: u32) -> f64;
    /// Occupation (m) of lane `k` ahead of the vehicle's front: the vehicles strictly
    /// ahead with their min gaps.
    fn occupation(&self, k: u32) -> f64;
    /// The vehicle's leader on lane `k` (as if it were there).
    fn leader(&self, k: u32) -> Option<Car<'_>>;
    /// The vehicle's follower on lane `k` (as if it were there).
    fn follower(&self, k: u32) -> Option<Car<'_>>;
    /// Whether an active blockage on lane `k` covers the vehicle's front.
    fn closed_beside(&self, k: u32) -> bool;
    /// The last and the first vehicle of lane `k` blocked from an urgent change in this
    /// phase (`MSLaneChanger`'s `lastBlocked`, `firstBlocked`).
    fn blocked(&self, k: u32) -> (Option<Car<'_>>, Option<Car<'_>>);
    /// The changer's safety check of a change to lane `k` now.
    fn check(&self, k: u32) -> Result<(), LaneChangeRefused>;
    /// Whether the follower on lane `k` could not stay behind the vehicle there (the
    /// follower side of the check, asked when the leader side failed).
    fn follower_blocks(&self, k: u32) -> bool;
}

/// Speed advice and flags for a neighbour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advice {
    /// The neighbour.
    pub id: u32,
    /// Speed advice for its next step (`INFINITY`: none; the lowest one wins).
    pub speed: f64,
    /// `LCA_AMBLOCKINGLEADER`: speed up to let the changer fall in behind.
    pub hurry: bool,
    /// `LCA_AMBLOCKINGFOLLOWER` with the changer's direction (−1 right, +1 left, 0 none).
    pub coop: i8,
}

impl Advice {
    /// No advice yet, to `id`.
    pub(super) fn to(id: u32) -> Advice {
        Advice {
            id,
            speed: f64::INFINITY,
            hurry: false,
            coop: 0,
        }
    }
}

/// The model's answer for one vehicle and step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The change to make (the check already passed); `Stay` for none.
    pub change: LaneChange,
    /// Its new LC2013 state (a change resets it: [`State::default`]).
    pub state: State,
    /// Own speed advice for the next step (`INFINITY`: none).
    pub advice: f64,
    /// Blocked and strategic: speed up unless advised otherwise (`_patchSpeed`).
    pub hurry: bool,
    /// Blocked from an urgent change: the changer notes it as its lane's last blocked.
    pub blocked: bool,
    /// Advice to the leader on the target lane.
    pub leader: Option<Advice>,
    /// Advice to the follower on the target lane.
    pub follower: Option<Advice>,
}

impl Decision {
    /// Speed advice for the vehicle itself (the lowest one wins).
    #[inline]
    pub(super) fn advise(&mut self, speed: f64) {
        self.advice = self.advice.min(speed.max(0.0));
    }
}

/// Speed advice for a neighbour (the lowest one wins).
pub(super) fn advise(a: &mut Advice, speed: f64) {
    a.speed = a.speed.min(speed.max(0.0));
}
