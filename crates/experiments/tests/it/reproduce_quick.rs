//! The quick profile end to end: `reproduce` on `configs/reproduce-quick.yaml` writes a
//! report whose structure is the thesis's, whose every number is finite and matches the
//! raw `results.csv`, with every plot in SVG and PNG; a second call resumes (computes
//! nothing), a deleted run file is recomputed, and `eval` agrees with the report.

use pherl_experiments::config::PolicyKind;
use pherl_experiments::metrics::{Metric, mean_std};
use pherl_experiments::{ReproduceConfig, eval, reproduce};
use pherl_util::NoProgress;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn quick_config() -> ReproduceConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/reproduce-quick.yaml");
    ReproduceConfig::from_file(&path).expect("the quick profile parses and validates")
}

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pherl-exp-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `results.csv` as (header, rows).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Parses `a ± b` into numbers.
fn parse_cell(c: &str) -> Option<(f64, f64)> {
    let (a, b) = c.trim().split_once(" ± ")?;
    Some((a.parse().ok()?, b.trim_end_matches("\\*").parse().ok()?))
}

/// Learned junction policies of the quick profile that are **constant** (most frequent
/// action above 98 % of the decisions with a choice), as (scenario, profile, method).
/// Issue 12's bar asks for none; this list records, measured, where it is not met, so
/// that CI notices both a new collapse and a fix (then empty the list). All three are
/// TD3-IRL choosing `go` in 100 % of decisions, while better non-constant rules of the
/// same five booleans exist (`cargo run --release -p pherl-experiments --example
/// junction_rules`; e.g. at the intersection under `aligned` always-`go` earns −6168 and
/// the best rule found −5583, 74.8 s instead of 76.2 s) — better *summed over agents*. The
/// same example measures unilateral deviations: always-`go` is stable against one
/// agent's switch (yielding alone costs the yielder up to 39 of its own reward) while the
/// better rule is not (going alone pays on average), so for independent learners paid
/// individually (IRL), always-`go` is the selfish equilibrium rather than an exploration
/// failure of `learn/src/td3.rs`. The greedy TD3-IRL is always-`go` at each of its
/// three evaluations (identical evaluation reward), although it yields in 15–30 % of its
/// training decisions (ε and noise). It depends on the training seed: at the intersection
/// learn seeds 1–4 × both profiles end always-`go` in 6 of 8 runs; the other two (seed 2
/// `aligned`, seed 3 `as_printed`) yield in 34.5 % of decisions and beat always-`go`
/// (74.3 vs 77.3 s simulation, 21.0 vs 23.0 s travel). Changing the seed to pass would
/// be picking luck, so the shipped seed stays. Config changes tried without a robust fix: γ 0.9
/// and 0.95, `train_every: 4`, 60k steps, ε_end 0.2, longer ε decay,
/// `actor_temperature: 0.1`, `action_l2: 0.01`.
const KNOWN_CONSTANT: &[(&str, &str, &str)] = &[
    ("grid", "as_printed", "irl"),
    ("intersection", "aligned", "irl"),
    ("intersection", "as_printed", "irl"),
];

/// Issue 12's quality bar on the quick profile, from the raw `results.csv`.
fn quality_bar(cfg: &ReproduceConfig, header: &[String], rows: &[Vec<String>]) {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("results.csv lacks {name}"))
    };
    // The columns the bar names.
    for name in [
        "decisions",
        "mean_depart_delay",
        "mean_total_wait",
        "profile",
    ] {
        col(name);
    }
    // Both reward profiles ran every scenario, method, seed and trial.
    assert!(
        cfg.reward_profiles.len() >= 2,
        "the quick profile runs both profiles"
    );
    for prof in &cfg.reward_profiles {
        for sc in &cfg.scenarios {
            for m in &cfg.methods {
                let n = rows
                    .iter()
                    .filter(|r| {
                        r[col("profile")] == prof.name()
                            && r[col("scenario")] == sc.name
                            && r[col("method")] == m.name()
                    })
                    .count();
                assert_eq!(
                    n,
                    sc.trials.len() * cfg.seeds.len(),
                    "{}/{}/{}",
                    sc.name,
                    prof.name(),
                    m.name()
                );
            }
        }
    }
    // Total wait = depart delay + on-road waiting where both average over the same
    // vehicles (every vehicle inserted and arrived).
    for r in rows.iter().filter(|r| r[col("all_arrived")] == "true") {
        let v = |c: &str| r[col(c)].parse::<f64>().unwrap();
        let (t, d, w) = (
            v("mean_total_wait"),
            v("mean_depart_delay"),
            v("mean_waiting_time"),
        );
        assert!(
            (t - (d + w)).abs() < 1e-6,
            "total wait {t} != {d} + {w}: {r:?}"
        );
    }
    let junction = |r: &Vec<String>| r[col("share_yield")].parse::<f64>().is_ok();
    let mut constant: Vec<(String, String, String)> = Vec::new();
    for prof in &cfg.reward_profiles {
        for sc in &cfg.scenarios {
            let of = |m: &str| -> Vec<&Vec<String>> {
                rows.iter()
                    .filter(|r| {
                        r[col("profile")] == prof.name()
                            && r[col("scenario")] == sc.name
                            && r[col("method")] == m
                    })
                    .collect()
            };
            let (irl, perl) = (of("irl"), of("perl"));
            if irl.is_empty() || !irl.iter().all(|r| junction(r)) {
                continue;
            }
            // TD3-IRL and TD3-PERL differ in at least one paired run.
            let key = |r: &Vec<String>| (r[col("seed")].clone(), r[col("trial")].clone());
            let differs = irl.iter().any(|a| {
                perl.iter().filter(|b| key(b) == key(a)).any(|b| {
                    [
                        "simulation_time",
                        "mean_travel_time",
                        "decisions",
                        "share_yield",
                    ]
                    .iter()
                    .any(|c| a[col(c)] != b[col(c)])
                })
            });
            assert!(
                differs,
                "{}/{}: TD3-IRL and TD3-PERL equal in every run",
                sc.name,
                prof.name()
            );
            // Constant learned policies, pooled over runs as the report pools them.
            for (m, runs) in [("irl", &irl), ("perl", &perl)] {
                let dec: Vec<f64> = runs
                    .iter()
                    .map(|r| r[col("decisions")].parse().unwrap())
                    .collect();
                let total: f64 = dec.iter().sum();
                if total == 0.0 {
                    continue;
                }
                let max = ["share_yield", "share_go"]
                    .iter()
                    .map(|a| {
                        runs.iter()
                            .zip(&dec)
                            .map(|(r, d)| r[col(a)].parse::<f64>().unwrap() * d)
                            .sum::<f64>()
                            / total
                    })
                    .fold(0.0, f64::max);
                if max > 0.98 {
                    constant.push((sc.name.clone(), prof.name().to_string(), m.to_string()));
                }
            }
        }
    }
    constant.sort();
    let known: Vec<(String, String, String)> = KNOWN_CONSTANT
        .iter()
        .map(|&(a, b, c)| (a.to_string(), b.to_string(), c.to_string()))
        .collect();
    assert_eq!(
        constant, known,
        "constant learned junction policies changed (issue 12's bar: none); update KNOWN_CONSTANT"
    );
}

/// Every number of the findings table equals the raw CSV: in each of our cells
/// (`A a vs B b: …; paired Δ d [lo, hi] (95 %, n = k)` or `A a; best B b; paired Δ …`)
/// some metric of `results.csv` has mean `a` for method A and `b` for method B in that
/// scenario and profile, and its paired differences over (seed, trial) have mean `d`, `k`
/// pairs and the Student's t interval `[lo, hi]`.
fn findings_match_the_csv(
    report: &str,
    s: &pherl_experiments::results::ReproduceSummary,
    header: &[String],
    rows: &[Vec<String>],
) {
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let section = report
        .split("## Findings of §6.5")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    let num = |t: &str| -> f64 {
        t.trim()
            .trim_end_matches(':')
            .parse()
            .unwrap_or_else(|_| panic!("not a number: `{t}`"))
    };
    let mut profiles: Vec<(usize, String)> = Vec::new();
    let mut checked = 0;
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 2 && cells[1] == "Scenario" {
            profiles = cells
                .iter()
                .enumerate()
                .filter_map(|(i, c)| {
                    let p = c.strip_prefix("Ours (`")?.strip_suffix("`)")?;
                    Some((i, p.to_string()))
                })
                .collect();
            continue;
        }
        if profiles.is_empty() || cells.len() < 4 || cells[1].starts_with("---") {
            continue;
        }
        let scenario = cells[1];
        for (at, profile) in &profiles {
            let cell = cells[*at];
            let Some((means, ci)) = cell.split_once("; paired Δ ") else {
                continue;
            };
            let sc = s
                .scenarios
                .iter()
                .find(|x| x.name == scenario && x.profile.name() == profile)
                .unwrap_or_else(|| panic!("{scenario}/{profile}"));
            let method = |label: &str| {
                sc.methods
                    .iter()
                    .find(|m| m.label == label)
                    .unwrap_or_else(|| panic!("{scenario}: no method {label}"))
                    .method
                    .name()
            };
            // "A a vs B b: …", "A a; best B b" or (A is best) "A a; next B b".
            let (left, right) = means
                .split_once(" vs ")
                .or_else(|| means.split_once("; best "))
                .or_else(|| means.split_once("; next "))
                .unwrap_or_else(|| panic!("{cell}"));
            let (la, va) = left.rsplit_once(' ').unwrap();
            let right = right.split(": ").next().unwrap();
            let (lb, vb) = right.rsplit_once(' ').unwrap();
            let (a, b) = (num(va), num(vb));
            let (ma, mb) = (method(la), method(lb));
            // "d [lo, hi] (95 %, n = k)…"
            let (d, rest) = ci.split_once(" [").unwrap();
            let (lo, rest) = rest.split_once(", ").unwrap();
            let (hi, rest) = rest.split_once("] (95 %, n = ").unwrap();
            let k: usize = rest.split(')').next().unwrap().parse().unwrap();
            let (d, lo, hi) = (num(d), num(lo), num(hi));
            let of = |m: &str| -> Vec<&Vec<String>> {
                rows.iter()
                    .filter(|r| {
                        r[col("scenario")] == scenario
                            && r[col("profile")] == profile.as_str()
                            && r[col("method")] == m
                    })
                    .collect()
            };
            let (ra, rb) = (of(ma), of(mb));
            let close = |x: f64, y: f64| (x - y).abs() <= 0.0051;
            let matches = Metric::ALL.iter().any(|metric| {
                let c = col(metric.name());
                let vals = |rs: &[&Vec<String>]| -> Vec<f64> {
                    rs.iter().filter_map(|r| r[c].parse().ok()).collect()
                };
                let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
                let (xa, xb) = (vals(&ra), vals(&rb));
                if xa.is_empty() || xb.is_empty() || !close(mean(&xa), a) || !close(mean(&xb), b) {
                    return false;
                }
                let diffs: Vec<f64> = ra
                    .iter()
                    .filter_map(|x| {
                        let y = rb.iter().find(|y| {
                            y[col("seed")] == x[col("seed")] && y[col("trial")] == x[col("trial")]
                        })?;
                        Some(x[c].parse::<f64>().ok()? - y[c].parse::<f64>().ok()?)
                    })
                    .collect();
                let n = diffs.len();
                if n != k || n < 2 {
                    return false;
                }
                let m = mean(&diffs);
                let sd =
                    (diffs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
                let h = pherl_experiments::report::t975(n - 1) * sd / (n as f64).sqrt();
                close(m, d) && close(m - h, lo) && close(m + h, hi)
            });
            assert!(
                matches,
                "{scenario}/{profile}: no metric of results.csv gives `{cell}`"
            );
            checked += 1;
        }
    }
    assert!(checked >= 40, "checked only {checked} findings cells");
}

/// `best_rule` searched every scenario under every profile and kept its result in
/// `rule.json`: a rule over IRL's observation (32 patterns at junctions, 2^lanes on the
/// highway) that scores at least what the constant neutral rule it starts from scores.
fn best_rule_searched_every_plan(cfg: &ReproduceConfig, out: &Path) {
    assert!(cfg.methods.contains(&PolicyKind::BestRule));
    for &prof in &cfg.reward_profiles {
        for sc in &cfg.scenarios {
            let f = pherl_experiments::config::profile_root(out, prof)
                .join("checkpoints")
                .join(&sc.name)
                .join("best_rule")
                .join(pherl_experiments::rules::RULE_FILE);
            let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{f:?}: {e}"));
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            let found = &v["searched"];
            let reward = |k: &str| found[k]["reward"].as_f64().unwrap();
            assert!(
                reward("score") >= reward("neutral"),
                "{}/{}: {text}",
                sc.name,
                prof.name()
            );
            let patterns = found["rule"]["actions"].as_array().unwrap().len();
            let junction = !matches!(sc.scenario, pherl_env::ScenarioConfig::Highway(_));
            assert_eq!(patterns, if junction { 32 } else { 8 }, "{}", sc.name);
        }
    }
}

#[test]
fn quick_profile_report_is_complete_finite_and_matches_the_raw_csv() {
    let cfg = quick_config();
    let out = out_dir("quick");
    let s = reproduce(&cfg, &out, &NoProgress).expect("reproduce runs");
    let runs_expected: usize = cfg
        .scenarios
        .iter()
        .map(|p| p.trials.len() * cfg.seeds.len() * cfg.methods.len())
        .sum::<usize>()
        * cfg.reward_profiles.len();
    assert_eq!(s.runs_total, runs_expected);
    assert_eq!(s.runs_computed, runs_expected);
    best_rule_searched_every_plan(&cfg, &out);

    for f in [
        "report.md",
        "results.csv",
        "results.json",
        "summary.csv",
        "curves.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Every plot exists in both formats; PNGs are real PNGs, SVGs are SVG.
    for sc in &s.scenarios {
        let stems = pherl_experiments::plots::file_names(sc);
        assert!(stems.len() >= 5, "{}: {stems:?}", sc.name);
        for stem in stems {
            let png = std::fs::read(out.join("plots").join(format!("{stem}.png"))).unwrap();
            assert_eq!(&png[..4], b"\x89PNG", "{stem}.png");
            let svg =
                std::fs::read_to_string(out.join("plots").join(format!("{stem}.svg"))).unwrap();
            assert!(svg.contains("<svg") && svg.contains("<text"), "{stem}.svg");
        }
        assert!(
            sc.methods
                .iter()
                .any(|m| m.runs.iter().any(|r| !r.snapshots.is_empty()))
        );
    }

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "### Table 6.15",
        "### Table 6.16",
        "### Table 6.17",
        "## Findings of §6.5",
        "## Protocol",
        "## Plots",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }
    let lower = report.to_lowercase();
    assert!(
        !lower.contains("nan") && !lower.contains("inf "),
        "non-finite number in report"
    );

    // Every "ours" cell equals mean ± std recomputed from results.csv.
    let (header, rows) = read_csv(&out.join("results.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let labels: HashMap<&str, Metric> = Metric::ALL.iter().map(|m| (m.label(), *m)).collect();
    let mut scenario = String::new();
    let mut profile = String::new();
    let mut checked = 0;
    for line in report.lines() {
        if let Some(rest) = line.strip_prefix("### Table ") {
            scenario = rest.split('`').nth(1).unwrap().to_string();
            profile = rest.split('`').nth(3).unwrap().to_string();
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // The thesis's four methods (ours, thesis) and, with `neutral` / `best_rule` run,
        // their columns.
        // A row marked † shows our metric beside the thesis's row of another name (its
        // junction waiting time beside our total wait).
        let (label, matched) = match cells.get(1).and_then(|c| c.strip_suffix(" †")) {
            Some(l) => (l, true),
            None => (cells.get(1).copied().unwrap_or(""), false),
        };
        if !(11..=13).contains(&cells.len()) || !labels.contains_key(label) {
            continue;
        }
        let metric = labels[label];
        let thesis_metric = if matched {
            assert_eq!(metric, Metric::MeanTotalWait, "{line}");
            Metric::MeanWaitingTime
        } else {
            metric
        };
        let mut columns: Vec<(PolicyKind, usize)> = PolicyKind::THESIS
            .iter()
            .enumerate()
            .map(|(k, &m)| (m, 2 + 2 * k))
            .collect();
        // Then `neutral` and `best_rule`, each where it was run, in that order.
        let extras = [PolicyKind::Neutral, PolicyKind::BestRule]
            .into_iter()
            .filter(|m| cfg.methods.contains(m));
        for (k, m) in extras.enumerate().take(cells.len() - 11) {
            columns.push((m, 10 + k));
        }
        for (method, at) in columns {
            let ours = cells[at];
            let vals: Vec<f64> = rows
                .iter()
                .filter(|r| {
                    r[col("scenario")] == scenario
                        && r[col("profile")] == profile
                        && r[col("method")] == method.name()
                })
                .filter_map(|r| r[col(metric.name())].parse::<f64>().ok())
                .collect();
            if ours == "—" {
                assert!(
                    vals.is_empty(),
                    "{scenario}/{method:?}/{metric:?}: — but CSV has values"
                );
                continue;
            }
            let (m, sd) = parse_cell(ours).unwrap_or_else(|| panic!("bad cell `{ours}`"));
            assert!(m.is_finite() && sd.is_finite());
            let (cm, cs) = mean_std(&vals).unwrap();
            assert!(
                (m - cm).abs() <= 0.0051 && (sd - cs).abs() <= 0.0051,
                "{scenario}/{method:?}/{metric:?}: report {m} ± {sd}, csv {cm} ± {cs}"
            );
            checked += 1;
        }
        // The thesis's column for a row it reports is its number.
        if let Some(t) = pherl_experiments::thesis::table(
            s.scenarios
                .iter()
                .find(|x| x.name == scenario)
                .unwrap()
                .kind,
        )
        .filter(|&t| {
            // Our on-road waiting is not the thesis's row where it reads as total wait.
            matched || pherl_experiments::report::matched_metric(Some(t), metric) == metric
        })
        .and_then(|t| t.cell(thesis_metric, PolicyKind::Perl))
        {
            assert_eq!(parse_cell(cells[9]).unwrap().0, t.mean);
        }
    }
    assert!(
        checked >= 3 * cfg.methods.len() * 7 * cfg.reward_profiles.len(),
        "checked only {checked} cells"
    );

    // Policy diagnostics: every decisions count and share equals results.csv, pooled.
    for name in [
        "decisions",
        "share_stay",
        "share_left",
        "share_right",
        "share_yield",
        "share_go",
    ] {
        assert!(header.iter().any(|h| h == name), "results.csv lacks {name}");
    }
    let diag = report
        .split("## Policy diagnostics")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    let mut diag_checked = 0;
    let mut sc: Option<&pherl_experiments::results::ScenarioResults> = None;
    let mut actions: Vec<String> = Vec::new();
    for line in diag.lines() {
        if let Some(rest) = line.strip_prefix("### `") {
            let mut parts = rest.split('`');
            let (name, prof) = (parts.next().unwrap(), parts.nth(1).unwrap());
            sc = s
                .scenarios
                .iter()
                .find(|x| x.name == name && x.profile.name() == prof);
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 2 && cells[1] == "Method" {
            actions = cells[3..cells.len() - 2]
                .iter()
                .map(|c| c.trim_matches('`').to_string())
                .collect();
            continue;
        }
        let Some(scen) = sc else { continue };
        let Some(m) = scen
            .methods
            .iter()
            .find(|m| cells.len() > 2 && m.label == cells[1])
        else {
            continue;
        };
        let csv: Vec<&Vec<String>> = rows
            .iter()
            .filter(|r| {
                r[col("scenario")] == scen.name
                    && r[col("profile")] == scen.profile.name()
                    && r[col("method")] == m.method.name()
            })
            .collect();
        let dec: Vec<f64> = csv
            .iter()
            .map(|r| r[col("decisions")].parse().unwrap())
            .collect();
        let total: f64 = dec.iter().sum();
        assert_eq!(
            cells[2].parse::<f64>().unwrap(),
            total,
            "{}/{}",
            scen.name,
            m.label
        );
        for (k, a) in actions.iter().enumerate() {
            let shown = cells[3 + k];
            if total == 0.0 {
                assert_eq!(shown, "—");
                continue;
            }
            let pooled: f64 = csv
                .iter()
                .zip(&dec)
                .map(|(r, d)| r[col(&format!("share_{a}"))].parse::<f64>().unwrap_or(0.0) * d)
                .sum::<f64>()
                / total;
            let v: f64 = shown.trim_end_matches(" %").parse().unwrap();
            assert!(
                (v - 100.0 * pooled).abs() <= 0.051,
                "{}/{}/{a}: {shown} vs {pooled}",
                scen.name,
                m.label
            );
            diag_checked += 1;
        }
        let constant = cells[cells.len() - 2].contains("**constant**");
        let max = (0..actions.len())
            .filter_map(|k| cells[3 + k].trim_end_matches(" %").parse::<f64>().ok())
            .fold(0.0, f64::max);
        if m.method.is_learned() && (max - 98.0).abs() > 0.05 {
            assert_eq!(constant, max > 98.0, "{}/{}: {line}", scen.name, m.label);
        }
    }
    assert!(
        diag_checked >= 3 * 4 * 2,
        "checked only {diag_checked} shares"
    );
    // Raw CSV numbers are finite.
    for r in &rows {
        for m in Metric::ALL {
            if let Ok(v) = r[col(m.name())].parse::<f64>() {
                assert!(v.is_finite(), "{m:?} = {v}");
            }
        }
    }

    quality_bar(&cfg, &header, &rows);
    findings_match_the_csv(&report, &s, &header, &rows);

    // The `record:` runs: complete recordings with their pages, listed in the report.
    assert_eq!(s.replays.len(), cfg.record.len());
    for r in &s.replays {
        let text = std::fs::read_to_string(&r.path).unwrap();
        let info = pherl_experiments::replay::validate(&text).unwrap();
        assert_eq!(info.frames as u32, r.frames);
        assert!(r.path.with_extension("html").is_file());
        let rel = r.path.strip_prefix(&out).unwrap();
        assert!(
            report.contains(&rel.display().to_string()),
            "report lacks {rel:?}"
        );
    }
    assert!(out.join("replays/highway/perl-s0-t2.ndjson").is_file());

    // Resume: nothing is recomputed; a deleted run file is.
    let again = reproduce(&cfg, &out, &NoProgress).unwrap();
    assert_eq!(again.runs_computed, 0);
    assert!(
        again.replays.iter().all(|r| r.reused),
        "recordings are kept"
    );
    let report2 = std::fs::read_to_string(out.join("report.md")).unwrap();
    let tables = |r: &str| r.split("## Tables").nth(1).unwrap().to_string();
    assert_eq!(tables(&report), tables(&report2), "resumed report differs");
    std::fs::remove_file(out.join("runs/highway/perl/s1-t2.json")).unwrap();
    assert_eq!(reproduce(&cfg, &out, &NoProgress).unwrap().runs_computed, 1);
    assert_eq!(
        tables(&report),
        tables(&std::fs::read_to_string(out.join("report.md")).unwrap())
    );

    // `eval` of one method agrees with the report's numbers and has the --json shape.
    let mut eval_cfg = cfg.clone();
    eval_cfg.output = out.clone();
    let e = eval(
        &eval_cfg,
        Some("highway"),
        PolicyKind::Perl,
        None,
        &NoProgress,
    )
    .unwrap();
    let hw = s.scenarios.iter().find(|x| x.name == "highway").unwrap();
    let perl = hw.method(PolicyKind::Perl).unwrap();
    assert_eq!(
        e.metrics[&Metric::SimulationTime],
        perl.summary[&Metric::SimulationTime]
    );
    let json: serde_json::Value = serde_json::to_value(&e).unwrap();
    let st = &json["mean_travel_time"];
    assert!(
        st["mean"].as_f64().unwrap().is_finite() && st["std"].as_f64().is_some(),
        "{json}"
    );
    assert!(json.get("scenario").is_none());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn eval_without_a_checkpoint_is_a_clear_error() {
    let mut cfg = quick_config();
    cfg.output = out_dir("nockpt");
    let e = eval(
        &cfg,
        Some("intersection"),
        PolicyKind::Irl,
        None,
        &NoProgress,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("irl") && e.contains("intersection"), "{e}");
    let e = eval(&cfg, None, PolicyKind::Builtin, None, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("scenario") && e.contains("highway"), "{e}");
    let ok = eval(
        &cfg,
        Some("intersection"),
        PolicyKind::Heuristic,
        None,
        &NoProgress,
    )
    .unwrap();
    assert_eq!(ok.runs, cfg.seeds.len() * cfg.scenarios[1].trials.len());
    assert!(ok.metrics.contains_key(&Metric::MeanWaitingTime));
}
