//! The road network: nodes, directed edges with lanes, junctions with connections
//! (movements from an incoming lane to an outgoing lane, each with its own internal lane)
//! and the conflicts between connections. Built from a serde description
//! ([`NetworkDesc`]) which is validated once; the builders in `builders.rs` produce such
//! descriptions.
//!
//! Right of way per link (`links.rs`): the conflicts between connections come from the
//! junction's geometry, or from SUMO's `<request>` rows where the description gives them
//! (`foes`, `response`, `state`), as do traffic lights (`signals.rs`).
//!
//! Conventions (as in SUMO): lane index 0 is the rightmost lane; positions are metres
//! from the start of a lane; a vehicle's position is that of its front bumper.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::PI;

use crate::error::TrafficError;
use crate::signals::{Detectors, LinkState, Program, ProgramKind};

mod desc;
mod links;

pub use desc::{ConnectionDesc, EdgeDesc, NetworkDesc, NodeDesc};

/// A node of the network (junction or dead end), index into [`Network::nodes`] order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct NodeId(pub u32);
/// A directed edge (road), index in description order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct EdgeId(pub u32);
/// A lane: road lanes first (edge by edge, rightmost first), then one internal lane per
/// connection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct LaneId(pub u32);
/// A junction: a node that has at least one connection. Wraps the node's index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct JunctionId(pub u32);
/// A connection (movement through a junction), index in description order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ConnectionId(pub u32);

/// Built-in right-of-way rule at unsignalized junctions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RightOfWay {
    /// The connection from the edge with the higher `priority` has right of way; equal
    /// priorities fall back to right-before-left.
    #[default]
    Priority,
    /// Yield to every conflicting connection that approaches from the right.
    RightBeforeLeft,
    /// As the network's links say: each connection's `state` and `response` (SUMO's
    /// `<request>` rows) and its traffic light; connections without them as `Priority`.
    Network,
}

/// Default length of the internal lane of a connection (m) when the description omits it.
pub const DEFAULT_CONNECTION_LENGTH: f64 = 8.0;

/// A node as built.
#[derive(Clone, Debug)]
pub struct Node {
    /// Name from the description.
    pub name: String,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Edges ending here, in edge order.
    pub incoming: Vec<EdgeId>,
    /// Edges starting here, in edge order.
    pub outgoing: Vec<EdgeId>,
    /// Connections through this node, in connection order.
    pub connections: Vec<ConnectionId>,
}

/// An edge as built.
#[derive(Clone, Debug)]
pub struct Edge {
    /// Name from the description.
    pub name: String,
    /// Start node.
    pub from: NodeId,
    /// End node.
    pub to: NodeId,
    /// Length (m).
    pub length: f64,
    /// Speed limit (m/s).
    pub speed: f64,
    /// Priority.
    pub priority: i32,
    /// Lanes of the source network left out at its right ([`EdgeDesc::source_lane_offset`]).
    pub source_lane_offset: u32,
    pub(crate) first_lane: u32,
    pub(crate) lane_count: u32,
}

/// A lane as built (road lane or internal lane of a connection).
#[derive(Clone, Debug)]
pub struct Lane {
    /// Owning edge, or `None` for the internal lane of a connection.
    pub edge: Option<EdgeId>,
    /// Index within the edge (0 = rightmost); 0 for internal lanes.
    pub index: u32,
    /// Length (m).
    pub length: f64,
    /// Speed limit (m/s).
    pub speed: f64,
    /// For internal lanes: the connection it belongs to.
    pub connection: Option<ConnectionId>,
    pub(crate) out: (u32, u32),
    pub(crate) inn: (u32, u32),
}

/// A connection as built.
#[derive(Clone, Debug)]
pub struct Connection {
    /// Junction it crosses.
    pub junction: JunctionId,
    /// Incoming road lane.
    pub from_lane: LaneId,
    /// Outgoing road lane.
    pub to_lane: LaneId,
    /// Internal lane vehicles drive on while crossing.
    pub via: LaneId,
    /// Length of the internal lane (m).
    pub length: f64,
    /// Its state when no traffic light controls it (under [`RightOfWay::Network`]).
    pub state: LinkState,
    /// `(program, link index)` of the traffic light that controls it, if any.
    pub signal: Option<(u32, u32)>,
    /// Its internal junction's waiting position (m from its start), if it has one.
    pub wait_pos: Option<f64>,
    /// The source network's id of its internal lane ([`ConnectionDesc::via`]).
    pub via_name: Option<String>,
    pub(crate) foes: (u32, u32),
    pub(crate) yields: [(u32, u32); 3],
}

/// A validated road network. Immutable once built; cheap to share by reference.
#[derive(Clone, Debug)]
pub struct Network {
    pub(crate) nodes: Vec<Node>,
    pub(crate) edges: Vec<Edge>,
    pub(crate) lanes: Vec<Lane>,
    pub(crate) connections: Vec<Connection>,
    pub(crate) lane_out: Vec<u32>,
    pub(crate) lane_in: Vec<u32>,
    pub(crate) foe_list: Vec<u32>,
    pub(crate) yield_list: Vec<u32>,
    pub(crate) routes: Vec<Vec<EdgeId>>,
    pub(crate) road_lanes: u32,
    pub(crate) programs: Vec<Program>,
    /// Index of the names (a lookup per route edge of a city's demand).
    pub(crate) names: Names,
}

/// Edge and node indices by name.
#[derive(Clone, Debug, Default)]
pub(crate) struct Names {
    edges: HashMap<String, u32>,
    nodes: HashMap<String, u32>,
}

fn check(
    field: impl FnOnce() -> String,
    v: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), TrafficError> {
    if ok && v.is_finite() {
        Ok(())
    } else {
        Err(TrafficError::InvalidValue {
            field: field(),
            value: v,
            expected,
        })
    }
}

pub(crate) fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a < 0.0 {
        a += 2.0 * PI;
    }
    a
}

impl Network {
    /// Builds and validates a network from its description.
    pub fn from_desc(desc: &NetworkDesc) -> Result<Network, TrafficError> {
        let mut node_ix: HashMap<&str, u32> = HashMap::new();
        let mut nodes = Vec::with_capacity(desc.nodes.len());
        for (i, n) in desc.nodes.iter().enumerate() {
            check(
                || format!("node '{}'.x", n.id),
                n.x,
                true,
                "a finite number",
            )?;
            check(
                || format!("node '{}'.y", n.id),
                n.y,
                true,
                "a finite number",
            )?;
            if node_ix.insert(n.id.as_str(), i as u32).is_some() {
                return Err(TrafficError::DuplicateId {
                    kind: "node",
                    id: n.id.clone(),
                });
            }
            nodes.push(Node {
                name: n.id.clone(),
                x: n.x,
                y: n.y,
                incoming: vec![],
                outgoing: vec![],
                connections: vec![],
            });
        }
        let mut edge_ix: HashMap<&str, u32> = HashMap::new();
        let mut edges = Vec::with_capacity(desc.edges.len());
        let mut lanes = Vec::new();
        for (i, e) in desc.edges.iter().enumerate() {
            if edge_ix.insert(e.id.as_str(), i as u32).is_some() {
                return Err(TrafficError::DuplicateId {
                    kind: "edge",
                    id: e.id.clone(),
                });
            }
            let from = *node_ix
                .get(e.from.as_str())
                .ok_or_else(|| TrafficError::UnknownNode {
                    context: format!("edge '{}'.from", e.id),
                    node: e.from.clone(),
                })?;
            let to = *node_ix
                .get(e.to.as_str())
                .ok_or_else(|| TrafficError::UnknownNode {
                    context: format!("edge '{}'.to", e.id),
                    node: e.to.clone(),
                })?;
            check(
                || format!("edge '{}'.length", e.id),
                e.length,
                e.length > 0.0,
                "> 0 m",
            )?;
            check(
                || format!("edge '{}'.speed", e.id),
                e.speed,
                e.speed > 0.0,
                "> 0 m/s",
            )?;
            if e.lanes == 0 || e.lanes > 64 {
                return Err(TrafficError::InvalidValue {
                    field: format!("edge '{}'.lanes", e.id),
                    value: e.lanes as f64,
                    expected: "between 1 and 64",
                });
            }
            edges.push(Edge {
                name: e.id.clone(),
                from: NodeId(from),
                to: NodeId(to),
                length: e.length,
                speed: e.speed,
                priority: e.priority,
                source_lane_offset: e.source_lane_offset,
                first_lane: lanes.len() as u32,
                lane_count: e.lanes,
            });
            for k in 0..e.lanes {
                lanes.push(Lane {
                    edge: Some(EdgeId(i as u32)),
                    index: k,
                    length: e.length,
                    speed: e.speed,
                    connection: None,
                    out: (0, 0),
                    inn: (0, 0),
                });
            }
            nodes[from as usize].outgoing.push(EdgeId(i as u32));
            nodes[to as usize].incoming.push(EdgeId(i as u32));
        }
        let road_lanes = lanes.len() as u32;
        let mut connections: Vec<Connection> = Vec::with_capacity(desc.connections.len());
        let mut seen = std::collections::BTreeSet::new();
        for (ci, c) in desc.connections.iter().enumerate() {
            let ctx = || format!("connection {ci}");
            let fe = *edge_ix
                .get(c.from.as_str())
                .ok_or_else(|| TrafficError::UnknownEdge {
                    context: format!("connection {ci}.from"),
                    edge: c.from.clone(),
                })?;
            let te = *edge_ix
                .get(c.to.as_str())
                .ok_or_else(|| TrafficError::UnknownEdge {
                    context: format!("connection {ci}.to"),
                    edge: c.to.clone(),
                })?;
            let (f, t) = (&edges[fe as usize], &edges[te as usize]);
            if c.from_lane >= f.lane_count {
                return Err(TrafficError::LaneOutOfRange {
                    context: format!("connection {ci}.from_lane"),
                    lane: c.from_lane,
                    lanes: f.lane_count,
                });
            }
            if c.to_lane >= t.lane_count {
                return Err(TrafficError::LaneOutOfRange {
                    context: format!("connection {ci}.to_lane"),
                    lane: c.to_lane,
                    lanes: t.lane_count,
                });
            }
            if f.to != t.from {
                return Err(TrafficError::DisjointConnection {
                    index: ci,
                    from: c.from.clone(),
                    to: c.to.clone(),
                });
            }
            let len = c.length.unwrap_or(DEFAULT_CONNECTION_LENGTH);
            check(|| format!("{}.length", ctx()), len, len >= 0.0, ">= 0 m")?;
            if let Some(s) = c.speed {
                check(|| format!("{}.speed", ctx()), s, s > 0.0, "> 0 m/s")?;
            }
            if let Some(w) = c.wait_pos {
                let ok = (0.0..=len).contains(&w);
                check(|| format!("{}.wait_pos", ctx()), w, ok, "in [0, length] m")?;
            }
            let from_lane = f.first_lane + c.from_lane;
            let to_lane = t.first_lane + c.to_lane;
            if !seen.insert((from_lane, to_lane)) {
                return Err(TrafficError::DuplicateId {
                    kind: "connection",
                    id: format!("{}_{} -> {}_{}", c.from, c.from_lane, c.to, c.to_lane),
                });
            }
            let via = lanes.len() as u32;
            lanes.push(Lane {
                edge: None,
                index: 0,
                length: len,
                speed: c.speed.unwrap_or(f.speed.min(t.speed)),
                connection: Some(ConnectionId(ci as u32)),
                out: (0, 0),
                inn: (0, 0),
            });
            let j = f.to;
            nodes[j.0 as usize]
                .connections
                .push(ConnectionId(ci as u32));
            connections.push(Connection {
                junction: JunctionId(j.0),
                from_lane: LaneId(from_lane),
                to_lane: LaneId(to_lane),
                via: LaneId(via),
                length: len,
                state: LinkState::Major,
                signal: None,
                wait_pos: c.wait_pos,
                via_name: c.via.clone(),
                foes: (0, 0),
                yields: [(0, 0); 3],
            });
        }
        if lanes.len() > (u32::MAX / 2) as usize {
            return Err(TrafficError::TooMany {
                what: "lanes",
                count: lanes.len(),
                max: (u32::MAX / 2) as usize,
            });
        }
        // Lane adjacency (outgoing / incoming connections of road lanes), sorted by connection id.
        let mut outs: Vec<Vec<u32>> = vec![vec![]; road_lanes as usize];
        let mut ins: Vec<Vec<u32>> = vec![vec![]; road_lanes as usize];
        for (ci, c) in connections.iter().enumerate() {
            outs[c.from_lane.0 as usize].push(ci as u32);
            ins[c.to_lane.0 as usize].push(ci as u32);
        }
        let mut lane_out = Vec::with_capacity(connections.len());
        let mut lane_in = Vec::with_capacity(connections.len());
        for (lane, (o, i)) in lanes.iter_mut().zip(outs.iter().zip(&ins)) {
            lane.out = (lane_out.len() as u32, o.len() as u32);
            lane_out.extend_from_slice(o);
            lane.inn = (lane_in.len() as u32, i.len() as u32);
            lane_in.extend_from_slice(i);
        }
        let mut net = Network {
            nodes,
            edges,
            lanes,
            connections,
            lane_out,
            lane_in,
            foe_list: vec![],
            yield_list: vec![],
            routes: vec![],
            road_lanes,
            programs: vec![],
            names: Names {
                edges: edge_ix.iter().map(|(k, &v)| (k.to_string(), v)).collect(),
                nodes: node_ix.iter().map(|(k, &v)| (k.to_string(), v)).collect(),
            },
        };
        let explicit = links::Explicit::read(desc, &net)?;
        net.compute_conflicts(&explicit);
        net.programs = links::programs(desc, &mut net.connections)?;
        // Detectors where SUMO places them, once the links are bound.
        for p in 0..net.programs.len() {
            let prog = &net.programs[p];
            let d = match prog.kind {
                ProgramKind::Static => Detectors::None,
                ProgramKind::Actuated => {
                    Detectors::Loops(crate::signals::actuated::place(&net, prog)?)
                }
                ProgramKind::DelayBased => {
                    Detectors::Areas(crate::signals::delay_based::place(&net, prog)?)
                }
            };
            net.programs[p].detectors = d;
        }
        Ok(net)
    }

    /// All nodes.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// All edges.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }
    /// All lanes (road lanes first, then internal lanes).
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }
    /// All connections.
    pub fn connections(&self) -> &[Connection] {
        &self.connections
    }
    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }
    /// Number of lanes, internal lanes included.
    pub fn lane_count_total(&self) -> usize {
        self.lanes.len()
    }
    /// Edge data; panics on an id not from this network.
    pub fn edge(&self, e: EdgeId) -> &Edge {
        &self.edges[e.0 as usize]
    }
    /// Lane data; panics on an id not from this network.
    pub fn lane(&self, l: LaneId) -> &Lane {
        &self.lanes[l.0 as usize]
    }
    /// Connection data; panics on an id not from this network.
    pub fn connection(&self, c: ConnectionId) -> &Connection {
        &self.connections[c.0 as usize]
    }
    /// Edge id by name.
    pub fn edge_by_name(&self, name: &str) -> Option<EdgeId> {
        self.names.edges.get(name).map(|&i| EdgeId(i))
    }
    /// Node id by name.
    pub fn node_by_name(&self, name: &str) -> Option<NodeId> {
        self.names.nodes.get(name).map(|&i| NodeId(i))
    }
    /// Length of an edge (m).
    pub fn edge_length(&self, e: EdgeId) -> f64 {
        self.edges[e.0 as usize].length
    }
    /// Number of lanes of an edge.
    pub fn lane_count(&self, e: EdgeId) -> u32 {
        self.edges[e.0 as usize].lane_count
    }
    /// The lane `index` of edge `e` (0 = rightmost), if it exists.
    pub fn lane_id(&self, e: EdgeId, index: u32) -> Option<LaneId> {
        let ed = self.edges.get(e.0 as usize)?;
        (index < ed.lane_count).then(|| LaneId(ed.first_lane + index))
    }
    /// Whether a lane is the internal lane of a connection.
    pub fn is_internal(&self, l: LaneId) -> bool {
        l.0 >= self.road_lanes
    }
    /// All junctions (nodes with at least one connection), in node order.
    pub fn junctions(&self) -> impl Iterator<Item = JunctionId> + '_ {
        self.nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| !n.connections.is_empty())
            .map(|(i, _)| JunctionId(i as u32))
    }
    /// The junction at the end of an edge, if its end node has connections.
    pub fn junction_at_end(&self, e: EdgeId) -> Option<JunctionId> {
        let n = self.edges[e.0 as usize].to;
        (!self.nodes[n.0 as usize].connections.is_empty()).then_some(JunctionId(n.0))
    }
    /// Edges entering a junction (its incoming legs), in edge order.
    pub fn incoming_legs(&self, j: JunctionId) -> &[EdgeId] {
        &self.nodes[j.0 as usize].incoming
    }
    /// Edges leaving a junction (its outgoing legs), in edge order.
    pub fn outgoing_legs(&self, j: JunctionId) -> &[EdgeId] {
        &self.nodes[j.0 as usize].outgoing
    }
    /// Connections through a junction.
    pub fn junction_connections(&self, j: JunctionId) -> &[ConnectionId] {
        &self.nodes[j.0 as usize].connections
    }
    /// The traffic-light programs.
    pub fn traffic_lights(&self) -> &[Program] {
        &self.programs
    }
    /// Connections that conflict with `c` (crossing or merging movements).
    pub fn foes(&self, c: ConnectionId) -> impl Iterator<Item = ConnectionId> + '_ {
        let (s, n) = self.connections[c.0 as usize].foes;
        self.foe_list[s as usize..(s + n) as usize]
            .iter()
            .map(|&x| ConnectionId(x))
    }
    /// Connections that `c` must yield to under the given built-in rule.
    pub fn yields_to(
        &self,
        c: ConnectionId,
        rule: RightOfWay,
    ) -> impl Iterator<Item = ConnectionId> + '_ {
        let (s, n) = self.connections[c.0 as usize].yields[rule as usize];
        self.yield_list[s as usize..(s + n) as usize]
            .iter()
            .map(|&x| ConnectionId(x))
    }
    /// Outgoing connections of a road lane.
    pub fn lane_connections(&self, l: LaneId) -> impl Iterator<Item = ConnectionId> + '_ {
        let (s, n) = self.lanes[l.0 as usize].out;
        self.lane_out[s as usize..(s + n) as usize]
            .iter()
            .map(|&x| ConnectionId(x))
    }
    /// Whether some connection joins edge `a` to edge `b`.
    pub fn connected(&self, a: EdgeId, b: EdgeId) -> bool {
        let e = &self.edges[a.0 as usize];
        (0..e.lane_count).any(|k| self.find_conn(e.first_lane + k, b.0).is_some())
    }
    /// The connection from road lane `lane` into edge `to` (lowest target lane), if any.
    pub(crate) fn find_conn(&self, lane: u32, to: u32) -> Option<u32> {
        let (s, n) = self.lanes[lane as usize].out;
        self.lane_out[s as usize..(s + n) as usize]
            .iter()
            .copied()
            .find(|&c| {
                self.lanes[self.connections[c as usize].to_lane.0 as usize].edge == Some(EdgeId(to))
            })
    }
    /// Canonical routes of a built-in network (one per flow), empty for described networks.
    pub fn builtin_routes(&self) -> &[Vec<EdgeId>] {
        &self.routes
    }
    /// Validates a route (non-empty, known edges, consecutive edges connected).
    pub fn validate_route(&self, route: &[EdgeId], index: usize) -> Result<(), TrafficError> {
        if route.is_empty() {
            return Err(TrafficError::EmptyRoute { route: index });
        }
        for e in route {
            if e.0 as usize >= self.edges.len() {
                return Err(TrafficError::UnknownEdge {
                    context: format!("route {index}"),
                    edge: e.0.to_string(),
                });
            }
        }
        for w in route.windows(2) {
            if !self.connected(w[0], w[1]) {
                return Err(TrafficError::UnconnectedRoute {
                    route: index,
                    from: self.edges[w[0].0 as usize].name.clone(),
                    to: self.edges[w[1].0 as usize].name.clone(),
                });
            }
        }
        Ok(())
    }
}
