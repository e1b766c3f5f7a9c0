//! What a viewer draws of an environment, in SUMO's x/y plane (y up; lanes laid out as
//! `pherl_traffic::geometry` does, SUMO's convention): the network's nodes, edges and
//! lanes as polylines, the zones' and the blockages' shapes, and every running vehicle's
//! pose. The env owns this view so that recorders (`pherl_experiments::replay`) need no
//! simulator types: the layout is the scenario's knowledge, not the recorder's.
//!
//! A [`Scene`] is built once per environment ([`Scene::of`]); the blockages
//! ([`Scene::blockages`]) and the vehicles ([`Scene::vehicle_poses`]) are read per
//! episode and per step.

use pherl_traffic::geometry::Geometry;
use pherl_traffic::{LaneId, Network};

use crate::scenario::ScenarioEnv;
use crate::zones::ZoneKind;

/// SUMO's default lane width (m), the width every lane is drawn with.
pub use pherl_traffic::geometry::LANE_WIDTH;

/// A node of the network.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneNode {
    /// Its name.
    pub name: String,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Whether it is a junction (has connections).
    pub junction: bool,
}

/// An edge (road) of the network.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEdge {
    /// Its name.
    pub name: String,
    /// The name of the node it leaves.
    pub from: String,
    /// The name of the node it enters.
    pub to: String,
    /// Length (m).
    pub length: f64,
    /// Speed limit (m/s).
    pub speed: f64,
    /// Its lanes (ids into [`Scene::lanes`]), rightmost first.
    pub lanes: Vec<u32>,
}

/// A lane: one of an edge's, or an internal lane crossing a junction.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneLane {
    /// Lane id (index into [`Scene::lanes`]).
    pub id: u32,
    /// The edge it belongs to (`None` for an internal lane).
    pub edge: Option<u32>,
    /// Index on its edge (0 = rightmost).
    pub index: u32,
    /// Length (m).
    pub length: f64,
    /// Speed limit (m/s).
    pub speed: f64,
    /// The connection an internal lane drives (`None` for an edge's lane).
    pub connection: Option<u32>,
    /// Its centre line: the two ends of a straight lane, nine points of a turning one.
    pub shape: Vec<[f64; 2]>,
}

impl SceneLane {
    /// Whether it is an internal lane (crossing a junction).
    pub fn internal(&self) -> bool {
        self.edge.is_none()
    }
}

/// What a zone covers.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneZoneKind {
    /// A segment of a highway lane.
    LaneSegment {
        /// The network lane it lies on (id into [`Scene::lanes`]).
        lane: u32,
        /// Lane index on the road (0 = rightmost).
        lane_index: u32,
        /// Segment index (0 = at the road start).
        segment: u32,
        /// Start (m from the road start).
        start: f64,
        /// End (m).
        end: f64,
    },
    /// One leg (edge) of a junction network.
    Leg {
        /// The edge (index into [`Scene::edges`]).
        edge: u32,
    },
}

/// A zone of the pheromone field as drawn: a strip along `shape`, `width` m wide.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneZone {
    /// Zone id (index into the field's values).
    pub id: u32,
    /// Its label (`l{lane}_s{segment}` or the edge name).
    pub label: String,
    /// What it covers.
    pub kind: SceneZoneKind,
    /// The strip's centre line.
    pub shape: Vec<[f64; 2]>,
    /// The strip's width (m): one lane, or all of a leg's lanes.
    pub width: f64,
}

/// A blockage of the episode (a closed stretch of one lane).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneBlockage {
    /// The lane (id into [`Scene::lanes`]).
    pub lane: u32,
    /// Start of the closed stretch (m along the lane).
    pub start: f64,
    /// Its length (m).
    pub length: f64,
    /// When it closes (s).
    pub from: f64,
    /// When it reopens (s; `None`: never).
    pub until: Option<f64>,
    /// The stretch's centre line.
    pub shape: Vec<[f64; 2]>,
}

/// Where a running vehicle is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehiclePose {
    /// Vehicle id (the slot it drives, for agent-driven scenarios).
    pub id: u32,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Driving direction in SUMO's convention: degrees, 0 = north, clockwise.
    pub angle: f64,
    /// Lane id (into [`Scene::lanes`]).
    pub lane: u32,
    /// Lane index on its edge (0 = rightmost).
    pub lane_index: u32,
    /// Position along the lane (m).
    pub pos: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Whether a blockage active now lies ahead of it on its lane.
    pub blocked: bool,
}

/// The drawable layout of one environment's network (see the module doc).
#[derive(Debug, Clone)]
pub struct Scene {
    geom: Geometry,
    /// Nodes, in the network's order.
    pub nodes: Vec<SceneNode>,
    /// Edges, in the network's order.
    pub edges: Vec<SceneEdge>,
    /// Lanes, by id.
    pub lanes: Vec<SceneLane>,
    /// The field's zones, by id.
    pub zones: Vec<SceneZone>,
    /// `[x_min, y_min, x_max, y_max]` of every lane, widened by half a lane.
    pub bounds: [f64; 4],
}

/// Points along `lane` from `start` to `end` m: the two ends for a straight lane, nine
/// points along a curved (turning) one.
fn lane_polyline(
    geom: &Geometry,
    lane: LaneId,
    length: f64,
    start: f64,
    end: f64,
) -> Vec<[f64; 2]> {
    let sh = geom.shape(lane);
    let mid = ((sh.p0.0 + sh.p2.0) / 2.0, (sh.p0.1 + sh.p2.1) / 2.0);
    let straight = (sh.p1.0 - mid.0).hypot(sh.p1.1 - mid.1) < 1e-6;
    let n = if straight || length <= 0.0 { 1 } else { 8 };
    (0..=n)
        .map(|k| {
            let p = geom.pose(lane, start + (end - start) * f64::from(k) / f64::from(n));
            [p.x, p.y]
        })
        .collect()
}

impl Scene {
    /// The layout of `env`'s network and zones.
    pub fn of(env: &ScenarioEnv) -> Scene {
        let net = env.sim().network();
        let geom = Geometry::new(net);
        let nodes = net
            .nodes()
            .iter()
            .map(|n| SceneNode {
                name: n.name.clone(),
                x: n.x,
                y: n.y,
                junction: !n.connections.is_empty(),
            })
            .collect();
        let mut edge_lanes: Vec<Vec<u32>> = vec![Vec::new(); net.edge_count()];
        let mut lanes = Vec::with_capacity(net.lanes().len());
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (i, l) in net.lanes().iter().enumerate() {
            let shape = lane_polyline(&geom, LaneId(i as u32), l.length, 0.0, l.length);
            for p in &shape {
                x0 = x0.min(p[0]);
                y0 = y0.min(p[1]);
                x1 = x1.max(p[0]);
                y1 = y1.max(p[1]);
            }
            if let Some(e) = l.edge {
                edge_lanes[e.0 as usize].push(i as u32);
            }
            lanes.push(SceneLane {
                id: i as u32,
                edge: l.edge.map(|e| e.0),
                index: l.index,
                length: l.length,
                speed: l.speed,
                connection: l.connection.map(|c| c.0),
                shape,
            });
        }
        let half = LANE_WIDTH / 2.0;
        let bounds = if x0 <= x1 {
            [x0 - half, y0 - half, x1 + half, y1 + half]
        } else {
            [0.0, 0.0, 1.0, 1.0]
        };
        let edges = net
            .edges()
            .iter()
            .zip(edge_lanes)
            .map(|(e, lanes)| SceneEdge {
                name: e.name.clone(),
                from: net.nodes()[e.from.0 as usize].name.clone(),
                to: net.nodes()[e.to.0 as usize].name.clone(),
                length: e.length,
                speed: e.speed,
                lanes,
            })
            .collect();
        let zones = env
            .zones()
            .iter()
            .map(|z| zone_shape(net, &geom, z))
            .collect();
        Scene {
            geom,
            nodes,
            edges,
            lanes,
            zones,
            bounds,
        }
    }

    /// The width every lane is drawn with (m).
    pub fn lane_width(&self) -> f64 {
        self.geom.lane_width()
    }

    /// The current episode's blockages (drawn anew each episode).
    pub fn blockages(&self, env: &ScenarioEnv) -> Vec<SceneBlockage> {
        env.blockages()
            .iter()
            .map(|b| SceneBlockage {
                lane: b.lane.0,
                start: b.start,
                length: b.length,
                from: b.from,
                until: b.until,
                shape: lane_polyline(&self.geom, b.lane, b.length, b.start, b.end()),
            })
            .collect()
    }

    /// Indices (into [`Scene::blockages`]) of the blockages active at `env`'s current time.
    pub fn active_blockages(&self, env: &ScenarioEnv, out: &mut Vec<u32>) {
        let t = env.sim_time();
        out.clear();
        out.extend(
            env.blockages()
                .iter()
                .enumerate()
                .filter(|(_, b)| b.active_at(t))
                .map(|(i, _)| i as u32),
        );
    }

    /// Appends the pose of every running vehicle of `env` to `out` (cleared first), in
    /// id order; `active` are the blockages active now, as [`Scene::active_blockages`]
    /// gives them.
    pub fn vehicle_poses(&self, env: &ScenarioEnv, active: &[u32], out: &mut Vec<VehiclePose>) {
        out.clear();
        let sim = env.sim();
        let blockages = sim.blockages();
        for id in sim.running_vehicles() {
            let Some(v) = sim.vehicle(id) else { continue };
            let p = self.geom.pose(v.lane, v.position);
            let blocked = active.iter().any(|&i| {
                let b = &blockages[i as usize];
                b.lane == v.lane && v.position < b.start
            });
            out.push(VehiclePose {
                id: id.0,
                x: p.x,
                y: p.y,
                angle: p.angle,
                lane: v.lane.0,
                lane_index: v.lane_index,
                pos: v.position,
                speed: v.speed,
                blocked,
            });
        }
    }
}

/// A zone's strip: along its lane segment, or along the middle of all of a leg's lanes.
fn zone_shape(net: &Network, geom: &Geometry, z: &crate::zones::ZoneInfo) -> SceneZone {
    let (kind, shape, width) = match &z.kind {
        ZoneKind::LaneSegment {
            lane,
            segment,
            start,
            end,
        } => {
            let road = net.builtin_routes()[0][0];
            let lid = net.lane_id(road, *lane).unwrap_or(LaneId(0));
            (
                SceneZoneKind::LaneSegment {
                    lane: lid.0,
                    lane_index: *lane,
                    segment: *segment,
                    start: *start,
                    end: *end,
                },
                lane_polyline(geom, lid, 1.0, *start, *end),
                LANE_WIDTH,
            )
        }
        ZoneKind::Leg { edge, .. } => {
            let n = net.lane_count(*edge);
            let first = net.lane_id(*edge, 0).unwrap_or(LaneId(0));
            let last = net.lane_id(*edge, n - 1).unwrap_or(first);
            let len = net.edge_length(*edge);
            let (a, b) = (
                lane_polyline(geom, first, len, 0.0, len),
                lane_polyline(geom, last, len, 0.0, len),
            );
            let mid = a
                .iter()
                .zip(&b)
                .map(|(p, q)| [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0])
                .collect();
            (
                SceneZoneKind::Leg { edge: edge.0 },
                mid,
                f64::from(n) * LANE_WIDTH,
            )
        }
    };
    SceneZone {
        id: z.id.0,
        label: z.label.clone(),
        kind,
        shape,
        width,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MultiAgentEnv, ScenarioConfig, StepOut, make_env};

    #[test]
    fn the_highway_is_drawn_along_x_with_one_strip_per_zone() {
        let cfg = ScenarioConfig::from_yaml_str("kind: highway\nlanes: 3\nlength: 1000\n").unwrap();
        let mut env = make_env(&cfg).unwrap();
        let scene = Scene::of(&env);
        let road: Vec<&SceneLane> = scene.lanes.iter().filter(|l| !l.internal()).collect();
        assert_eq!(road.len(), 3);
        for l in &road {
            // Lane 0 rightmost: 2.5 lane widths below the centre line of a 3-lane road.
            let y = -(2.5 - f64::from(l.index)) * LANE_WIDTH;
            assert_eq!(l.shape.len(), 2, "straight: two points");
            assert!((l.shape[0][1] - y).abs() < 1e-9 && (l.shape[1][1] - y).abs() < 1e-9);
            assert!((l.shape[1][0] - l.shape[0][0] - l.length).abs() < 1e-9);
        }
        assert_eq!(scene.zones.len(), env.zones().len());
        assert!(scene.zones.iter().all(|z| z.width == LANE_WIDTH));
        assert!(scene.bounds[0] <= 0.0 && scene.bounds[2] >= 1000.0);

        let mut out = StepOut::new(env.spec());
        env.reset(3, &mut out);
        let (mut poses, mut active) = (Vec::new(), Vec::new());
        let neutral = vec![env.spec().neutral_action; env.spec().num_slots];
        for _ in 0..20 {
            env.step(&neutral, &mut out);
        }
        scene.active_blockages(&env, &mut active);
        scene.vehicle_poses(&env, &active, &mut poses);
        assert!(!poses.is_empty());
        for p in &poses {
            let lane = &scene.lanes[p.lane as usize];
            assert!((p.x - (lane.shape[0][0] + p.pos)).abs() < 1e-9, "{p:?}");
            assert!((p.angle - 90.0).abs() < 1e-9, "heading east: {p:?}");
        }
    }
}
