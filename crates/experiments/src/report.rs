//! `report.md`: Tables 6.15, 6.16 and 6.17 in the thesis's layout with the thesis's own
//! numbers beside ours, the findings of §6.5 checked against our numbers, the protocol,
//! and links to the plots.
//!
//! Every cell is `mean ± std` with two decimals, computed from the runs in
//! `results.csv` (population std over seeds × trials). Findings compare methods on the
//! **paired** runs (same seed and trial, hence the same blockage, demand and initial
//! field): a difference is called *clear* when the 95 % confidence interval of the mean
//! paired difference (Student's t) excludes 0, else *within noise*. With several reward
//! profiles (`reward_profiles`), tables and diagnostics come once per profile and the
//! findings table has one column pair per profile.

use crate::config::{PolicyKind, ReproduceConfig};
use crate::metrics::{Metric, mean_std};
use crate::results::{MethodResults, ScenarioResults};
use crate::thesis::{self, Claim, Finding};
use pherl_env::KindInfo;
use std::fmt::Write;

/// Facts about the reproduce call shown in the report's header.
#[derive(Debug, Clone, Copy)]
pub struct RunInfo {
    /// Wall-clock seconds of the call.
    pub wall_s: f64,
    /// Evaluation runs in total.
    pub runs_total: usize,
    /// Runs computed by this call (the rest reused from an earlier, interrupted call).
    pub runs_computed: usize,
}

/// `mean ± std` with two decimals.
pub fn cell(mean: f64, std: f64) -> String {
    format!("{mean:.2} ± {std:.2}")
}

/// The verdict on one finding.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The finding.
    pub finding: Finding,
    /// What our numbers say, in words.
    pub ours: String,
    /// `Some(true)`: the thesis's direction reproduces; `Some(false)`: it does not;
    /// `None`: not evaluated (method or metric missing).
    pub reproduces: Option<bool>,
    /// Whether our difference is clear (beyond twice its paired standard error).
    pub clear: bool,
}

/// Paired differences `metric(a) − metric(b)` over runs with the same (seed, trial).
fn paired(a: &MethodResults, b: &MethodResults, metric: Metric) -> Vec<f64> {
    a.runs
        .iter()
        .filter_map(|ra| {
            let rb = b
                .runs
                .iter()
                .find(|rb| rb.seed == ra.seed && rb.trial == ra.trial)?;
            Some(metric.of(&ra.metrics)? - metric.of(&rb.metrics)?)
        })
        .collect()
}

/// Two-sided 97.5 % quantile of Student's t with `df` degrees of freedom (table for
/// df ≤ 30, then `1.96 + 2.4/df`, within 0.003 of the exact value).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        d if d <= 30 => T[d - 1],
        d => 1.96 + 2.4 / d as f64,
    }
}

/// The paired 95 % confidence interval of the mean difference: `(mean, lo, hi, n)`, from
/// the sample standard deviation (`n − 1`) and Student's t; `None` for fewer than two
/// pairs.
pub fn paired_ci(d: &[f64]) -> Option<(f64, f64, f64, usize)> {
    let n = d.len();
    if n < 2 {
        return None;
    }
    let (m, pop_sd) = mean_std(d)?;
    let sd = pop_sd * (n as f64 / (n - 1) as f64).sqrt();
    let h = t975(n - 1) * sd / (n as f64).sqrt();
    Some((m, m - h, m + h, n))
}

/// Clear: the paired 95 % interval excludes 0 (a single pair: any non-zero difference).
fn is_clear(d: &[f64]) -> bool {
    match paired_ci(d) {
        Some((m, lo, hi, _)) => m != 0.0 && (lo > 0.0 || hi < 0.0),
        None => d.len() == 1 && d[0] != 0.0,
    }
}

/// `; paired Δ = m [lo, hi] (95 %, n = k)` for the differences `d`.
fn ci_text(d: &[f64]) -> String {
    match paired_ci(d) {
        Some((m, lo, hi, n)) => format!("; paired Δ {m:+.2} [{lo:+.2}, {hi:+.2}] (95 %, n = {n})"),
        None => String::new(),
    }
}

/// Checks one finding against our results.
pub fn judge(f: &Finding, s: &ScenarioResults) -> Verdict {
    let none = |why: String| Verdict {
        finding: *f,
        ours: why,
        reproduces: None,
        clear: false,
    };
    let mean = |m: PolicyKind, metric: Metric| {
        s.method(m)
            .and_then(|r| r.summary.get(&metric))
            .map(|st| st.mean)
    };
    let label = |m: PolicyKind| m.label(s.algorithm);
    // The thesis's metric read as ours (its junction "waiting" is `mean_total_wait`).
    let t = thesis::table(s.kind);
    let read = |m: Metric| matched_metric(t, m);
    let as_ours = |m: Metric| {
        if read(m) == m {
            String::new()
        } else {
            format!(" (its {} read as our `{}`)", m.name(), read(m).name())
        }
    };
    match f.claim {
        Claim::Relative { metric, a, b, .. } | Claim::Higher { metric, a, b } => {
            let (note, metric) = (as_ours(metric), read(metric));
            let (Some(ma), Some(mb)) = (mean(a, metric), mean(b, metric)) else {
                return none(format!(
                    "not evaluated ({} or {} lacks `{}`)",
                    label(a),
                    label(b),
                    metric.name()
                ));
            };
            let d = paired(
                s.method(a).expect("has a"),
                s.method(b).expect("has b"),
                metric,
            );
            let clear = is_clear(&d);
            let rel = if mb != 0.0 {
                (ma - mb) / mb.abs()
            } else {
                f64::NAN
            };
            let want_lower = match f.claim {
                Claim::Relative { thesis_rel, .. } => thesis_rel < 0.0,
                _ => false,
            };
            let reproduces = if want_lower { ma < mb } else { ma > mb };
            let change = if ma == mb {
                "equal".to_string()
            } else if rel.is_finite() {
                format!("{:+.1}%", 100.0 * rel)
            } else {
                format!("{:+.2}", ma - mb)
            };
            let ours = format!(
                "{} {:.2} vs {} {:.2}: {change}{}{}{note}",
                label(a),
                ma,
                label(b),
                mb,
                ci_text(&d),
                if clear { "" } else { " (within noise)" }
            );
            Verdict {
                finding: *f,
                ours,
                reproduces: Some(reproduces),
                clear,
            }
        }
        Claim::Best { metric, method } | Claim::Largest { metric, method } => {
            let (note, metric) = (as_ours(metric), read(metric));
            // Among the thesis's four methods (not the `neutral` baseline it lacks).
            let vals: Vec<(PolicyKind, f64)> = s
                .methods
                .iter()
                .filter(|m| m.method.thesis_column().is_some())
                .filter_map(|m| m.summary.get(&metric).map(|st| (m.method, st.mean)))
                .collect();
            if vals.len() < 2 || !vals.iter().any(|v| v.0 == method) {
                return none(format!(
                    "not evaluated (needs {} and another method with `{}`)",
                    label(method),
                    metric.name()
                ));
            }
            let higher = match f.claim {
                Claim::Largest { .. } => true,
                _ => !metric.lower_is_better(),
            };
            let better = |x: f64, y: f64| if higher { x > y } else { x < y };
            let (best, bv) = vals
                .iter()
                .copied()
                .reduce(|acc, v| if better(v.1, acc.1) { v } else { acc })
                .expect("two values");
            let reproduces = best == method;
            // Clear when the claimed method beats (or loses to) the runner-up beyond noise.
            let other = if reproduces {
                vals.iter()
                    .filter(|v| v.0 != method)
                    .copied()
                    .reduce(|acc, v| if better(v.1, acc.1) { v } else { acc })
                    .expect("another")
            } else {
                (best, bv)
            };
            let d = paired(
                s.method(method).expect("has"),
                s.method(other.0).expect("has"),
                metric,
            );
            let clear = is_clear(&d);
            let mv = vals.iter().find(|v| v.0 == method).expect("has").1;
            let ours = format!(
                "{} {:.2}; {} {} {:.2}{}{}{note}",
                label(method),
                mv,
                if reproduces { "next" } else { "best" },
                label(other.0),
                other.1,
                ci_text(&d),
                if clear { "" } else { " (within noise)" }
            );
            Verdict {
                finding: *f,
                ours,
                reproduces: Some(reproduces),
                clear,
            }
        }
    }
}

/// Rows of a scenario the thesis has no table for: Table 6.1's metrics that apply to it.
fn base_rows(info: &KindInfo) -> Vec<Metric> {
    let mut rows = vec![Metric::SimulationTime];
    if info.disturbances {
        rows.push(Metric::MeanRecoveryTime);
    }
    rows.extend([
        Metric::MeanWaitingTime,
        Metric::MeanTravelTime,
        Metric::PheromoneGini,
        Metric::PheromoneEntropy,
        Metric::AgentGini,
        Metric::AgentEntropy,
    ]);
    rows
}

/// Extra rows we report beyond the thesis's tables (the figures' metrics): lane changes
/// (and the waiting time the highway table lacks) where agents change lanes, else stops;
/// the time to equilibrium everywhere. Rows already in the table are skipped.
fn extra_rows(info: &KindInfo) -> &'static [Metric] {
    if info.lane_changes {
        &[
            Metric::MeanLaneChanges,
            Metric::MeanWaitingTime,
            Metric::MeanDepartDelay,
            Metric::MeanTotalWait,
            Metric::TimeToEquilibrium,
        ]
    } else {
        &[
            Metric::MeanWaitingTime,
            Metric::MeanDepartDelay,
            Metric::MeanStops,
            Metric::TimeToEquilibrium,
        ]
    }
}

/// Our metric that matches a thesis row's definition best. The thesis's "mean waiting
/// time" is ours (SUMO's on-road `waitingTime`) unless its table reports a waiting time
/// above the travel time in some column — impossible for on-road waiting, which never
/// exceeds the trip — in which case it must include the time queued before insertion:
/// ours is then `mean_total_wait` (depart delay + on-road waiting).
pub fn matched_metric(t: Option<&thesis::ThesisTable>, metric: Metric) -> Metric {
    let Some(t) = t else { return metric };
    if metric != Metric::MeanWaitingTime {
        return metric;
    }
    let waits_exceed_travel = PolicyKind::THESIS.iter().any(|&m| {
        match (
            t.cell(Metric::MeanWaitingTime, m),
            t.cell(Metric::MeanTravelTime, m),
        ) {
            (Some(w), Some(tr)) => w.mean > tr.mean,
            _ => false,
        }
    });
    if waits_exceed_travel {
        Metric::MeanTotalWait
    } else {
        metric
    }
}

/// The table's method columns: the thesis's four, then `neutral` and `best_rule` when
/// they were evaluated.
fn table_methods(s: &ScenarioResults) -> Vec<PolicyKind> {
    let mut v = PolicyKind::THESIS.to_vec();
    for extra in [PolicyKind::Neutral, PolicyKind::BestRule] {
        if s.method(extra).is_some() {
            v.push(extra);
        }
    }
    v
}

/// A learned policy is flagged **constant** when its most frequent action exceeds this
/// share of the decisions with a choice.
pub const CONSTANT_SHARE: f64 = 0.98;

/// A method's pooled policy diagnostics over its runs: decisions with more than one legal
/// action, and per action (in the scenario's order) its share of them.
pub fn pooled_shares(m: &MethodResults, actions: &[String]) -> (u64, Vec<f64>) {
    let decisions: u64 = m.runs.iter().map(|r| r.metrics.decisions).sum();
    let shares = actions
        .iter()
        .map(|a| {
            let c: u64 = m
                .runs
                .iter()
                .flat_map(|r| r.metrics.choices.iter())
                .filter(|(n, _)| n == a)
                .map(|(_, c)| *c)
                .sum();
            if decisions > 0 {
                c as f64 / decisions as f64
            } else {
                f64::NAN
            }
        })
        .collect();
    (decisions, shares)
}

/// `## Policy diagnostics`: per scenario and method, the decisions with a choice and each
/// action's share of them; a learned method whose most frequent action exceeds
/// [`CONSTANT_SHARE`] is flagged **constant**, with the constant policy it equals.
fn diagnostics(out: &mut String, scenarios: &[ScenarioResults]) {
    let _ = writeln!(
        out,
        "## Policy diagnostics
"
    );
    let _ = writeln!(
        out,
        "Per method, over all its runs: the agent decisions with more than one legal action (`decisions` in \
         `results.csv`, per run) and the share of each action among them (`share_<action>`). A learned method \
         whose most frequent action exceeds {:.0} % of them is flagged **constant**: it is (nearly) a constant \
         policy, whatever its inputs. Under `builtin` the simulator decides, so there are no policy decisions.\n",
        100.0 * CONSTANT_SHARE
    );
    for s in scenarios {
        let actions = &s.action_names;
        let _ = writeln!(
            out,
            "### `{}`, reward profile `{}`\n",
            s.name,
            s.profile.name()
        );
        let mut header = String::from("| Method | decisions |");
        let mut rule = String::from("|---|---:|");
        for a in actions {
            let _ = write!(header, " `{a}` |");
            rule.push_str("---:|");
        }
        let _ = writeln!(
            out,
            "{header} Verdict |
{rule}---|"
        );
        let neutral_name = actions.get(s.neutral_action).cloned().unwrap_or_default();
        for m in &s.methods {
            let (decisions, shares) = pooled_shares(m, actions);
            let mut line = format!("| {} | {decisions} |", m.label);
            for sh in &shares {
                if sh.is_finite() {
                    let _ = write!(line, " {:.1} % |", 100.0 * sh);
                } else {
                    line.push_str(" — |");
                }
            }
            let verdict = verdict(s, m, &shares, &neutral_name);
            let _ = writeln!(out, "{line} {verdict} |");
        }
        let _ = writeln!(out);
    }
}

/// The diagnostics verdict of one method.
fn verdict(s: &ScenarioResults, m: &MethodResults, shares: &[f64], neutral: &str) -> String {
    if m.method == PolicyKind::Builtin {
        return "the simulator decides".into();
    }
    let top = shares
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .max_by(|a, b| a.1.total_cmp(b.1));
    let Some((k, &share)) = top else {
        return "no decisions".into();
    };
    let action = &s.action_names[k];
    if m.method == PolicyKind::Neutral {
        return format!("constant by construction (always `{action}`)");
    }
    if !m.method.is_learned() || share <= CONSTANT_SHARE {
        return String::new();
    }
    let mut v = format!(
        "**constant**: `{action}` in {:.1} % of decisions, i.e. the constant policy always `{action}`",
        100.0 * share
    );
    if *action == neutral {
        let _ = write!(v, " (= `neutral`)");
        if let Some(n) = s.method(PolicyKind::Neutral) {
            let same = m
                .runs
                .iter()
                .filter(|r| {
                    n.runs.iter().any(|q| {
                        q.seed == r.seed
                            && q.trial == r.trial
                            && q.metrics.simulation_time == r.metrics.simulation_time
                            && q.metrics.mean_travel_time == r.metrics.mean_travel_time
                    })
                })
                .count();
            let _ = write!(
                v,
                "; same simulation and travel time as `neutral` in {same} of {} paired runs",
                m.runs.len()
            );
        }
    }
    v
}

fn table(out: &mut String, s: &ScenarioResults) {
    let t = thesis::table(s.kind);
    let info = s.kind.info();
    match t {
        Some(t) => {
            let _ = writeln!(
                out,
                "### Table {} — {} (scenario `{}`, reward profile `{}`)\n",
                t.number,
                t.caption,
                s.name,
                s.profile.name()
            );
        }
        None => {
            let _ = writeln!(
                out,
                "### Scenario `{}` ({}; reward profile `{}`; the thesis has no table for it)\n",
                s.name,
                s.kind.name(),
                s.profile.name()
            );
        }
    }
    let mut header = String::from("| Metric |");
    let mut rule = String::from("|---|");
    let columns = table_methods(s);
    for &m in &columns {
        match (t, m.thesis_column()) {
            (Some(t), Some(c)) => {
                let _ = write!(
                    header,
                    " {} (ours) | {} (thesis) |",
                    m.label(s.algorithm),
                    t.columns[c]
                );
                rule.push_str("---:|---:|");
            }
            _ => {
                let _ = write!(header, " {} (ours) |", m.label(s.algorithm));
                rule.push_str("---:|");
            }
        }
    }
    let _ = writeln!(out, "{header}\n{rule}");
    // (our metric, the thesis's row it stands beside, if any)
    let mut rows: Vec<(Metric, Option<Metric>)> = t.map_or_else(
        || base_rows(info).into_iter().map(|m| (m, None)).collect(),
        |t| {
            t.metrics()
                .map(|m| (matched_metric(Some(t), m), Some(m)))
                .collect()
        },
    );
    for &m in extra_rows(info) {
        if !rows.iter().any(|r| r.0 == m) {
            rows.push((m, None));
        }
    }
    // The Gini's feasibility bound right below the Gini.
    if let Some(i) = rows.iter().position(|r| r.0 == Metric::PheromoneGini) {
        rows.insert(i + 1, (Metric::PheromoneGiniBound, None));
    }
    let mut notes = Vec::new();
    for (metric, thesis_row) in rows {
        let mut line = format!("| {} |", metric.label());
        if let Some(tr) = thesis_row.filter(|&tr| tr != metric) {
            line = format!("| {} † |", metric.label());
            notes.push(format!(
                "† {}: the thesis's cells are its *{}* row, which exceeds its travel time, so it cannot be \
                 on-road waiting (which never exceeds the trip); the reading that fits is ours `{}` (the time \
                 queued before insertion plus on-road waiting). Our on-road `{}` is the row *{}* below",
                metric.label(),
                tr.label(),
                metric.name(),
                tr.name(),
                tr.label()
            ));
        }
        let thesis_metric = thesis_row.unwrap_or(metric);
        for &m in &columns {
            let ours = s
                .method(m)
                .and_then(|r| r.summary.get(&metric))
                .map_or("—".to_string(), |st| cell(st.mean, st.std));
            let (Some(t), Some(col)) = (t, m.thesis_column()) else {
                let _ = write!(line, " {ours} |");
                continue;
            };
            let th = match thesis_row.and(t.cell(thesis_metric, m)) {
                Some(c) => {
                    if let Some(n) = c.note {
                        notes.push(format!(
                            "{} / {}: {n}",
                            thesis_metric.label(),
                            t.columns[col]
                        ));
                        format!("{}\\*", c.text)
                    } else {
                        c.text.to_string()
                    }
                }
                None => "—".to_string(),
            };
            let _ = write!(line, " {ours} | {th} |");
        }
        let _ = writeln!(out, "{line}");
    }
    if let Some(t) = t {
        let g: Vec<f64> = PolicyKind::THESIS
            .iter()
            .filter_map(|&m| t.cell(Metric::PheromoneGini, m).map(|c| c.mean))
            .collect();
        if let (Some(lo), Some(hi)) = (
            g.iter().copied().reduce(f64::min),
            g.iter().copied().reduce(f64::max),
        ) {
            notes.push(format!(
                "‡ Feasibility: values in [0, 1] with mean μ have a Gini of at most 1 − μ. The thesis's pheromone \
                 Gini of {lo}–{hi} needs a mean read value of at most {:.2}–{:.2}, i.e. under `shift` a mean \
                 pheromone of at most {:.2}–{:.2} in [−1, 1]; the row *{}* is that bound for our fields under \
                 the configured reading (`metrics.pheromone_scale`)",
                1.0 - hi,
                1.0 - lo,
                1.0 - 2.0 * hi,
                1.0 - 2.0 * lo,
                Metric::PheromoneGiniBound.label()
            ));
        }
    }
    let _ = writeln!(out);
    for n in notes {
        if n.starts_with('†') || n.starts_with('‡') {
            let _ = writeln!(out, "{n}.");
        } else {
            let _ = writeln!(out, "\\* {n}.");
        }
    }
    let runs: Vec<String> = s
        .methods
        .iter()
        .map(|m| {
            let undefined: Vec<String> = [Metric::MeanRecoveryTime, Metric::TimeToEquilibrium]
                .iter()
                .filter_map(|x| {
                    let n = m.summary.get(x).map_or(0, |st| st.n);
                    (n < m.runs.len()).then(|| format!("{} defined in {n}", x.name()))
                })
                .collect();
            let censored: u32 = m.runs.iter().map(|r| r.metrics.recoveries_censored).sum();
            let never: u32 = m.runs.iter().map(|r| r.metrics.recoveries_never_left).sum();
            let cut = m.runs.iter().filter(|r| !r.metrics.all_arrived).count();
            let mut parts = vec![format!("{} runs", m.runs.len())];
            if cut > 0 {
                parts.push(format!("{cut} cut at the step limit"));
            }
            if censored > 0 {
                parts.push(format!("{censored} recoveries censored at the episode end"));
            }
            if never > 0 {
                parts.push(format!(
                    "the pheromone Gini never left the recovery band after {never} blockages (recovery time 0)"
                ));
            }
            parts.extend(undefined);
            format!("{}: {}", m.label, parts.join(", "))
        })
        .collect();
    let _ = writeln!(out, "\nRuns: {}.\n", runs.join("; "));
}

/// `## The thesis's internal inconsistencies`: what its own numbers and text contradict,
/// with the arithmetic (computed from [`thesis::TABLES`] where it is a table's).
fn inconsistencies(out: &mut String) {
    let _ = writeln!(out, "## The thesis's internal inconsistencies\n");
    let _ = writeln!(
        out,
        "Numbers of the thesis that cannot all be what its text says they are; each shapes how we compare.\n"
    );
    // 1. Waiting above travel.
    for t in thesis::TABLES {
        let pairs: Vec<String> = PolicyKind::THESIS
            .iter()
            .filter_map(|&m| {
                let w = t.cell(Metric::MeanWaitingTime, m)?;
                let tr = t.cell(Metric::MeanTravelTime, m)?;
                let c = t.columns[m.thesis_column()?];
                (w.mean > tr.mean).then(|| format!("{c} {} s > {} s", w.mean, tr.mean))
            })
            .collect();
        if !pairs.is_empty() {
            let _ = writeln!(
                out,
                "- **Waiting above travel (Table {})**: mean waiting time exceeds mean travel time in {} of 4 \
                 columns ({}). SUMO's on-road `waitingTime` is time spent within the trip, so it can never exceed \
                 the trip's duration: the thesis's waiting must include the time vehicles queue before insertion. \
                 Our tables print its waiting row beside our `mean_total_wait` (depart delay + on-road waiting, \
                 marked †) and our on-road `mean_waiting_time` separately.",
                t.number,
                pairs.len(),
                pairs.join("; ")
            );
        }
    }
    // 2. Highway travel below the physical minimum.
    let (road, vehicle, vmax) = (1000.0_f64, 5.0_f64, 20.0_f64);
    let min = (road - vehicle) / vmax;
    let t = &thesis::TABLE_6_15;
    let below: Vec<String> = PolicyKind::THESIS
        .iter()
        .filter_map(|&m| {
            let tr = t.cell(Metric::MeanTravelTime, m)?;
            let c = t.columns[m.thesis_column()?];
            (tr.mean < min).then(|| format!("{c} {} s", tr.mean))
        })
        .collect();
    let _ = writeln!(
        out,
        "- **Highway travel below the shortest possible trip (Table 6.15)**: on the {road} m road of §6.5.1 \
         (Table 6.2) at the maximum speed of {vmax} m/s, a {vehicle} m vehicle inserted with its front at {vehicle} m \
         needs at least ({road} − {vehicle}) / {vmax} = {min:.2} s; the table reports {} — so whatever it measured \
         was not the trip's duration.",
        below.join(", ")
    );
    // 3. The grid's evaluation interval.
    let (total, tenth, stated) = (5_000_000_u64, 5_000_000_u64 / 10, 100_000_u64);
    let _ = writeln!(
        out,
        "- **The grid's evaluation interval (§6.4.3, after Table 6.14)**: \"evaluations occur every 1/10th of \
         the total training steps, resulting in an evaluation frequency of every {stated} training steps\" with \
         {total} total steps: 1/10 of {total} is {tenth}, not {stated} (the sentence is copied from §6.4.2's \
         1,000,000-step budget). `configs/reproduce.yaml` takes the 1/10 rule ({tenth})."
    );
    // 4. Stray ±.
    let stray: Vec<String> = thesis::TABLES
        .iter()
        .flat_map(|t| {
            t.rows.iter().flat_map(move |(metric, cells)| {
                cells.iter().enumerate().filter_map(move |(k, c)| {
                    c.note.map(|_| {
                        format!(
                            "Table {}, {} / {}: \"{} ±\"",
                            t.number,
                            metric.label(),
                            t.columns[k],
                            c.text
                        )
                    })
                })
            })
        })
        .collect();
    let _ = writeln!(
        out,
        "- **{} stray `±`**: {} — a trailing `±` with no number after it; we read the cell without it.\n",
        stray.len(),
        stray.join("; ")
    );
}

/// Renders `report.md`.
pub fn render(cfg: &ReproduceConfig, scenarios: &[ScenarioResults], info: &RunInfo) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# PERL reproduction: thesis chapter 6 on pherl's simulator\n"
    );
    let _ = writeln!(
        out,
        "Generated by `pherl reproduce` in {:.1} s ({} evaluation runs, {} computed by this call, {} reused). \
         Numbers are mean ± std (population) over seeds × trials; the thesis's numbers (Tables 6.15–6.17) \
         come from SUMO with its own trained policies, so only directions and rough sizes are comparable.\n",
        info.wall_s,
        info.runs_total,
        info.runs_computed,
        info.runs_total - info.runs_computed
    );
    let _ = writeln!(out, "## Protocol (§6.4)\n");
    let profiles: Vec<String> = cfg
        .reward_profiles
        .iter()
        .map(|p| format!("`{}`", p.name()))
        .collect();
    let _ = writeln!(
        out,
        "- Reward profiles: {} (`as_printed`: eq. 6.6–6.8 as printed; `aligned`: junction step penalty −1 as \
         eq. 6.6, highway MAD term weighted 0.5, so that every step costs; see `pherl_env::RewardProfile`).",
        profiles.join(", ")
    );
    let seeds: Vec<String> = cfg.seeds.iter().map(|s| s.to_string()).collect();
    let _ = writeln!(
        out,
        "- Seeds: {} ({}); methods: {}.",
        cfg.seeds.len(),
        seeds.join(", "),
        cfg.methods
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (plan, s) in cfg.scenarios.iter().zip(scenarios) {
        let trials: Vec<String> = plan
            .trials
            .iter()
            .map(|t| format!("({}, {} m/s)", t.vehicles, t.depart_speed))
            .collect();
        let per = s.kind.info().demand_unit;
        let _ = writeln!(
            out,
            "- `{}` ({}): {} trials of ({per}, insertion speed): {}.",
            s.name,
            s.kind.name(),
            plan.trials.len(),
            trials.join(", ")
        );
        for (s, t) in scenarios
            .iter()
            .filter(|x| x.name == s.name)
            .flat_map(|x| x.training.iter().map(move |t| (x, t)))
        {
            let _ = writeln!(
                out,
                "  - {} (`{}`) trained {} agent-steps{}{}.",
                t.method.label(s.algorithm),
                s.profile.name(),
                t.steps,
                if t.stopped_early {
                    " (stopped early: 5 evaluations without improvement)"
                } else {
                    ""
                },
                t.best_eval_reward.map_or(String::new(), |r| format!(
                    ", best evaluation reward {r:.1}"
                ))
            );
        }
    }
    let _ = writeln!(
        out,
        "- Metrics (§6.3): pheromone values read for Gini, entropy and recovery as `{}` ({}); recovery band ±{} \
         around the Gini just before the blockage; time to equilibrium = first step (after {} warm-up steps) of \
         the maximum of the cumulative-mean pheromone Gini.\n",
        cfg.metrics.pheromone_scale.name(),
        match cfg.metrics.pheromone_scale {
            crate::metrics::PheromoneScale::Shift => "(v + 1)/2, the map §6.3.1 states",
            crate::metrics::PheromoneScale::PerStepMinmax => "each step's min–max over the zones",
            crate::metrics::PheromoneScale::Clip0 => "max(v, 0)",
        },
        cfg.metrics.recovery_tolerance,
        cfg.metrics.equilibrium_warmup
    );

    let _ = writeln!(out, "## Tables\n");
    for s in scenarios {
        table(&mut out, s);
    }

    diagnostics(&mut out, scenarios);
    inconsistencies(&mut out);

    let _ = writeln!(out, "## Findings of §6.5: which reproduce\n");
    let _ = writeln!(
        out,
        "Directions compare our means, one column pair per reward profile. Δ is the mean paired difference \
         (first method minus second, over runs with the same seed and trial) with its 95 % confidence interval \
         (Student's t); *within noise* means the interval contains 0.\n"
    );
    let profiles = &cfg.reward_profiles;
    let mut head = String::from("| Scenario | The thesis says | Source |");
    let mut rule = String::from("|---|---|---|");
    for p in profiles {
        let _ = write!(
            head,
            " Ours (`{}`) | Reproduces? (`{}`) |",
            p.name(),
            p.name()
        );
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let mut counts = vec![(0, 0, 0); profiles.len()];
    for f in thesis::FINDINGS {
        let per: Vec<Option<&ScenarioResults>> = profiles
            .iter()
            .map(|&p| {
                scenarios
                    .iter()
                    .find(|s| s.kind == f.scenario && s.profile == p)
            })
            .collect();
        let Some(first) = per.iter().flatten().next() else {
            continue;
        };
        let mut line = format!("| {} | {} | {} |", first.name, f.statement, f.source);
        for (k, s) in per.iter().enumerate() {
            let Some(s) = s else {
                line.push_str(" — | — |");
                continue;
            };
            let v = judge(f, s);
            let c = &mut counts[k];
            let verdict = match (v.reproduces, v.clear) {
                (Some(true), true) => {
                    c.0 += 1;
                    "yes"
                }
                (Some(true), false) => {
                    c.0 += 1;
                    "yes, within noise"
                }
                (Some(false), true) => {
                    c.1 += 1;
                    "**no**"
                }
                (Some(false), false) => {
                    c.1 += 1;
                    "**no**, within noise"
                }
                (None, _) => {
                    c.2 += 1;
                    "not evaluated"
                }
            };
            let _ = write!(line, " {} | {verdict} |", v.ours);
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(out);
    for (p, (yes, no, na)) in profiles.iter().zip(&counts) {
        let _ = writeln!(
            out,
            "Under `{}`: {yes} of the thesis's findings reproduce in direction, {no} do not, {na} could not be evaluated with this config.\n",
            p.name()
        );
    }

    let _ = writeln!(out, "## Plots\n");
    for s in scenarios {
        let _ = writeln!(
            out,
            "- `{}` (`{}`): {}",
            s.name,
            s.profile.name(),
            crate::plots::file_names(s).join(", ")
        );
    }
    let _ = writeln!(
        out,
        "\nEach plot is in `plots/` as SVG and PNG. Curves average the runs step by step; a run that ended \
         holds its final value.\n"
    );
    let _ = writeln!(out, "## Raw data\n");
    let _ = writeln!(
        out,
        "`results.csv` / `results.json`: one row per run (scenario, method, seed, trial, demand, episode seed, \
         every metric); `summary.csv`: the cells above with n and the std of per-seed means; `curves.csv`: the \
         plotted curves; `runs/`: per-run files (with the per-step pheromone Gini and the snapshots)."
    );
    out
}
