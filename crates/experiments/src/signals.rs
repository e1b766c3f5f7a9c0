//! Evaluation of the `signals` scenario (traffic lights as agents, `pherl_env::signals`):
//! its baseline policies ([`SignalsPolicy`]: the network's own fixed-time programs, max
//! pressure, uniformly random legal greens), one episode run to its end with its trip
//! statistics and throughput ([`run_episode`], [`SignalsEpisode`]), and their mean ±
//! std over seeds ([`SignalsSummary`]). Building the env from the config's files is the
//! caller's (the CLI reads them with `pherl-sumo`).
//!
//! The trip statistics are those of `pherl sumo compare` on a `.sumocfg`: arrived
//! vehicles, mean duration (arrival − insertion) of the arrived ones, and the means of
//! waiting time, time loss and depart delay over the inserted ones, and teleports.

use pherl_env::{MultiAgentEnv, SignalsEnv, StepOut, masked_argmax};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

use crate::metrics::mean_std;

/// The baselines of the signals scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalsPolicy {
    /// The network's own programs, untouched (sumo-rl's `fixed_ts`): what `pherl sim`
    /// and SUMO run.
    FixedTime,
    /// Per light, the legal green of largest pressure (vehicles on the incoming lanes of
    /// its green links minus those on their outgoing lanes, each lane pair once), the
    /// current green on ties; min green holds it as the mask does.
    MaxPressure,
    /// A uniformly random legal green per light (seeded by the episode).
    Random,
}

impl SignalsPolicy {
    /// Every policy.
    pub const ALL: [SignalsPolicy; 3] = [
        SignalsPolicy::FixedTime,
        SignalsPolicy::MaxPressure,
        SignalsPolicy::Random,
    ];

    /// Its name: `fixed_time`, `max_pressure`, `random`.
    pub fn name(self) -> &'static str {
        match self {
            SignalsPolicy::FixedTime => "fixed_time",
            SignalsPolicy::MaxPressure => "max_pressure",
            SignalsPolicy::Random => "random",
        }
    }

    /// The policy of a name.
    pub fn from_name(s: &str) -> Option<SignalsPolicy> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }
}

/// One episode of the signals scenario under a policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SignalsEpisode {
    /// The episode seed.
    pub seed: u64,
    /// Vehicles of the demand.
    pub vehicles: usize,
    /// Vehicles arrived by the end.
    pub arrived: usize,
    /// Mean duration of the arrived vehicles' trips, arrival − insertion (s).
    pub mean_trip_duration: f64,
    /// Mean waiting time of the inserted vehicles (s at < 0.1 m/s).
    pub mean_waiting_time: f64,
    /// Mean time loss of the inserted vehicles (s).
    pub mean_time_loss: f64,
    /// Mean depart delay of the inserted vehicles (s).
    pub mean_depart_delay: f64,
    /// Teleports.
    pub teleports: u64,
    /// Sum of every light's rewards over the episode.
    pub total_reward: f64,
    /// Env steps.
    pub steps: u32,
    /// Agent-steps (one decision of one light).
    pub agent_steps: u64,
    /// Decisions the mask forbade (executed as sumo-rl would).
    pub illegal_actions: u64,
    /// Changes of green.
    pub phase_changes: u64,
    /// Wall time of the episode (s; reset, policy and steps).
    pub wall_seconds: f64,
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Runs one episode of `env` from `seed` under `policy` to its end (fixed time switches
/// the env to the programs for the episode and back).
pub fn run_episode(env: &mut SignalsEnv, policy: SignalsPolicy, seed: u64) -> SignalsEpisode {
    let t0 = Instant::now();
    let was_fixed = env.fixed_time();
    env.set_fixed_time(policy == SignalsPolicy::FixedTime);
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![0u32; spec.num_slots];
    let mut pressure = vec![0f32; spec.action_count];
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5349_474E_414C_5321);
    env.reset(seed, &mut out);
    let mut total_reward = 0.0;
    let mut agent_steps = 0u64;
    let a = spec.action_count;
    while !out.episode_done {
        for (s, act) in actions.iter_mut().enumerate() {
            let mask = &out.action_mask[s * a..(s + 1) * a];
            *act = match policy {
                SignalsPolicy::FixedTime => 0,
                SignalsPolicy::MaxPressure => {
                    let n = env.agent_action_count(s);
                    env.green_pressures(s, &mut pressure[..n]);
                    let cur = env.agents()[s].ctl.green;
                    let best = masked_argmax(&pressure[..n], &mask[..n]).unwrap_or(cur);
                    // Ties keep the current green.
                    if mask[cur] && pressure[cur] >= pressure[best] {
                        cur as u32
                    } else {
                        best as u32
                    }
                }
                SignalsPolicy::Random => {
                    let legal = mask.iter().filter(|&&m| m).count();
                    let k = rng.random_range(0..legal.max(1));
                    mask.iter()
                        .enumerate()
                        .filter(|(_, m)| **m)
                        .nth(k)
                        .map_or(0, |(i, _)| i as u32)
                }
            };
        }
        agent_steps += out.active.iter().filter(|&&x| x).count() as u64;
        env.step(&actions, &mut out);
        total_reward += out.reward.iter().map(|&r| f64::from(r)).sum::<f64>();
    }
    let wall_seconds = t0.elapsed().as_secs_f64();
    let trips: Vec<_> = env.trip_records().filter(|t| t.depart.is_some()).collect();
    let arrived = || trips.iter().filter(|t| t.arrival.is_some());
    let ep = SignalsEpisode {
        seed,
        vehicles: env.sim().vehicle_count(),
        arrived: arrived().count(),
        mean_trip_duration: mean(arrived().filter_map(|t| t.travel_time())),
        mean_waiting_time: mean(trips.iter().map(|t| t.waiting_time)),
        mean_time_loss: mean(trips.iter().map(|t| t.time_loss)),
        mean_depart_delay: mean(trips.iter().filter_map(|t| t.depart_delay())),
        teleports: env.sim().teleports(),
        total_reward,
        steps: out.step,
        agent_steps,
        illegal_actions: env.stats().illegal_actions,
        phase_changes: env.stats().phase_changes,
        wall_seconds,
    };
    env.set_fixed_time(was_fixed);
    ep
}

/// One metric of an episode.
type Metric = fn(&SignalsEpisode) -> f64;

/// Mean and population std of one metric over the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SignalsStat {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Episodes where it is defined.
    pub n: usize,
}

/// A policy's episodes on one signals scenario, and their means.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SignalsSummary {
    /// The policy.
    pub policy: SignalsPolicy,
    /// The agents (tlLogic ids), slot by slot.
    pub agents: Vec<String>,
    /// Each agent's observation size (sumo-rl's `n_green + 1 + 2 × lanes`).
    pub obs_dims: Vec<usize>,
    /// Each agent's action count (its greens).
    pub action_counts: Vec<usize>,
    /// Mean ± std per metric over the episodes.
    pub metrics: BTreeMap<String, SignalsStat>,
    /// The episodes.
    pub episodes: Vec<SignalsEpisode>,
}

impl SignalsSummary {
    /// The summary of `episodes` of `policy` on `env`.
    pub fn new(env: &SignalsEnv, policy: SignalsPolicy, episodes: Vec<SignalsEpisode>) -> Self {
        let n = env.spec().num_slots;
        let mut metrics = BTreeMap::new();
        let per: [(&str, Metric); 9] = [
            ("arrived", |e| e.arrived as f64),
            ("mean_trip_duration", |e| e.mean_trip_duration),
            ("mean_waiting_time", |e| e.mean_waiting_time),
            ("mean_time_loss", |e| e.mean_time_loss),
            ("mean_depart_delay", |e| e.mean_depart_delay),
            ("teleports", |e| e.teleports as f64),
            ("total_reward", |e| e.total_reward),
            ("phase_changes", |e| e.phase_changes as f64),
            ("agent_steps_per_second", |e| {
                e.agent_steps as f64 / e.wall_seconds.max(1e-9)
            }),
        ];
        for (k, f) in per {
            let xs: Vec<f64> = episodes.iter().map(f).filter(|x| x.is_finite()).collect();
            if let Some((mean, std)) = mean_std(&xs) {
                metrics.insert(
                    k.to_string(),
                    SignalsStat {
                        mean,
                        std,
                        n: xs.len(),
                    },
                );
            }
        }
        SignalsSummary {
            policy,
            agents: env.agent_ids().map(str::to_string).collect(),
            obs_dims: (0..n).map(|s| env.agent_obs_dim(s)).collect(),
            action_counts: (0..n).map(|s| env.agent_action_count(s)).collect(),
            metrics,
            episodes,
        }
    }
}

impl std::fmt::Display for SignalsSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "signals, policy {}: {} lights, {} episode(s)",
            self.policy.name(),
            self.agents.len(),
            self.episodes.len()
        )?;
        for (k, s) in &self.metrics {
            writeln!(f, "  {k:<24} {:>12.3} ± {:.3}", s.mean, s.std)?;
        }
        Ok(())
    }
}
