//! The evaluation metrics of thesis §6.3 (Table 6.1), computed from an
//! [`EpisodeRecord`], and their mean ± std over runs.
//!
//! Readings of the thesis, each a choice documented here:
//! - **Total simulation time** (§6.3.3): steps until every vehicle arrived, times the step
//!   length; an episode cut at the step limit reports the limit.
//! - **Mean travel / waiting time, stops, lane changes** (§6.3.3–6.3.6): means over the
//!   vehicles of the episode (travel time over arrived vehicles; the others over every
//!   inserted vehicle). The waiting time is SUMO's on-road `waitingTime` (time at
//!   < 0.1 m/s after insertion), so it can never exceed the trip's duration.
//! - **Mean depart delay** (SUMO's `departDelay`): the time a vehicle queued before it
//!   could be inserted, `depart − scheduled departure`, over every vehicle scheduled
//!   before the episode ended (one still queued at the end counts with its wait so far, a
//!   lower bound). **Mean total wait**: depart delay plus on-road waiting, over the same
//!   vehicles — the reading of the thesis's junction "waiting time", which exceeds its
//!   travel time (Table 6.16: 147.25 s vs 32.45 s) and so cannot be on-road waiting.
//! - **Policy diagnostics** (not in the thesis): per run, the agent decisions with more
//!   than one legal action and how often each action was chosen at them
//!   ([`RunMetrics::decisions`], [`RunMetrics::choices`]); none under `control: builtin`.
//! - **Cumulative-mean Gini / entropy** (§6.3.1, §6.3.2, the tables' "Mean ... Gini"):
//!   the running mean ([`RunningMean`]) of the per-step value; the table reports its
//!   final value, i.e. the mean over the episode. The agent distribution is averaged only
//!   over steps with at least one agent on the road (an empty road has no distribution).
//! - **Pheromone scale** (§6.3.1: "we normalize our pheromone values in the range 0 to 1
//!   (from -1 to +1)"): Gini and entropy need non-negative values; [`PheromoneScale`]
//!   says how field values are read (default `shift`, `(v + 1)/2`, the text's map). The
//!   pheromone Gini, entropy and recovery time follow the chosen reading. On `[0, 1]` a
//!   distribution of mean `μ` has Gini at most `1 − μ` (the mass `nμ` concentrated on as
//!   few zones as possible), reported per run as the cumulative mean of `1 − μ_t`
//!   ([`Metric::PheromoneGiniBound`]): a Gini above it is not reachable.
//! - **Recovery time** (§6.3.4): see [`recovery_time`].
//! - **Time to equilibrium** (§6.5.2): see [`time_to_equilibrium`].
//! - **std** is the population standard deviation (numpy's default, `ddof = 0`) over the
//!   runs (seeds × trials); `seed_std` is the same over the per-seed means.

use crate::record::EpisodeRecord;
use pherl_pheromone::RunningMean;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Tolerance of the recovery band around the pre-disturbance Gini (§6.3.4: ±0.1).
pub const RECOVERY_TOLERANCE: f64 = 0.1;

/// Outcome of the recovery-time measurement for one disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recovery {
    /// Back in the band this many steps after the onset (0: never left it).
    Recovered(u32),
    /// Still outside the band when the episode ended, this many steps after the onset
    /// (a lower bound on the recovery time).
    Censored(u32),
}

impl Recovery {
    /// Steps, recovered or censored.
    pub fn steps(self) -> u32 {
        match self {
            Recovery::Recovered(s) | Recovery::Censored(s) => s,
        }
    }
}

/// Recovery after a disturbance, §6.3.4, on the per-step pheromone Gini series `gini`.
///
/// Precise reading: the baseline is the Gini just before the disturbance
/// (`gini[onset - 1]`, or `gini[0]` for an onset at 0). The field has *recovered* at the
/// first step `t ≥ onset` at which `|gini[t] − baseline| ≤ tolerance` after the series
/// has left that band at some step in `[onset, t)`; the recovery time is `t − onset`
/// steps. A series that never leaves the band recovered at once (0). One still outside
/// the band at the end is [`Recovery::Censored`] at `len − onset`. `None` when the onset
/// lies beyond the series.
pub fn recovery_time(gini: &[f64], onset: usize, tolerance: f64) -> Option<Recovery> {
    if onset >= gini.len() {
        return None;
    }
    let baseline = gini[onset.saturating_sub(1)];
    let mut left = false;
    for (t, &g) in gini.iter().enumerate().skip(onset) {
        let inside = (g - baseline).abs() <= tolerance;
        if !inside {
            left = true;
        } else if left {
            return Some(Recovery::Recovered((t - onset) as u32));
        }
    }
    Some(if left {
        Recovery::Censored((gini.len() - onset) as u32)
    } else {
        Recovery::Recovered(0)
    })
}

/// Time to equilibrium, §6.5.2 ("PERL seems to start decreasing at 190 steps"): the step
/// at which the cumulative-mean pheromone Gini `cum_gini` starts to fall for good, read as
/// the first step of its maximum over steps `≥ warmup`. `None` when that maximum is the
/// last step (the curve never falls) or the series is shorter than `warmup + 2`.
pub fn time_to_equilibrium(cum_gini: &[f64], warmup: usize) -> Option<u32> {
    if cum_gini.len() < warmup + 2 {
        return None;
    }
    let mut best = warmup;
    for t in warmup..cum_gini.len() {
        if cum_gini[t] > cum_gini[best] {
            best = t;
        }
    }
    (best + 1 < cum_gini.len()).then_some(best as u32)
}

/// Running mean of a series, one value per entry (the "cumulative mean" of §6.3).
pub fn cumulative_mean(xs: &[f64]) -> Vec<f64> {
    let mut m = RunningMean::new();
    xs.iter().map(|&x| m.push(x)).collect()
}

/// Running mean over the entries where `keep` holds; earlier entries repeat the last
/// mean (NaN before the first kept entry).
pub fn cumulative_mean_where(xs: &[f64], keep: impl Fn(usize) -> bool) -> Vec<f64> {
    let mut m = RunningMean::new();
    xs.iter()
        .enumerate()
        .map(|(i, &x)| {
            if keep(i) {
                m.push(x)
            } else {
                m.mean().unwrap_or(f64::NAN)
            }
        })
        .collect()
}

/// The metrics of one run (Table 6.1), `None` where a metric does not apply or is
/// undefined (e.g. recovery time without a disturbance).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Total simulation time (s): until every vehicle arrived, or the step limit.
    pub simulation_time: f64,
    /// Mean travel time of arrived vehicles (s).
    pub mean_travel_time: Option<f64>,
    /// Mean waiting (standstill) time per vehicle (s).
    pub mean_waiting_time: Option<f64>,
    /// Mean time queued before insertion per scheduled vehicle (s).
    #[serde(default)]
    pub mean_depart_delay: Option<f64>,
    /// Mean of depart delay plus on-road waiting per scheduled vehicle (s).
    #[serde(default)]
    pub mean_total_wait: Option<f64>,
    /// Mean number of stops (halts) per vehicle.
    pub mean_stops: Option<f64>,
    /// Mean number of lane changes per vehicle.
    pub mean_lane_changes: Option<f64>,
    /// Mean recovery time after the disturbances (s); censored ones count at their
    /// lower bound.
    pub mean_recovery_time: Option<f64>,
    /// Disturbances whose recovery was censored by the end of the episode.
    pub recoveries_censored: u32,
    /// Disturbances after which the Gini never left the band (recovery time 0).
    #[serde(default)]
    pub recoveries_never_left: u32,
    /// Cumulative-mean pheromone Gini at the end of the episode.
    pub pheromone_gini: f64,
    /// Cumulative mean of the per-step bound `1 − mean` on that Gini (see the module doc).
    #[serde(default)]
    pub pheromone_gini_bound: Option<f64>,
    /// Cumulative-mean pheromone entropy (bits) at the end of the episode.
    pub pheromone_entropy: f64,
    /// Cumulative-mean agent-distribution Gini at the end of the episode.
    pub agent_gini: Option<f64>,
    /// Cumulative-mean agent-distribution entropy (bits) at the end of the episode.
    pub agent_entropy: Option<f64>,
    /// Step at which the cumulative-mean pheromone Gini starts to fall (§6.5.2).
    pub time_to_equilibrium: Option<f64>,
    /// Vehicles inserted.
    pub vehicles_inserted: u32,
    /// Vehicles arrived.
    pub vehicles_arrived: u32,
    /// Whether the episode ended with every vehicle arrived.
    pub all_arrived: bool,
    /// Decelerations beyond the comfortable `decel` in the run (vehicle-steps); 0 under
    /// the built-in driver.
    #[serde(default)]
    pub emergency_brakes: u32,
    /// Agent decisions with more than one legal action (0 under `control: builtin`).
    #[serde(default)]
    pub decisions: u64,
    /// Per action (name, in the env's order): how often it was chosen at those decisions.
    #[serde(default)]
    pub choices: Vec<(String, u64)>,
}

impl RunMetrics {
    /// Share of `action` among the decisions (`None` without decisions or action).
    pub fn share(&self, action: &str) -> Option<f64> {
        let c = self.choices.iter().find(|(n, _)| n == action)?.1;
        (self.decisions > 0).then(|| c as f64 / self.decisions as f64)
    }
}

/// How pheromone values in `[-1, 1]` are read as the non-negative values the Gini index
/// and the entropy need (§6.3.1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PheromoneScale {
    /// `(v + 1)/2`: the fixed map from `[-1, 1]` to `[0, 1]` the thesis's text states.
    #[default]
    Shift,
    /// `(v − min_t)/(max_t − min_t)` over the zones at each step (all 1 when the zones are
    /// equal): each step's own range.
    PerStepMinmax,
    /// `max(v, 0)`: negative (congested) values count as no pheromone.
    Clip0,
}

impl PheromoneScale {
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            PheromoneScale::Shift => "shift",
            PheromoneScale::PerStepMinmax => "per_step_minmax",
            PheromoneScale::Clip0 => "clip0",
        }
    }

    /// `values` read under this scale, each in `[0, 1]`.
    pub fn apply(self, values: &[f32]) -> Vec<f64> {
        let v = values.iter().map(|&x| f64::from(x).clamp(-1.0, 1.0));
        match self {
            PheromoneScale::Shift => v.map(|x| (x + 1.0) / 2.0).collect(),
            PheromoneScale::Clip0 => v.map(|x| x.max(0.0)).collect(),
            PheromoneScale::PerStepMinmax => {
                let xs: Vec<f64> = v.collect();
                let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if hi > lo {
                    xs.iter().map(|x| (x - lo) / (hi - lo)).collect()
                } else {
                    vec![1.0; xs.len()]
                }
            }
        }
    }
}

/// Per-step pheromone Gini, entropy and Gini bound `1 − mean` of `rec` under `scale`.
/// Under `shift` the Gini and entropy are the recorded series; the others are computed
/// from the recorded field (a record without it gives the recorded series and no bound).
pub fn pheromone_series(rec: &EpisodeRecord, scale: PheromoneScale) -> PheromoneSeries {
    let s = &rec.series;
    if rec.field.len() != s.len() {
        return PheromoneSeries {
            gini: s.pheromone_gini.clone(),
            entropy: s.pheromone_entropy.clone(),
            bound: Vec::new(),
        };
    }
    let mut out = PheromoneSeries::default();
    for (t, f) in rec.field.iter().enumerate() {
        let u = scale.apply(f);
        let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
        out.bound.push(1.0 - mean);
        if scale == PheromoneScale::Shift {
            out.gini.push(s.pheromone_gini[t]);
            out.entropy.push(s.pheromone_entropy[t]);
        } else {
            out.gini.push(pherl_pheromone::gini(&u).unwrap_or(f64::NAN));
            out.entropy
                .push(pherl_pheromone::shannon_entropy(&u).unwrap_or(f64::NAN));
        }
    }
    out
}

/// What [`pheromone_series`] gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PheromoneSeries {
    /// Gini index per step.
    pub gini: Vec<f64>,
    /// Entropy (bits) per step.
    pub entropy: Vec<f64>,
    /// `1 − mean` of the read values per step: the largest Gini that step allows.
    pub bound: Vec<f64>,
}

/// Options of the metric computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricOptions {
    /// Recovery band (§6.3.4), default 0.1.
    pub recovery_tolerance: f64,
    /// Steps ignored when looking for the time to equilibrium.
    pub equilibrium_warmup: usize,
    /// How pheromone values are read for Gini and entropy.
    pub pheromone_scale: PheromoneScale,
}

impl Default for MetricOptions {
    fn default() -> Self {
        MetricOptions {
            recovery_tolerance: RECOVERY_TOLERANCE,
            equilibrium_warmup: 10,
            pheromone_scale: PheromoneScale::Shift,
        }
    }
}

fn mean_of(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut n, mut s) = (0u64, 0.0);
    for x in xs {
        n += 1;
        s += x;
    }
    (n > 0).then(|| s / n as f64)
}

/// Computes the metrics of one run from its records.
pub fn run_metrics(rec: &EpisodeRecord, opts: &MetricOptions) -> RunMetrics {
    let dt = rec.step_length;
    let end = f64::from(rec.steps) * dt;
    let s = &rec.series;
    let inserted: Vec<_> = rec.trips.iter().filter(|t| t.depart.is_some()).collect();
    let arrived = rec.trips.iter().filter(|t| t.arrival.is_some()).count() as u32;

    let ph = pheromone_series(rec, opts.pheromone_scale);
    let cum_pg = cumulative_mean(&ph.gini);
    let cum_pe = cumulative_mean(&ph.entropy);
    let occupied = |i: usize| s.agents.get(i).is_some_and(|&a| a > 0);
    let agent_gini = mean_of(
        (0..s.len())
            .filter(|&i| occupied(i))
            .map(|i| s.agent_gini[i]),
    );
    let agent_entropy = mean_of(
        (0..s.len())
            .filter(|&i| occupied(i))
            .map(|i| s.agent_entropy[i]),
    );

    let recoveries: Vec<Recovery> = rec
        .disturbance_steps
        .iter()
        .filter_map(|&b| recovery_time(&ph.gini, b as usize, opts.recovery_tolerance))
        .collect();

    RunMetrics {
        simulation_time: f64::from(rec.steps) * dt,
        mean_travel_time: mean_of(rec.trips.iter().filter_map(|t| t.travel_time())),
        mean_waiting_time: mean_of(inserted.iter().map(|t| t.waiting_time)),
        mean_stops: mean_of(inserted.iter().map(|t| f64::from(t.stops))),
        mean_lane_changes: mean_of(inserted.iter().map(|t| f64::from(t.lane_changes))),
        mean_recovery_time: mean_of(recoveries.iter().map(|r| f64::from(r.steps()) * dt)),
        recoveries_censored: recoveries
            .iter()
            .filter(|r| matches!(r, Recovery::Censored(_)))
            .count() as u32,
        recoveries_never_left: recoveries
            .iter()
            .filter(|r| **r == Recovery::Recovered(0))
            .count() as u32,
        pheromone_gini: cum_pg.last().copied().unwrap_or(0.0),
        pheromone_gini_bound: cumulative_mean(&ph.bound).last().copied(),
        pheromone_entropy: cum_pe.last().copied().unwrap_or(0.0),
        agent_gini,
        agent_entropy,
        time_to_equilibrium: time_to_equilibrium(&cum_pg, opts.equilibrium_warmup).map(f64::from),
        vehicles_inserted: inserted.len() as u32,
        vehicles_arrived: arrived,
        all_arrived: rec.all_arrived,
        emergency_brakes: rec.trips.iter().map(|t| t.emergency_brakes).sum(),
        mean_depart_delay: mean_of(rec.trips.iter().filter_map(|t| t.depart_delay(end))),
        mean_total_wait: mean_of(
            rec.trips
                .iter()
                .filter_map(|t| Some(t.depart_delay(end)? + t.waiting_time)),
        ),
        decisions: rec.decisions,
        choices: rec
            .action_names
            .iter()
            .zip(&rec.choices)
            .map(|(n, &c)| (n.clone(), c))
            .collect(),
    }
}

/// The reported metrics, in report order, with their snake_case names (the `--json`
/// keys and CSV columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Total simulation time (s).
    SimulationTime,
    /// Mean recovery time after a blockage (s).
    MeanRecoveryTime,
    /// Mean waiting time (s).
    MeanWaitingTime,
    /// Mean depart (insertion) delay (s).
    MeanDepartDelay,
    /// Mean depart delay plus on-road waiting (s).
    MeanTotalWait,
    /// Mean travel time (s).
    MeanTravelTime,
    /// Mean number of stops.
    MeanStops,
    /// Mean number of lane changes.
    MeanLaneChanges,
    /// Cumulative-mean pheromone Gini.
    PheromoneGini,
    /// Cumulative mean of the largest Gini each step allows, `1 − mean`.
    PheromoneGiniBound,
    /// Cumulative-mean pheromone entropy (bits).
    PheromoneEntropy,
    /// Cumulative-mean agent-distribution Gini.
    AgentGini,
    /// Cumulative-mean agent-distribution entropy (bits).
    AgentEntropy,
    /// Step at which the cumulative-mean pheromone Gini starts to fall.
    TimeToEquilibrium,
}

impl Metric {
    /// Every metric, in report order.
    pub const ALL: [Metric; 14] = [
        Metric::SimulationTime,
        Metric::MeanRecoveryTime,
        Metric::MeanWaitingTime,
        Metric::MeanDepartDelay,
        Metric::MeanTotalWait,
        Metric::MeanTravelTime,
        Metric::MeanStops,
        Metric::MeanLaneChanges,
        Metric::PheromoneGini,
        Metric::PheromoneGiniBound,
        Metric::PheromoneEntropy,
        Metric::AgentGini,
        Metric::AgentEntropy,
        Metric::TimeToEquilibrium,
    ];

    /// snake_case name (JSON key, CSV column).
    pub fn name(self) -> &'static str {
        match self {
            Metric::SimulationTime => "simulation_time",
            Metric::MeanRecoveryTime => "mean_recovery_time",
            Metric::MeanWaitingTime => "mean_waiting_time",
            Metric::MeanDepartDelay => "mean_depart_delay",
            Metric::MeanTotalWait => "mean_total_wait",
            Metric::MeanTravelTime => "mean_travel_time",
            Metric::MeanStops => "mean_stops",
            Metric::MeanLaneChanges => "mean_lane_changes",
            Metric::PheromoneGini => "pheromone_gini",
            Metric::PheromoneGiniBound => "pheromone_gini_bound",
            Metric::PheromoneEntropy => "pheromone_entropy",
            Metric::AgentGini => "agent_gini",
            Metric::AgentEntropy => "agent_entropy",
            Metric::TimeToEquilibrium => "time_to_equilibrium",
        }
    }

    /// Row label as in the thesis's tables.
    pub fn label(self) -> &'static str {
        match self {
            Metric::SimulationTime => "Simulation time (s)",
            Metric::MeanRecoveryTime => "Mean recovery time (s)",
            Metric::MeanWaitingTime => "Mean waiting time (s)",
            Metric::MeanDepartDelay => "Mean depart delay (s)",
            Metric::MeanTotalWait => "Mean total wait: depart delay + waiting (s)",
            Metric::MeanTravelTime => "Mean travel time (s)",
            Metric::MeanStops => "Mean number of stops",
            Metric::MeanLaneChanges => "Mean number of lane changes",
            Metric::PheromoneGini => "Mean pheromone distribution Gini",
            Metric::PheromoneGiniBound => "Largest Gini the field allows (1 − mean)",
            Metric::PheromoneEntropy => "Mean pheromone distribution entropy (bits)",
            Metric::AgentGini => "Mean agent distribution Gini",
            Metric::AgentEntropy => "Mean agent distribution entropy (bits)",
            Metric::TimeToEquilibrium => "Time to equilibrium (step)",
        }
    }

    /// Whether a lower value is better (for "best method" findings).
    pub fn lower_is_better(self) -> bool {
        !matches!(self, Metric::PheromoneEntropy | Metric::AgentEntropy)
    }

    /// The metric's value in one run.
    pub fn of(self, m: &RunMetrics) -> Option<f64> {
        match self {
            Metric::SimulationTime => Some(m.simulation_time),
            Metric::MeanRecoveryTime => m.mean_recovery_time,
            Metric::MeanWaitingTime => m.mean_waiting_time,
            Metric::MeanDepartDelay => m.mean_depart_delay,
            Metric::MeanTotalWait => m.mean_total_wait,
            Metric::MeanTravelTime => m.mean_travel_time,
            Metric::MeanStops => m.mean_stops,
            Metric::MeanLaneChanges => m.mean_lane_changes,
            Metric::PheromoneGini => Some(m.pheromone_gini),
            Metric::PheromoneGiniBound => m.pheromone_gini_bound,
            Metric::PheromoneEntropy => Some(m.pheromone_entropy),
            Metric::AgentGini => m.agent_gini,
            Metric::AgentEntropy => m.agent_entropy,
            Metric::TimeToEquilibrium => m.time_to_equilibrium,
        }
    }

    /// Parses a snake_case name.
    pub fn from_name(name: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Mean ± std of one metric over runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Mean over the runs where the metric is defined.
    pub mean: f64,
    /// Population standard deviation over the same runs.
    pub std: f64,
    /// Number of runs where the metric is defined.
    pub n: usize,
    /// Population standard deviation of the per-seed means (the spread across seeds).
    pub seed_std: f64,
}

/// Population mean and std of `xs` (`None` when empty).
pub fn mean_std(xs: &[f64]) -> Option<(f64, f64)> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    Some((mean, var.sqrt()))
}

/// Mean ± std of every metric over `runs` (pairs of seed and metrics); metrics defined in
/// no run are absent.
pub fn summarize<'a>(
    runs: impl IntoIterator<Item = (u64, &'a RunMetrics)>,
) -> BTreeMap<Metric, Stat> {
    let runs: Vec<(u64, &RunMetrics)> = runs.into_iter().collect();
    let mut out = BTreeMap::new();
    for metric in Metric::ALL {
        let vals: Vec<(u64, f64)> = runs
            .iter()
            .filter_map(|(seed, m)| metric.of(m).map(|v| (*seed, v)))
            .collect();
        let xs: Vec<f64> = vals.iter().map(|v| v.1).collect();
        let Some((mean, std)) = mean_std(&xs) else {
            continue;
        };
        let mut by_seed: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for (seed, v) in &vals {
            by_seed.entry(*seed).or_default().push(*v);
        }
        let seed_means: Vec<f64> = by_seed
            .values()
            .filter_map(|v| mean_std(v).map(|p| p.0))
            .collect();
        let seed_std = mean_std(&seed_means).map_or(0.0, |p| p.1);
        out.insert(
            metric,
            Stat {
                mean,
                std,
                n: xs.len(),
                seed_std,
            },
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Series, Trip};

    #[test]
    fn recovery_waits_for_return_after_leaving_the_band() {
        // Baseline 0.5 (step 2); leaves at step 4, back within ±0.1 at step 6.
        let g = [0.4, 0.45, 0.5, 0.55, 0.7, 0.65, 0.58, 0.5];
        assert_eq!(recovery_time(&g, 3, 0.1), Some(Recovery::Recovered(3)));
        // Never leaves: recovered at once.
        let flat = [0.5, 0.5, 0.52, 0.48, 0.5];
        assert_eq!(recovery_time(&flat, 2, 0.1), Some(Recovery::Recovered(0)));
        // Never returns: censored at len - onset.
        let up = [0.5, 0.5, 0.8, 0.9, 0.9];
        assert_eq!(recovery_time(&up, 2, 0.1), Some(Recovery::Censored(3)));
        // A drop below the band also counts as leaving it (symmetric band).
        let down = [0.5, 0.5, 0.3, 0.45];
        assert_eq!(recovery_time(&down, 2, 0.1), Some(Recovery::Recovered(1)));
        // Onset 0 uses the first value; onset past the end is undefined.
        assert_eq!(recovery_time(&up, 0, 0.1), Some(Recovery::Censored(5)));
        assert_eq!(recovery_time(&up, 9, 0.1), None);
    }

    #[test]
    fn equilibrium_is_the_start_of_the_final_fall() {
        let c = [0.1, 0.2, 0.3, 0.35, 0.3, 0.2];
        assert_eq!(time_to_equilibrium(&c, 0), Some(3));
        // Warm-up skips an early peak.
        let early = [0.9, 0.2, 0.3, 0.4, 0.3];
        assert_eq!(time_to_equilibrium(&early, 0), Some(0));
        assert_eq!(time_to_equilibrium(&early, 1), Some(3));
        // Rising to the end: no equilibrium reached.
        assert_eq!(time_to_equilibrium(&[0.1, 0.2, 0.3], 0), None);
        assert_eq!(time_to_equilibrium(&[0.1], 0), None);
        // Ties take the first step of the plateau.
        assert_eq!(time_to_equilibrium(&[0.1, 0.3, 0.3, 0.2], 0), Some(1));
    }

    #[test]
    fn cumulative_means() {
        assert_eq!(cumulative_mean(&[1.0, 3.0, 2.0]), vec![1.0, 2.0, 2.0]);
        let c = cumulative_mean_where(&[9.0, 1.0, 9.0, 3.0], |i| i % 2 == 1);
        assert!(c[0].is_nan());
        assert_eq!(&c[1..], &[1.0, 1.0, 2.0]);
    }

    fn record() -> EpisodeRecord {
        let trip = |depart: f64, arrival: Option<f64>, w: f64, stops: u32, lc: u32| Trip {
            scheduled_depart: depart,
            depart: Some(depart),
            arrival,
            waiting_time: w,
            stops,
            lane_changes: lc,
            emergency_brakes: stops,
        };
        EpisodeRecord {
            step_length: 1.0,
            steps: 5,
            all_arrived: false,
            series: Series {
                pheromone_gini: vec![0.2, 0.2, 0.5, 0.25, 0.2, 0.1],
                pheromone_entropy: vec![1.0, 2.0, 3.0, 2.0, 2.0, 2.0],
                agent_gini: vec![0.0, 0.5, 0.3, 0.1, 0.0, 0.0],
                agent_entropy: vec![0.0, 1.0, 1.0, 1.0, 0.0, 0.0],
                agents: vec![0, 2, 3, 1, 0, 0],
            },
            trips: vec![
                trip(0.0, Some(4.0), 1.0, 1, 2),
                trip(1.0, Some(3.0), 0.0, 0, 0),
                trip(2.0, None, 2.0, 2, 1),
                Trip {
                    scheduled_depart: 9.0,
                    depart: None,
                    arrival: None,
                    waiting_time: 0.0,
                    stops: 0,
                    lane_changes: 0,
                    emergency_brakes: 0,
                },
            ],
            disturbance_steps: vec![2],
            ..EpisodeRecord::default()
        }
    }

    #[test]
    fn run_metrics_by_hand() {
        let m = run_metrics(
            &record(),
            &MetricOptions {
                recovery_tolerance: 0.1,
                equilibrium_warmup: 0,
                pheromone_scale: PheromoneScale::Shift,
            },
        );
        assert_eq!(m.simulation_time, 5.0);
        assert_eq!(m.mean_travel_time, Some(3.0)); // (4 + 2) / 2
        assert_eq!(m.mean_waiting_time, Some(1.0)); // inserted only: (1 + 0 + 2) / 3
        assert_eq!(m.mean_stops, Some(1.0));
        assert_eq!(m.mean_lane_changes, Some(1.0));
        // emergency_brakes = stops in this record: 1 + 0 + 2 + 0, summed (not averaged).
        assert_eq!(m.emergency_brakes, 3);
        // Baseline g[1] = 0.2; g[2] = 0.5 leaves; g[3] = 0.25 back: 1 step.
        assert_eq!(m.mean_recovery_time, Some(1.0));
        assert_eq!(m.recoveries_censored, 0);
        assert!((m.pheromone_gini - 1.45 / 6.0).abs() < 1e-12);
        assert!((m.pheromone_entropy - 2.0).abs() < 1e-12);
        // Agents only on steps 1..=3: (0.5 + 0.3 + 0.1) / 3.
        assert!((m.agent_gini.unwrap() - 0.3).abs() < 1e-12);
        assert_eq!(m.agent_entropy, Some(1.0));
        // Cumulative Gini 0.2, 0.2, 0.3, 0.2875, ... peaks at step 2.
        assert_eq!(m.time_to_equilibrium, Some(2.0));
        assert_eq!((m.vehicles_inserted, m.vehicles_arrived), (3, 2));
        // Inserted on schedule (delay 0); the fourth, scheduled at 9 s, was not yet due
        // when the episode ended at 5 s: no delay, not counted.
        assert_eq!(m.mean_depart_delay, Some(0.0));
        assert_eq!(m.mean_total_wait, Some(1.0));
        assert_eq!((m.decisions, m.choices.len()), (0, 0));
    }

    #[test]
    fn pheromone_scales_and_the_gini_bound_by_hand() {
        let f = [-1.0f32, 0.0, 0.5, 1.0];
        assert_eq!(PheromoneScale::Shift.apply(&f), vec![0.0, 0.5, 0.75, 1.0]);
        assert_eq!(PheromoneScale::Clip0.apply(&f), vec![0.0, 0.0, 0.5, 1.0]);
        assert_eq!(PheromoneScale::PerStepMinmax.apply(&[0.2, 0.4, 0.6]), {
            let v: Vec<f64> = [0.2f32, 0.4, 0.6].iter().map(|&x| f64::from(x)).collect();
            v.iter()
                .map(|x| (x - v[0]) / (v[2] - v[0]))
                .collect::<Vec<_>>()
        });
        assert_eq!(
            PheromoneScale::PerStepMinmax.apply(&[0.3, 0.3]),
            vec![1.0, 1.0]
        );
        // A field of 4 zones at +0.5 except one at -1: shift reads 0.75, 0.75, 0.75, 0;
        // mean 0.5625, so no Gini above 0.4375; its Gini is 0.25 (by eq. 6.4:
        // Σ|xi − xj| = 6·0.75 over 2·16·0.5625).
        let rec = EpisodeRecord {
            step_length: 1.0,
            steps: 1,
            series: Series {
                pheromone_gini: vec![0.25, 0.25],
                pheromone_entropy: vec![0.0, 0.0],
                agent_gini: vec![0.0, 0.0],
                agent_entropy: vec![0.0, 0.0],
                agents: vec![0, 0],
            },
            field: vec![vec![0.5, 0.5, 0.5, -1.0]; 2],
            ..EpisodeRecord::default()
        };
        let s = pheromone_series(&rec, PheromoneScale::Shift);
        assert_eq!(s.bound, vec![1.0 - 0.5625; 2]);
        let g = pherl_pheromone::gini(&PheromoneScale::Shift.apply(&rec.field[0])).unwrap();
        assert!((g - 6.0 * 0.75 / (2.0 * 16.0 * 0.5625)).abs() < 1e-12 && g <= s.bound[0]);
        // Per-step min-max reads 1, 1, 1, 0: mean 0.75, Gini 0.25 = its bound.
        let m = pheromone_series(&rec, PheromoneScale::PerStepMinmax);
        assert!((m.gini[0] - 0.25).abs() < 1e-12 && (m.bound[0] - 0.25).abs() < 1e-12);
        // Clip0 reads 0.5, 0.5, 0.5, 0: the same shape, Gini 0.25, mean 0.375.
        let c = pheromone_series(&rec, PheromoneScale::Clip0);
        assert!((c.gini[0] - 0.25).abs() < 1e-12 && (c.bound[0] - 0.625).abs() < 1e-12);
        let opts = MetricOptions {
            pheromone_scale: PheromoneScale::Clip0,
            ..MetricOptions::default()
        };
        let r = run_metrics(&rec, &opts);
        assert!((r.pheromone_gini - 0.25).abs() < 1e-12);
        assert_eq!(r.pheromone_gini_bound, Some(0.625));
    }

    #[test]
    fn depart_delay_and_total_wait_by_hand() {
        // A vehicle scheduled at 3 s waits 7 s to be inserted (10 s), then waits 4 s on
        // the road: depart delay 7, total wait 11. A second, scheduled at 20 s, is still
        // queued when the episode ends at 30 s: 10 s so far, no on-road waiting. A third
        // is inserted on time and never stops. One scheduled after the end is not counted.
        let t = |sched: f64, depart: Option<f64>, w: f64| Trip {
            scheduled_depart: sched,
            depart,
            arrival: depart.map(|d| d + 20.0),
            waiting_time: w,
            stops: 0,
            lane_changes: 0,
            emergency_brakes: 0,
        };
        let seven = t(3.0, Some(10.0), 4.0);
        assert_eq!(seven.depart_delay(30.0), Some(7.0));
        let rec = EpisodeRecord {
            step_length: 0.5,
            steps: 60,
            trips: vec![
                seven,
                t(20.0, None, 0.0),
                t(0.0, Some(0.0), 0.0),
                t(31.0, None, 0.0),
            ],
            ..EpisodeRecord::default()
        };
        let m = run_metrics(&rec, &MetricOptions::default());
        assert_eq!(m.simulation_time, 30.0);
        assert_eq!(m.mean_depart_delay, Some((7.0 + 10.0 + 0.0) / 3.0));
        assert_eq!(m.mean_total_wait, Some((11.0 + 10.0 + 0.0) / 3.0));
        // On-road waiting stays over the inserted vehicles only: (4 + 0) / 2.
        assert_eq!(m.mean_waiting_time, Some(2.0));
    }

    #[test]
    fn policy_diagnostics_count_decisions_with_a_choice() {
        use pherl_env::{BoxSpace, EnvSpec, StepOut};
        let spec = EnvSpec {
            observation: BoxSpace {
                low: vec![0.0],
                high: vec![1.0],
                names: vec!["x".into()],
            },
            action_count: 2,
            action_names: vec!["yield".into(), "go".into()],
            neutral_action: 1,
            num_slots: 3,
            max_steps: 10,
        };
        let mut out = StepOut::new(&spec);
        // Slot 0: both legal; slot 1: only go legal (no choice); slot 2: inactive.
        out.active = vec![true, true, false];
        out.action_mask = vec![true, true, false, true, true, true];
        let (mut d, mut c) = (0, vec![0; 2]);
        crate::runner::count_choices(&out, &[0, 1, 0], 2, &mut d, &mut c);
        crate::runner::count_choices(&out, &[1, 1, 0], 2, &mut d, &mut c);
        crate::runner::count_choices(&out, &[1, 0, 0], 2, &mut d, &mut c);
        assert_eq!((d, c.clone()), (3, vec![1, 2]));
        let rec = EpisodeRecord {
            decisions: d,
            choices: c,
            action_names: spec.action_names.clone(),
            ..EpisodeRecord::default()
        };
        let m = run_metrics(&rec, &MetricOptions::default());
        assert_eq!(m.decisions, 3);
        assert_eq!(m.share("go"), Some(2.0 / 3.0));
        assert_eq!(m.share("yield"), Some(1.0 / 3.0));
        assert_eq!(m.share("left"), None);
    }

    #[test]
    fn summaries_use_population_std_and_skip_undefined() {
        let mut a = RunMetrics {
            simulation_time: 10.0,
            ..RunMetrics::default()
        };
        let mut b = a.clone();
        b.simulation_time = 20.0;
        a.mean_recovery_time = Some(4.0);
        let c = RunMetrics {
            simulation_time: 30.0,
            ..RunMetrics::default()
        };
        let s = summarize([(0, &a), (0, &b), (1, &c)]);
        let st = s[&Metric::SimulationTime];
        assert_eq!((st.mean, st.n), (20.0, 3));
        assert!((st.std - (200.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // Per-seed means 15 and 30 -> std 7.5.
        assert!((st.seed_std - 7.5).abs() < 1e-12);
        assert_eq!(s[&Metric::MeanRecoveryTime].n, 1);
        assert!(!s.contains_key(&Metric::MeanTravelTime));
        assert_eq!(Metric::from_name("mean_stops"), Some(Metric::MeanStops));
    }
}
