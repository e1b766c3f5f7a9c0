//! The figures of §6.5 as SVG and PNG (plotters; text in DejaVu Sans embedded through
//! the `dejavu` crate, so no system font or fontconfig is needed):
//! - cumulative-mean Gini and entropy of the pheromone and agent distributions per method
//!   (Figures 6.5, 6.6, 6.9, 6.14);
//! - bar charts with ±std whiskers: mean lane changes and mean recovery time (Figures
//!   6.7, 6.8), mean stops (Figures 6.10, 6.15);
//! - field snapshots with agents coloured by their chosen action (Figures 6.11–6.13,
//!   6.16–6.18), drawn schematically: one row per lane (highway) or per leg (junctions),
//!   zones as cells coloured by pheromone from blue (−1) through white (0) to red (+1).

use crate::error::{ExperimentError, Result};
use crate::metrics::Metric;
use crate::record::Snapshot;
use crate::results::{Curves, ScenarioResults};
use pherl_env::KindInfo;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

const SIZE: (u32, u32) = (800, 500);
pub(crate) const FONT: &str = "sans-serif";

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure would only lose text, never panic.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Line colour of the i-th method (builtin, HP, IRL, PERL, neutral, best rule).
fn method_color(i: usize) -> RGBColor {
    [
        RGBColor(90, 90, 90),
        RGBColor(230, 140, 20),
        RGBColor(40, 110, 200),
        RGBColor(200, 30, 40),
        RGBColor(120, 170, 60),
        RGBColor(140, 70, 170),
    ][i % 6]
}

fn action_color(a: u32) -> RGBColor {
    [
        RGBColor(0, 0, 0),
        RGBColor(255, 255, 255),
        RGBColor(255, 170, 0),
    ][(a as usize) % 3]
}

/// Blue (−1) → white (0) → red (+1).
fn pheromone_color(v: f32) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let t = |x: f32| (255.0 * (1.0 - x)).round() as u8;
    if v >= 0.0 {
        RGBColor(255, t(v), t(v))
    } else {
        RGBColor(t(-v), t(-v), 255)
    }
}

type DrawResult = std::result::Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws with both backends: `{stem}.svg` and `{stem}.png`.
fn both(
    dir: &Path,
    stem: &str,
    f_svg: impl Fn(DrawingArea<SVGBackend, Shift>) -> DrawResult,
    f_png: impl Fn(DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> Result<Vec<PathBuf>> {
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    for (path, is_svg) in [(&svg, true), (&png, false)] {
        // The backend writes the temporary file; the durability policy is pherl_util's.
        pherl_util::atomic_write_with(
            path,
            |tmp| {
                let r = if is_svg {
                    f_svg(SVGBackend::new(tmp, SIZE).into_drawing_area())
                } else {
                    f_png(BitMapBackend::new(tmp, SIZE).into_drawing_area())
                };
                r.map_err(|message| ExperimentError::Plot {
                    path: path.clone(),
                    message,
                })
            },
            |e| ExperimentError::io(path, e),
        )?;
    }
    Ok(vec![svg, png])
}

fn lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    series: &[(String, usize, Vec<f64>)],
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let len = series.iter().map(|s| s.2.len()).max().unwrap_or(1).max(2);
    let finite = || {
        series
            .iter()
            .flat_map(|s| s.2.iter().copied())
            .filter(|v| v.is_finite())
    };
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let pad = ((hi - lo) * 0.08).max(1e-3);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..(len - 1) as f64, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc(y_desc)
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    for (name, color_i, ys) in series {
        let c = method_color(*color_i);
        chart
            .draw_series(LineSeries::new(
                ys.iter()
                    .enumerate()
                    .filter(|(_, y)| y.is_finite())
                    .map(|(t, &y)| (t as f64, y)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

fn bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    bars: &[(String, usize, f64, f64)],
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let hi = bars
        .iter()
        .map(|b| b.2 + b.3)
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.15;
    let n = bars.len().max(1);
    let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..n as f64, 0f64..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 1e-6 && i < labels.len() {
                labels[i].clone()
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    for (i, (_, color_i, mean, std)) in bars.iter().enumerate() {
        let x = i as f64;
        let c = method_color(*color_i);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x + 0.2, 0.0), (x + 0.8, *mean)],
                c.filled(),
            )))
            .map_err(err)?;
        let (a, b) = ((mean - std).max(0.0), mean + std);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x + 0.5, a), (x + 0.5, b)],
                BLACK.stroke_width(2),
            )))
            .map_err(err)?;
        chart
            .draw_series(
                [a, b].map(|y| {
                    PathElement::new(vec![(x + 0.4, y), (x + 0.6, y)], BLACK.stroke_width(2))
                }),
            )
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Row layout of a snapshot: (row label, zones in the row left to right): one row per
/// lane for lane-segment zones ([`KindInfo::lane_zones`]), else one row per zone.
fn snapshot_rows(info: &KindInfo, labels: &[String]) -> Vec<(String, Vec<usize>)> {
    if info.lane_zones {
        // Labels are `l{lane}_s{segment}`; one row per lane, top = leftmost lane.
        let mut lanes: std::collections::BTreeMap<u32, Vec<(u32, usize)>> = Default::default();
        for (i, l) in labels.iter().enumerate() {
            let parsed = l
                .strip_prefix('l')
                .and_then(|r| r.split_once("_s"))
                .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)));
            let (lane, seg) = parsed.unwrap_or((0, i as u32));
            lanes.entry(lane).or_default().push((seg, i));
        }
        lanes
            .into_iter()
            .rev()
            .map(|(lane, mut z)| {
                z.sort();
                (format!("lane {lane}"), z.into_iter().map(|p| p.1).collect())
            })
            .collect()
    } else {
        labels
            .iter()
            .enumerate()
            .map(|(i, l)| (l.clone(), vec![i]))
            .collect()
    }
}

fn snapshot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    info: &KindInfo,
    snap: &Snapshot,
    labels: &[String],
    actions: &[String],
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let rows = snapshot_rows(info, labels);
    let cols = rows.iter().map(|r| r.1.len()).max().unwrap_or(1).max(1);
    let nrows = rows.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(110)
        .build_cartesian_2d(0f64..cols as f64, 0f64..nrows as f64)
        .map_err(err)?;
    let row_names: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    let legend: String = actions
        .iter()
        .enumerate()
        .map(|(i, a)| format!("{a}: {}", ["black", "white", "orange"][i % 3]))
        .collect::<Vec<_>>()
        .join(", ");
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(nrows * 2 + 1)
        .y_label_formatter(&|y| {
            let i = y.floor() as usize;
            if (y - y.floor() - 0.5).abs() < 1e-6 && i < row_names.len() {
                row_names[nrows - 1 - i].clone()
            } else {
                String::new()
            }
        })
        .x_labels(0)
        .x_desc(format!(
            "zones (blue −1 … white 0 … red +1); agents by action — {legend}"
        ))
        .label_style((FONT, 12))
        .draw()
        .map_err(err)?;
    let mut zone_pos = vec![None; labels.len()];
    for (r, (_, zones)) in rows.iter().enumerate() {
        let y = (nrows - 1 - r) as f64;
        for (c, &z) in zones.iter().enumerate() {
            zone_pos[z] = Some((c as f64, y));
            let v = snap.field.get(z).copied().unwrap_or(0.0);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(c as f64 + 0.02, y + 0.1), (c as f64 + 0.98, y + 0.9)],
                    pheromone_color(v).filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(c as f64 + 0.02, y + 0.1), (c as f64 + 0.98, y + 0.9)],
                    BLACK.stroke_width(1),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{v:+.2}"),
                    (c as f64 + 0.05, y + 0.85),
                    (FONT, 12),
                )))
                .map_err(err)?;
        }
    }
    for a in &snap.agents {
        let Some((x, y)) = zone_pos.get(a.zone as usize).copied().flatten() else {
            continue;
        };
        let px = x + 0.05 + 0.9 * f64::from(a.along);
        chart
            .draw_series([
                Circle::new((px, y + 0.5), 5, action_color(a.action).filled()),
                Circle::new((px, y + 0.5), 5, BLACK.stroke_width(1)),
            ])
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// A curve plot: file stem, title, y label, and which curve.
type CurveSet = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Curves) -> &Vec<f64>,
);

fn curve_sets() -> [CurveSet; 4] {
    [
        (
            "cum-pheromone-gini",
            "Cumulative mean Gini of the pheromone distribution",
            "Gini",
            |c| &c.pheromone_gini,
        ),
        (
            "cum-pheromone-entropy",
            "Cumulative mean Shannon entropy of the pheromone distribution",
            "entropy (bits)",
            |c| &c.pheromone_entropy,
        ),
        (
            "cum-agent-gini",
            "Cumulative mean Gini of the agent distribution",
            "Gini",
            |c| &c.agent_gini,
        ),
        (
            "cum-agent-entropy",
            "Cumulative mean Shannon entropy of the agent distribution",
            "entropy (bits)",
            |c| &c.agent_entropy,
        ),
    ]
}

/// The bar plots of a scenario: lane changes where agents change lanes, recovery time
/// where episodes are disturbed, stops where agents do not change lanes.
fn bar_metrics(info: &KindInfo) -> Vec<(Metric, &'static str, &'static str)> {
    let mut bars = Vec::new();
    if info.lane_changes {
        bars.push((
            Metric::MeanLaneChanges,
            "lane-changes",
            "Mean number of lane changes (cf. Figure 6.7)",
        ));
    }
    if info.disturbances {
        bars.push((
            Metric::MeanRecoveryTime,
            "recovery-time",
            "Mean recovery time after the blockage, s (cf. Figure 6.8)",
        ));
    }
    if !info.lane_changes {
        bars.push((
            Metric::MeanStops,
            "stops",
            "Mean number of stops (cf. Figures 6.10, 6.15)",
        ));
    }
    bars
}

/// Stems of the files [`write_all`] writes for a scenario (without extension).
pub fn file_names(s: &ScenarioResults) -> Vec<String> {
    let mut v: Vec<String> = curve_sets()
        .iter()
        .map(|c| format!("{}-{}", s.tag(), c.0))
        .collect();
    v.extend(
        bar_metrics(s.kind.info())
            .iter()
            .map(|b| format!("{}-{}", s.tag(), b.1)),
    );
    for m in &s.methods {
        for snap in m.runs.iter().flat_map(|r| &r.snapshots) {
            v.push(format!(
                "{}-snapshot-{}-step{}",
                s.tag(),
                m.method.name(),
                snap.step
            ));
        }
    }
    v
}

/// Writes every plot of every scenario into `dir`; returns the files written.
pub fn write_all(dir: &Path, scenarios: &[ScenarioResults]) -> Result<Vec<PathBuf>> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    let mut files = Vec::new();
    for s in scenarios {
        let info = s.kind.info();
        for (stem, title, y, pick) in curve_sets() {
            let series: Vec<(String, usize, Vec<f64>)> = s
                .methods
                .iter()
                .map(|m| (m.label.clone(), m.method.index(), pick(&m.curves).clone()))
                .collect();
            let title = format!("{title} — {}", s.tag());
            files.extend(both(
                dir,
                &format!("{}-{stem}", s.tag()),
                |a| lines(a, &title, y, &series),
                |a| lines(a, &title, y, &series),
            )?);
        }
        for (metric, stem, title) in bar_metrics(info) {
            let data: Vec<(String, usize, f64, f64)> = s
                .methods
                .iter()
                .filter_map(|m| {
                    m.summary
                        .get(&metric)
                        .map(|st| (m.label.clone(), m.method.index(), st.mean, st.std))
                })
                .collect();
            let title = format!("{title} — {}", s.tag());
            files.extend(both(
                dir,
                &format!("{}-{stem}", s.tag()),
                |a| bars(a, &title, metric.name(), &data),
                |a| bars(a, &title, metric.name(), &data),
            )?);
        }
        for m in &s.methods {
            for r in &m.runs {
                for snap in &r.snapshots {
                    let title = format!(
                        "{} — {} — step {} (seed {}, trial {})",
                        s.name, m.label, snap.step, r.seed, r.trial
                    );
                    let stem =
                        format!("{}-snapshot-{}-step{}", s.tag(), m.method.name(), snap.step);
                    files.extend(both(
                        dir,
                        &stem,
                        |a| snapshot(a, &title, info, snap, &r.zone_labels, &r.action_names),
                        |a| snapshot(a, &title, info, snap, &r.zone_labels, &r.action_names),
                    )?);
                }
            }
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_scale_and_rows() {
        assert_eq!(pheromone_color(0.0), RGBColor(255, 255, 255));
        assert_eq!(pheromone_color(1.0), RGBColor(255, 0, 0));
        assert_eq!(pheromone_color(-1.0), RGBColor(0, 0, 255));
        let labels: Vec<String> = ["l0_s0", "l0_s1", "l1_s0", "l1_s1"]
            .map(String::from)
            .to_vec();
        let rows = snapshot_rows(&pherl_env::config::HighwayConfig::INFO, &labels);
        assert_eq!(
            rows,
            vec![
                ("lane 1".to_string(), vec![2, 3]),
                ("lane 0".to_string(), vec![0, 1])
            ]
        );
        assert_eq!(
            snapshot_rows(&pherl_env::config::GridConfig::INFO, &labels).len(),
            4
        );
    }
}
