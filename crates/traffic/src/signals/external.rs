//! Externally controlled traffic lights: a controller outside the simulator (a learned
//! agent, a max-pressure rule, a test) sets the state of a light's links, as TraCI's
//! `trafficlight.setRedYellowGreenState` does in SUMO. From the next step on the light
//! shows that state and its own program no longer runs, until the controller sets
//! another state or hands the light back to its program
//! ([`Simulation::release_signal`](crate::Simulation::release_signal)).
//!
//! This file owns the state of the external control ([`External`]: which lights are
//! taken over and what they show) and the validation of a state string against a
//! program ([`parse_state`]); the simulation's signal stage (`sim/signals.rs`) applies
//! it each step in place of the program, and the public API is on
//! [`Simulation`](crate::Simulation): `set_signal_state`, `set_signal_links`,
//! `release_signal`, `signal_links`. Setting a state allocates nothing (the buffers
//! are sized by the programs up front).

use super::{LinkState, Program};
use crate::error::TrafficError;

/// Which lights an external controller holds and the link states it set.
#[derive(Clone, Debug, Default)]
pub(crate) struct External {
    /// Per program: whether it is externally controlled.
    pub held: Vec<bool>,
    /// Per program: the state set last (one entry per link index).
    pub states: Vec<Vec<LinkState>>,
    /// Per program: a state was set since the signal stage last applied it.
    pub pending: Vec<bool>,
    /// Room to parse a state string into (the widest program's link count).
    pub scratch: Vec<LinkState>,
}

impl External {
    /// Nothing held; buffers sized for `programs`.
    pub fn new(programs: &[Program]) -> Self {
        External {
            held: vec![false; programs.len()],
            states: programs
                .iter()
                .map(|p| vec![LinkState::Red; p.width()])
                .collect(),
            pending: vec![false; programs.len()],
            scratch: vec![LinkState::Red; programs.iter().map(Program::width).max().unwrap_or(0)],
        }
    }
}

/// The link states of the state string `state` (one character per link index, SUMO's
/// `G g y Y r R u s o O`) for program `prog`, written into `out` (`prog.width()` long);
/// an error names the light and the first bad character or the length.
pub fn parse_state(prog: &Program, state: &str, out: &mut [LinkState]) -> Result<(), TrafficError> {
    let field = || format!("traffic light '{}'.state", prog.name);
    let n = state.chars().count();
    if n != prog.width() || out.len() != n {
        return Err(TrafficError::InvalidSignal {
            field: field(),
            message: format!(
                "\"{state}\" has {n} links, the light controls {}",
                prog.width()
            ),
        });
    }
    for (o, c) in out.iter_mut().zip(state.chars()) {
        *o = LinkState::from_signal_char(c).ok_or_else(|| TrafficError::InvalidSignal {
            field: field(),
            message: format!("'{c}' is not a signal state (allowed: G g y Y r R u s o O)"),
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::{PhaseDesc, TrafficLightDesc};

    #[test]
    fn state_strings_are_checked_against_the_program() {
        let p = Program::from_desc(&TrafficLightDesc {
            id: "A".into(),
            phases: vec![PhaseDesc {
                duration: 5.0,
                state: "Gr".into(),
                ..PhaseDesc::default()
            }],
            ..TrafficLightDesc::default()
        })
        .unwrap();
        let mut out = [LinkState::Red; 2];
        parse_state(&p, "yG", &mut out).unwrap();
        assert_eq!(out, [LinkState::Yellow, LinkState::Major]);
        let e = parse_state(&p, "G", &mut out).unwrap_err().to_string();
        assert!(e.contains("'A'.state") && e.contains("controls 2"), "{e}");
        let e = parse_state(&p, "Gx", &mut out).unwrap_err().to_string();
        assert!(e.contains("'x'"), "{e}");
    }
}
