//! The thesis's own reported numbers (§6.5: Tables 6.15, 6.16 and 6.17) and the findings
//! its text states, transcribed for side-by-side comparison in `report.md`.
//!
//! Transcribed from `perl-thesis.txt` lines ~1867–1876 (Table 6.15), ~1961–1970 (6.16)
//! and ~2024–2034 (6.17). Values keep the thesis's printed precision in `text`. Two cells
//! carry a stray trailing `±` in the thesis (Table 6.15 HP recovery "119.97 ± 7.85 ±",
//! Table 6.16 HP waiting "121.97 ± 1.28 ±"); they are read as `mean ± std` and flagged.
//! Table 6.16 TD3-PERL travel time is printed "32.37 ± 1" (std without decimals).

use crate::config::{PolicyKind, ScenarioKind};
use crate::metrics::Metric;
use pherl_learn::{Algorithm, LearnConfig};

/// One cell of a thesis table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisValue {
    /// Reported mean.
    pub mean: f64,
    /// Reported standard deviation.
    pub std: f64,
    /// The cell as printed (without LaTeX).
    pub text: &'static str,
    /// A transcription note (typo in the source), if any.
    pub note: Option<&'static str>,
}

const fn v(mean: f64, std: f64, text: &'static str) -> ThesisValue {
    ThesisValue {
        mean,
        std,
        text,
        note: None,
    }
}

const TYPO: Option<&str> = Some("the thesis prints a stray trailing `±` after this cell");

/// A thesis table: its number, caption, row metrics and one cell per method
/// (columns in the order builtin "SUMO", heuristic "HP", IRL, PERL).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisTable {
    /// "6.15", "6.16" or "6.17".
    pub number: &'static str,
    /// The caption as printed.
    pub caption: &'static str,
    /// Scenario the table reports.
    pub scenario: ScenarioKind,
    /// The learner of its IRL / PERL columns (Tables 6.6, 6.10, 6.14).
    pub learner: Algorithm,
    /// Column headers as printed.
    pub columns: [&'static str; 4],
    /// Rows: the metric and its four cells (builtin, heuristic, irl, perl).
    pub rows: &'static [(Metric, [ThesisValue; 4])],
}

impl ThesisTable {
    /// The thesis's cell for `metric` and `method`, if the table has that row.
    pub fn cell(&self, metric: Metric, method: PolicyKind) -> Option<ThesisValue> {
        self.rows
            .iter()
            .find(|(m, _)| *m == metric)
            .and_then(|(_, cells)| method.thesis_column().map(|c| cells[c]))
    }

    /// The table's row metrics, in order.
    pub fn metrics(&self) -> impl Iterator<Item = Metric> + '_ {
        self.rows.iter().map(|(m, _)| *m)
    }
}

/// Table 6.15: highlights of PERL vs. baselines for blockage on multilane highway.
pub const TABLE_6_15: ThesisTable = ThesisTable {
    number: "6.15",
    caption: "Highlights of PERL vs. baselines for blockage on multilane highway",
    scenario: ScenarioKind::Highway,
    learner: Algorithm::Ppo,
    columns: ["SUMO", "HP", "PPO-IRL", "PPO-PERL"],
    rows: &[
        (
            Metric::SimulationTime,
            [
                v(192.5, 0.2, "192.5 ± 0.2"),
                v(329.8, 1.6, "329.8 ± 1.6"),
                v(274.2, 0.8, "274.2 ± 0.8"),
                v(183.2, 0.9, "183.2 ± 0.9"),
            ],
        ),
        (
            Metric::MeanRecoveryTime,
            [
                v(39.7, 1.76, "39.7 ± 1.76"),
                ThesisValue {
                    mean: 119.97,
                    std: 7.85,
                    text: "119.97 ± 7.85",
                    note: TYPO,
                },
                v(85.91, 5.43, "85.91 ± 5.43"),
                v(33.19, 2.1, "33.19 ± 2.1"),
            ],
        ),
        (
            Metric::MeanTravelTime,
            [
                v(33.15, 0.44, "33.15 ± 0.44"),
                v(40.98, 0.28, "40.98 ± 0.28"),
                v(38.77, 1.17, "38.77 ± 1.17"),
                v(32.59, 0.36, "32.59 ± 0.36"),
            ],
        ),
        (
            Metric::PheromoneGini,
            [
                v(0.67, 0.03, "0.67 ± 0.03"),
                v(0.69, 0.02, "0.69 ± 0.02"),
                v(0.67, 0.04, "0.67 ± 0.04"),
                v(0.59, 0.02, "0.59 ± 0.02"),
            ],
        ),
        (
            Metric::PheromoneEntropy,
            [
                v(1.54, 0.01, "1.54 ± 0.01"),
                v(1.61, 0.02, "1.61 ± 0.02"),
                v(1.57, 0.03, "1.57 ± 0.03"),
                v(1.64, 0.01, "1.64 ± 0.01"),
            ],
        ),
        (
            Metric::AgentGini,
            [
                v(0.58, 0.02, "0.58 ± 0.02"),
                v(0.61, 0.02, "0.61 ± 0.02"),
                v(0.63, 0.09, "0.63 ± 0.09"),
                v(0.56, 0.01, "0.56 ± 0.01"),
            ],
        ),
        (
            Metric::AgentEntropy,
            [
                v(1.86, 0.01, "1.86 ± 0.01"),
                v(1.48, 0.03, "1.48 ± 0.03"),
                v(0.97, 0.05, "0.97 ± 0.05"),
                v(1.92, 0.02, "1.92 ± 0.02"),
            ],
        ),
    ],
};

/// Table 6.16: highlights of PERL vs. baselines for single intersection.
pub const TABLE_6_16: ThesisTable = ThesisTable {
    number: "6.16",
    caption: "Highlights of PERL vs. baselines for single intersection",
    scenario: ScenarioKind::Intersection,
    learner: Algorithm::Td3,
    columns: ["SUMO", "HP", "TD3-IRL", "TD3-PERL"],
    rows: &[
        (
            Metric::SimulationTime,
            [
                v(407.1, 1.0, "407.1 ± 1.0"),
                v(371.6, 1.4, "371.6 ± 1.4"),
                v(389.2, 2.33, "389.2 ± 2.33"),
                v(356.5, 1.0, "356.5 ± 1.0"),
            ],
        ),
        (
            Metric::MeanWaitingTime,
            [
                v(147.25, 0.5, "147.25 ± 0.5"),
                ThesisValue {
                    mean: 121.97,
                    std: 1.28,
                    text: "121.97 ± 1.28",
                    note: TYPO,
                },
                v(144.82, 4.98, "144.82 ± 4.98"),
                v(115.28, 2.67, "115.28 ± 2.67"),
            ],
        ),
        (
            Metric::MeanTravelTime,
            [
                v(32.45, 0.01, "32.45 ± 0.01"),
                v(37.38, 0.22, "37.38 ± 0.22"),
                v(34.12, 1.84, "34.12 ± 1.84"),
                v(32.37, 1.0, "32.37 ± 1"),
            ],
        ),
        (
            Metric::PheromoneGini,
            [
                v(0.19, 0.02, "0.19 ± 0.02"),
                v(0.18, 0.05, "0.18 ± 0.05"),
                v(0.22, 0.02, "0.22 ± 0.02"),
                v(0.17, 0.03, "0.17 ± 0.03"),
            ],
        ),
        (
            Metric::PheromoneEntropy,
            [
                v(1.79, 0.02, "1.79 ± 0.02"),
                v(1.85, 0.03, "1.85 ± 0.03"),
                v(1.82, 0.06, "1.82 ± 0.06"),
                v(1.88, 0.02, "1.88 ± 0.02"),
            ],
        ),
        (
            Metric::AgentGini,
            [
                v(0.68, 0.01, "0.68 ± 0.01"),
                v(0.56, 0.02, "0.56 ± 0.02"),
                v(0.61, 0.09, "0.61 ± 0.09"),
                v(0.54, 0.04, "0.54 ± 0.04"),
            ],
        ),
        (
            Metric::AgentEntropy,
            [
                v(0.98, 0.01, "0.98 ± 0.01"),
                v(1.05, 0.13, "1.05 ± 0.13"),
                v(1.02, 0.08, "1.02 ± 0.08"),
                v(1.09, 0.04, "1.09 ± 0.04"),
            ],
        ),
    ],
};

/// Table 6.17: highlights of PERL vs. baselines for multiple interconnected intersection.
pub const TABLE_6_17: ThesisTable = ThesisTable {
    number: "6.17",
    caption: "Highlights of PERL vs. baselines for multiple interconnected intersection",
    scenario: ScenarioKind::Grid,
    learner: Algorithm::Td3,
    columns: ["SUMO", "HP", "TD3-IRL", "TD3-PERL"],
    rows: &[
        (
            Metric::SimulationTime,
            [
                v(435.1, 0.8, "435.1 ± 0.8"),
                v(613.23, 3.4, "613.23 ± 3.4"),
                v(562.78, 1.93, "562.78 ± 1.93"),
                v(432.3, 1.0, "432.3 ± 1.0"),
            ],
        ),
        (
            Metric::MeanWaitingTime,
            [
                v(137.26, 1.32, "137.26 ± 1.32"),
                v(201.46, 3.11, "201.46 ± 3.11"),
                v(209.43, 4.78, "209.43 ± 4.78"),
                v(136.98, 2.19, "136.98 ± 2.19"),
            ],
        ),
        (
            Metric::MeanTravelTime,
            [
                v(38.66, 0.06, "38.66 ± 0.06"),
                v(61.73, 0.34, "61.73 ± 0.34"),
                v(49.32, 0.17, "49.32 ± 0.17"),
                v(37.45, 0.09, "37.45 ± 0.09"),
            ],
        ),
        (
            Metric::PheromoneGini,
            [
                v(0.44, 0.03, "0.44 ± 0.03"),
                v(0.55, 0.04, "0.55 ± 0.04"),
                v(0.50, 0.07, "0.50 ± 0.07"),
                v(0.42, 0.03, "0.42 ± 0.03"),
            ],
        ),
        (
            Metric::PheromoneEntropy,
            [
                v(2.11, 0.04, "2.11 ± 0.04"),
                v(2.12, 0.03, "2.12 ± 0.03"),
                v(1.78, 0.05, "1.78 ± 0.05"),
                v(2.23, 0.02, "2.23 ± 0.02"),
            ],
        ),
        (
            Metric::AgentGini,
            [
                v(0.62, 0.02, "0.62 ± 0.02"),
                v(0.65, 0.03, "0.65 ± 0.03"),
                v(0.69, 0.08, "0.69 ± 0.08"),
                v(0.58, 0.05, "0.58 ± 0.05"),
            ],
        ),
        (
            Metric::AgentEntropy,
            [
                v(1.59, 0.02, "1.59 ± 0.02"),
                v(1.36, 0.12, "1.36 ± 0.12"),
                v(1.53, 0.07, "1.53 ± 0.07"),
                v(1.68, 0.05, "1.68 ± 0.05"),
            ],
        ),
    ],
};

/// The thesis's tables of §6.5.
pub const TABLES: [&ThesisTable; 3] = [&TABLE_6_15, &TABLE_6_16, &TABLE_6_17];

/// The thesis table of a scenario kind; `None` for a kind the thesis does not evaluate.
pub fn table(scenario: ScenarioKind) -> Option<&'static ThesisTable> {
    TABLES.into_iter().find(|t| t.scenario == scenario)
}

/// The learner the thesis trains on a scenario kind (PPO on the highway, Table 6.6; TD3
/// at junctions, Tables 6.10, 6.14), with pherl-learn's defaults; PPO for a kind the
/// thesis does not evaluate.
pub fn default_learn(scenario: ScenarioKind) -> LearnConfig {
    LearnConfig::new(table(scenario).map_or(Algorithm::Ppo, |t| t.learner))
}

/// What a finding compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Claim {
    /// `metric(a)` relative to `metric(b)`: `(a − b) / b`, which the thesis puts at
    /// `thesis_rel` (negative: `a` is lower).
    Relative {
        /// Metric compared.
        metric: Metric,
        /// The method claimed to differ.
        a: PolicyKind,
        /// The reference method.
        b: PolicyKind,
        /// The thesis's relative difference.
        thesis_rel: f64,
    },
    /// `metric(a)` is higher than `metric(b)`, without a stated size.
    Higher {
        /// Metric compared.
        metric: Metric,
        /// The method claimed higher.
        a: PolicyKind,
        /// The reference method.
        b: PolicyKind,
    },
    /// `method` has the best value of `metric` among all four methods.
    Best {
        /// Metric compared.
        metric: Metric,
        /// The method claimed best.
        method: PolicyKind,
    },
    /// `method` has the largest value of `metric` among all four methods (e.g. the most
    /// lane changes, Figure 6.7).
    Largest {
        /// Metric compared.
        metric: Metric,
        /// The method claimed largest.
        method: PolicyKind,
    },
}

/// One finding the thesis states in §6.5, with where it says so.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finding {
    /// Scenario of the finding.
    pub scenario: ScenarioKind,
    /// The claim in the thesis's words (shortened).
    pub statement: &'static str,
    /// Where the thesis says it.
    pub source: &'static str,
    /// What to compare.
    pub claim: Claim,
}

use Claim::{Best, Largest, Relative};
use PolicyKind::{Builtin, Heuristic, Irl, Perl};
use ScenarioKind::{Grid, Highway, Intersection};

/// The findings of §6.5 that numbers can check, in the order the thesis states them.
pub const FINDINGS: &[Finding] = &[
    Finding {
        scenario: Highway,
        statement: "PERL lowers simulation time vs SUMO by ~5%",
        source: "§6.5.1, Table 6.15",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.0483,
        },
    },
    Finding {
        scenario: Highway,
        statement: "PERL lowers mean travel time vs SUMO by ~2%",
        source: "§6.5.1, Table 6.15",
        claim: Relative {
            metric: Metric::MeanTravelTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.0169,
        },
    },
    Finding {
        scenario: Highway,
        statement: "PERL recovers from blockages ~18% faster than the second best (SUMO)",
        source: "§6.5.1, Figure 6.8, Table 6.15",
        claim: Relative {
            metric: Metric::MeanRecoveryTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.164,
        },
    },
    Finding {
        scenario: Highway,
        statement: "PERL lowers simulation time vs PPO-IRL",
        source: "§6.1 criterion 2, Table 6.15",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Irl,
            thesis_rel: -0.3319,
        },
    },
    Finding {
        scenario: Highway,
        statement: "PERL has the lowest pheromone Gini (closest to equilibrium)",
        source: "§6.5.1, Figure 6.5, Table 6.15",
        claim: Best {
            metric: Metric::PheromoneGini,
            method: Perl,
        },
    },
    Finding {
        scenario: Highway,
        statement: "PERL has the highest pheromone entropy",
        source: "§6.5.1, Figure 6.6, Table 6.15",
        claim: Best {
            metric: Metric::PheromoneEntropy,
            method: Perl,
        },
    },
    Finding {
        scenario: Highway,
        statement: "The heuristic policy (HP) changes lanes the most",
        source: "§6.5.1, Figure 6.7",
        claim: Largest {
            metric: Metric::MeanLaneChanges,
            method: Heuristic,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL lowers simulation time by ~4% vs the best baseline (HP)",
        source: "§6.5.2, Table 6.16",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Heuristic,
            thesis_rel: -0.0406,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL lowers simulation time by ~13% vs the worst baseline (SUMO)",
        source: "§6.5.2, Table 6.16",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.1243,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL lowers mean waiting time by ~6% vs the best baseline (HP)",
        source: "§6.5.2, Table 6.16",
        claim: Relative {
            metric: Metric::MeanWaitingTime,
            a: Perl,
            b: Heuristic,
            thesis_rel: -0.0549,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL lowers mean waiting time by ~24% vs the worst baseline (SUMO)",
        source: "§6.5.2, Table 6.16",
        claim: Relative {
            metric: Metric::MeanWaitingTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.2171,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL has the least mean travel time",
        source: "§6.5.2, Table 6.16",
        claim: Best {
            metric: Metric::MeanTravelTime,
            method: Perl,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL's cumulative-mean Gini starts falling ~20% earlier (step 190 vs 240)",
        source: "§6.5.2, Figure 6.9",
        claim: Relative {
            metric: Metric::TimeToEquilibrium,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.2083,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL halts more often than SUMO",
        source: "§6.5.2, Figure 6.10",
        claim: Claim::Higher {
            metric: Metric::MeanStops,
            a: Perl,
            b: Builtin,
        },
    },
    Finding {
        scenario: Intersection,
        statement: "PERL has the lowest pheromone Gini",
        source: "§6.5.2, Table 6.16",
        claim: Best {
            metric: Metric::PheromoneGini,
            method: Perl,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL keeps a slight simulation-time advantage over SUMO (~0.6%)",
        source: "§6.5.3, Table 6.17",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Builtin,
            thesis_rel: -0.0064,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL has the least mean waiting time",
        source: "§6.5.3, Table 6.17",
        claim: Best {
            metric: Metric::MeanWaitingTime,
            method: Perl,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL has the least mean travel time",
        source: "§6.5.3, Table 6.17",
        claim: Best {
            metric: Metric::MeanTravelTime,
            method: Perl,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL stops ~5% more often than SUMO",
        source: "§6.5.3, Figure 6.15",
        claim: Relative {
            metric: Metric::MeanStops,
            a: Perl,
            b: Builtin,
            thesis_rel: 0.05,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL lowers simulation time vs TD3-IRL",
        source: "§6.1 criterion 2, Table 6.17",
        claim: Relative {
            metric: Metric::SimulationTime,
            a: Perl,
            b: Irl,
            thesis_rel: -0.2319,
        },
    },
    Finding {
        scenario: Grid,
        statement: "PERL has the lowest pheromone Gini",
        source: "§6.5.3, Figure 6.14, Table 6.17",
        claim: Best {
            metric: Metric::PheromoneGini,
            method: Perl,
        },
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_complete_and_cells_parse_back() {
        for t in TABLES {
            assert_eq!(t.rows.len(), 7, "table {}", t.number);
            for (metric, cells) in t.rows {
                for c in cells {
                    // The printed text starts with the mean and ends with the std.
                    let (m, s) = c.text.split_once(" ± ").expect("mean ± std");
                    assert_eq!(m.parse::<f64>().unwrap(), c.mean, "{} {metric:?}", t.number);
                    assert_eq!(s.parse::<f64>().unwrap(), c.std, "{} {metric:?}", t.number);
                }
            }
        }
        assert_eq!(
            TABLE_6_15
                .cell(Metric::MeanRecoveryTime, Heuristic)
                .unwrap()
                .note,
            TYPO
        );
        assert_eq!(
            TABLE_6_16
                .cell(Metric::MeanWaitingTime, Heuristic)
                .unwrap()
                .note,
            TYPO
        );
        assert_eq!(
            TABLE_6_17.cell(Metric::SimulationTime, Perl).unwrap().mean,
            432.3
        );
        assert_eq!(
            table(Grid).unwrap().cell(Metric::MeanRecoveryTime, Perl),
            None
        );
        for k in [Highway, Intersection, Grid] {
            assert_eq!(table(k).unwrap().scenario, k);
        }
        assert_eq!(default_learn(Highway).algorithm, Algorithm::Ppo);
        assert_eq!(default_learn(Grid).algorithm, Algorithm::Td3);
    }

    #[test]
    fn stated_relative_differences_match_the_tables() {
        for f in FINDINGS {
            if let Relative {
                metric,
                a,
                b,
                thesis_rel,
            } = f.claim
            {
                let t = table(f.scenario).expect("findings are about thesis scenarios");
                let Some(ta) = t.cell(metric, a) else {
                    continue;
                };
                let tb = t.cell(metric, b).unwrap();
                let rel = (ta.mean - tb.mean) / tb.mean;
                assert!(
                    (rel - thesis_rel).abs() < 5e-4,
                    "{}: {rel} vs {thesis_rel}",
                    f.statement
                );
            }
        }
    }
}
