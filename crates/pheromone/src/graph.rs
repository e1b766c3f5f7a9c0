//! The zone graph (§4.2.2, §4.2.6): zones with ids and optional labels, and the directed
//! diffusion edges `influencer -> affected`, stored CSR-style (the influencers of each
//! affected zone are contiguous). Built in code with [`ZoneGraphBuilder`] or from a
//! serde description, [`GraphSpec`].

use std::collections::HashMap;
use std::fmt;

use serde::Deserialize;

use crate::error::{PheromoneError, Result};

/// Index of a zone in a [`ZoneGraph`]: `0..n_zones`, in declaration order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[repr(transparent)]
pub struct ZoneId(pub u32);

impl ZoneId {
    /// The id as a `usize` index into per-zone arrays.
    #[inline]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl From<u32> for ZoneId {
    fn from(v: u32) -> Self {
        ZoneId(v)
    }
}

impl fmt::Display for ZoneId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Zones plus directed diffusion edges; immutable once built.
///
/// Invariants (checked by [`ZoneGraphBuilder::build`]): at least one zone, unique labels,
/// every edge end is a zone, no self-loops, no duplicate edges.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneGraph {
    labels: Vec<Option<String>>,
    /// CSR offsets: influencers of zone `a` are `sources[offsets[a]..offsets[a+1]]`.
    offsets: Vec<u32>,
    /// Influencer ids, grouped by affected zone, in declaration order within a group.
    sources: Vec<u32>,
}

impl ZoneGraph {
    /// Start declaring a graph in code.
    pub fn builder() -> ZoneGraphBuilder {
        ZoneGraphBuilder::default()
    }

    /// Build from a serde description (zones by count or labels, edges by id or label).
    pub fn from_spec(spec: &GraphSpec) -> Result<Self> {
        let mut b = ZoneGraph::builder();
        match &spec.zones {
            ZonesSpec::Count(n) => {
                // Reject before allocating: a config file may ask for any number.
                if *n > u32::MAX as usize {
                    return Err(PheromoneError::TooManyZones { count: *n });
                }
                b.add_zones(*n);
            }
            ZonesSpec::Labels(labels) => {
                for l in labels {
                    b.zone(l.clone());
                }
            }
        }
        // Resolve labels with a temporary index (duplicates are reported by build()).
        let mut by_label: HashMap<&str, u32> = HashMap::new();
        if let ZonesSpec::Labels(labels) = &spec.zones {
            for (i, l) in labels.iter().enumerate() {
                by_label.entry(l.as_str()).or_insert(i as u32);
            }
        }
        for (e, EdgeSpec(from, to)) in spec.edges.iter().enumerate() {
            let ctx = || format!("zone graph: edge #{e}");
            let f = from.resolve(&by_label, &ctx)?;
            let t = to.resolve(&by_label, &ctx)?;
            b.edge(f, t);
        }
        b.build()
    }

    /// Number of zones.
    #[inline]
    pub fn n_zones(&self) -> usize {
        self.labels.len()
    }

    /// Number of directed diffusion edges.
    #[inline]
    pub fn n_edges(&self) -> usize {
        self.sources.len()
    }

    /// All zone ids, in order.
    pub fn zones(&self) -> impl ExactSizeIterator<Item = ZoneId> + '_ {
        (0..self.labels.len() as u32).map(ZoneId)
    }

    /// The label of `zone`, if it has one (and exists).
    pub fn label(&self, zone: ZoneId) -> Option<&str> {
        self.labels.get(zone.index()).and_then(|l| l.as_deref())
    }

    /// The zone carrying `label`, if any.
    pub fn find(&self, label: &str) -> Option<ZoneId> {
        self.labels
            .iter()
            .position(|l| l.as_deref() == Some(label))
            .map(|i| ZoneId(i as u32))
    }

    /// Whether `zone` is a zone of this graph.
    #[inline]
    pub fn contains(&self, zone: ZoneId) -> bool {
        zone.index() < self.labels.len()
    }

    /// The influencers of `affected` (zones whose pheromone diffuses into it), in
    /// declaration order; empty for an unknown zone.
    pub fn influencers(&self, affected: ZoneId) -> &[u32] {
        let a = affected.index();
        if a >= self.labels.len() {
            return &[];
        }
        &self.sources[self.offsets[a] as usize..self.offsets[a + 1] as usize]
    }

    /// All edges as `(influencer, affected)`, grouped by affected zone.
    pub fn edges(&self) -> impl Iterator<Item = (ZoneId, ZoneId)> + '_ {
        (0..self.labels.len()).flat_map(move |a| {
            self.influencers(ZoneId(a as u32))
                .iter()
                .map(move |&s| (ZoneId(s), ZoneId(a as u32)))
        })
    }

    /// CSR arrays `(offsets, sources)` for hot loops.
    #[inline]
    pub(crate) fn csr(&self) -> (&[u32], &[u32]) {
        (&self.offsets, &self.sources)
    }

    /// Error unless `zone` exists; `context` says where it was referenced.
    pub(crate) fn check_zone(&self, zone: u64, context: impl FnOnce() -> String) -> Result<()> {
        if zone < self.labels.len() as u64 {
            Ok(())
        } else {
            Err(PheromoneError::UnknownZone {
                context: context(),
                zone,
                n_zones: self.labels.len(),
            })
        }
    }
}

impl TryFrom<GraphSpec> for ZoneGraph {
    type Error = PheromoneError;
    fn try_from(spec: GraphSpec) -> Result<Self> {
        ZoneGraph::from_spec(&spec)
    }
}

impl<'de> Deserialize<'de> for ZoneGraph {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let spec = GraphSpec::deserialize(d)?;
        ZoneGraph::from_spec(&spec).map_err(serde::de::Error::custom)
    }
}

/// Declares a [`ZoneGraph`] in code; all checks happen in [`build`](Self::build).
#[derive(Debug, Clone, Default)]
pub struct ZoneGraphBuilder {
    labels: Vec<Option<String>>,
    edges: Vec<(ZoneId, ZoneId)>,
}

impl ZoneGraphBuilder {
    /// Add one labelled zone; returns its id.
    pub fn zone(&mut self, label: impl Into<String>) -> ZoneId {
        self.labels.push(Some(label.into()));
        ZoneId(self.labels.len() as u32 - 1)
    }

    /// Add one unlabelled zone; returns its id.
    pub fn unlabelled_zone(&mut self) -> ZoneId {
        self.labels.push(None);
        ZoneId(self.labels.len() as u32 - 1)
    }

    /// Add `n` unlabelled zones; returns the id of the first.
    pub fn add_zones(&mut self, n: usize) -> ZoneId {
        let first = ZoneId(self.labels.len() as u32);
        self.labels.resize(self.labels.len() + n, None);
        first
    }

    /// Declare that `influencer`'s pheromone diffuses into `affected` (eq. 4.5).
    pub fn edge(
        &mut self,
        influencer: impl Into<ZoneId>,
        affected: impl Into<ZoneId>,
    ) -> &mut Self {
        self.edges.push((influencer.into(), affected.into()));
        self
    }

    /// Validate and freeze the graph.
    pub fn build(&self) -> Result<ZoneGraph> {
        let n = self.labels.len();
        if n == 0 {
            return Err(PheromoneError::NoZones);
        }
        if n > u32::MAX as usize {
            return Err(PheromoneError::TooManyZones { count: n });
        }
        let mut seen: HashMap<&str, u32> = HashMap::new();
        for (i, l) in self.labels.iter().enumerate() {
            let Some(l) = l else { continue };
            if let Some(&first) = seen.get(l.as_str()) {
                return Err(PheromoneError::DuplicateLabel {
                    label: l.clone(),
                    first,
                    second: i as u32,
                });
            }
            seen.insert(l.as_str(), i as u32);
        }
        let mut counts = vec![0u32; n + 1];
        for (e, &(from, to)) in self.edges.iter().enumerate() {
            for z in [from, to] {
                if z.index() >= n {
                    return Err(PheromoneError::UnknownZone {
                        context: format!("zone graph: edge #{e} ({from} -> {to})"),
                        zone: u64::from(z.0),
                        n_zones: n,
                    });
                }
            }
            if from == to {
                return Err(PheromoneError::SelfLoop { zone: from.0 });
            }
            counts[to.index() + 1] += 1;
        }
        // Prefix sum -> offsets.
        for a in 0..n {
            counts[a + 1] += counts[a];
        }
        let offsets = counts;
        let mut fill = offsets.clone();
        let mut sources = vec![0u32; self.edges.len()];
        for &(from, to) in &self.edges {
            let slot = &mut fill[to.index()];
            sources[*slot as usize] = from.0;
            *slot += 1;
        }
        for a in 0..n {
            let group = &sources[offsets[a] as usize..offsets[a + 1] as usize];
            for (i, s) in group.iter().enumerate() {
                if group[..i].contains(s) {
                    return Err(PheromoneError::DuplicateEdge {
                        influencer: *s,
                        affected: a as u32,
                    });
                }
            }
        }
        Ok(ZoneGraph {
            labels: self.labels.clone(),
            offsets,
            sources,
        })
    }
}

/// Serde description of a zone graph, e.g. in YAML:
///
/// ```yaml
/// zones: [in_n, out_s, in_e, out_w]   # or a count: `zones: 12`
/// edges: [[in_n, out_s], [in_e, out_w]]   # influencer -> affected; ids or labels
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// The zones: a count (unlabelled zones `0..n`) or a list of unique labels.
    pub zones: ZonesSpec,
    /// Directed diffusion edges `[influencer, affected]`.
    #[serde(default)]
    pub edges: Vec<EdgeSpec>,
}

/// How a [`GraphSpec`] declares its zones.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ZonesSpec {
    /// `n` unlabelled zones with ids `0..n`.
    Count(usize),
    /// One zone per label, ids in list order.
    Labels(Vec<String>),
}

/// One directed edge `[influencer, affected]` of a [`GraphSpec`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EdgeSpec(pub ZoneRef, pub ZoneRef);

/// A reference to a zone in a description: its id or its label.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum ZoneRef {
    /// Zone id.
    Id(u32),
    /// Zone label.
    Label(String),
}

impl ZoneRef {
    fn resolve(&self, by_label: &HashMap<&str, u32>, ctx: &dyn Fn() -> String) -> Result<ZoneId> {
        match self {
            ZoneRef::Id(i) => Ok(ZoneId(*i)),
            ZoneRef::Label(l) => by_label.get(l.as_str()).map(|&i| ZoneId(i)).ok_or_else(|| {
                PheromoneError::UnknownLabel {
                    context: ctx(),
                    label: l.clone(),
                }
            }),
        }
    }

    /// Resolve against a built graph.
    pub fn resolve_in(&self, graph: &ZoneGraph, context: &str) -> Result<ZoneId> {
        match self {
            ZoneRef::Id(i) => {
                graph.check_zone(u64::from(*i), || context.to_string())?;
                Ok(ZoneId(*i))
            }
            ZoneRef::Label(l) => graph.find(l).ok_or_else(|| PheromoneError::UnknownLabel {
                context: context.to_string(),
                label: l.clone(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csr_groups_influencers_by_affected_zone_in_declaration_order() {
        let mut b = ZoneGraph::builder();
        b.add_zones(4);
        b.edge(3, 0).edge(1, 2).edge(2, 0).edge(0, 1);
        let g = b.build().unwrap();
        assert_eq!(g.n_zones(), 4);
        assert_eq!(g.n_edges(), 4);
        assert_eq!(g.influencers(ZoneId(0)), &[3, 2]);
        assert_eq!(g.influencers(ZoneId(1)), &[0]);
        assert_eq!(g.influencers(ZoneId(2)), &[1]);
        assert_eq!(g.influencers(ZoneId(3)), &[] as &[u32]);
        assert_eq!(g.influencers(ZoneId(9)), &[] as &[u32]);
        let edges: Vec<_> = g.edges().map(|(a, b)| (a.0, b.0)).collect();
        assert_eq!(edges, vec![(3, 0), (2, 0), (0, 1), (1, 2)]);
    }

    #[test]
    fn labels_are_found_and_optional() {
        let mut b = ZoneGraph::builder();
        let a = b.zone("a");
        let u = b.unlabelled_zone();
        let g = b.build().unwrap();
        assert_eq!(g.label(a), Some("a"));
        assert_eq!(g.label(u), None);
        assert_eq!(g.find("a"), Some(a));
        assert_eq!(g.find("nope"), None);
    }

    #[test]
    fn build_rejects_bad_graphs() {
        assert_eq!(ZoneGraph::builder().build(), Err(PheromoneError::NoZones));

        let mut b = ZoneGraph::builder();
        b.add_zones(2);
        b.edge(0, 5);
        let err = b.build().unwrap_err();
        assert!(matches!(
            err,
            PheromoneError::UnknownZone {
                zone: 5,
                n_zones: 2,
                ..
            }
        ));
        assert!(err.to_string().contains("valid zone ids are 0..2"), "{err}");

        let mut b = ZoneGraph::builder();
        b.add_zones(2);
        b.edge(1, 1);
        assert_eq!(b.build(), Err(PheromoneError::SelfLoop { zone: 1 }));

        let mut b = ZoneGraph::builder();
        b.add_zones(2);
        b.edge(0, 1).edge(0, 1);
        assert_eq!(
            b.build(),
            Err(PheromoneError::DuplicateEdge {
                influencer: 0,
                affected: 1
            })
        );

        let mut b = ZoneGraph::builder();
        b.zone("x");
        b.zone("x");
        assert!(matches!(
            b.build(),
            Err(PheromoneError::DuplicateLabel {
                first: 0,
                second: 1,
                ..
            })
        ));
    }

    #[test]
    fn spec_with_labels_and_ids() {
        let spec = GraphSpec {
            zones: ZonesSpec::Labels(vec!["a".into(), "b".into(), "c".into()]),
            edges: vec![
                EdgeSpec(ZoneRef::Label("a".into()), ZoneRef::Id(1)),
                EdgeSpec(ZoneRef::Id(2), ZoneRef::Label("b".into())),
            ],
        };
        let g = ZoneGraph::from_spec(&spec).unwrap();
        assert_eq!(g.influencers(ZoneId(1)), &[0, 2]);

        let bad = GraphSpec {
            zones: ZonesSpec::Count(2),
            edges: vec![EdgeSpec(ZoneRef::Label("a".into()), ZoneRef::Id(1))],
        };
        assert!(matches!(
            ZoneGraph::from_spec(&bad),
            Err(PheromoneError::UnknownLabel { .. })
        ));
    }
}
