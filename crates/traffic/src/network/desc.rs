//! The serde description of a network ([`NetworkDesc`]: nodes, edges, connections and
//! traffic-light programs), the form YAML files and `pherl sumo import` use; validated
//! and built into a [`super::Network`] by `Network::from_desc`.

use serde::{Deserialize, Serialize};

use crate::signals::{LinkState, SignalLink, TrafficLightDesc};

/// Serde description of a node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeDesc {
    /// Unique name.
    pub id: String,
    /// x coordinate (m); used for junction geometry (conflicts, right-before-left).
    pub x: f64,
    /// y coordinate (m).
    pub y: f64,
}

fn one() -> u32 {
    1
}

/// Serde description of an edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeDesc {
    /// Unique name.
    pub id: String,
    /// Start node name.
    pub from: String,
    /// End node name.
    pub to: String,
    /// Length (m), > 0.
    pub length: f64,
    /// Speed limit (m/s), > 0.
    pub speed: f64,
    /// Number of lanes, >= 1 (default 1).
    #[serde(default = "one")]
    pub lanes: u32,
    /// Road priority for [`RightOfWay::Priority`](super::RightOfWay::Priority) (default 0; higher wins).
    #[serde(default)]
    pub priority: i32,
    /// Lanes of the source network left out at the edge's right (an imported SUMO edge's
    /// sidewalk or bike lane, closed to cars): lane `k` here is the source's lane
    /// `k + source_lane_offset`, the index outputs name it by (default 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub source_lane_offset: u32,
}

fn is_zero(x: &u32) -> bool {
    *x == 0
}

/// Serde description of a connection from an incoming lane to an outgoing lane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionDesc {
    /// Incoming edge name.
    pub from: String,
    /// Lane index on the incoming edge.
    pub from_lane: u32,
    /// Outgoing edge name.
    pub to: String,
    /// Lane index on the outgoing edge.
    pub to_lane: u32,
    /// Length of the movement through the junction (m), >= 0 (default 8 m).
    #[serde(default)]
    pub length: Option<f64>,
    /// Speed limit on the movement (m/s), > 0 (SUMO: its internal lanes' speed, lower
    /// for turns); none: the smaller of its two lanes' limits.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Link state at an unsignalized junction (SUMO's `state`: `M m = s w Z`); none:
    /// major if it yields to nobody, else minor. Read under [`RightOfWay::Network`](super::RightOfWay::Network).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<LinkState>,
    /// Connections (indices in this description, at the same junction) it yields to:
    /// SUMO's `<request response>` row. Read under [`RightOfWay::Network`](super::RightOfWay::Network).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub response: Option<Vec<u32>>,
    /// Connections (indices, same junction) it conflicts with: SUMO's `<request foes>`
    /// row. Given for one connection of a junction, the junction's geometric conflicts
    /// are replaced by these rows (a connection without a row has no foes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foes: Option<Vec<u32>>,
    /// The traffic light that controls it, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<SignalLink>,
    /// Its internal junction (SUMO's `cont="1"`): the distance (m, in [0, length]) from
    /// its start at which a vehicle waits inside the junction for the movements it
    /// yields to, having driven in while they had right of way. Read under
    /// [`RightOfWay::Network`](super::RightOfWay::Network).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wait_pos: Option<f64>,
    /// The source network's id of its (first) internal lane (an imported SUMO
    /// connection's `via`), the name outputs give a vehicle inside the junction; none:
    /// `:NODE_C_0` with C its index here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub via: Option<String>,
}

impl ConnectionDesc {
    /// A connection from lane `from_lane` of `from` to lane `to_lane` of `to`, of the
    /// default length, with right of way from the junction's geometry.
    pub fn new(from: &str, from_lane: u32, to: &str, to_lane: u32) -> Self {
        ConnectionDesc {
            from: from.into(),
            from_lane,
            to: to.into(),
            to_lane,
            length: None,
            speed: None,
            state: None,
            response: None,
            foes: None,
            signal: None,
            wait_pos: None,
            via: None,
        }
    }
}

/// Serde description of a whole network (`deny_unknown_fields`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct NetworkDesc {
    /// Nodes.
    pub nodes: Vec<NodeDesc>,
    /// Edges.
    pub edges: Vec<EdgeDesc>,
    /// Connections through junctions.
    #[serde(default)]
    pub connections: Vec<ConnectionDesc>,
    /// Traffic-light programs (named by the connections' `signal`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub traffic_lights: Vec<TrafficLightDesc>,
}
