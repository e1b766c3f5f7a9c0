//! Phase 1b, signals: each traffic light's program is advanced to the step's time and
//! the state of every link it controls is set ([`SignalState::link`]); a link no light
//! controls keeps its static state. The foe visibility of a signalized link follows its
//! state (a minor `g` link approaches slowly, a major `G` link does not). Reads the
//! network and the clock; writes [`SignalState`] and the per-connection visibility.
//! The programs themselves are `crate::signals`.

use crate::network::Network;
use crate::signals::LinkState;

/// The current state of every link and the position of every program.
#[derive(Clone, Debug)]
pub(crate) struct SignalState {
    /// Per connection: its state now.
    pub link: Vec<LinkState>,
    /// Per program: its current phase.
    pub phase: Vec<u32>,
    /// Per program: the time at which its current phase ends (s).
    pub next_switch: Vec<f64>,
    /// Per connection: its foe visibility (m) while it is minor.
    pub vis: Vec<f64>,
}

impl SignalState {
    /// Every link in its static state; programs not started (the first step sets them).
    pub fn new(net: &Network, vis: Vec<f64>) -> Self {
        SignalState {
            link: net.connections.iter().map(|c| c.state).collect(),
            phase: vec![0; net.programs.len()],
            next_switch: vec![f64::NEG_INFINITY; net.programs.len()],
            vis,
        }
    }
}

/// Sets the links of every program whose phase ended by `time`, and their visibility
/// (`minor_vis`: the visibility where the link is minor, else negative).
pub(crate) fn run(net: &Network, time: f64, st: &mut SignalState, minor_vis: &mut [f64]) {
    for (p, prog) in net.programs.iter().enumerate() {
        // A small tolerance: phase ends are sums of step lengths (0.1 s steps).
        if time + 1e-9 < st.next_switch[p] {
            continue;
        }
        let (k, end) = prog.phase_at(time + 1e-9);
        st.phase[p] = k as u32;
        st.next_switch[p] = end;
        for &(idx, c) in &prog.links {
            let s = prog.states[k][idx as usize];
            st.link[c as usize] = s;
            minor_vis[c as usize] = if s.is_major() {
                -1.0
            } else {
                st.vis[c as usize]
            };
        }
    }
}
