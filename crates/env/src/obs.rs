//! Observations (Tables 6.3, 6.8, 6.12), action pheromones (eq. 6.1, eq. 6.2) and rewards
//! (eq. 6.6, eq. 6.7, eq. 6.8) as plain functions of per-agent data, so that each can be checked
//! by hand.
//!
//! Highway observation (Table 6.3): `[pheromone_left, pheromone_own, pheromone_right,
//! lane_0, …, lane_{L-1}]` — the three perceived values (`[-1, 1]`), then the lane
//! one-hot (`lane_0` = rightmost). Junction observation (Tables 6.8 / 6.12):
//! `[pheromone_own, pheromone_other_in, pheromone_out_next, pheromone_out_other,
//! at_intersection, decided_to_yield, has_foes, is_stopped, foe_yielded]` with booleans
//! as 0/1. Without pheromones in the observation (IRL, Table 4.1 without method 3) the
//! pheromone columns are absent, not zeroed.
//!
//! Rewards use the perception *after* the step and its field update (§5.4.3: `step()`
//! "updates pheromone information, and computes rewards"), so the MAD term reflects the
//! zone the action led to. An agent that arrived in the step is scored on the perception
//! of the last zone it was in.

use pherl_pheromone::mad_reward_fixed;

use crate::config::{HighwayRewardConfig, JunctionRewardConfig};

/// Highway action: stay in the lane (the neutral action).
pub const STAY: u32 = 0;
/// Highway action: change to the lane on the left (`lane + 1`).
pub const LEFT: u32 = 1;
/// Highway action: change to the lane on the right (`lane − 1`).
pub const RIGHT: u32 = 2;
/// Junction action: yield (stop at the stop line, let the conflicting leg pass).
pub const YIELD: u32 = 0;
/// Junction action: go (take right of way; the neutral action — the simulator's safety
/// layer still holds the vehicle while a conflicting movement is occupied, §4.5).
pub const GO: u32 = 1;

/// Observation width of the highway.
pub fn highway_obs_dim(lanes: u32, with_pheromone: bool) -> usize {
    lanes as usize + if with_pheromone { 3 } else { 0 }
}

/// Observation width at junctions.
pub fn junction_obs_dim(with_pheromone: bool) -> usize {
    5 + if with_pheromone { 4 } else { 0 }
}

/// Writes a highway observation row (Table 6.3). `perceived` is `[left, own, right]`.
#[inline]
pub fn highway_obs(perceived: &[f32; 3], lane: u32, with_pheromone: bool, row: &mut [f32]) {
    let rest = if with_pheromone {
        row[..3].copy_from_slice(perceived);
        &mut row[3..]
    } else {
        row
    };
    rest.fill(0.0);
    rest[lane as usize] = 1.0;
}

/// The junction booleans of Table 6.8, each defined from the simulator's state after the
/// step:
/// - `at_intersection`: the vehicle is inside the junction (on the internal lane of its
///   movement, "in the midst of crossing");
/// - `decided_to_yield`: its standing command for the junction ahead is `Yield` (its last
///   executed action was yield and it has not entered since);
/// - `has_foes`: some vehicle of a conflicting movement (crossing the agent's path or
///   merging into its exit) is inside the junction, or is the first vehicle approaching
///   that movement (whether or not it already holds right of way) and at most
///   `foe_range` m from its stop line; the nearest such vehicle is *the* foe (a vehicle
///   inside counts as distance 0). Also for an agent already inside the junction;
/// - `is_stopped`: speed below 0.1 m/s (SUMO's halting threshold);
/// - `foe_yielded`: it has foes and the nearest one's standing command is `Yield`.
///
/// On an exit leg (no junction ahead) all are false except `is_stopped`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct JunctionFlags {
    /// Inside the junction.
    pub at_intersection: bool,
    /// Standing command is yield.
    pub decided_to_yield: bool,
    /// A foe is within range.
    pub has_foes: bool,
    /// Speed < 0.1 m/s.
    pub is_stopped: bool,
    /// The nearest foe's standing command is yield.
    pub foe_yielded: bool,
}

/// Writes a junction observation row (Table 6.8). `perceived` is `[own, other in, own
/// out, other out]`.
#[inline]
pub fn junction_obs(
    perceived: &[f32; 4],
    flags: JunctionFlags,
    with_pheromone: bool,
    row: &mut [f32],
) {
    let rest = if with_pheromone {
        row[..4].copy_from_slice(perceived);
        &mut row[4..]
    } else {
        row
    };
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    rest[0] = b(flags.at_intersection);
    rest[1] = b(flags.decided_to_yield);
    rest[2] = b(flags.has_foes);
    rest[3] = b(flags.is_stopped);
    rest[4] = b(flags.foe_yielded);
}

/// Pheromone per highway action `[stay, left, right]` = `[own, left, right]` zone value:
/// eq. 6.1's argmax (of a softmax, i.e. of the values) moves to the most desirable lane.
#[inline]
pub fn highway_action_pheromone(perceived: &[f32; 3]) -> [f32; 3] {
    [perceived[1], perceived[0], perceived[2]]
}

/// Pheromone per junction action `[yield, go]` = `[−other incoming, −own]` for a leg that
/// enters a junction, `[−own, −own]` otherwise. Negated so that the argmax (eq. 6.1's
/// rule, shared by every greedy pheromone policy) implements eq. 6.2: go exactly when
/// the own leg has the least pheromone of the junction's incoming legs (ties yield).
#[inline]
pub fn junction_action_pheromone(perceived: &[f32; 4], enters_junction: bool) -> [f32; 2] {
    if enters_junction {
        [-perceived[1], -perceived[0]]
    } else {
        [-perceived[0], -perceived[0]]
    }
}

/// Highway reward, eq. 6.6: `mad_weight · exp(−β·MAD)` (if pheromones are in the reward;
/// weight 1 as printed) + `step_penalty`
/// unless the agent arrived in this step + `illegal_penalty` for an intended illegal action.
#[inline]
pub fn highway_reward(
    perceived: &[f32; 3],
    beta: f32,
    mad_term: bool,
    arrived: bool,
    illegal: bool,
    w: &HighwayRewardConfig,
) -> f32 {
    let mut r = if mad_term {
        w.mad_weight * mad_reward_fixed(perceived, beta)
    } else {
        0.0
    };
    if !arrived {
        r += w.step_penalty;
    }
    if illegal {
        r += w.illegal_penalty;
    }
    r
}

/// Junction reward, eq. 6.7, eq. 6.8: `mad_weight · exp(−β·MAD)` (if in the reward; weight 1
/// as printed) + `arrival_bonus` in
/// the step the agent arrives, else `step_penalty` + `at_rest_penalty` if it is at rest
/// (speed < `rest_speed`) after the step; + `illegal_penalty` for an intended illegal
/// action.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn junction_reward(
    perceived: &[f32; 4],
    beta: f32,
    mad_term: bool,
    arrived: bool,
    speed: f32,
    illegal: bool,
    w: &JunctionRewardConfig,
) -> f32 {
    let mut r = if mad_term {
        w.mad_weight * mad_reward_fixed(perceived, beta)
    } else {
        0.0
    };
    if arrived {
        r += w.arrival_bonus;
    } else {
        r += w.step_penalty;
        if speed < w.rest_speed {
            r += w.at_rest_penalty;
        }
    }
    if illegal {
        r += w.illegal_penalty;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn highway_rows_by_hand() {
        let mut row = [9.0; 6];
        highway_obs(&[0.5, -0.25, 1.0], 1, true, &mut row);
        assert_eq!(row, [0.5, -0.25, 1.0, 0.0, 1.0, 0.0]);
        let mut row = [9.0; 3];
        highway_obs(&[0.5, -0.25, 1.0], 2, false, &mut row);
        assert_eq!(row, [0.0, 0.0, 1.0]);
        assert_eq!(
            highway_action_pheromone(&[0.5, -0.25, 1.0]),
            [-0.25, 0.5, 1.0]
        );
    }

    #[test]
    fn highway_reward_eq_6_6() {
        let w = HighwayRewardConfig::default();
        // [0, 0.3, 0.6]: mean 0.3, MAD 0.2 -> e^-0.2 = 0.8187308; -1 step.
        let r = highway_reward(&[0.0, 0.3, 0.6], 1.0, true, false, false, &w);
        assert!((r - (0.818_730_8 - 1.0)).abs() < 1e-6, "{r}");
        // Illegal adds -0.1; arrival drops the step penalty; no MAD term for IRL.
        let r = highway_reward(&[0.0, 0.3, 0.6], 1.0, true, false, true, &w);
        assert!((r - (0.818_730_8 - 1.1)).abs() < 1e-6);
        assert_eq!(highway_reward(&[0.2; 3], 1.0, true, true, false, &w), 1.0);
        assert_eq!(
            highway_reward(&[0.0, 0.3, 0.6], 1.0, false, false, false, &w),
            -1.0
        );
    }

    #[test]
    fn aligned_profile_makes_every_step_cost() {
        use crate::config::{RewardProfile, ScenarioConfig};
        let reward_of = |yaml: &str, p: RewardProfile| {
            let mut c = ScenarioConfig::from_yaml_str(yaml).unwrap();
            c.apply_reward_profile(p);
            c.validate().unwrap();
            c
        };
        // Highway: MAD term weighted 1/2, so a step costs at least 0.5 even at MAD 0.
        let ScenarioConfig::Highway(h) = reward_of("kind: highway\n", RewardProfile::Aligned)
        else {
            panic!()
        };
        assert_eq!(h.reward.mad_weight, 0.5);
        let r = highway_reward(&[0.2; 3], 1.0, true, false, false, &h.reward);
        assert!((r - (0.5 - 1.0)).abs() < 1e-6, "{r}");
        let printed = HighwayRewardConfig::default();
        let r = highway_reward(&[0.2; 3], 1.0, true, false, false, &printed);
        assert!(
            r.abs() < 1e-6,
            "as printed, MAD 0 cancels the step penalty: {r}"
        );
        // Junctions: step penalty -1 (eq. 6.6), so a moving agent at MAD 0 earns 0, not 0.9.
        for kind in ["intersection", "grid"] {
            let c = reward_of(&format!("kind: {kind}\n"), RewardProfile::Aligned);
            let w = match c {
                ScenarioConfig::Intersection(c) => c.reward,
                ScenarioConfig::Grid(c) => c.reward,
                _ => panic!(),
            };
            assert_eq!(w.step_penalty, -1.0);
            let r = junction_reward(&[0.1; 4], 1.0, true, false, 20.0, false, &w);
            assert!(r.abs() < 1e-6, "{kind}: {r}");
            let p = JunctionRewardConfig::default();
            let r = junction_reward(&[0.1; 4], 1.0, true, false, 20.0, false, &p);
            assert!((r - 0.9).abs() < 1e-6, "{kind} as printed: {r}");
        }
        // as_printed changes nothing.
        let a = ScenarioConfig::from_yaml_str("kind: grid\n").unwrap();
        assert_eq!(reward_of("kind: grid\n", RewardProfile::AsPrinted), a);
    }

    #[test]
    fn junction_rows_and_reward_eq_6_7() {
        let f = JunctionFlags {
            at_intersection: false,
            decided_to_yield: true,
            has_foes: true,
            is_stopped: true,
            foe_yielded: false,
        };
        let mut row = [9.0; 9];
        junction_obs(&[0.1, 0.2, 0.3, 0.4], f, true, &mut row);
        assert_eq!(row, [0.1, 0.2, 0.3, 0.4, 0.0, 1.0, 1.0, 1.0, 0.0]);
        let mut row = [9.0; 5];
        junction_obs(&[0.1, 0.2, 0.3, 0.4], f, false, &mut row);
        assert_eq!(row, [0.0, 1.0, 1.0, 1.0, 0.0]);
        let w = JunctionRewardConfig::default();
        // [0, 0, 1, 1]: MAD 0.5 -> e^-0.5 = 0.6065307; at rest: -0.1 - 0.5.
        let r = junction_reward(&[0.0, 0.0, 1.0, 1.0], 1.0, true, false, 0.0, false, &w);
        assert!((r - (0.606_530_7 - 0.6)).abs() < 1e-6, "{r}");
        // Moving and illegal: -0.1 - 0.5.
        let r = junction_reward(&[0.0, 0.0, 1.0, 1.0], 1.0, true, false, 5.0, true, &w);
        assert!((r - (0.606_530_7 - 0.6)).abs() < 1e-6);
        // Arrival: +5, no step or rest penalty.
        let r = junction_reward(&[0.3; 4], 1.0, true, true, 0.0, false, &w);
        assert_eq!(r, 6.0);
        // Eq. 6.2 through the argmax: go iff own leg has the least pheromone.
        assert_eq!(
            junction_action_pheromone(&[-0.5, 0.2, 0.0, 0.0], true),
            [-0.2, 0.5]
        );
        assert_eq!(
            junction_action_pheromone(&[0.7, 0.2, 0.0, 0.0], false),
            [-0.7, -0.7]
        );
    }
}
