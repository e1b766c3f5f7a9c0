//! The changer's fast neighbourhood against the reference one: on a busy seeded
//! three-lane road with a closure and at a busy three-lane fork, every answer the model
//! may ask for and every decision are the same, bit for bit; the split cursors are exact
//! from any start.

use super::neighbourhood::{Snapshots, Walk, split_from};
use super::*;
use crate::blockage::Blockage;
use crate::insertion::{Demand, Departure};
use crate::models::lc2013::Neighbourhood;
use crate::sim::{SimConfig, Simulation, road};

/// What the comparisons met (so that the test can say they covered the model).
#[derive(Debug, Default)]
struct Tally {
    decisions: usize,
    changes: usize,
    /// Neighbour lanes the safety check let a change into.
    safe: usize,
    blocked: usize,
    leader_advices: usize,
    follower_advices: usize,
}

/// Every answer of `nb` about lane `k` (`k` a neighbour lane: also the safety check).
fn answers(nb: &impl Neighbourhood, k: u32) -> String {
    let neighbour = k != nb.own().lane;
    format!(
        "{:?}",
        (
            nb.usable(k).to_bits(),
            nb.lane_speed(k).to_bits(),
            nb.occupation(k).to_bits(),
            nb.leader(k),
            nb.follower(k),
            nb.closed_beside(k),
            nb.blocked(k),
            neighbour.then(|| (nb.check(k), nb.follower_blocks(k))),
        )
    )
}

/// The reference check of one decision of the fast path.
fn compare<const IDM: bool>(nb: &Snapshots<IDM>, d: &Decision, tally: &mut Tally) {
    let own = nb.own();
    let walk = Walk::<IDM>::new(
        nb.road,
        nb.vs,
        nb.lane_q,
        nb.blocked,
        nb.v(),
        nb.first,
        own.lanes,
        own.decay,
    );
    assert_eq!(format!("{:?}", walk.own()), format!("{own:?}"));
    let p = own.car.pos;
    for k in 0..own.lanes {
        assert_eq!(
            answers(&walk, k),
            answers(nb, k),
            "vehicle {}, lane {k}",
            nb.v()
        );
        tally.safe += usize::from(k != own.lane && nb.check(k).is_ok());
        let lane = (nb.first + k) as usize;
        let split = road::split_index(&nb.lane_q[lane], &nb.vs.pos, p);
        let snap = &nb.lanes[k as usize];
        for h in 0..=snap.ids.len() + 1 {
            let mut hint = h;
            assert_eq!(split_from(snap, p, &mut hint), split);
            assert_eq!(hint, split);
        }
    }
    let reference = lc2013::decide(&walk);
    assert_eq!(
        format!("{reference:?}"),
        format!("{d:?}"),
        "vehicle {}",
        nb.v()
    );
    tally.decisions += 1;
    tally.changes += usize::from(d.change != LaneChange::Stay);
    tally.blocked += usize::from(d.blocked);
    tally.leader_advices += usize::from(d.leader.is_some());
    tally.follower_advices += usize::from(d.follower.is_some());
}

/// 90 vehicles on a 1000 m three-lane road whose middle lane closes from 700 m at 5 s;
/// with `idm`, every other one drives with SUMO's IDM.
fn busy_three_lane_road(idm: bool) -> Simulation {
    let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
    let road = net.builtin_routes()[0].clone();
    let lane1 = net.lane_id(road[0], 1).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(road);
    let idm_type = d.add_type(crate::insertion::VehicleType {
        car_follow: crate::models::car_following::CarFollowModel::IDM,
        ..Default::default()
    });
    for k in 0..90u32 {
        let mut dep = Departure {
            lane: k % 3,
            speed: 10.0,
            ..Departure::new(0.5 * k as f64, r)
        };
        if idm && k % 2 == 1 {
            dep.vtype = idm_type;
        }
        d.add_departure(dep);
    }
    let cfg = SimConfig {
        seed: 3,
        blockages: vec![Blockage {
            lane: lane1,
            start: 700.0,
            length: 300.0,
            from: 5.0,
            until: None,
        }],
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

/// A busy three-way fork on a hand-built network: `a` (3 lanes, 500 m) leads lane by
/// lane into `b` (3 lanes, 300 m), whose lane 0 alone goes on to `right`, lane 1 to
/// `straight` and lane 2 to `left`; a vehicle every 0.4 s on one of the three routes, so
/// most have to change lanes for their route (best lanes over several edges, junctions).
fn busy_fork() -> Simulation {
    use crate::network::{ConnectionDesc, EdgeDesc, NetworkDesc, NodeDesc};
    let node = |id: &str, x: f64, y: f64| NodeDesc {
        id: id.into(),
        x,
        y,
    };
    let edge = |id: &str, from: &str, to: &str, length: f64, lanes: u32| EdgeDesc {
        id: id.into(),
        from: from.into(),
        to: to.into(),
        length,
        speed: 19.4,
        lanes,
        priority: 0,
        source_lane_offset: 0,
    };
    let desc = NetworkDesc {
        nodes: vec![
            node("s", 0.0, 0.0),
            node("m", 500.0, 0.0),
            node("f", 800.0, 0.0),
            node("l", 800.0, 300.0),
            node("e", 1100.0, 0.0),
            node("r", 800.0, -300.0),
        ],
        edges: vec![
            edge("a", "s", "m", 500.0, 3),
            edge("b", "m", "f", 300.0, 3),
            edge("left", "f", "l", 300.0, 1),
            edge("straight", "f", "e", 300.0, 2),
            edge("right", "f", "r", 300.0, 1),
        ],
        connections: vec![
            ConnectionDesc::new("a", 0, "b", 0),
            ConnectionDesc::new("a", 1, "b", 1),
            ConnectionDesc::new("a", 2, "b", 2),
            ConnectionDesc::new("b", 0, "right", 0),
            ConnectionDesc::new("b", 1, "straight", 0),
            ConnectionDesc::new("b", 2, "left", 0),
        ],
        traffic_lights: vec![],
    };
    let net = Network::from_desc(&desc).unwrap();
    let id = |name: &str| net.edge_by_name(name).unwrap();
    let mut d = Demand::new();
    let routes: Vec<_> = ["right", "straight", "left"]
        .iter()
        .map(|&to| d.add_route(vec![id("a"), id("b"), id(to)]))
        .collect();
    for k in 0..240u32 {
        d.add_departure(Departure {
            lane: (k * 7 / 3) % 3,
            speed: 12.0,
            ..Departure::new(0.4 * k as f64, routes[(k % 3) as usize])
        });
    }
    let cfg = SimConfig {
        seed: 7,
        junction_control: crate::sim::JunctionControl::Builtin(crate::RightOfWay::Network),
        ..SimConfig::default()
    };
    Simulation::new(net, d, cfg).unwrap()
}

/// `steps` steps of `sim`, after each the changer once more over a copy with every
/// decision checked against the reference before it is applied (so that the later ones
/// see the blocked marks, advices and changes of the earlier ones, as in the phase).
fn compare_over(mut sim: Simulation, steps: usize) -> Tally {
    let mut tally = Tally::default();
    for _ in 0..steps {
        sim.step();
        let mut s = sim.clone();
        let road = road!(s);
        let t = &mut tally;
        if s.v.any_idm {
            let cmp = |nb: &Snapshots<true>, d: &Decision| compare(nb, d, t);
            run_with::<true>(&road, &mut s.v, &mut s.lane_q, &mut s.lc, &mut s.stats, cmp);
        } else {
            let cmp = |nb: &Snapshots<false>, d: &Decision| compare(nb, d, t);
            run_with::<false>(&road, &mut s.v, &mut s.lane_q, &mut s.lc, &mut s.stats, cmp);
        }
    }
    tally
}

#[test]
fn fast_and_reference_neighbourhoods_decide_alike() {
    let t = compare_over(busy_three_lane_road(false), 80);
    assert!(t.decisions > 1000, "{t:?}");
    assert!(t.changes > 0 && t.safe > 100 && t.blocked > 100, "{t:?}");
    assert!(t.leader_advices > 0 && t.follower_advices > 0, "{t:?}");
}

/// The same with IDM and Krauss vehicles mixed: the safety check's shortcut is Krauss'
/// test, so it must not answer for an IDM vehicle (whose test is its own secure gap).
#[test]
fn fast_and_reference_neighbourhoods_decide_alike_with_idm() {
    let t = compare_over(busy_three_lane_road(true), 80);
    assert!(t.decisions > 1000, "{t:?}");
    assert!(t.safe > 100 && t.blocked > 100, "{t:?}");
}

#[test]
fn fast_and_reference_neighbourhoods_decide_alike_at_a_fork() {
    let t = compare_over(busy_fork(), 150);
    assert!(t.decisions > 5000, "{t:?}");
    assert!(t.changes > 0 && t.safe > 500 && t.blocked > 100, "{t:?}");
    assert!(t.leader_advices > 0 && t.follower_advices > 0, "{t:?}");
}
