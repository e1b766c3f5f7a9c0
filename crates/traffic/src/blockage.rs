//! Blockages (Table 6.4): a stretch of one road lane closed from a start time for a
//! duration or until the end of the run. An active blockage is a standing obstacle for
//! every vehicle whose front has not yet passed its start; vehicles already inside the
//! stretch when it switches on drive out of it.

use serde::{Deserialize, Serialize};

use crate::error::TrafficError;
use crate::network::{LaneId, Network};

/// A lane closure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Blockage {
    /// Closed road lane.
    pub lane: LaneId,
    /// Start of the closed stretch (m from lane start), >= 0.
    pub start: f64,
    /// Length of the closed stretch (m), > 0; `start + length <= lane length`.
    pub length: f64,
    /// Time (s) from which it is active.
    pub from: f64,
    /// Time (s) at which it is lifted (`None` = until the end).
    #[serde(default)]
    pub until: Option<f64>,
}

impl Blockage {
    /// Whether the blockage is active at time `t`: `from <= t < until`.
    #[inline]
    pub fn active_at(&self, t: f64) -> bool {
        self.from <= t && self.until.is_none_or(|u| t < u)
    }

    /// End of the closed stretch (m).
    pub fn end(&self) -> f64 {
        self.start + self.length
    }

    pub(crate) fn validate(&self, index: usize, net: &Network) -> Result<(), TrafficError> {
        let bad = |field: &str, v: f64, expected| TrafficError::InvalidValue {
            field: format!("blockage {index}.{field}"),
            value: v,
            expected,
        };
        if self.lane.0 as usize >= net.lanes.len() || net.is_internal(self.lane) {
            return Err(TrafficError::UnknownLane {
                context: format!("blockage {index}"),
                lane: self.lane.0,
            });
        }
        if !self.start.is_finite() {
            return Err(bad("start", self.start, "a finite number of metres"));
        }
        if !(self.length.is_finite() && self.length > 0.0) {
            return Err(bad("length", self.length, "> 0 m"));
        }
        if !(self.from.is_finite() && self.from >= 0.0) {
            return Err(bad("from", self.from, ">= 0 s"));
        }
        if let Some(u) = self.until {
            if !(u.is_finite() && u > self.from) {
                return Err(bad("until", u, "> from"));
            }
        }
        let ll = net.lanes[self.lane.0 as usize].length;
        if self.start < 0.0 || self.end() > ll + 1e-9 {
            return Err(TrafficError::BlockageOutsideLane {
                index,
                start: self.start,
                end: self.end(),
                lane_length: ll,
            });
        }
        Ok(())
    }
}
