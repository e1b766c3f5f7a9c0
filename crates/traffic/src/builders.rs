//! Network builders for the thesis's scenarios (§6.4): a straight multilane road, a single
//! 4-leg intersection with two crossing straight flows, and an N×M grid of unilane
//! intersections. Each produces a [`NetworkDesc`], validated by [`Network::from_desc`],
//! and records the canonical routes (one per flow) in [`Network::builtin_routes`].

use crate::error::TrafficError;
use crate::network::{ConnectionDesc, EdgeDesc, EdgeId, Network, NetworkDesc, NodeDesc};

/// Length (m) of the movement through an intersection built by these builders.
pub const CROSSING_LENGTH: f64 = 8.0;
/// Priority of the horizontal (west–east) roads in the intersection and grid builders.
pub const MAJOR_PRIORITY: i32 = 2;
/// Priority of the vertical (south–north) roads in the intersection and grid builders.
pub const MINOR_PRIORITY: i32 = 1;

fn node(id: &str, x: f64, y: f64) -> NodeDesc {
    NodeDesc {
        id: id.into(),
        x,
        y,
    }
}
fn edge(
    id: &str,
    from: &str,
    to: &str,
    length: f64,
    speed: f64,
    lanes: u32,
    priority: i32,
) -> EdgeDesc {
    EdgeDesc {
        id: id.into(),
        from: from.into(),
        to: to.into(),
        length,
        speed,
        lanes,
        priority,
        source_lane_offset: 0,
    }
}
fn conn(from: &str, to: &str) -> ConnectionDesc {
    ConnectionDesc {
        from: from.into(),
        from_lane: 0,
        to: to.into(),
        to_lane: 0,
        length: Some(CROSSING_LENGTH),
        ..ConnectionDesc::new(from, 0, to, 0)
    }
}

fn finish(desc: &NetworkDesc, routes: &[Vec<&str>]) -> Result<Network, TrafficError> {
    let mut net = Network::from_desc(desc)?;
    let ix: std::collections::HashMap<&str, u32> = desc
        .edges
        .iter()
        .enumerate()
        .map(|(i, e)| (e.id.as_str(), i as u32))
        .collect();
    net.routes = routes
        .iter()
        .map(|r| r.iter().map(|n| EdgeId(ix[n])).collect::<Vec<EdgeId>>())
        .collect();
    Ok(net)
}

impl Network {
    /// Description of a straight one-edge road `road` from node `start` to `end`
    /// (highway, §6.4.1, Table 6.2).
    pub fn straight_road_desc(lanes: u32, length: f64, speed: f64) -> NetworkDesc {
        NetworkDesc {
            nodes: vec![node("start", 0.0, 0.0), node("end", length, 0.0)],
            edges: vec![edge("road", "start", "end", length, speed, lanes, 0)],
            connections: vec![],
            traffic_lights: vec![],
        }
    }

    /// A straight one-edge road with `lanes` lanes (highway, §6.4.1).
    pub fn straight_road(lanes: u32, length: f64, speed: f64) -> Result<Network, TrafficError> {
        finish(
            &Self::straight_road_desc(lanes, length, speed),
            &[vec!["road"]],
        )
    }

    /// Description of the single intersection (§6.4.2, Table 6.7): incoming legs
    /// `west_in` (major, priority 2) and `south_in` (minor, priority 1) of `leg_length` m,
    /// outgoing legs `east_out` and `north_out`, unilane, straight movements only.
    pub fn intersection_desc(leg_length: f64, speed: f64) -> NetworkDesc {
        let l = leg_length;
        NetworkDesc {
            nodes: vec![
                node("C", 0.0, 0.0),
                node("W", -l, 0.0),
                node("E", l, 0.0),
                node("S", 0.0, -l),
                node("N", 0.0, l),
            ],
            edges: vec![
                edge(
                    "west_in",
                    "W",
                    "C",
                    l,
                    speed,
                    1,
                    super::builders::MAJOR_PRIORITY,
                ),
                edge("east_out", "C", "E", l, speed, 1, MAJOR_PRIORITY),
                edge("south_in", "S", "C", l, speed, 1, MINOR_PRIORITY),
                edge("north_out", "C", "N", l, speed, 1, MINOR_PRIORITY),
            ],
            connections: vec![conn("west_in", "east_out"), conn("south_in", "north_out")],
            traffic_lights: vec![],
        }
    }

    /// The single intersection with two crossing straight flows (§6.4.2). Routes:
    /// `[west_in, east_out]`, `[south_in, north_out]`.
    pub fn intersection(leg_length: f64, speed: f64) -> Result<Network, TrafficError> {
        finish(
            &Self::intersection_desc(leg_length, speed),
            &[vec!["west_in", "east_out"], vec!["south_in", "north_out"]],
        )
    }

    /// Description of an `rows`×`cols` grid of unilane intersections `J{r}_{c}` at
    /// `(c·L, r·L)`. Row `r` is one one-way road eastbound when `r` is even, westbound when
    /// odd; column `c` is northbound when `c` is even, southbound when odd (the 2×2 case is
    /// the thesis's §6.4.3 with its four flows and 12 legs). Edges are `r{r}_{k}` and
    /// `c{c}_{k}`, `k` counting from the road's entry; horizontal roads have priority.
    pub fn grid_desc(
        rows: u32,
        cols: u32,
        leg_length: f64,
        speed: f64,
    ) -> Result<NetworkDesc, TrafficError> {
        for (name, v) in [("grid rows", rows), ("grid cols", cols)] {
            if v == 0 || v > 1000 {
                return Err(TrafficError::InvalidValue {
                    field: name.into(),
                    value: v as f64,
                    expected: "between 1 and 1000",
                });
            }
        }
        let l = leg_length;
        let mut d = NetworkDesc::default();
        for r in 0..rows {
            for c in 0..cols {
                d.nodes
                    .push(node(&format!("J{r}_{c}"), c as f64 * l, r as f64 * l));
            }
        }
        for r in 0..rows {
            d.nodes.push(node(&format!("row{r}_w"), -l, r as f64 * l));
            d.nodes
                .push(node(&format!("row{r}_e"), cols as f64 * l, r as f64 * l));
        }
        for c in 0..cols {
            d.nodes.push(node(&format!("col{c}_s"), c as f64 * l, -l));
            d.nodes
                .push(node(&format!("col{c}_n"), c as f64 * l, rows as f64 * l));
        }
        let add_line = |d: &mut NetworkDesc,
                        prefix: String,
                        mut pts: Vec<String>,
                        reverse: bool,
                        prio: i32| {
            if reverse {
                pts.reverse();
            }
            for k in 0..pts.len() - 1 {
                d.edges.push(edge(
                    &format!("{prefix}_{k}"),
                    &pts[k],
                    &pts[k + 1],
                    l,
                    speed,
                    1,
                    prio,
                ));
                if k > 0 {
                    d.connections.push(conn(
                        &format!("{prefix}_{}", k - 1),
                        &format!("{prefix}_{k}"),
                    ));
                }
            }
        };
        for r in 0..rows {
            let mut pts = vec![format!("row{r}_w")];
            pts.extend((0..cols).map(|c| format!("J{r}_{c}")));
            pts.push(format!("row{r}_e"));
            add_line(&mut d, format!("r{r}"), pts, r % 2 == 1, MAJOR_PRIORITY);
        }
        for c in 0..cols {
            let mut pts = vec![format!("col{c}_s")];
            pts.extend((0..rows).map(|r| format!("J{r}_{c}")));
            pts.push(format!("col{c}_n"));
            add_line(&mut d, format!("c{c}"), pts, c % 2 == 1, MINOR_PRIORITY);
        }
        Ok(d)
    }

    /// An `rows`×`cols` grid of unilane intersections with straight flows only (§6.4.3);
    /// see [`Network::grid_desc`]. Routes: one per row (in row order), then one per column.
    pub fn grid(
        rows: u32,
        cols: u32,
        leg_length: f64,
        speed: f64,
    ) -> Result<Network, TrafficError> {
        let d = Self::grid_desc(rows, cols, leg_length, speed)?;
        let mut routes: Vec<Vec<String>> = Vec::new();
        for r in 0..rows {
            routes.push((0..=cols).map(|k| format!("r{r}_{k}")).collect());
        }
        for c in 0..cols {
            routes.push((0..=rows).map(|k| format!("c{c}_{k}")).collect());
        }
        let rr: Vec<Vec<&str>> = routes
            .iter()
            .map(|r| r.iter().map(|s| s.as_str()).collect())
            .collect();
        finish(&d, &rr)
    }
}
