//! Right of way per link: which connections of a junction conflict (`foes`) and which
//! each must yield to (`yields`, one list per [`RightOfWay`] rule), from the junction's
//! geometry or from SUMO's `<request>` rows where the description gives them; and the
//! traffic-light programs bound to their links.

use std::f64::consts::PI;

use super::{LaneId, Network, NetworkDesc, NodeId, RightOfWay, wrap};
use crate::error::TrafficError;
use crate::signals::{LinkState, Program};

/// The description's explicit per-link data (its connections' `foes`, `response` and
/// `state`), validated.
pub(super) struct Explicit<'d> {
    /// Per node: its conflicts come from the rows (some connection of it has `foes`).
    node_rows: Vec<bool>,
    desc: &'d NetworkDesc,
}

impl<'d> Explicit<'d> {
    /// Reads and checks the rows of `desc` against the connections `net` built from it.
    pub(super) fn read(desc: &'d NetworkDesc, net: &Network) -> Result<Explicit<'d>, TrafficError> {
        let n = net.connections.len();
        let mut node_rows = vec![false; net.nodes.len()];
        let check = |ci: usize, what: &str, list: &[u32]| -> Result<(), TrafficError> {
            let j = net.connections[ci].junction;
            for &f in list {
                let bad = if f as usize >= n {
                    Some(format!("{f} is not a connection index (there are {n})"))
                } else if f as usize == ci {
                    Some(format!("{f} is the connection itself"))
                } else if net.connections[f as usize].junction != j {
                    Some(format!(
                        "connection {f} crosses junction '{}', not '{}'",
                        net.nodes[net.connections[f as usize].junction.0 as usize].name,
                        net.nodes[j.0 as usize].name
                    ))
                } else {
                    None
                };
                if let Some(message) = bad {
                    return Err(TrafficError::InvalidSignal {
                        field: format!("connection {ci}.{what}"),
                        message,
                    });
                }
            }
            Ok(())
        };
        for (ci, c) in desc.connections.iter().enumerate() {
            if let Some(f) = &c.foes {
                check(ci, "foes", f)?;
                node_rows[net.connections[ci].junction.0 as usize] = true;
            }
            if let Some(r) = &c.response {
                check(ci, "response", r)?;
            }
        }
        Ok(Explicit { node_rows, desc })
    }
}

/// Binds each program of `desc` to the connections its links control.
pub(super) fn programs(
    desc: &NetworkDesc,
    conns: &mut [super::Connection],
) -> Result<Vec<Program>, TrafficError> {
    let mut progs = Vec::with_capacity(desc.traffic_lights.len());
    let mut by_name = std::collections::HashMap::new();
    for d in &desc.traffic_lights {
        if by_name.insert(d.id.as_str(), progs.len() as u32).is_some() {
            return Err(TrafficError::DuplicateId {
                kind: "traffic light",
                id: d.id.clone(),
            });
        }
        progs.push(Program::from_desc(d)?);
    }
    for (ci, c) in desc.connections.iter().enumerate() {
        let Some(s) = &c.signal else { continue };
        let Some(&p) = by_name.get(s.tl.as_str()) else {
            return Err(TrafficError::InvalidSignal {
                field: format!("connection {ci}.signal.tl"),
                message: format!("no traffic light '{}'", s.tl),
            });
        };
        let prog = &mut progs[p as usize];
        if s.index as usize >= prog.width() {
            return Err(TrafficError::InvalidSignal {
                field: format!("connection {ci}.signal.index"),
                message: format!(
                    "{}: traffic light '{}' controls link indices 0..{}",
                    s.index,
                    s.tl,
                    prog.width()
                ),
            });
        }
        conns[ci].signal = Some((p, s.index));
        prog.links.push((s.index, ci as u32));
    }
    for p in &mut progs {
        p.links.sort_unstable();
    }
    Ok(progs)
}

impl Network {
    /// Angle (rad, [0, 2π)) at which a lane of `edge` meets its junction node, offset
    /// slightly by side of the road (right-hand traffic) and lane index.
    fn leg_angle(&self, node: NodeId, lane: LaneId, incoming: bool) -> f64 {
        let l = &self.lanes[lane.0 as usize];
        let e = &self.edges[l.edge.expect("road lane").0 as usize];
        let other = if incoming { e.from } else { e.to };
        let (n, o) = (&self.nodes[node.0 as usize], &self.nodes[other.0 as usize]);
        let base = (o.y - n.y).atan2(o.x - n.x);
        // Incoming lanes lie counter-clockwise of the leg's axis, outgoing lanes clockwise
        // (right-hand traffic); the rightmost lane is farthest from the axis.
        let off = 0.05 * (1.0 + (e.lane_count - 1 - l.index) as f64 / e.lane_count as f64);
        wrap(if incoming { base + off } else { base - off })
    }

    /// Fills each connection's foes and its yield lists (the geometric rules
    /// `Priority` and `RightBeforeLeft` over its foes; `Network`: the explicit
    /// `response`, else as `Priority`) and its static link state.
    pub(super) fn compute_conflicts(&mut self, ex: &Explicit) {
        let n = self.connections.len();
        let mut foes: Vec<Vec<u32>> = vec![vec![]; n];
        let mut yields: [Vec<Vec<u32>>; 2] = [vec![vec![]; n], vec![vec![]; n]];
        for node in 0..self.nodes.len() {
            let conns = self.nodes[node].connections.clone();
            let ang: Vec<(f64, f64)> = conns
                .iter()
                .map(|c| {
                    let c = &self.connections[c.0 as usize];
                    (
                        self.leg_angle(NodeId(node as u32), c.from_lane, true),
                        self.leg_angle(NodeId(node as u32), c.to_lane, false),
                    )
                })
                .collect();
            for i in 0..conns.len() {
                for k in 0..conns.len() {
                    if i == k {
                        continue;
                    }
                    let (ci, ck) = (
                        &self.connections[conns[i].0 as usize],
                        &self.connections[conns[k].0 as usize],
                    );
                    let foe = if ex.node_rows[node] {
                        ex.desc.connections[conns[i].0 as usize]
                            .foes
                            .as_ref()
                            .is_some_and(|f| f.contains(&conns[k].0))
                    } else {
                        if ci.from_lane == ck.from_lane {
                            continue; // same lane: vehicles follow each other
                        }
                        let merge = ci.to_lane == ck.to_lane;
                        let inside = |a0: f64, a1: f64, x: f64| {
                            let span = wrap(a1 - a0);
                            let d = wrap(x - a0);
                            d > 1e-9 && d < span - 1e-9
                        };
                        let (a0, a1) = ang[i];
                        let (b0, b1) = ang[k];
                        let cross = inside(a0, a1, b0) != inside(a0, a1, b1);
                        merge || cross
                    };
                    if !foe {
                        continue;
                    }
                    let (a0, _) = ang[i];
                    let (b0, _) = ang[k];
                    foes[conns[i].0 as usize].push(conns[k].0);
                    // Does connection i yield to k?
                    let d = wrap(b0 - a0); // ccw angle from i's approach to k's approach
                    let tie = d < 0.3 || (d - PI).abs() < 0.3 || d > 2.0 * PI - 0.3;
                    let rbl = if tie { conns[k].0 < conns[i].0 } else { d < PI };
                    if rbl {
                        yields[1][conns[i].0 as usize].push(conns[k].0);
                    }
                    let pi = self.edges
                        [self.lanes[ci.from_lane.0 as usize].edge.unwrap().0 as usize]
                        .priority;
                    let pk = self.edges
                        [self.lanes[ck.from_lane.0 as usize].edge.unwrap().0 as usize]
                        .priority;
                    if pk > pi || (pk == pi && rbl) {
                        yields[0][conns[i].0 as usize].push(conns[k].0);
                    }
                }
            }
        }
        for (c, f) in foes.iter().enumerate() {
            let s = self.foe_list.len() as u32;
            self.foe_list.extend_from_slice(f);
            self.connections[c].foes = (s, f.len() as u32);
            let row = &ex.desc.connections[c];
            let network = row.response.as_deref().unwrap_or(&yields[0][c]);
            for (r, y) in [&yields[0][c][..], &yields[1][c][..], network]
                .into_iter()
                .enumerate()
            {
                let s = self.yield_list.len() as u32;
                self.yield_list.extend_from_slice(y);
                self.connections[c].yields[r] = (s, y.len() as u32);
            }
            self.connections[c].state = row.state.unwrap_or(if network.is_empty() {
                LinkState::Major
            } else {
                LinkState::Minor
            });
        }
    }

    /// The rule's yield list of connection `c`, as indices.
    #[inline]
    pub(crate) fn yield_slice(&self, c: usize, rule: RightOfWay) -> &[u32] {
        let (s, n) = self.connections[c].yields[rule as usize];
        &self.yield_list[s as usize..(s + n) as usize]
    }
}
