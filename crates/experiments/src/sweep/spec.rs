//! The sweep file: a base config, fixed overrides, axes of overrides (values or ranges;
//! a grid or a seeded random sample), and what to report — parsed, checked against the
//! base config, and expanded into cells, each a complete reproduce config with a stable
//! id (the hash of what it computes).
//!
//! ```yaml
//! base: ../configs/reproduce-quick.yaml   # relative to this file
//! output: results/sweep                   # default for --out
//! seeds: [0, 1]                           # optional: the base's `seeds`, replaced
//! set:                                    # optional: the same override in every cell
//!   methods: [perl]
//! axes:
//!   - key: scenarios.*.scenario.pheromone.evaporation
//!     values: [0.25, 0.5, 0.75]
//!   - key: scenarios.*.scenario.pheromone.diffusion
//!     name: diffusion                     # column name; default the key's last segment
//!     range: {from: 0.25, to: 0.75, count: 3}
//! search: grid                            # or {random: {samples: 8, seed: 0}}
//! report: {metrics: [simulation_time, mean_travel_time], best_by: simulation_time}
//! ```

use super::overrides::{self, OverrideError};
use super::tree::Tree;
use crate::config::ReproduceConfig;
use crate::error::{ExperimentError, Result};
use crate::metrics::Metric;
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The most cells one sweep may expand to (a typo in a range should not plan a million runs).
pub const MAX_CELLS: usize = 10_000;

/// Keys the sweep sets itself in every cell; an axis or `set` may not name them.
const RUNTIME_KEYS: [&str; 3] = ["output", "threads", "parallel_trainings"];

/// The metrics reported when `report.metrics` is not given.
const DEFAULT_METRICS: [Metric; 3] = [
    Metric::SimulationTime,
    Metric::MeanTravelTime,
    Metric::MeanWaitingTime,
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: PathBuf,
    #[serde(default)]
    output: Option<PathBuf>,
    #[serde(default)]
    seeds: Option<Vec<u64>>,
    #[serde(default)]
    set: OrderedMap,
    axes: Vec<AxisFile>,
    #[serde(default)]
    search: SearchFile,
    #[serde(default)]
    report: ReportFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    key: String,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    values: Option<Vec<Tree>>,
    #[serde(default)]
    range: Option<RangeFile>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    from: f64,
    to: f64,
    #[serde(default)]
    count: Option<usize>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SearchFile {
    #[default]
    Grid,
    Random(RandomFile),
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct RandomFile {
    samples: usize,
    #[serde(default)]
    seed: u64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportFile {
    #[serde(default)]
    metrics: Option<Vec<String>>,
    #[serde(default)]
    best_by: Option<String>,
}

/// A YAML map read in its written order (later keys override earlier ones).
#[derive(Debug, Default)]
struct OrderedMap(Vec<(String, Tree)>);

impl<'de> Deserialize<'de> for OrderedMap {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = OrderedMap;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a map of dotted keys to values")
            }
            fn visit_unit<E>(self) -> std::result::Result<OrderedMap, E> {
                Ok(OrderedMap::default())
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut m: A,
            ) -> std::result::Result<OrderedMap, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, Tree>()? {
                    out.push((k, v));
                }
                Ok(OrderedMap(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// One axis: a dotted key and the values it takes (a grid) or its range (random search
/// draws uniformly from a range without `count`).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The dotted key (see [`overrides`]).
    pub key: String,
    /// Column name in the tables and plots.
    pub name: String,
    /// The values it takes; empty for a continuous range in a random search.
    pub values: Vec<Tree>,
    /// `[from, to]` of a continuous range (random search only).
    pub continuous: Option<(f64, f64)>,
}

/// How cells are chosen from the axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// Every combination of the axes' values, the first axis varying slowest.
    Grid,
    /// `samples` draws, each axis independently uniform, from a ChaCha8 stream seeded
    /// with `seed` (the same file gives the same cells on every machine).
    Random {
        /// Cells drawn.
        samples: usize,
        /// RNG seed.
        seed: u64,
    },
}

/// One cell: its axis values and the complete config it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Stable id: the hash of the resolved config (without the keys that do not change
    /// results: output, threads, parallel_trainings). Names its folder `cells/<id>`.
    pub id: String,
    /// One value per axis, in axis order.
    pub values: Vec<Tree>,
    /// The resolved reproduce config, as YAML.
    pub config_yaml: String,
}

/// What the summary reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Metrics tabulated and plotted.
    pub metrics: Vec<Metric>,
    /// The metric that names the best cell per scenario.
    pub best_by: Metric,
}

/// A parsed, checked and expanded sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file (as given).
    pub file: PathBuf,
    /// The base config as the file spells it, and resolved against the file's folder.
    pub base: (String, PathBuf),
    /// The default output folder (`output:`), resolved against the current folder.
    pub output: Option<PathBuf>,
    /// The axes, in file order.
    pub axes: Vec<Axis>,
    /// Grid or random.
    pub search: Search,
    /// What to report.
    pub report: Report,
    /// The cells, in plan order, without duplicates.
    pub cells: Vec<Cell>,
}

fn parse_err(file: &Path, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Parse {
        path: file.display().to_string(),
        message: message.into(),
    }
}

fn invalid(key: impl Into<String>, value: impl Into<String>, allowed: &str) -> ExperimentError {
    ExperimentError::Invalid {
        key: key.into(),
        value: value.into(),
        allowed: allowed.to_string(),
    }
}

/// Reads the YAML text of a config into a tree, with pherl's YAML options.
fn yaml_tree(text: &str, origin: &Path) -> Result<Tree> {
    serde_saphyr::from_str_with_options::<Tree>(text, pherl_env::yaml_options())
        .map_err(|e| parse_err(origin, e.to_string()))
}

impl Sweep {
    /// Parses the sweep file `text` (read from `file`); the base config is read with
    /// `read` (the caller's bounded reader), relative to `file`'s folder.
    pub fn parse(text: &str, file: &Path, read: impl Fn(&Path) -> Result<String>) -> Result<Self> {
        let raw: SweepFile = serde_saphyr::from_str_with_options(text, pherl_env::yaml_options())
            .map_err(|e| parse_err(file, e.to_string()))?;
        let dir = file.parent().unwrap_or(Path::new(""));
        let base_path = dir.join(&raw.base);
        let base_text = read(&base_path)?;
        let base = yaml_tree(&base_text, &base_path)?;
        if !matches!(base, Tree::Map(_)) {
            return Err(parse_err(&base_path, "a reproduce config is a map of keys"));
        }
        let in_file = |e: ExperimentError| match e {
            ExperimentError::Invalid { .. } => parse_err(file, e.to_string()),
            e => e,
        };
        let report = report(&raw.report).map_err(in_file)?;
        let axes = axes(&raw.axes, &raw.search).map_err(in_file)?;
        let search = match raw.search {
            SearchFile::Grid => Search::Grid,
            SearchFile::Random(r) => {
                if r.samples == 0 {
                    return Err(in_file(invalid("search.random.samples", "0", "at least 1")));
                }
                Search::Random {
                    samples: r.samples,
                    seed: r.seed,
                }
            }
        };
        let mut fixed = raw.set.0;
        if let Some(seeds) = &raw.seeds {
            fixed.insert(
                0,
                (
                    "seeds".to_string(),
                    Tree::Seq(seeds.iter().map(|&x| Tree::Num(x.into())).collect()),
                ),
            );
        }
        for (key, _) in &fixed {
            check_key(key, "set").map_err(in_file)?;
        }
        let resolver = Resolver {
            base,
            fixed,
            file: file.to_path_buf(),
        };
        // The base with the fixed overrides must be a valid config on its own.
        resolver.resolve(&[], &[], "`set` and `seeds`")?;
        let combos = combinations(&axes, search).map_err(in_file)?;
        // Each axis value alone: an error names the axis, not a combination.
        for (k, axis) in axes.iter().enumerate() {
            for v in &axis.values {
                let lone: Vec<(&Axis, &Tree)> = vec![(axis, v)];
                let what = format!("axis {} (`{}`) = {}", k + 1, axis.key, v);
                resolver.resolve_pairs(&lone, &what)?;
            }
        }
        let mut cells: Vec<Cell> = Vec::with_capacity(combos.len());
        for values in combos {
            let what = cell_label(&axes, &values);
            let pairs: Vec<(&Axis, &Tree)> = axes.iter().zip(&values).collect();
            let (id, config_yaml) = resolver.resolve_pairs(&pairs, &what)?;
            if cells.iter().all(|c| c.id != id) {
                cells.push(Cell {
                    id,
                    values,
                    config_yaml,
                });
            }
        }
        Ok(Sweep {
            file: file.to_path_buf(),
            base: (raw.base.display().to_string(), base_path),
            output: raw.output,
            axes,
            search,
            report,
            cells,
        })
    }

    /// `name=value name=value` for a cell.
    pub fn label(&self, cell: &Cell) -> String {
        cell_label(&self.axes, &cell.values)
    }
}

fn cell_label(axes: &[Axis], values: &[Tree]) -> String {
    axes.iter()
        .zip(values)
        .map(|(a, v)| format!("{}={}", a.name, v))
        .collect::<Vec<_>>()
        .join(" ")
}

fn check_key(key: &str, field: &str) -> Result<()> {
    let first = key.split('.').next().unwrap_or("");
    if RUNTIME_KEYS.contains(&first) {
        return Err(invalid(
            field.to_string(),
            key,
            "a key other than output, threads and parallel_trainings (the sweep sets those in every cell)",
        ));
    }
    Ok(())
}

fn report(r: &ReportFile) -> Result<Report> {
    let valid = || {
        Metric::ALL
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let metric = |key: &str, name: &str| {
        Metric::from_name(name).ok_or_else(|| invalid(key, name, &format!("one of {}", valid())))
    };
    let metrics = match &r.metrics {
        None => DEFAULT_METRICS.to_vec(),
        Some(names) if names.is_empty() => {
            return Err(invalid("report.metrics", "[]", "at least one metric"));
        }
        Some(names) => names
            .iter()
            .map(|n| metric("report.metrics", n))
            .collect::<Result<Vec<_>>>()?,
    };
    let best_by = match &r.best_by {
        None => metrics[0],
        Some(n) => metric("report.best_by", n)?,
    };
    Ok(Report { metrics, best_by })
}

fn axes(raw: &[AxisFile], search: &SearchFile) -> Result<Vec<Axis>> {
    if raw.is_empty() {
        return Err(invalid("axes", "[]", "at least one axis"));
    }
    let random = matches!(search, SearchFile::Random(_));
    let mut out: Vec<Axis> = Vec::new();
    for (k, a) in raw.iter().enumerate() {
        let at = |field: &str| format!("axes[{k}].{field}");
        if a.key.is_empty() || a.key.split('.').any(str::is_empty) {
            return Err(invalid(
                at("key"),
                &a.key,
                "segments joined by dots, none of them empty",
            ));
        }
        check_key(&a.key, &at("key"))?;
        let name = a
            .name
            .clone()
            .unwrap_or_else(|| a.key.rsplit('.').next().unwrap_or(&a.key).to_string());
        if name.is_empty() || name.contains([',', '"', '\n', '|', '/']) {
            return Err(invalid(
                at("name"),
                &name,
                "a non-empty name without , \" | / or newlines",
            ));
        }
        if let Some(prev) = out.iter().find(|x| x.name == name || x.key == a.key) {
            return Err(invalid(
                at("name"),
                &name,
                &format!(
                    "a key and name no other axis has (`{}` has them); give `name:`",
                    prev.key
                ),
            ));
        }
        let (values, continuous) = match (&a.values, a.range) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    at("values"),
                    "values and range",
                    "one of values or range, not both",
                ));
            }
            (None, None) => {
                return Err(invalid(
                    at("values"),
                    "nothing",
                    "a list `values: [...]` or `range: {from, to, count}`",
                ));
            }
            (Some(v), None) if v.is_empty() => {
                return Err(invalid(
                    at("values"),
                    "[]",
                    "at least one value (an empty axis has no cells)",
                ));
            }
            (Some(v), None) => (v.clone(), None),
            (None, Some(r)) => range(r, random, &at("range"))?,
        };
        out.push(Axis {
            key: a.key.clone(),
            name,
            values,
            continuous,
        });
    }
    Ok(out)
}

/// The points of a range: `count` evenly spaced from `from` to `to` inclusive (integers
/// where both ends and every point are); without `count`, a continuous range (random
/// search only).
/// An axis's points and, for a continuous range, its ends.
type AxisPoints = (Vec<Tree>, Option<(f64, f64)>);

fn range(r: RangeFile, random: bool, at: &str) -> Result<AxisPoints> {
    if !r.from.is_finite() || !r.to.is_finite() || r.from > r.to {
        return Err(invalid(
            at.to_string(),
            format!("{} to {}", r.from, r.to),
            "finite ends with from ≤ to",
        ));
    }
    let Some(count) = r.count else {
        if !random {
            return Err(invalid(
                format!("{at}.count"),
                "nothing",
                "a count of points (a grid needs them; only a random search draws from a continuous range)",
            ));
        }
        return Ok((Vec::new(), Some((r.from, r.to))));
    };
    if count == 0 || count > MAX_CELLS {
        return Err(invalid(
            format!("{at}.count"),
            count.to_string(),
            &format!("1 to {MAX_CELLS} (an empty axis has no cells)"),
        ));
    }
    if count == 1 && r.from != r.to {
        return Err(invalid(
            format!("{at}.count"),
            "1",
            "at least 2 when from ≠ to",
        ));
    }
    let step = if count > 1 {
        (r.to - r.from) / (count - 1) as f64
    } else {
        0.0
    };
    let points: Vec<f64> = (0..count)
        .map(|i| {
            if i + 1 == count {
                r.to
            } else {
                r.from + step * i as f64
            }
        })
        .collect();
    let integral = points.iter().all(|p| p.fract() == 0.0 && p.abs() < 9e15);
    let values = points
        .into_iter()
        .map(|p| {
            if integral {
                Tree::Num((p as i64).into())
            } else {
                Tree::float(p)
            }
        })
        .collect();
    Ok((values, None))
}

/// The cells' axis values, in plan order.
fn combinations(axes: &[Axis], search: Search) -> Result<Vec<Vec<Tree>>> {
    match search {
        Search::Grid => {
            let total = axes
                .iter()
                .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
                .filter(|&n| n <= MAX_CELLS);
            let Some(total) = total else {
                return Err(invalid(
                    "axes",
                    "a grid of more cells than allowed",
                    &format!("at most {MAX_CELLS} cells"),
                ));
            };
            let mut out = Vec::with_capacity(total);
            for mut i in 0..total {
                let mut values = vec![Tree::Null; axes.len()];
                for (k, a) in axes.iter().enumerate().rev() {
                    values[k] = a.values[i % a.values.len()].clone();
                    i /= a.values.len();
                }
                out.push(values);
            }
            Ok(out)
        }
        Search::Random { samples, seed } => {
            if samples > MAX_CELLS {
                return Err(invalid(
                    "search.random.samples",
                    samples.to_string(),
                    &format!("at most {MAX_CELLS}"),
                ));
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            Ok((0..samples)
                .map(|_| {
                    axes.iter()
                        .map(|a| match a.continuous {
                            Some((lo, hi)) => {
                                let x = if hi > lo {
                                    rng.random_range(lo..hi)
                                } else {
                                    lo
                                };
                                Tree::float(x)
                            }
                            None => a.values[rng.random_range(0..a.values.len())].clone(),
                        })
                        .collect()
                })
                .collect())
        }
    }
}

/// The parser's message on a generated config without its line, column and snippet
/// (they point into text the user never wrote): `the config: error: line 3 column 7:
/// unknown field ...` → `unknown field ...`.
fn first_line(message: &str) -> String {
    let line = message.lines().next().unwrap_or(message);
    let line = line.strip_prefix("the config: ").unwrap_or(line);
    let line = line.strip_prefix("error: ").unwrap_or(line);
    match line.strip_prefix("line ").and_then(|r| r.split_once(": ")) {
        Some((pos, rest)) if pos.contains(" column ") => rest.to_string(),
        _ => line.to_string(),
    }
}

/// Builds cells' configs from the base and the fixed overrides.
struct Resolver {
    base: Tree,
    fixed: Vec<(String, Tree)>,
    file: PathBuf,
}

impl Resolver {
    fn resolve(&self, keys: &[&str], values: &[&Tree], what: &str) -> Result<(String, String)> {
        let mut tree = self.base.clone();
        let fixed = self.fixed.iter().map(|(k, v)| (k.as_str(), v));
        let chosen = keys.iter().copied().zip(values.iter().copied());
        for (key, value) in fixed.chain(chosen) {
            overrides::apply(&mut tree, key, value).map_err(|e: OverrideError| {
                parse_err(&self.file, format!("{what}: key `{key}`: {e}"))
            })?;
        }
        for k in RUNTIME_KEYS {
            tree.remove(k);
        }
        let id = crate::cache::fnv(tree.to_json());
        tree.insert("output", Tree::Str(format!("cells/{id}")))
            .ok_or_else(|| parse_err(&self.file, "the base config is not a map of keys"))?;
        let yaml = serde_saphyr::to_string(&tree).map_err(|e| {
            parse_err(
                &self.file,
                format!("{what}: cannot write the cell's config: {e}"),
            )
        })?;
        ReproduceConfig::from_yaml_str(&yaml, "the config").map_err(|e| {
            parse_err(
                &self.file,
                format!(
                    "{what}: the base config with this override is invalid: {}",
                    first_line(&e.to_string())
                ),
            )
        })?;
        Ok((id, yaml))
    }

    fn resolve_pairs(&self, pairs: &[(&Axis, &Tree)], what: &str) -> Result<(String, String)> {
        let keys: Vec<&str> = pairs.iter().map(|(a, _)| a.key.as_str()).collect();
        let values: Vec<&Tree> = pairs.iter().map(|(_, v)| *v).collect();
        self.resolve(&keys, &values, what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "\
seeds: [0]
methods: [builtin]
scenarios:
  - name: intersection
    scenario:
      kind: intersection
      max_agents_per_flow: 4
      max_steps: 100
      demand: {vehicles_per_flow: 4}
    trials:
      - {vehicles: 4, depart_speed: 10}
    snapshot_steps: [1]
    learn: {algorithm: td3, total_steps: 1000}
";

    fn parse(sweep: &str) -> Result<Sweep> {
        Sweep::parse(sweep, Path::new("dir/s.yaml"), |p| {
            assert_eq!(
                p,
                Path::new("dir/base.yaml"),
                "the base is read beside the sweep file"
            );
            Ok(BASE.to_string())
        })
    }

    fn message(sweep: &str) -> String {
        parse(sweep).unwrap_err().to_string()
    }

    const EVAP: &str = "scenarios.*.scenario.pheromone.evaporation";

    #[test]
    fn a_grid_is_every_combination_first_axis_slowest() {
        let s = parse(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.25, 0.75]}}\n  - {{key: scenarios.intersection.trials.0.vehicles, range: {{from: 1, to: 3, count: 3}}}}\n"
        ))
        .unwrap();
        let labels: Vec<String> = s.cells.iter().map(|c| s.label(c)).collect();
        assert_eq!(
            labels,
            [
                "evaporation=0.25 vehicles=1",
                "evaporation=0.25 vehicles=2",
                "evaporation=0.25 vehicles=3",
                "evaporation=0.75 vehicles=1",
                "evaporation=0.75 vehicles=2",
                "evaporation=0.75 vehicles=3"
            ]
        );
        // Integral range points are integers (a u64 key accepts them), ids are distinct
        // and every cell's config parses with its values in place.
        let mut ids: Vec<&str> = s.cells.iter().map(|c| c.id.as_str()).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 6);
        let cfg = ReproduceConfig::from_yaml_str(&s.cells[5].config_yaml, "t").unwrap();
        assert_eq!(cfg.scenarios[0].trials[0].vehicles, 3);
        assert_eq!(cfg.scenarios[0].scenario.pheromone().evaporation, 0.75);
        assert_eq!(s.report.best_by, Metric::SimulationTime);
    }

    #[test]
    fn ids_are_the_config_not_the_position() {
        let a = parse(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.25, 0.75]}}\n"
        ))
        .unwrap();
        let b = parse(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.75, 0.5]}}\n"
        ))
        .unwrap();
        assert_eq!(
            a.cells[1].id, b.cells[0].id,
            "the same config is the same cell"
        );
        assert_ne!(a.cells[0].id, b.cells[1].id);
        // `threads` and `output` do not change results, so not the id either.
        let c = parse(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.75]}}\n"
        ))
        .unwrap();
        assert_eq!(c.cells[0].id, a.cells[1].id);
        assert!(
            c.cells[0]
                .config_yaml
                .contains(&format!("output: cells/{}", c.cells[0].id))
        );
    }

    #[test]
    fn random_search_is_reproducible_and_within_the_range() {
        let text = "base: base.yaml\naxes:\n  - {key: scenarios.*.scenario.pheromone.diffusion, range: {from: 0.1, to: 0.9}}\n  - {key: seeds, values: [[0], [1]]}\nsearch: {random: {samples: 5, seed: 7}}\n";
        let (a, b) = (parse(text).unwrap(), parse(text).unwrap());
        assert_eq!(a.cells, b.cells);
        assert_eq!(a.cells.len(), 5);
        for c in &a.cells {
            let x = c.values[0].as_f64().unwrap();
            assert!((0.1..0.9).contains(&x), "{x}");
        }
        let other = parse(&text.replace("seed: 7", "seed: 8")).unwrap();
        assert_ne!(other.cells, a.cells);
    }

    #[test]
    fn bad_sweeps_get_one_error_naming_the_field() {
        let one = |axis: &str| format!("base: base.yaml\naxes:\n  - {axis}\n");
        assert!(
            message(&one("{key: seeds, values: []}"))
                .contains("axes[0].values = [], but must be at least one value")
        );
        assert!(
            message("base: base.yaml\naxes: []\n")
                .contains("axes = [], but must be at least one axis")
        );
        assert!(message(&one("{key: seeds}")).contains("axes[0].values"));
        assert!(
            message(&one(
                "{key: seeds, values: [[1]], range: {from: 0, to: 1, count: 2}}"
            ))
            .contains("not both")
        );
        assert!(
            message(&one(
                "{key: scenarios.*.trials.0.vehicles, range: {from: 0, to: 1}}"
            ))
            .contains("axes[0].range.count")
        );
        assert!(
            message(&one(
                "{key: scenarios.*.trials.0.vehicles, range: {from: 2, to: 1, count: 2}}"
            ))
            .contains("from ≤ to")
        );
        assert!(message(&one("{key: threads, values: [1]}")).contains("the sweep sets those"));
        assert!(
            message(&format!(
                "base: base.yaml\nset: {{output: x}}\naxes:\n  - {{key: {EVAP}, values: [0.5]}}\n"
            ))
            .contains("set = output")
        );
        let e = message(&one(
            "{key: scenarios.*.scenario.pheromone.evaporaton, values: [0.5]}",
        ));
        assert!(
            e.contains("axis 1 (`scenarios.*.scenario.pheromone.evaporaton`) = 0.5")
                && e.contains("unknown field `evaporaton`, expected one of"),
            "{e}"
        );
        assert!(!e.contains("line "), "no line of a generated config: {e}");
        let e = message(&one("{key: scenarios.grid.learn.total_steps, values: [5]}"));
        assert!(e.contains("`scenarios.grid` matches no element of the list (it has `intersection`, or `*` for all)"), "{e}");
        let e = message(&one(&format!("{{key: {EVAP}, values: [0.5, 2]}}")));
        assert!(
            e.contains("= 2:") && e.contains("allowed range [0, 1]"),
            "{e}"
        );
        let e = message(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.5]}}\nreport: {{metrics: [speed]}}\n"
        ));
        assert!(
            e.contains("report.metrics = speed") && e.contains("simulation_time"),
            "{e}"
        );
        let e = message(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.5]}}\n  - {{key: x.evaporation, values: [1]}}\n"
        ));
        assert!(e.contains("axes[1].name = evaporation"), "{e}");
        let e = message(&format!(
            "base: base.yaml\naxes:\n  - {{key: {EVAP}, values: [0.5]}}\nsearch: {{random: {{samples: 0}}}}\n"
        ));
        assert!(e.contains("search.random.samples = 0"), "{e}");
        assert!(message("base: base.yaml\naxis: []\n").contains("unknown field `axis`"));
        let e = message(&format!(
            "base: base.yaml\naxes:\n  - {{key: scenarios.*.trials.0.vehicles, range: {{from: 0, to: 1000, count: 101}}}}\n  - {{key: {EVAP}, range: {{from: 0, to: 1, count: 101}}}}\n"
        ));
        assert!(e.contains("at most 10000 cells"), "{e}");
    }

    #[test]
    fn first_line_drops_the_generated_configs_position() {
        assert_eq!(
            first_line("the config: error: line 3 column 7: unknown field `x`\n  --> snippet"),
            "unknown field `x`"
        );
        assert_eq!(
            first_line("scenarios[0].scenario: out of range"),
            "scenarios[0].scenario: out of range"
        );
    }
}
