//! Perception sets (§4.2.3): for each zone, the ordered list of zones an agent in it
//! perceives, with a declared padding rule for missing neighbours (e.g. no lane to the
//! left), and an allocation-free read of the perceived values.

use serde::{Deserialize, Serialize};

use crate::error::{PheromoneError, Result, check_range};
use crate::graph::{ZoneGraph, ZoneId, ZoneRef};

/// Marker for a missing entry in the flat table.
const MISSING: u32 = u32::MAX;

/// Largest perception width accepted (a guard against absurd sizes from a config file).
pub const MAX_WIDTH: usize = 1024;

/// What a missing perceived zone (`None` entry) reads as.
///
/// The default, [`PadRule::Own`], repeats the agent's own zone value: it invents no signal
/// (a wall is neither good nor bad), keeps every entry inside the field's range, and with
/// the MAD reward (§4.2.4) it does not create an artificial deviation at the edge lanes.
/// [`PadRule::Value`] pads with a constant instead (e.g. `-1` to read a missing lane as
/// the worst possible zone).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PadRule {
    /// Read the agent's own zone value (default).
    #[default]
    Own,
    /// Read this constant, in `[-1, 1]`.
    Value(f32),
}

/// For each zone of a graph, `width` perceived zones in a fixed order.
#[derive(Debug, Clone, PartialEq)]
pub struct Perception {
    width: usize,
    pad: PadRule,
    /// `n_zones × width`, row-major, `MISSING` for padded entries.
    table: Vec<u32>,
}

impl Perception {
    /// Declare each zone's perceived zones with a closure `zone -> [Option<ZoneId>; ..]`.
    ///
    /// Each row may be shorter than `width` (the rest is padding) but not longer; every
    /// `Some` must be a zone of `graph`.
    pub fn from_fn<F, I>(graph: &ZoneGraph, width: usize, pad: PadRule, mut row: F) -> Result<Self>
    where
        F: FnMut(ZoneId) -> I,
        I: IntoIterator<Item = Option<ZoneId>>,
    {
        if width == 0 {
            return Err(PheromoneError::ZeroWidth);
        }
        if width > MAX_WIDTH {
            return Err(PheromoneError::OutOfRange {
                name: "perception width".into(),
                value: width as f64,
                min: 1.0,
                max: MAX_WIDTH as f64,
            });
        }
        if let PadRule::Value(x) = pad {
            check_range("perception pad value", x, -1.0, 1.0)?;
        }
        let n = graph.n_zones();
        let mut table = vec![MISSING; n * width];
        for z in graph.zones() {
            let dst = &mut table[z.index() * width..(z.index() + 1) * width];
            for (i, entry) in row(z).into_iter().enumerate() {
                if i >= width {
                    return Err(PheromoneError::RowTooLong {
                        zone: z.0,
                        got: i + 1,
                        width,
                    });
                }
                if let Some(p) = entry {
                    graph.check_zone(u64::from(p.0), || {
                        format!("perception: row of zone {z}, entry {i}")
                    })?;
                    dst[i] = p.0;
                }
            }
        }
        Ok(Perception { width, pad, table })
    }

    /// Build from a serde description; zones without a row perceive `[own, pad, ...]`.
    pub fn from_spec(graph: &ZoneGraph, spec: &PerceptionSpec) -> Result<Self> {
        let n = graph.n_zones();
        let mut rows: Vec<Option<Vec<Option<ZoneId>>>> = vec![None; n];
        for (r, row) in spec.rows.iter().enumerate() {
            let ctx = format!("perception: row #{r}");
            let z = row.zone.resolve_in(graph, &ctx)?;
            if rows[z.index()].is_some() {
                return Err(PheromoneError::DuplicateRow { zone: z.0 });
            }
            let mut sees = Vec::with_capacity(row.sees.len());
            for (i, e) in row.sees.iter().enumerate() {
                sees.push(match e {
                    None => None,
                    Some(e) => Some(e.resolve_in(graph, &format!("{ctx}, entry {i}"))?),
                });
            }
            rows[z.index()] = Some(sees);
        }
        Perception::from_fn(graph, spec.width, spec.pad, |z| {
            rows[z.index()].take().unwrap_or_else(|| vec![Some(z)])
        })
    }

    /// Number of values each agent perceives.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// The padding rule.
    pub fn pad(&self) -> PadRule {
        self.pad
    }

    /// Number of zones the table covers.
    pub fn n_zones(&self) -> usize {
        self.table.len() / self.width
    }

    /// The perceived zones of `zone` in order (`None` = padded); empty for an unknown zone.
    pub fn perceived(&self, zone: ZoneId) -> impl Iterator<Item = Option<ZoneId>> + '_ {
        let row: &[u32] = if zone.index() < self.n_zones() {
            &self.table[zone.index() * self.width..(zone.index() + 1) * self.width]
        } else {
            &[]
        };
        row.iter().map(|&p| (p != MISSING).then_some(ZoneId(p)))
    }

    /// Write the values perceived from `zone` into `out` (length `width`), reading the
    /// field `values` (one per zone). Allocates nothing.
    pub fn read(&self, values: &[f32], zone: ZoneId, out: &mut [f32]) -> Result<()> {
        let n = self.n_zones();
        if values.len() != n {
            return Err(PheromoneError::LengthMismatch {
                what: "perception read: field values (one per zone)",
                expected: n,
                got: values.len(),
            });
        }
        if out.len() != self.width {
            return Err(PheromoneError::LengthMismatch {
                what: "perception read: output slice (perception width)",
                expected: self.width,
                got: out.len(),
            });
        }
        if zone.index() >= n {
            return Err(PheromoneError::UnknownZone {
                context: "perception read".into(),
                zone: u64::from(zone.0),
                n_zones: n,
            });
        }
        let pad = match self.pad {
            PadRule::Own => values[zone.index()],
            PadRule::Value(x) => x,
        };
        let row = &self.table[zone.index() * self.width..(zone.index() + 1) * self.width];
        for (o, &p) in out.iter_mut().zip(row) {
            *o = if p == MISSING {
                pad
            } else {
                values[p as usize]
            };
        }
        Ok(())
    }
}

/// A [`Perception`] flattened for a step loop (§4.2.3): per zone `W` indices into the
/// field's values extended by one padding entry (index `n_zones`), so a read is `W`
/// loads and allocates nothing. Reads exactly what [`Perception::read`] reads.
#[derive(Debug, Clone)]
pub struct PerceptionTable<const W: usize> {
    idx: Vec<[u32; W]>,
    pad: PadRule,
    ext: Vec<f32>,
}

impl<const W: usize> PerceptionTable<W> {
    /// Flattens `p` (which must have width `W`).
    pub fn new(p: &Perception) -> Self {
        assert_eq!(p.width(), W, "perception width");
        let n = p.n_zones();
        let idx = (0..n as u32)
            .map(|z| {
                let mut row = [n as u32; W];
                for (i, e) in p.perceived(ZoneId(z)).enumerate() {
                    row[i] = match (e, p.pad()) {
                        (Some(q), _) => q.0,
                        (None, PadRule::Own) => z,
                        (None, PadRule::Value(_)) => n as u32,
                    };
                }
                row
            })
            .collect();
        PerceptionTable {
            idx,
            pad: p.pad(),
            ext: vec![0.0; n + 1],
        }
    }

    /// Loads the field's current values (once per step, before [`read`](Self::read)).
    #[inline]
    pub fn load(&mut self, values: &[f32]) {
        let n = self.idx.len();
        self.ext[..n].copy_from_slice(values);
        self.ext[n] = match self.pad {
            PadRule::Own => 0.0,
            PadRule::Value(x) => x,
        };
    }

    /// The values perceived from `zone` (as [`Perception::read`] on the loaded values).
    #[inline]
    pub fn read(&self, zone: u32) -> [f32; W] {
        let row = &self.idx[zone as usize];
        std::array::from_fn(|i| self.ext[row[i] as usize])
    }
}

/// Serde description of a [`Perception`] table, e.g. in YAML:
///
/// ```yaml
/// width: 3
/// pad: own            # or {value: -1.0}
/// rows:
///   - {zone: l0_s0, sees: [null, l0_s0, l1_s0]}   # ids or labels; null = padded
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionSpec {
    /// Values perceived per agent.
    pub width: usize,
    /// Padding for missing entries (default: own zone's value).
    #[serde(default)]
    pub pad: PadRule,
    /// Declared rows; zones not listed perceive `[own, pad, pad, ...]`.
    #[serde(default)]
    pub rows: Vec<RowSpec>,
}

/// One row of a [`PerceptionSpec`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// The perceiving zone.
    pub zone: ZoneRef,
    /// The perceived zones in order; `null` entries are padded.
    pub sees: Vec<Option<ZoneRef>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two lanes × one segment: zone 0 = left lane, zone 1 = right lane.
    /// Perception order [left, own, right].
    fn two_lanes(pad: PadRule) -> (ZoneGraph, Perception) {
        let mut b = ZoneGraph::builder();
        b.zone("l0");
        b.zone("l1");
        let g = b.build().unwrap();
        let p = Perception::from_fn(&g, 3, pad, |z| match z.0 {
            0 => [None, Some(ZoneId(0)), Some(ZoneId(1))],
            _ => [Some(ZoneId(0)), Some(ZoneId(1)), None],
        })
        .unwrap();
        (g, p)
    }

    #[test]
    fn read_with_own_padding() {
        let (_, p) = two_lanes(PadRule::Own);
        let mut out = [0.0; 3];
        p.read(&[0.3, -0.5], ZoneId(0), &mut out).unwrap();
        assert_eq!(out, [0.3, 0.3, -0.5]);
        p.read(&[0.3, -0.5], ZoneId(1), &mut out).unwrap();
        assert_eq!(out, [0.3, -0.5, -0.5]);
    }

    #[test]
    fn flattened_table_reads_like_the_perception() {
        let values = [0.3, -0.5];
        for pad in [PadRule::Own, PadRule::Value(-0.75)] {
            let (_, p) = two_lanes(pad);
            let mut t = PerceptionTable::<3>::new(&p);
            t.load(&values);
            for zone in 0..2 {
                let mut want = [0.0; 3];
                p.read(&values, ZoneId(zone), &mut want).unwrap();
                assert_eq!(t.read(zone), want);
            }
        }
    }

    #[test]
    fn read_with_value_padding() {
        let (_, p) = two_lanes(PadRule::Value(-1.0));
        let mut out = [0.0; 3];
        p.read(&[0.3, -0.5], ZoneId(0), &mut out).unwrap();
        assert_eq!(out, [-1.0, 0.3, -0.5]);
        let got: Vec<_> = p.perceived(ZoneId(1)).collect();
        assert_eq!(got, vec![Some(ZoneId(0)), Some(ZoneId(1)), None]);
    }

    #[test]
    fn read_rejects_bad_slices() {
        let (_, p) = two_lanes(PadRule::Own);
        let mut out = [0.0; 2];
        assert!(matches!(
            p.read(&[0.0, 0.0], ZoneId(0), &mut out),
            Err(PheromoneError::LengthMismatch { .. })
        ));
        let mut out = [0.0; 3];
        assert!(matches!(
            p.read(&[0.0], ZoneId(0), &mut out),
            Err(PheromoneError::LengthMismatch { .. })
        ));
        assert!(matches!(
            p.read(&[0.0, 0.0], ZoneId(2), &mut out),
            Err(PheromoneError::UnknownZone { .. })
        ));
    }

    #[test]
    fn construction_errors() {
        let mut b = ZoneGraph::builder();
        b.add_zones(2);
        let g = b.build().unwrap();
        assert_eq!(
            Perception::from_fn(&g, 0, PadRule::Own, |z| [Some(z)]),
            Err(PheromoneError::ZeroWidth)
        );
        assert!(matches!(
            Perception::from_fn(&g, 1, PadRule::Own, |z| [Some(z), None]),
            Err(PheromoneError::RowTooLong {
                zone: 0,
                got: 2,
                width: 1
            })
        ));
        assert!(matches!(
            Perception::from_fn(&g, 1, PadRule::Own, |_| [Some(ZoneId(7))]),
            Err(PheromoneError::UnknownZone { zone: 7, .. })
        ));
        assert!(Perception::from_fn(&g, 1, PadRule::Value(1.5), |z| [Some(z)]).is_err());
        let err = Perception::from_fn(&g, MAX_WIDTH + 1, PadRule::Own, |z| [Some(z)]).unwrap_err();
        assert!(err.to_string().contains("perception width = 1025"), "{err}");
    }

    #[test]
    fn spec_rows_default_to_own_then_padding() {
        let mut b = ZoneGraph::builder();
        b.zone("a");
        b.zone("b");
        b.zone("c");
        let g = b.build().unwrap();
        let spec = PerceptionSpec {
            width: 3,
            pad: PadRule::Value(0.0),
            rows: vec![RowSpec {
                zone: ZoneRef::Label("a".into()),
                sees: vec![Some(ZoneRef::Label("a".into())), Some(ZoneRef::Id(2)), None],
            }],
        };
        let p = Perception::from_spec(&g, &spec).unwrap();
        let mut out = [9.0; 3];
        p.read(&[0.1, 0.2, 0.3], ZoneId(0), &mut out).unwrap();
        assert_eq!(out, [0.1, 0.3, 0.0]);
        p.read(&[0.1, 0.2, 0.3], ZoneId(1), &mut out).unwrap();
        assert_eq!(out, [0.2, 0.0, 0.0]);

        let dup = PerceptionSpec {
            rows: vec![spec.rows[0].clone(), spec.rows[0].clone()],
            ..spec.clone()
        };
        assert_eq!(
            Perception::from_spec(&g, &dup),
            Err(PheromoneError::DuplicateRow { zone: 0 })
        );
        let bad = PerceptionSpec {
            rows: vec![RowSpec {
                zone: ZoneRef::Label("zz".into()),
                sees: vec![],
            }],
            ..spec
        };
        assert!(matches!(
            Perception::from_spec(&g, &bad),
            Err(PheromoneError::UnknownLabel { .. })
        ));
    }
}
