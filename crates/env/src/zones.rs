//! From road to field: the zones of each scenario (§4.2.2), what an agent in a zone
//! perceives (§4.2.3) and which zones diffuse into which (§4.2.6, §4.2.8).
//!
//! - Highway: each lane cut into `zones_per_lane` equal segments; zone id
//!   `lane · zones_per_lane + segment` (lane 0 = rightmost, SUMO's convention; segment 0
//!   at the road start), label `l{lane}_s{segment}`. The segment ahead influences the
//!   segment behind it in the same lane ("the zones in front will affect the zones in the
//!   back", §4.2.6). Perception `[left, own, right]`: the same segment on the lanes
//!   `lane + 1` (left) and `lane − 1` (right); missing lanes are padded by the
//!   configured [`PadRule`].
//! - Junctions: each leg (edge) is one zone, zone id = edge id, label = edge name.
//!   Perception of an agent on a leg that ends at a junction: `[own leg, the other
//!   incoming leg, the outgoing leg its movement leads to, the other outgoing leg]`
//!   (§4.2.3, Table 6.8's 1×4); on a leg that ends at no junction (an exit leg) it
//!   perceives only its own leg, the other three entries padded (§4.2.3: "an agent on
//!   the outgoing leg does not perceive any pheromones other than its own").
//!   Diffusion, single intersection: each incoming leg into the outgoing leg it connects
//!   to (§4.2.8: "from zone 1 to zone 2 and from zone 3 to zone 4"). Diffusion, grid:
//!   every other leg of a junction (the conflicting incoming leg and both outgoing legs)
//!   into each incoming leg of that junction (§4.2.8, §6.4.3: "values from zones
//!   representing every other leg of the local intersection are diffused into the zones
//!   for incoming legs"; 8 of the 12 legs of the 2×2 grid are affected). Several
//!   influencers combine by the field's [`MultiInfluencer`](pherl_pheromone::MultiInfluencer)
//!   rule (default: their mean).

use pherl_pheromone::{PadRule, Perception, ZoneGraph, ZoneId};
use pherl_traffic::{EdgeId, JunctionId, Network};

use crate::error::EnvError;

/// What a zone covers on the road.
#[derive(Debug, Clone, PartialEq)]
pub enum ZoneKind {
    /// A segment of a highway lane.
    LaneSegment {
        /// Lane index (0 = rightmost).
        lane: u32,
        /// Segment index (0 = at the road start).
        segment: u32,
        /// Start of the segment (m from the road start).
        start: f64,
        /// End of the segment (m).
        end: f64,
    },
    /// One leg (edge) of a junction network.
    Leg {
        /// The edge.
        edge: EdgeId,
        /// The junction the leg enters, if any (`None` for an exit leg).
        enters: Option<JunctionId>,
        /// The junction the leg leaves, if any (`None` for an entry leg).
        leaves: Option<JunctionId>,
    },
}

/// One zone: id, label and geometry (for plots and the metrics of §6.3).
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneInfo {
    /// Zone id (index into the field's values).
    pub id: ZoneId,
    /// Label (`l{lane}_s{segment}` or the edge name).
    pub label: String,
    /// What it covers.
    pub kind: ZoneKind,
}

/// The highway's zones: `lanes × zones_per_lane` equal segments.
#[derive(Debug, Clone)]
pub struct HighwayZones {
    lanes: u32,
    per_lane: u32,
    inv_seg: f64,
    info: Vec<ZoneInfo>,
}

impl HighwayZones {
    /// Zones of a road of `length` m with `lanes` lanes cut into `per_lane` segments.
    pub fn new(lanes: u32, per_lane: u32, length: f64) -> Self {
        let seg = length / f64::from(per_lane);
        let mut info = Vec::with_capacity((lanes * per_lane) as usize);
        for lane in 0..lanes {
            for s in 0..per_lane {
                info.push(ZoneInfo {
                    id: ZoneId(lane * per_lane + s),
                    label: format!("l{lane}_s{s}"),
                    kind: ZoneKind::LaneSegment {
                        lane,
                        segment: s,
                        start: f64::from(s) * seg,
                        end: f64::from(s + 1) * seg,
                    },
                });
            }
        }
        HighwayZones {
            lanes,
            per_lane,
            inv_seg: 1.0 / seg,
            info,
        }
    }

    /// Number of zones.
    pub fn len(&self) -> usize {
        self.info.len()
    }

    /// Always false (at least one lane and one segment).
    pub fn is_empty(&self) -> bool {
        self.info.is_empty()
    }

    /// The zones.
    pub fn info(&self) -> &[ZoneInfo] {
        &self.info
    }

    /// Zone of a vehicle whose front is at `pos` m on lane `lane`; positions beyond the
    /// road (or before it) fall in the last (first) segment.
    #[inline]
    pub fn zone_of(&self, lane: u32, pos: f64) -> u32 {
        let s = (pos * self.inv_seg).max(0.0) as u32;
        lane * self.per_lane + s.min(self.per_lane - 1)
    }

    /// The diffusion graph: segment `s + 1` → segment `s` in every lane.
    pub fn graph(&self) -> Result<ZoneGraph, EnvError> {
        let mut b = ZoneGraph::builder();
        for z in &self.info {
            b.zone(z.label.clone());
        }
        for lane in 0..self.lanes {
            for s in 0..self.per_lane - 1 {
                let base = lane * self.per_lane;
                b.edge(ZoneId(base + s + 1), ZoneId(base + s));
            }
        }
        Ok(b.build()?)
    }

    /// Perception `[left, own, right]` of every zone, padded by `pad` at the edge lanes.
    pub fn perception(&self, graph: &ZoneGraph, pad: PadRule) -> Result<Perception, EnvError> {
        let (lanes, per) = (self.lanes, self.per_lane);
        Ok(Perception::from_fn(graph, 3, pad, |z| {
            let (lane, seg) = (z.0 / per, z.0 % per);
            let at = |l: u32| (l < lanes).then_some(ZoneId(l * per + seg));
            [at(lane + 1), Some(z), lane.checked_sub(1).and_then(at)]
        })?)
    }
}

/// How pheromones diffuse between the legs of a junction network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegDiffusion {
    /// Incoming leg → the outgoing leg it connects to (single intersection, §4.2.8).
    IncomingToOutgoing,
    /// Every other leg of a junction → each of its incoming legs (grid, §4.2.8).
    OthersToIncoming,
}

/// The legs of a junction network as zones, and what an agent on each leg perceives.
#[derive(Debug, Clone)]
pub struct LegZones {
    info: Vec<ZoneInfo>,
    /// Per zone: the perceived legs `[own, other in, own out, other out]` (`None` = pad).
    rows: Vec<[Option<u32>; 4]>,
}

impl LegZones {
    /// One zone per edge of `net`.
    pub fn new(net: &Network) -> Self {
        let n = net.edge_count();
        let is_junction = |node: u32| !net.nodes()[node as usize].connections.is_empty();
        let mut info = Vec::with_capacity(n);
        let mut rows = Vec::with_capacity(n);
        for (i, e) in net.edges().iter().enumerate() {
            let enters = is_junction(e.to.0).then_some(JunctionId(e.to.0));
            let leaves = is_junction(e.from.0).then_some(JunctionId(e.from.0));
            info.push(ZoneInfo {
                id: ZoneId(i as u32),
                label: e.name.clone(),
                kind: ZoneKind::Leg {
                    edge: EdgeId(i as u32),
                    enters,
                    leaves,
                },
            });
            let mut row = [Some(i as u32), None, None, None];
            if let Some(j) = enters {
                let others_in = net
                    .incoming_legs(j)
                    .iter()
                    .filter(|x| x.0 as usize != i)
                    .map(|x| x.0);
                let outs = net.outgoing_legs(j);
                let own_out = outs
                    .iter()
                    .find(|o| net.connected(EdgeId(i as u32), **o))
                    .map(|o| o.0);
                let other_out = outs.iter().map(|o| o.0).filter(|&o| Some(o) != own_out);
                let mut k = 1;
                for x in others_in
                    .take(1)
                    .map(Some)
                    .chain([own_out])
                    .chain(other_out.take(1).map(Some))
                {
                    if k < 4 {
                        row[k] = x;
                        k += 1;
                    }
                }
            }
            rows.push(row);
        }
        LegZones { info, rows }
    }

    /// Number of zones (= edges).
    pub fn len(&self) -> usize {
        self.info.len()
    }

    /// Always false for a network with edges.
    pub fn is_empty(&self) -> bool {
        self.info.is_empty()
    }

    /// The zones.
    pub fn info(&self) -> &[ZoneInfo] {
        &self.info
    }

    /// Whether the leg `zone` enters a junction.
    pub fn enters_junction(&self, zone: u32) -> bool {
        matches!(
            self.info[zone as usize].kind,
            ZoneKind::Leg {
                enters: Some(_),
                ..
            }
        )
    }

    /// The perceived legs of `zone`: `[own, other in, own out, other out]`.
    pub fn row(&self, zone: u32) -> [Option<u32>; 4] {
        self.rows[zone as usize]
    }

    /// The diffusion graph over the legs of `net`.
    pub fn graph(&self, net: &Network, mode: LegDiffusion) -> Result<ZoneGraph, EnvError> {
        let mut b = ZoneGraph::builder();
        for z in &self.info {
            b.zone(z.label.clone());
        }
        for j in net.junctions() {
            let ins = net.incoming_legs(j);
            let outs = net.outgoing_legs(j);
            match mode {
                LegDiffusion::IncomingToOutgoing => {
                    for &i in ins {
                        for &o in outs {
                            if net.connected(i, o) {
                                b.edge(ZoneId(i.0), ZoneId(o.0));
                            }
                        }
                    }
                }
                LegDiffusion::OthersToIncoming => {
                    for &i in ins {
                        for &l in ins.iter().chain(outs) {
                            if l != i {
                                b.edge(ZoneId(l.0), ZoneId(i.0));
                            }
                        }
                    }
                }
            }
        }
        Ok(b.build()?)
    }

    /// The perception table (width 4) over `graph`, padded by `pad`.
    pub fn perception(&self, graph: &ZoneGraph, pad: PadRule) -> Result<Perception, EnvError> {
        Ok(Perception::from_fn(graph, 4, pad, |z| {
            self.rows[z.index()].map(|x| x.map(ZoneId))
        })?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn highway_zone_ids_and_edges() {
        let z = HighwayZones::new(3, 4, 1000.0);
        assert_eq!(z.len(), 12);
        assert_eq!(z.zone_of(0, 0.0), 0);
        assert_eq!(z.zone_of(0, 249.9), 0);
        assert_eq!(z.zone_of(0, 250.0), 1);
        assert_eq!(z.zone_of(2, 999.0), 11);
        assert_eq!(z.zone_of(1, 1004.0), 7); // past the end: last segment
        let g = z.graph().unwrap();
        assert_eq!(g.n_edges(), 3 * 3);
        // l1_s2 (zone 6) is influenced by l1_s3 (zone 7) only.
        assert_eq!(g.influencers(ZoneId(6)), &[7]);
        assert!(g.influencers(ZoneId(7)).is_empty());
        let p = z.perception(&g, PadRule::Value(-1.0)).unwrap();
        let values: Vec<f32> = (0..12).map(|i| i as f32 / 100.0).collect();
        let mut seen = [0.0; 3];
        p.read(&values, ZoneId(5), &mut seen).unwrap(); // lane 1, seg 1
        assert_eq!(seen, [0.09, 0.05, 0.01]);
        p.read(&values, ZoneId(1), &mut seen).unwrap(); // lane 0 (rightmost), seg 1
        assert_eq!(seen, [0.05, 0.01, -1.0]);
        p.read(&values, ZoneId(10), &mut seen).unwrap(); // lane 2 (leftmost)
        assert_eq!(seen, [-1.0, 0.10, 0.06]);
    }

    #[test]
    fn intersection_legs_perception_and_diffusion() {
        let net = Network::intersection(100.0, 20.0).unwrap();
        let z = LegZones::new(&net);
        let id = |n: &str| net.edge_by_name(n).unwrap().0;
        let (wi, eo, si, no) = (
            id("west_in"),
            id("east_out"),
            id("south_in"),
            id("north_out"),
        );
        assert_eq!(z.row(wi), [Some(wi), Some(si), Some(eo), Some(no)]);
        assert_eq!(z.row(si), [Some(si), Some(wi), Some(no), Some(eo)]);
        assert_eq!(z.row(eo), [Some(eo), None, None, None]);
        let g = z.graph(&net, LegDiffusion::IncomingToOutgoing).unwrap();
        assert_eq!(g.n_edges(), 2);
        assert_eq!(g.influencers(ZoneId(eo)), &[wi]);
        assert_eq!(g.influencers(ZoneId(no)), &[si]);
        assert!(g.influencers(ZoneId(wi)).is_empty());
    }

    #[test]
    fn grid_diffuses_every_other_leg_into_the_eight_incoming_legs() {
        let net = Network::grid(2, 2, 100.0, 20.0).unwrap();
        let z = LegZones::new(&net);
        assert_eq!(z.len(), 12);
        let g = z.graph(&net, LegDiffusion::OthersToIncoming).unwrap();
        let affected = (0..12)
            .filter(|&i| !g.influencers(ZoneId(i)).is_empty())
            .count();
        assert_eq!(affected, 8);
        assert_eq!(g.n_edges(), 4 * 2 * 3);
        // Row 0 is eastbound: r0_0 enters J0_0, r0_1 leaves J0_0 and enters J0_1.
        let id = |n: &str| net.edge_by_name(n).unwrap().0;
        let (r00, r01, c00, c01) = (id("r0_0"), id("r0_1"), id("c0_0"), id("c0_1"));
        let mut inf = g.influencers(ZoneId(r00)).to_vec();
        inf.sort();
        let mut want = vec![c00, r01, c01];
        want.sort();
        assert_eq!(inf, want);
        // A middle leg perceives the legs of the junction it enters.
        let row = z.row(r01);
        assert_eq!(row[0], Some(r01));
        assert_eq!(row[2], Some(id("r0_2")));
        let exit = id("r0_2");
        assert_eq!(z.row(exit), [Some(exit), None, None, None]);
        assert!(!z.enters_junction(exit) && z.enters_junction(r01));
    }
}
