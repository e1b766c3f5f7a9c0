//! Phase 0, blockage onset: for each blockage switching on in this step, the vehicles on
//! its lane that can no longer stop comfortably before it may pass it (like those
//! already inside). Owns nothing; writes only the vehicles' `pass_blk`.

use super::road::{LaneQueues, Road};
use crate::krauss;
use crate::vehicles::VehicleStore;

/// Marks the vehicles that may pass a blockage switching on now (`v.pass_blk`).
pub(crate) fn run(road: &Road, lanes: &LaneQueues, v: &mut VehicleStore) {
    let (t, dt) = (road.time, road.dt);
    for (bi, bl) in road.blockages.iter().enumerate() {
        if !bl.active_at(t) || bl.active_at(t - dt) {
            continue;
        }
        for &w in &lanes[bl.lane.0 as usize] {
            let w = w as usize;
            let d = bl.start - v.pos[w];
            if d < -1e-9 {
                continue;
            }
            let (s, b) = (v.speed[w], v.decel[w]);
            let vs = krauss::stop_speed(d - v.min_gap[w], b, dt);
            if vs < s - b * dt - 1e-9 {
                v.pass_blk[w] = bi as u32;
            }
        }
    }
}
