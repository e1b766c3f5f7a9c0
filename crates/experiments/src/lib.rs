//! pherl-experiments: the evaluation of thesis chapter 6 — baselines, the protocol,
//! metrics, tables, plots and reports.
//!
//! - [`config`]: the protocol as YAML ([`ReproduceConfig`]: seeds × trials, methods,
//!   training budgets), with validation naming the key and the allowed range.
//! - [`policies`]: the four methods of §6.2 behind one [`EvalPolicy`] trait;
//!   [`rules`]: the rule-search baseline `best_rule`.
//! - [`signals`]: the baselines and episode statistics of the `signals` scenario
//!   (traffic lights as agents).
//! - [`runner`]: one recorded evaluation episode; [`record`]: what it records;
//!   [`replay`]: the episode step by step for the browser viewer (`pherl-replay` NDJSON).
//! - [`metrics`]: Table 6.1's metrics from the records (§6.3), mean ± std over runs.
//! - [`thesis`]: the thesis's Tables 6.15–6.17 and the findings of §6.5.
//! - [`reproduce()`] and [`eval()`]: the protocol end to end, with resume;
//!   [`report`], [`plots`], [`output`]: `report.md`, SVG/PNG figures, atomic CSV/JSON.
//!
//! It does not simulate (`pherl-traffic`), define scenarios (`pherl-env`), learn
//! (`pherl-learn`) or parse command lines (`pherl`).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod cache;
pub mod config;
pub mod error;
pub mod metrics;
pub mod output;
pub mod plots;
pub mod policies;
mod protocol;
pub mod record;
pub mod replay;
pub mod report;
pub mod reproduce;
pub mod results;
pub mod rules;
pub mod runner;
pub mod signals;
pub mod sweep;
pub mod thesis;
mod training;

pub use config::{
    EvalBackend, PolicyKind, RecordSpec, ReproduceConfig, ScenarioKind, ScenarioPlan, Trial,
};
pub use error::{ExperimentError, Result};
pub use metrics::{Metric, RunMetrics, Stat};
pub use policies::EvalPolicy;
pub use reproduce::{eval, reproduce};
pub use results::{EvalSummary, ReproduceSummary};
