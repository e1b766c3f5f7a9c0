//! Fastest routes through a [`Network`] by free-flow travel time, as SUMO's `duarouter`
//! (and `sumo` itself, for a `<trip>` or a `<flow>` given by `from`/`to`) computes them
//! with its default weights: each edge costs its length over its speed limit (capped at
//! the vehicle's maximum speed), and each junction movement its internal lane's length
//! over that lane's speed (SUMO routes over internal links by default; pherl's internal
//! lane has the lower limit of its two edges, where netconvert lowers a turn's speed by
//! its radius, so where two routes are within a few seconds SUMO may take the other: on
//! RESCO cologne8, 1946 of 2018 trips get SUMO's route, cologne1, ingolstadt1 and
//! 4x4-Lucas all of theirs, the sumo-rl routes compared with SUMO 1.28's). Dijkstra
//! with a binary heap; ties are broken by edge index (the lower index is settled first
//! and keeps its predecessor), so a route is the same on every run and platform.
//!
//! [`Router::new`] reads the network once (successors of each edge, sorted by edge
//! index, with the cheapest movement into each); [`Router::route`] then answers many
//! trips, reusing its buffers.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::network::{EdgeId, Network};

/// A heap entry: cost so far and the edge; the heap pops the smallest cost, then the
/// smallest edge index.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    cost: f64,
    edge: u32,
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap.
        o.cost
            .total_cmp(&self.cost)
            .then_with(|| o.edge.cmp(&self.edge))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Fastest-route search over one network, built once and reused for many trips.
#[derive(Clone, Debug)]
pub struct Router {
    /// Per edge: (length, speed limit).
    edges: Vec<(f64, f64)>,
    /// Per edge: successors (edge index, length and speed of the cheapest movement into
    /// it), sorted by edge index.
    succ: Vec<Vec<(u32, f64, f64)>>,
    dist: Vec<f64>,
    prev: Vec<u32>,
    done: Vec<bool>,
    touched: Vec<u32>,
    heap: BinaryHeap<Entry>,
}

const NONE: u32 = u32::MAX;

fn time(length: f64, speed: f64, vmax: f64) -> f64 {
    length / speed.min(vmax)
}

impl Router {
    /// Reads `net`'s edges and the movements between them.
    pub fn new(net: &Network) -> Router {
        let n = net.edge_count();
        let mut succ: Vec<Vec<(u32, f64, f64)>> = vec![Vec::new(); n];
        for (i, s) in succ.iter_mut().enumerate() {
            let e = EdgeId(i as u32);
            for k in 0..net.lane_count(e) {
                let Some(l) = net.lane_id(e, k) else { continue };
                for c in net.lane_connections(l) {
                    let c = net.connection(c);
                    let Some(to) = net.lane(c.to_lane).edge else {
                        continue;
                    };
                    let via = net.lane(c.via);
                    let (len, speed) = (c.length, via.speed);
                    match s.iter_mut().find(|x| x.0 == to.0) {
                        Some(x) => {
                            if len / speed < x.1 / x.2 {
                                (x.1, x.2) = (len, speed);
                            }
                        }
                        None => s.push((to.0, len, speed)),
                    }
                }
            }
            s.sort_by_key(|x| x.0);
        }
        Router {
            edges: net.edges().iter().map(|e| (e.length, e.speed)).collect(),
            succ,
            dist: vec![f64::INFINITY; n],
            prev: vec![NONE; n],
            done: vec![false; n],
            touched: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// The fastest route from `from` to `to` through each of `via` in order (edges
    /// appear once where legs meet), for a vehicle of unbounded maximum speed; `None` if
    /// some leg has no path. `from == to` (without via) is the one-edge route.
    pub fn route(&mut self, from: EdgeId, to: EdgeId, via: &[EdgeId]) -> Option<Vec<EdgeId>> {
        self.route_capped(from, to, via, f64::INFINITY)
    }

    /// [`Router::route`] for a vehicle of maximum speed `vmax` (m/s): its travel times
    /// use `min(speed limit, vmax)`, as SUMO's do.
    pub fn route_capped(
        &mut self,
        from: EdgeId,
        to: EdgeId,
        via: &[EdgeId],
        vmax: f64,
    ) -> Option<Vec<EdgeId>> {
        let n = self.edges.len();
        if from.0 as usize >= n || to.0 as usize >= n || via.iter().any(|v| v.0 as usize >= n) {
            return None;
        }
        let vmax = if vmax > 0.0 { vmax } else { f64::INFINITY };
        let mut out = vec![from];
        let mut at = from;
        for &next in via.iter().chain(std::iter::once(&to)) {
            let leg = self.leg(at, next, vmax)?;
            out.extend_from_slice(&leg[1..]);
            at = next;
        }
        Some(out)
    }

    /// One Dijkstra search from `a` to `b` (both included in the result).
    fn leg(&mut self, a: EdgeId, b: EdgeId, vmax: f64) -> Option<Vec<EdgeId>> {
        if a == b {
            return Some(vec![a]);
        }
        for &t in &self.touched {
            self.dist[t as usize] = f64::INFINITY;
            self.prev[t as usize] = NONE;
            self.done[t as usize] = false;
        }
        self.touched.clear();
        self.heap.clear();
        self.dist[a.0 as usize] = 0.0;
        self.touched.push(a.0);
        self.heap.push(Entry {
            cost: 0.0,
            edge: a.0,
        });
        let mut found = false;
        while let Some(Entry { cost, edge }) = self.heap.pop() {
            let u = edge as usize;
            if self.done[u] {
                continue;
            }
            self.done[u] = true;
            if edge == b.0 {
                found = true;
                break;
            }
            for &(v, clen, cspeed) in &self.succ[u] {
                let vi = v as usize;
                if self.done[vi] {
                    continue;
                }
                let (len, speed) = self.edges[vi];
                let c = cost + time(clen, cspeed, vmax) + time(len, speed, vmax);
                if c < self.dist[vi] {
                    if self.dist[vi] == f64::INFINITY {
                        self.touched.push(v);
                    }
                    self.dist[vi] = c;
                    self.prev[vi] = edge;
                    self.heap.push(Entry { cost: c, edge: v });
                }
            }
        }
        if !found {
            return None;
        }
        let mut path = vec![b];
        let mut e = b.0;
        while e != a.0 {
            e = self.prev[e as usize];
            path.push(EdgeId(e));
        }
        path.reverse();
        Some(path)
    }

    /// Free-flow travel time of `route` (s) under this router's weights, for a vehicle
    /// of maximum speed `vmax` (the first edge included); `None` if two consecutive edges
    /// are not connected or an edge is unknown.
    pub fn travel_time(&self, route: &[EdgeId], vmax: f64) -> Option<f64> {
        let vmax = if vmax > 0.0 { vmax } else { f64::INFINITY };
        let first = *route.first()?;
        let (l, s) = *self.edges.get(first.0 as usize)?;
        let mut t = time(l, s, vmax);
        for w in route.windows(2) {
            let &(_, cl, cs) = self
                .succ
                .get(w[0].0 as usize)?
                .iter()
                .find(|x| x.0 == w[1].0)?;
            let (l, s) = self.edges[w[1].0 as usize];
            t += time(cl, cs, vmax) + time(l, s, vmax);
        }
        Some(t)
    }
}

/// The fastest route from `from` to `to` through `via` in order (see [`Router::route`]);
/// for many trips on one network build one [`Router`] instead.
pub fn fastest_route(
    net: &Network,
    from: EdgeId,
    to: EdgeId,
    via: &[EdgeId],
) -> Option<Vec<EdgeId>> {
    Router::new(net).route(from, to, via)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::{ConnectionDesc, EdgeDesc, NetworkDesc, NodeDesc};

    fn node(id: &str, x: f64, y: f64) -> NodeDesc {
        NodeDesc {
            id: id.into(),
            x,
            y,
        }
    }
    fn edge(id: &str, from: &str, to: &str, length: f64, speed: f64) -> EdgeDesc {
        EdgeDesc {
            id: id.into(),
            from: from.into(),
            to: to.into(),
            length,
            speed,
            lanes: 1,
            priority: 0,
            source_lane_offset: 0,
        }
    }
    fn conn(from: &str, to: &str) -> ConnectionDesc {
        ConnectionDesc {
            length: Some(0.0),
            ..ConnectionDesc::new(from, 0, to, 0)
        }
    }

    /// in -> A; from A two ways to B: `short` (1000 m at 10 m/s: 100 s) or `long`
    /// (1500 m at 30 m/s: 50 s); then B -> out. `side` leaves A to a dead end. `back`
    /// returns from B to A.
    fn diamond() -> Network {
        let desc = NetworkDesc {
            nodes: vec![
                node("S", -100.0, 0.0),
                node("A", 0.0, 0.0),
                node("M1", 500.0, 10.0),
                node("M2", 500.0, -500.0),
                node("B", 1000.0, 0.0),
                node("T", 1100.0, 0.0),
                node("D", 0.0, 300.0),
            ],
            edges: vec![
                edge("in", "S", "A", 100.0, 10.0),
                edge("short1", "A", "M1", 500.0, 10.0),
                edge("short2", "M1", "B", 500.0, 10.0),
                edge("long1", "A", "M2", 750.0, 30.0),
                edge("long2", "M2", "B", 750.0, 30.0),
                edge("out", "B", "T", 100.0, 10.0),
                edge("side", "A", "D", 300.0, 10.0),
                edge("back", "B", "A", 1000.0, 10.0),
            ],
            connections: vec![
                conn("in", "short1"),
                conn("in", "long1"),
                conn("in", "side"),
                conn("short1", "short2"),
                conn("long1", "long2"),
                conn("short2", "out"),
                conn("long2", "out"),
                conn("short2", "back"),
                conn("long2", "back"),
                conn("back", "short1"),
                conn("back", "long1"),
                conn("back", "side"),
            ],
            traffic_lights: vec![],
        };
        Network::from_desc(&desc).unwrap()
    }

    fn names(net: &Network, r: &[EdgeId]) -> Vec<String> {
        r.iter().map(|e| net.edge(*e).name.clone()).collect()
    }
    fn id(net: &Network, n: &str) -> EdgeId {
        net.edge_by_name(n).unwrap()
    }

    #[test]
    fn fastest_is_not_shortest() {
        let net = diamond();
        let r = fastest_route(&net, id(&net, "in"), id(&net, "out"), &[]).unwrap();
        assert_eq!(names(&net, &r), ["in", "long1", "long2", "out"]);
        net.validate_route(&r, 0).unwrap();
        let mut router = Router::new(&net);
        // 10 + 25 + 25 + 10 s, the movements being 0 m long.
        assert_eq!(router.travel_time(&r, f64::INFINITY), Some(70.0));
        // A vehicle capped at 10 m/s gains nothing on the long way: the short one wins.
        let slow = router
            .route_capped(id(&net, "in"), id(&net, "out"), &[], 10.0)
            .unwrap();
        assert_eq!(names(&net, &slow), ["in", "short1", "short2", "out"]);
    }

    #[test]
    fn via_unreachable_and_trivial() {
        let net = diamond();
        let mut router = Router::new(&net);
        let r = router
            .route(id(&net, "in"), id(&net, "side"), &[id(&net, "short2")])
            .unwrap();
        assert_eq!(names(&net, &r), ["in", "short1", "short2", "back", "side"]);
        net.validate_route(&r, 0).unwrap();
        // Nothing leaves the dead end, nothing enters `in`.
        assert_eq!(router.route(id(&net, "side"), id(&net, "out"), &[]), None);
        assert_eq!(router.route(id(&net, "out"), id(&net, "in"), &[]), None);
        assert_eq!(
            router.route(id(&net, "out"), id(&net, "out"), &[]),
            Some(vec![id(&net, "out")])
        );
        assert_eq!(router.route(EdgeId(99), id(&net, "out"), &[]), None);
        // The buffers are reset between searches: the same answer again.
        let again = router.route(id(&net, "in"), id(&net, "out"), &[]).unwrap();
        assert_eq!(names(&net, &again), ["in", "long1", "long2", "out"]);
    }

    #[test]
    fn ties_go_to_the_lower_edge_index() {
        // Two equal ways from `a` to `z`: via `p` (index 1) or `q` (index 2).
        let desc = NetworkDesc {
            nodes: vec![
                node("A", 0.0, 0.0),
                node("B", 100.0, 0.0),
                node("C", 200.0, 0.0),
                node("D", 300.0, 0.0),
            ],
            edges: vec![
                edge("a", "A", "B", 100.0, 10.0),
                edge("q", "B", "C", 100.0, 10.0),
                edge("p", "B", "C", 100.0, 10.0),
                edge("z", "C", "D", 100.0, 10.0),
            ],
            connections: vec![
                conn("a", "q"),
                conn("a", "p"),
                conn("q", "z"),
                conn("p", "z"),
            ],
            traffic_lights: vec![],
        };
        let net = Network::from_desc(&desc).unwrap();
        let r = fastest_route(&net, id(&net, "a"), id(&net, "z"), &[]).unwrap();
        assert_eq!(names(&net, &r), ["a", "q", "z"]);
    }
}
