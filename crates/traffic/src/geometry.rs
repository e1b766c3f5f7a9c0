//! Planar geometry of a network: where a vehicle at `(lane, position)` stands in the
//! plane, for drawing and for SUMO's FCD output.
//!
//! pherl's network has no shapes, only node coordinates, so the geometry follows SUMO's
//! defaults for a network built from plain XML without shapes:
//!
//! - an edge is the straight line from its start node to its end node; its lanes lie to
//!   the right of that line (SUMO's default `spreadType="right"`: the line is the left
//!   border of the leftmost lane), each [`LANE_WIDTH`] wide, lane 0 rightmost, so the
//!   centre line of lane `i` of an `n`-lane edge is offset `(n − i − ½)·w` to the right;
//! - at a node with connections (a junction), road lanes stop short of the node by half
//!   of the longest connection length through it (at most 40 % of the edge's drawn
//!   length), leaving room for the internal lanes, like SUMO's junction shapes;
//! - the internal lane of a connection runs from the end of its incoming lane to the
//!   start of its outgoing lane: straight for a straight movement, otherwise a quadratic
//!   Bézier curve whose control point is where the two lanes' centre lines meet;
//! - a position along a lane maps to the same fraction of its drawn curve
//!   (`t = pos / length`, clamped to `[0, 1]`): pherl's lane lengths are the authority,
//!   the drawing is stretched to fit them.
//!
//! Angles follow SUMO's FCD convention: degrees, 0 = north (+y), clockwise, in
//! `[0, 360)`; [`Pose::heading`] gives the mathematical angle (radians,
//! counter-clockwise from +x) for drawing.
//!
//! ```
//! use pherl_traffic::{Network, geometry::Geometry};
//! let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
//! let geo = Geometry::new(&net);
//! let lane0 = net.lane_id(net.edge_by_name("road").unwrap(), 0).unwrap();
//! let p = geo.pose(lane0, 250.0);
//! assert!((p.x - 250.0).abs() < 1e-9);
//! assert!((p.y + 2.5 * 3.2).abs() < 1e-9); // rightmost of 3 lanes, right of the line
//! assert!((p.angle - 90.0).abs() < 1e-9); // heading east
//! ```

use crate::network::{LaneId, Network};

/// SUMO's default lane width (m).
pub const LANE_WIDTH: f64 = 3.2;

/// Where a point of a lane lies: coordinates and driving direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// x (m), in the network's node coordinates.
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Driving direction in SUMO's convention: degrees, 0 = north (+y), clockwise,
    /// in `[0, 360)`.
    pub angle: f64,
}

impl Pose {
    /// Driving direction as a mathematical angle: radians, counter-clockwise from +x,
    /// in `(−π, π]`.
    pub fn heading(&self) -> f64 {
        let h = (90.0 - self.angle).to_radians();
        h.sin().atan2(h.cos())
    }
}

/// The drawn shape of one lane: a quadratic Bézier curve `p0 → p2` with control point
/// `p1` (a straight segment when `p1` is the midpoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneShape {
    /// Start point `(x, y)`.
    pub p0: (f64, f64),
    /// Control point.
    pub p1: (f64, f64),
    /// End point.
    pub p2: (f64, f64),
}

impl LaneShape {
    fn straight(a: (f64, f64), b: (f64, f64)) -> Self {
        LaneShape {
            p0: a,
            p1: ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0),
            p2: b,
        }
    }

    /// Point and (unnormalised) tangent at parameter `t` in `[0, 1]`.
    fn eval(&self, t: f64) -> ((f64, f64), (f64, f64)) {
        let (a, b, c) = (self.p0, self.p1, self.p2);
        let u = 1.0 - t;
        let p = (
            u * u * a.0 + 2.0 * u * t * b.0 + t * t * c.0,
            u * u * a.1 + 2.0 * u * t * b.1 + t * t * c.1,
        );
        let d = (
            2.0 * u * (b.0 - a.0) + 2.0 * t * (c.0 - b.0),
            2.0 * u * (b.1 - a.1) + 2.0 * t * (c.1 - b.1),
        );
        (p, d)
    }
}

/// Precomputed lane shapes of a network. Build once per network, query per vehicle.
#[derive(Clone, Debug)]
pub struct Geometry {
    shapes: Vec<LaneShape>,
    lengths: Vec<f64>,
    lane_width: f64,
}

fn unit(dx: f64, dy: f64) -> (f64, f64) {
    let n = dx.hypot(dy);
    if n > 1e-12 {
        (dx / n, dy / n)
    } else {
        (1.0, 0.0)
    }
}

/// SUMO angle (degrees, 0 north, clockwise) of a direction vector.
fn sumo_angle(d: (f64, f64)) -> f64 {
    let a = d.0.atan2(d.1).to_degrees();
    let a = if a < 0.0 { a + 360.0 } else { a };
    if a >= 360.0 { a - 360.0 } else { a }
}

impl Geometry {
    /// The geometry of `net` with SUMO's default lane width ([`LANE_WIDTH`]).
    pub fn new(net: &Network) -> Geometry {
        Self::with_lane_width(net, LANE_WIDTH)
    }

    /// The geometry of `net` with lanes `lane_width` m wide.
    pub fn with_lane_width(net: &Network, lane_width: f64) -> Geometry {
        let w = lane_width;
        // Half the longest connection through each node: the junction's "radius".
        let cut: Vec<f64> = net
            .nodes()
            .iter()
            .map(|n| {
                n.connections
                    .iter()
                    .map(|&c| net.connection(c).length / 2.0)
                    .fold(0.0, f64::max)
            })
            .collect();
        let mut shapes = Vec::with_capacity(net.lane_count_total());
        for lane in net.lanes() {
            let Some(e) = lane.edge else { break };
            let e = net.edge(e);
            let (a, b) = (
                &net.nodes()[e.from.0 as usize],
                &net.nodes()[e.to.0 as usize],
            );
            let geo_len = (b.x - a.x).hypot(b.y - a.y);
            let d = unit(b.x - a.x, b.y - a.y);
            let right = (d.1, -d.0);
            let off = (e.lane_count - lane.index) as f64 * w - w / 2.0;
            let c0 = cut[e.from.0 as usize].min(0.4 * geo_len);
            let c1 = cut[e.to.0 as usize].min(0.4 * geo_len);
            let p0 = (
                a.x + d.0 * c0 + right.0 * off,
                a.y + d.1 * c0 + right.1 * off,
            );
            let p2 = (
                b.x - d.0 * c1 + right.0 * off,
                b.y - d.1 * c1 + right.1 * off,
            );
            shapes.push(LaneShape::straight(p0, p2));
        }
        for c in net.connections() {
            let (f, t) = (shapes[c.from_lane.0 as usize], shapes[c.to_lane.0 as usize]);
            let (p0, p2) = (f.p2, t.p0);
            let df = unit(f.p2.0 - f.p0.0, f.p2.1 - f.p0.1);
            let dt = unit(t.p2.0 - t.p0.0, t.p2.1 - t.p0.1);
            // Meet point of the two centre lines: p0 + s·df = p2 − r·dt.
            let cross = df.0 * dt.1 - df.1 * dt.0;
            let mid = LaneShape::straight(p0, p2);
            let shape = if cross.abs() < 1e-6 {
                mid
            } else {
                let (qx, qy) = (p2.0 - p0.0, p2.1 - p0.1);
                let s = (qx * dt.1 - qy * dt.0) / cross;
                let r = (df.0 * qy - df.1 * qx) / cross;
                if s > 0.0 && r > 0.0 {
                    LaneShape {
                        p0,
                        p1: (p0.0 + s * df.0, p0.1 + s * df.1),
                        p2,
                    }
                } else {
                    mid
                }
            };
            shapes.push(shape);
        }
        Geometry {
            shapes,
            lengths: net.lanes().iter().map(|l| l.length).collect(),
            lane_width: w,
        }
    }

    /// Lane width used (m).
    pub fn lane_width(&self) -> f64 {
        self.lane_width
    }

    /// The drawn shape of a lane. Panics on a lane not from this network.
    pub fn shape(&self, lane: LaneId) -> &LaneShape {
        &self.shapes[lane.0 as usize]
    }

    /// Pose of the point `pos` m along `lane` (a vehicle's front bumper for a vehicle's
    /// position). Positions outside `[0, lane length]` are clamped to the lane's ends.
    /// Panics on a lane not from this network.
    pub fn pose(&self, lane: LaneId, pos: f64) -> Pose {
        let s = &self.shapes[lane.0 as usize];
        let len = self.lengths[lane.0 as usize];
        let t = if len > 0.0 && pos.is_finite() {
            (pos / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (p, mut d) = s.eval(t);
        if d.0.hypot(d.1) < 1e-12 {
            // Degenerate curve (zero length): the chord's direction, else east.
            d = (s.p2.0 - s.p0.0, s.p2.1 - s.p0.1);
        }
        Pose {
            x: p.0,
            y: p.1,
            angle: sumo_angle(unit(d.0, d.1)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn highway_lanes_are_offset_right_of_the_node_line() {
        let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
        let g = Geometry::new(&net);
        let e = net.edge_by_name("road").unwrap();
        for i in 0..3 {
            let l = net.lane_id(e, i).unwrap();
            let p = g.pose(l, 0.0);
            assert!(close(p.x, 0.0), "{p:?}");
            assert!(close(p.y, -((3 - i) as f64 - 0.5) * LANE_WIDTH), "{p:?}");
            assert!(close(p.angle, 90.0));
            let q = g.pose(l, 1000.0);
            assert!(close(q.x, 1000.0));
            assert!(close(g.pose(l, 2000.0).x, 1000.0), "clamped");
            assert!(close(g.pose(l, -5.0).x, 0.0), "clamped");
        }
    }

    #[test]
    fn intersection_straight_movements_and_headings() {
        let net = Network::intersection(100.0, 20.0).unwrap();
        let g = Geometry::new(&net);
        let lane = |n: &str| net.lane_id(net.edge_by_name(n).unwrap(), 0).unwrap();
        // west_in: heading east, 1.6 m south of the axis, stops 4 m before the centre.
        let w = g.pose(lane("west_in"), 100.0);
        assert!(
            close(w.x, -4.0) && close(w.y, -1.6) && close(w.angle, 90.0),
            "{w:?}"
        );
        // south_in: heading north, 1.6 m east of the axis.
        let s = g.pose(lane("south_in"), 50.0);
        assert!(close(s.x, 1.6) && close(s.angle, 0.0), "{s:?}");
        assert!(close(s.heading(), std::f64::consts::FRAC_PI_2));
        // east_out starts 4 m after the centre.
        let e = g.pose(lane("east_out"), 0.0);
        assert!(close(e.x, 4.0) && close(e.y, -1.6));
        let n = g.pose(lane("north_out"), 100.0);
        assert!(close(n.y, 100.0) && close(n.angle, 0.0));
        // Internal lane of west_in -> east_out: halfway is the junction's x = 0.
        let c = net.connections()[0].via;
        let m = g.pose(c, net.lane(c).length / 2.0);
        assert!(
            close(m.x, 0.0) && close(m.y, -1.6) && close(m.angle, 90.0),
            "{m:?}"
        );
    }

    #[test]
    fn turning_connection_is_a_smooth_curve() {
        use crate::network::{ConnectionDesc, EdgeDesc, NetworkDesc, NodeDesc};
        let node = |id: &str, x, y| NodeDesc {
            id: id.into(),
            x,
            y,
        };
        let edge = |id: &str, f: &str, t: &str| EdgeDesc {
            id: id.into(),
            from: f.into(),
            to: t.into(),
            length: 100.0,
            speed: 10.0,
            lanes: 1,
            priority: 0,
            source_lane_offset: 0,
        };
        let desc = NetworkDesc {
            nodes: vec![
                node("W", -100.0, 0.0),
                node("C", 0.0, 0.0),
                node("N", 0.0, 100.0),
            ],
            edges: vec![edge("in", "W", "C"), edge("out", "C", "N")],
            connections: vec![ConnectionDesc {
                from: "in".into(),
                from_lane: 0,
                to: "out".into(),
                to_lane: 0,
                length: Some(10.0),
                ..ConnectionDesc::new("in", 0, "out", 0)
            }],
            ..NetworkDesc::default()
        };
        let net = Network::from_desc(&desc).unwrap();
        let g = Geometry::new(&net);
        let via = net.connections()[0].via;
        let a = g.pose(via, 0.0);
        let b = g.pose(via, 10.0);
        let end_in = g.pose(net.connections()[0].from_lane, 100.0);
        let start_out = g.pose(net.connections()[0].to_lane, 0.0);
        assert!(close(a.x, end_in.x) && close(a.y, end_in.y));
        assert!(close(b.x, start_out.x) && close(b.y, start_out.y));
        assert!(close(a.angle, 90.0) && close(b.angle, 0.0), "{a:?} {b:?}");
        // Left turn: the angle decreases monotonically from east to north.
        let mut last = 90.0;
        for k in 1..10 {
            let p = g.pose(via, k as f64);
            assert!(p.angle < last && p.angle > 0.0, "{p:?}");
            last = p.angle;
        }
    }

    #[test]
    fn grid_lanes_are_finite_and_junction_lanes_join_their_roads() {
        let net = Network::grid(3, 4, 100.0, 13.9).unwrap();
        let g = Geometry::new(&net);
        for (i, l) in net.lanes().iter().enumerate() {
            let id = LaneId(i as u32);
            for k in 0..=10 {
                let p = g.pose(id, l.length * k as f64 / 10.0);
                assert!(p.x.is_finite() && p.y.is_finite());
                assert!((0.0..360.0).contains(&p.angle));
            }
        }
        for c in net.connections() {
            let a = g.pose(c.from_lane, net.lane(c.from_lane).length);
            let b = g.pose(c.via, 0.0);
            assert!(close(a.x, b.x) && close(a.y, b.y));
        }
    }

    #[test]
    fn degenerate_nodes_do_not_produce_nan() {
        use crate::network::{EdgeDesc, NetworkDesc, NodeDesc};
        let desc = NetworkDesc {
            nodes: vec![
                NodeDesc {
                    id: "a".into(),
                    x: 5.0,
                    y: 5.0,
                },
                NodeDesc {
                    id: "b".into(),
                    x: 5.0,
                    y: 5.0,
                },
            ],
            edges: vec![EdgeDesc {
                id: "e".into(),
                from: "a".into(),
                to: "b".into(),
                length: 50.0,
                speed: 10.0,
                lanes: 2,
                priority: 0,
                source_lane_offset: 0,
            }],
            connections: vec![],
            traffic_lights: vec![],
        };
        let net = Network::from_desc(&desc).unwrap();
        let g = Geometry::new(&net);
        let p = g.pose(LaneId(1), 25.0);
        assert!(
            p.x.is_finite() && p.y.is_finite() && p.angle.is_finite(),
            "{p:?}"
        );
    }
}
