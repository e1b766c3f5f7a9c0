//! The changer's fast neighbourhood against the reference one: on a busy seeded
//! three-lane road with a closure, every answer the model may ask for and every
//! decision are the same, bit for bit; the split cursors are exact from any start.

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
fn compare(nb: &Snapshots, d: &Decision, tally: &mut Tally) {
    let own = nb.own();
    let walk = Walk::new(
        nb.road, nb.vs, nb.lane_q, nb.blocked, nb.v, nb.first, own.lanes, own.decay,
    );
    assert_eq!(format!("{:?}", walk.own()), format!("{own:?}"));
    let p = own.car.pos;
    for k in 0..own.lanes {
        assert_eq!(
            answers(&walk, k),
            answers(nb, k),
            "vehicle {}, lane {k}",
            nb.v
        );
        tally.safe += usize::from(k != own.lane && nb.check(k).is_ok());
        let lane = (nb.first + k) as usize;
        let split = road::split_index(&nb.lane_q[lane], &nb.vs.pos, p);
        let snap = &nb.lanes[lane];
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
        nb.v
    );
    tally.decisions += 1;
    tally.changes += usize::from(d.change != LaneChange::Stay);
    tally.blocked += usize::from(d.blocked);
    tally.leader_advices += usize::from(d.leader.is_some());
    tally.follower_advices += usize::from(d.follower.is_some());
}

/// 90 vehicles on a 1000 m three-lane road whose middle lane closes from 700 m at 5 s.
fn busy_three_lane_road() -> Simulation {
    let net = Network::straight_road(3, 1000.0, 20.0).unwrap();
    let road = net.builtin_routes()[0].clone();
    let lane1 = net.lane_id(road[0], 1).unwrap();
    let mut d = Demand::new();
    let r = d.add_route(road);
    for k in 0..90u32 {
        d.add_departure(Departure {
            lane: k % 3,
            speed: 10.0,
            ..Departure::new(0.5 * k as f64, r)
        });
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

#[test]
fn fast_and_reference_neighbourhoods_decide_alike() {
    let mut sim = busy_three_lane_road();
    let mut tally = Tally::default();
    for _ in 0..80 {
        sim.step();
        // The changer once more over a copy, each decision checked before it is applied
        // (so that the later ones see the blocked marks, advices and changes of the
        // earlier ones, as in the phase).
        let mut s = sim.clone();
        let road = road!(s);
        run_with(
            &road,
            &mut s.v,
            &mut s.lane_q,
            &mut s.lc,
            &mut s.stats,
            |nb, d| compare(nb, d, &mut tally),
        );
    }
    let t = &tally;
    assert!(t.decisions > 1000, "{t:?}");
    assert!(t.changes > 0 && t.safe > 100 && t.blocked > 100, "{t:?}");
    assert!(t.leader_advices > 0 && t.follower_advices > 0, "{t:?}");
}
