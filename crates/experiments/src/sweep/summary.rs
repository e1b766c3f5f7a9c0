//! A sweep's summary, from its cells' `results.csv` only (so a sweep run here and one run
//! on a Ray cluster give the same bytes): `sweep.csv` (every cell × scenario × method ×
//! metric: mean, 95 % CI, n), `sweep.md` (a table per scenario, the best cell named and
//! judged against the runner-up with a paired CI over the shared seeds and trials) and
//! `plots/` (each metric against each axis).

use super::spec::{Axis, Cell, Sweep};
use super::tree::Tree;
use crate::error::{ExperimentError, Result};
use crate::metrics::Metric;
use crate::output::{Csv, atomic_write, num};
use crate::report::paired_ci;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The files [`write`] wrote.
#[derive(Debug, Clone)]
pub struct SummaryFiles {
    /// `sweep.csv`.
    pub csv: PathBuf,
    /// `sweep.md`.
    pub markdown: PathBuf,
    /// The plots.
    pub plots: Vec<PathBuf>,
    /// One line per group: the best cell.
    pub best: Vec<String>,
}

/// One evaluation run of a cell: its key (seed, trial) and metric values by name.
struct Run {
    key: (String, String),
    values: BTreeMap<String, f64>,
}

/// (scenario, profile, method): the rows of one table.
type Group = (String, String, String);

/// A cell's runs by group.
type CellRuns = BTreeMap<Group, Vec<Run>>;

/// Splits one CSV line (RFC 4180 quotes, as `output::Csv` writes them).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn corrupt(path: &Path, reason: impl Into<String>) -> ExperimentError {
    ExperimentError::Corrupt {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Reads a cell's `results.csv` into runs by group, in the file's group order.
fn read_cell(path: &Path) -> Result<(Vec<Group>, CellRuns)> {
    let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
    let mut lines = text.lines();
    let header = split_csv(lines.next().ok_or_else(|| corrupt(path, "empty"))?);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| corrupt(path, format!("no column `{name}`")))
    };
    let (sc, pr, me, se, tr) = (
        col("scenario")?,
        col("profile")?,
        col("method")?,
        col("seed")?,
        col("trial")?,
    );
    let mut order = Vec::new();
    let mut runs: CellRuns = BTreeMap::new();
    for (k, line) in lines.enumerate() {
        let row = split_csv(line);
        if row.len() != header.len() {
            return Err(corrupt(
                path,
                format!(
                    "row {} has {} fields, the header {}",
                    k + 2,
                    row.len(),
                    header.len()
                ),
            ));
        }
        let group = (row[sc].clone(), row[pr].clone(), row[me].clone());
        if !runs.contains_key(&group) {
            order.push(group.clone());
        }
        let values = header
            .iter()
            .zip(&row)
            .filter_map(|(h, v)| {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .map(|x| (h.clone(), x))
            })
            .collect();
        runs.entry(group).or_default().push(Run {
            key: (row[se].clone(), row[tr].clone()),
            values,
        });
    }
    Ok((order, runs))
}

/// A metric over a cell's runs: mean, 95 % CI (none for a single run), runs.
type Stat = (f64, Option<(f64, f64)>, usize);

/// Mean and 95 % CI of `xs` (Student's t over the runs; a single run has no interval).
fn stat(xs: &[f64]) -> Option<Stat> {
    if xs.is_empty() {
        return None;
    }
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let ci = paired_ci(xs).map(|(_, lo, hi, _)| (lo, hi));
    Some((mean, ci, xs.len()))
}

fn values_of(runs: &[Run], metric: Metric) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.values.get(metric.name()).copied())
        .collect()
}

fn fmt_stat(s: Option<Stat>) -> String {
    match s {
        None => "–".to_string(),
        Some((m, Some((lo, hi)), _)) => format!("{m:.3} [{lo:.3}, {hi:.3}]"),
        Some((m, None, _)) => format!("{m:.3}"),
    }
}

/// Writes the summary of `sweep` in `out` from its finished cells.
pub fn write(sweep: &Sweep, out: &Path) -> Result<SummaryFiles> {
    let mut groups: Vec<Group> = Vec::new();
    let mut cells: Vec<(&Cell, CellRuns)> = Vec::new();
    for cell in &sweep.cells {
        let path = super::cell_dir(out, &cell.id).join("results.csv");
        if !super::is_done(out, cell) {
            return Err(corrupt(
                &path,
                format!("cell {} ({}) has not finished", cell.id, sweep.label(cell)),
            ));
        }
        let (order, runs) = read_cell(&path)?;
        for g in order {
            if !groups.contains(&g) {
                groups.push(g);
            }
        }
        cells.push((cell, runs));
    }
    let metrics = &sweep.report.metrics;
    let mut header = vec!["cell".to_string()];
    header.extend(sweep.axes.iter().map(|a| a.name.clone()));
    header.extend(
        [
            "scenario", "profile", "method", "metric", "mean", "ci95_lo", "ci95_hi", "n",
        ]
        .map(String::from),
    );
    let mut csv = Csv::new(&header);
    for g in &groups {
        for (cell, runs) in &cells {
            let Some(rs) = runs.get(g) else { continue };
            for &m in metrics {
                let Some((mean, ci, n)) = stat(&values_of(rs, m)) else {
                    continue;
                };
                let mut row = vec![cell.id.clone()];
                row.extend(cell.values.iter().map(Tree::to_string));
                row.extend([g.0.clone(), g.1.clone(), g.2.clone(), m.name().to_string()]);
                row.extend([
                    num(Some(mean)),
                    num(ci.map(|c| c.0)),
                    num(ci.map(|c| c.1)),
                    n.to_string(),
                ]);
                csv.row(&row);
            }
        }
    }
    let csv_path = out.join("sweep.csv");
    csv.write(&csv_path)?;

    let (md, best) = markdown(sweep, &groups, &cells);
    let md_path = out.join("sweep.md");
    atomic_write(&md_path, md.as_bytes())?;

    let plot_dir = out.join("plots");
    let mut plots = Vec::new();
    for g in &groups {
        for &m in metrics {
            for (k, axis) in sweep.axes.iter().enumerate() {
                let points: Vec<Point<'_>> = cells
                    .iter()
                    .filter_map(|(c, runs)| {
                        Some((&c.values[k], stat(&values_of(runs.get(g)?, m))?))
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let stem = format!("{}-{}-{}-{}-vs-{}", g.0, g.1, g.2, m.name(), axis.name);
                let path = plot_dir.join(format!("{}.svg", sanitize(&stem)));
                let title = format!("{} ({}, {}): {} vs {}", g.0, g.2, g.1, m.name(), axis.name);
                plot(&path, &title, axis, m, &points)?;
                plots.push(path);
            }
        }
    }
    Ok(SummaryFiles {
        csv: csv_path,
        markdown: md_path,
        plots,
        best,
    })
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `sweep.md` and the best-cell lines.
fn markdown(sweep: &Sweep, groups: &[Group], cells: &[(&Cell, CellRuns)]) -> (String, Vec<String>) {
    let mut md = String::new();
    let name = sweep.file.file_name().map_or_else(
        || sweep.file.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let _ = writeln!(md, "# Sweep `{name}`\n");
    let _ = writeln!(
        md,
        "Base config `{}`; {} cells ({}).\n",
        sweep.base.0,
        cells.len(),
        match sweep.search {
            super::Search::Grid => "every combination of the axes".to_string(),
            super::Search::Random { samples, seed } =>
                format!("{samples} random draws, seed {seed}"),
        }
    );
    let _ = writeln!(md, "| axis | key | values |\n|---|---|---|");
    for a in &sweep.axes {
        let values = match a.continuous {
            Some((lo, hi)) => format!("uniform on [{lo}, {hi}]"),
            None => a
                .values
                .iter()
                .map(Tree::to_string)
                .collect::<Vec<_>>()
                .join(", "),
        };
        let _ = writeln!(md, "| {} | `{}` | {} |", a.name, a.key, values);
    }
    let _ = writeln!(
        md,
        "\nEach value: mean over the cell's evaluation runs (seeds × trials) with its 95 % confidence \
         interval (Student's t). The best cell is judged against the runner-up by the paired 95 % CI \
         of the difference over the runs they share (same seed and trial): *clearly* better when it \
         excludes 0.\n"
    );
    let best_by = sweep.report.best_by;
    let mut best_lines = Vec::new();
    for g in groups {
        let _ = writeln!(md, "## {} ({}, {})\n", g.0, g.2, g.1);
        let mut head = String::from("| cell |");
        let mut rule = String::from("|---|");
        for a in &sweep.axes {
            let _ = write!(head, " {} |", a.name);
            rule.push_str("---|");
        }
        for m in &sweep.report.metrics {
            let _ = write!(head, " {} |", m.name());
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        let mut ranked: Vec<(f64, &Cell, &[Run])> = Vec::new();
        for (cell, runs) in cells {
            let Some(rs) = runs.get(g) else { continue };
            let mut line = format!("| {} |", cell.id);
            for v in &cell.values {
                let _ = write!(line, " {v} |");
            }
            for &m in &sweep.report.metrics {
                let _ = write!(line, " {} |", fmt_stat(stat(&values_of(rs, m))));
            }
            let _ = writeln!(md, "{line}");
            if let Some((mean, _, _)) = stat(&values_of(rs, best_by)) {
                ranked.push((mean, cell, rs));
            }
        }
        marginals(&mut md, sweep, g, cells);
        let sign = if best_by.lower_is_better() { 1.0 } else { -1.0 };
        // Stable: ties keep plan order.
        ranked.sort_by(|a, b| (sign * a.0).total_cmp(&(sign * b.0)));
        let line = match ranked.as_slice() {
            [] => format!(
                "{} ({}, {}): no cell has `{}`",
                g.0,
                g.2,
                g.1,
                best_by.name()
            ),
            [(m, c, _)] => format!(
                "{} ({}, {}): best by {} is the only cell, {} ({m:.3})",
                g.0,
                g.2,
                g.1,
                best_by.name(),
                sweep.label(c)
            ),
            [(m, _, _), rest @ ..] if rest.iter().all(|r| r.0 == *m) => format!(
                "{} ({}, {}): every cell gives {} = {m:.3} (the axes do not act on this method)",
                g.0,
                g.2,
                g.1,
                best_by.name()
            ),
            [(m, c, rs), (m2, c2, rs2), ..] => {
                let d = paired(rs, rs2, best_by);
                let verdict = match paired_ci(&d) {
                    Some((dm, lo, hi, n)) => {
                        let clear = lo > 0.0 || hi < 0.0;
                        format!(
                            "{} than the runner-up {} ({m2:.3}): paired Δ {dm:+.3} [{lo:+.3}, {hi:+.3}] (95 %, n = {n})",
                            if clear {
                                "clearly better"
                            } else {
                                "not clearly better"
                            },
                            sweep.label(c2)
                        )
                    }
                    None => format!(
                        "runner-up {} ({m2:.3}); too few shared runs for a CI",
                        sweep.label(c2)
                    ),
                };
                format!(
                    "{} ({}, {}): best by {} is {} ({m:.3}), {verdict}",
                    g.0,
                    g.2,
                    g.1,
                    best_by.name(),
                    sweep.label(c)
                )
            }
        };
        let _ = writeln!(md, "\n**Best:** {line}.\n");
        best_lines.push(line);
    }
    (md, best_lines)
}

/// Each axis's marginal effect: per value, the mean and the range (min–max) of the cells'
/// means over the other axes' values, for every metric.
fn marginals(md: &mut String, sweep: &Sweep, g: &Group, cells: &[(&Cell, CellRuns)]) {
    if sweep.axes.len() < 2 {
        return;
    }
    let mut head =
        String::from("\nMean over the other axes (min–max of the cells):\n\n| axis = value |");
    let mut rule = String::from("|---|");
    for m in &sweep.report.metrics {
        let _ = write!(head, " {} |", m.name());
        rule.push_str("---|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    for (k, axis) in sweep.axes.iter().enumerate() {
        let mut seen: Vec<&Tree> = Vec::new();
        for (c, _) in cells {
            if !seen.contains(&&c.values[k]) {
                seen.push(&c.values[k]);
            }
        }
        for v in seen {
            let mut line = format!("| {} = {v} |", axis.name);
            for &m in &sweep.report.metrics {
                let means: Vec<f64> = cells
                    .iter()
                    .filter(|(c, _)| &c.values[k] == v)
                    .filter_map(|(_, runs)| Some(stat(&values_of(runs.get(g)?, m))?.0))
                    .collect();
                if means.is_empty() {
                    line.push_str(" – |");
                    continue;
                }
                let mean = means.iter().sum::<f64>() / means.len() as f64;
                let lo = means.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let _ = write!(line, " {mean:.3} ({lo:.3}–{hi:.3}) |");
            }
            let _ = writeln!(md, "{line}");
        }
    }
}

/// Differences `a − b` of `metric` over the runs both have (same seed and trial).
fn paired(a: &[Run], b: &[Run], metric: Metric) -> Vec<f64> {
    let bs: BTreeMap<&(String, String), f64> = b
        .iter()
        .filter_map(|r| Some((&r.key, *r.values.get(metric.name())?)))
        .collect();
    a.iter()
        .filter_map(|r| Some(r.values.get(metric.name())? - bs.get(&r.key)?))
        .collect()
}

type Point<'a> = (&'a Tree, Stat);

/// One metric against one axis: each cell's mean with its CI, and the mean over the
/// other axes at each value (a line). Non-numeric values are placed in order.
fn plot(path: &Path, title: &str, axis: &Axis, metric: Metric, points: &[Point<'_>]) -> Result<()> {
    let numeric = points.iter().all(|(v, _)| v.as_f64().is_some());
    let mut cats: Vec<&Tree> = Vec::new();
    for (v, _) in points {
        if !cats.contains(v) {
            cats.push(v);
        }
    }
    let x_of = |v: &Tree| {
        if numeric {
            v.as_f64().unwrap_or(0.0)
        } else {
            cats.iter().position(|c| *c == v).unwrap_or(0) as f64
        }
    };
    let at: Vec<f64> = points.iter().map(|(v, _)| x_of(v)).collect();
    let (x0, x1) = at
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let xpad = ((x1 - x0) * 0.08).max(0.05);
    // The cells at one value side by side (1 % of the axis apart), not on top of each other.
    let xs: Vec<f64> = at
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let same: Vec<usize> = (0..at.len()).filter(|&j| at[j] == x).collect();
            let j = same.iter().position(|&j| j == i).unwrap_or(0) as f64;
            x + (j - (same.len() - 1) as f64 / 2.0) * 0.01 * (x1 - x0 + 2.0 * xpad)
        })
        .collect();
    let ys = points.iter().flat_map(|(_, (m, ci, _))| {
        let (lo, hi) = ci.unwrap_or((*m, *m));
        [lo, hi]
    });
    let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let ypad = ((y1 - y0) * 0.08).max(1e-3);
    let mut marginal: BTreeMap<u64, (f64, f64, usize)> = BTreeMap::new();
    for (x, (_, (m, _, _))) in at.iter().zip(points) {
        let e = marginal.entry(x.to_bits()).or_insert((*x, 0.0, 0));
        e.1 += m;
        e.2 += 1;
    }
    let mut line: Vec<(f64, f64)> = marginal
        .values()
        .map(|(x, s, n)| (*x, s / *n as f64))
        .collect();
    line.sort_by(|a, b| a.0.total_cmp(&b.0));
    crate::plots::register_font();
    let draw = |tmp: &Path| -> std::result::Result<(), String> {
        let root = SVGBackend::new(tmp, (800, 500)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (crate::plots::FONT, 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (y0 - ypad)..(y1 + ypad))
            .map_err(e)?;
        let label = |x: &f64| {
            if numeric {
                let t = format!("{x:.4}");
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                let k = x.round();
                if (x - k).abs() < 1e-9 && k >= 0.0 {
                    cats.get(k as usize)
                        .map(|v| v.to_string())
                        .unwrap_or_default()
                } else {
                    String::new()
                }
            }
        };
        chart
            .configure_mesh()
            .x_desc(format!("{} ({})", axis.name, axis.key))
            .y_desc(metric.label())
            .x_label_formatter(&label)
            .draw()
            .map_err(e)?;
        let red = RGBColor(200, 30, 40);
        chart
            .draw_series(points.iter().zip(&xs).filter_map(|((_, (_, ci, _)), &x)| {
                ci.map(|(lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], red.mix(0.5)))
            }))
            .map_err(e)?;
        chart
            .draw_series(
                points
                    .iter()
                    .zip(&xs)
                    .map(|((_, (m, _, _)), &x)| Circle::new((x, *m), 4, red.filled())),
            )
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                line.iter().copied(),
                RGBColor(40, 110, 200).stroke_width(2),
            ))
            .map_err(e)?
            .label("mean over the other axes")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(40, 110, 200)));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)
    };
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    pherl_util::atomic_write_with(
        path,
        |tmp| {
            draw(tmp).map_err(|message| ExperimentError::Plot {
                path: path.to_path_buf(),
                message,
            })
        },
        |e| ExperimentError::io(path, e),
    )
}
