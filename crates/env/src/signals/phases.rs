//! A traffic light as sumo-rl drives it: the green phases and the yellow transitions
//! built from its `<tlLogic>` ([`SignalPhases::from_program`]), and the per-light state
//! machine that turns "next green phase" actions into the states shown each second
//! ([`Controller`]). Pure functions of the program and the actions; the env
//! (`signals/mod.rs`) shows the states through the simulator's external control.
//!
//! sumo-rl 1.4.5, `sumo_rl/environment/traffic_signal.py`:
//! - `_build_phases`: a phase is green when its state has no `y` and is not all `r`/`s`
//!   (`"y" not in state and state.count("r") + state.count("s") != len(state)`); for every
//!   ordered pair `(i, j)` of different greens the yellow state has `y` where `i` is
//!   `G`/`g` and `j` is `r`/`s`, and `i`'s character elsewhere;
//! - `set_next_phase`: an action equal to the current green, or taken while
//!   `time_since_last_phase_change < yellow_time + min_green`, keeps the current green;
//!   otherwise the yellow `(current, new)` is shown at once, the counter restarts and the
//!   new green becomes current; with `enforce_max_green` (not in 1.4.5, which ignores
//!   `max_green`; later versions, off by default) keeping a green that has lasted
//!   `max_green` switches to the next one;
//! - `update` (each simulation second): the counter counts up; a yellow ends after
//!   `yellow_time`, showing the current green.

use pherl_traffic::{LinkState, Program};

/// The greens of a light and its yellow transitions, as sumo-rl builds them.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalPhases {
    /// The green phases' states, as characters (`G g r s ...`), in program order.
    pub greens: Vec<String>,
    /// Their index in the program's phases.
    pub program_phase: Vec<usize>,
    /// The green phases' link states.
    pub green_links: Vec<Vec<LinkState>>,
    /// Yellow of `(i, j)` at `i * n + j` (empty for `i == j`), as characters.
    pub yellows: Vec<String>,
    /// The same as link states.
    pub yellow_links: Vec<Vec<LinkState>>,
}

impl SignalPhases {
    /// The greens and yellows of `prog` (sumo-rl's `_build_phases`); `None` when the
    /// program has no green phase.
    pub fn from_program(prog: &Program) -> Option<SignalPhases> {
        let states: Vec<String> = prog
            .chars
            .iter()
            .map(|c| String::from_utf8_lossy(c).into_owned())
            .collect();
        Self::from_states(&states)
    }

    /// [`Self::from_program`] over the phases' state strings.
    pub fn from_states(states: &[String]) -> Option<SignalPhases> {
        let mut greens = Vec::new();
        let mut program_phase = Vec::new();
        for (k, s) in states.iter().enumerate() {
            let n = s.chars().count();
            let red = s.chars().filter(|&c| c == 'r' || c == 's').count();
            if !s.contains('y') && red != n {
                greens.push(s.clone());
                program_phase.push(k);
            }
        }
        if greens.is_empty() {
            return None;
        }
        let n = greens.len();
        let mut yellows = vec![String::new(); n * n];
        for (i, p1) in greens.iter().enumerate() {
            for (j, p2) in greens.iter().enumerate() {
                if i != j {
                    yellows[i * n + j] = yellow_state(p1, p2);
                }
            }
        }
        let links = |s: &String| -> Vec<LinkState> {
            s.chars()
                .map(|c| LinkState::from_signal_char(c).unwrap_or(LinkState::Red))
                .collect()
        };
        Some(SignalPhases {
            green_links: greens.iter().map(links).collect(),
            yellow_links: yellows.iter().map(links).collect(),
            greens,
            program_phase,
            yellows,
        })
    }

    /// Number of green phases (the action count of the light).
    pub fn count(&self) -> usize {
        self.greens.len()
    }

    /// The link states of what `shown` names.
    pub fn links(&self, shown: Shown) -> &[LinkState] {
        match shown {
            Shown::Green(g) => &self.green_links[g],
            Shown::Yellow { from, to } => &self.yellow_links[from * self.count() + to],
        }
    }
}

/// sumo-rl's yellow between greens `p1` and `p2`: `y` where `p1` is `G`/`g` and `p2` is
/// `r`/`s`, `p1`'s character elsewhere.
pub fn yellow_state(p1: &str, p2: &str) -> String {
    p1.chars()
        .zip(p2.chars())
        .map(|(a, b)| {
            if matches!(a, 'G' | 'g') && matches!(b, 'r' | 's') {
                'y'
            } else {
                a
            }
        })
        .collect()
}

/// What a light shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shown {
    /// Green phase `g` (index among the greens).
    Green(usize),
    /// The yellow from green `from` to green `to`.
    Yellow {
        /// The green it ends.
        from: usize,
        /// The green it leads to.
        to: usize,
    },
}

/// The timing of every light, in simulation steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Steps between decisions (`delta_time`).
    pub delta: u32,
    /// Steps of yellow (`yellow_time`).
    pub yellow: u32,
    /// Steps of green before a change is allowed (`min_green`).
    pub min_green: u32,
    /// Steps of green after which keeping it switches to the next (`max_green`), with
    /// `enforce_max_green`.
    pub max_green: u32,
    /// Whether `max_green` is enforced.
    pub enforce_max_green: bool,
}

/// One light's state (sumo-rl's `green_phase`, `is_yellow`,
/// `time_since_last_phase_change`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Controller {
    /// The current green (the one a yellow leads to while yellow).
    pub green: usize,
    /// Whether the yellow towards `green` is shown.
    pub is_yellow: bool,
    /// Steps since the last change (the start of the last yellow), or since the start.
    pub since: u32,
}

impl Controller {
    /// Whether a change of green is allowed now (sumo-rl's min-green condition; also
    /// the observation's min-green flag).
    pub fn min_green_passed(&self, t: &Timing) -> bool {
        self.since >= t.yellow + t.min_green
    }

    /// Whether keeping the current green now switches to the next one (enforced max
    /// green).
    pub fn max_green_reached(&self, t: &Timing) -> bool {
        t.enforce_max_green && self.since >= t.max_green
    }

    /// The green that action `action` leads to (`n` greens): the action itself when
    /// legal, else the current green — or, past an enforced max green, the next one.
    pub fn target(&self, action: usize, n: usize, t: &Timing) -> usize {
        let mut a = if action < n { action } else { self.green };
        if a == self.green && self.max_green_reached(t) {
            a = (self.green + 1) % n;
        }
        if a == self.green || !self.min_green_passed(t) {
            self.green
        } else {
            a
        }
    }

    /// A decision (sumo-rl's `set_next_phase`): returns what to show from the next step.
    pub fn decide(&mut self, action: usize, n: usize, t: &Timing) -> Shown {
        let to = self.target(action, n, t);
        if to == self.green {
            Shown::Green(self.green)
        } else {
            let from = self.green;
            self.green = to;
            self.is_yellow = true;
            self.since = 0;
            Shown::Yellow { from, to }
        }
    }

    /// One simulation step went by (sumo-rl's `update`): returns the green to show when a
    /// yellow just ended.
    pub fn tick(&mut self, t: &Timing) -> Option<Shown> {
        self.since += 1;
        if self.is_yellow && self.since == t.yellow {
            self.is_yellow = false;
            return Some(Shown::Green(self.green));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn grid4x4_like() -> Vec<String> {
        [
            "GGrrsG", "yyrrsy", "rrGGsr", "rryysr", "rrrrss", "GgrrsG", "yyrrsy",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    #[test]
    fn greens_and_yellows_are_built_as_sumo_rl_builds_them() {
        let p = SignalPhases::from_states(&grid4x4_like()).unwrap();
        // No `y`, not all red: phases 0, 2 and 5; the all-red phase 4 is not green.
        assert_eq!(p.greens, ["GGrrsG", "rrGGsr", "GgrrsG"]);
        assert_eq!(p.program_phase, [0, 2, 5]);
        assert_eq!(p.yellows[1], "yyrrsy"); // 0 -> 1
        assert_eq!(p.yellows[3], "rryysr"); // 1 -> 0
        // 0 -> 2: links green in both stay green.
        assert_eq!(p.yellows[2], "GGrrsG");
        assert_eq!(p.yellows[0], "");
        assert!(SignalPhases::from_states(&["rrs".into(), "yyr".into()]).is_none());
    }

    const T: Timing = Timing {
        delta: 5,
        yellow: 2,
        min_green: 5,
        max_green: 50,
        enforce_max_green: false,
    };

    #[test]
    fn a_change_waits_for_yellow_plus_min_green() {
        let mut c = Controller::default();
        // sumo-rl: an action at 0 s and at 5 s is ignored (5 < 2 + 5), taken at 10 s.
        assert_eq!(c.decide(1, 2, &T), Shown::Green(0));
        (0..5).for_each(|_| assert_eq!(c.tick(&T), None));
        assert_eq!(c.decide(1, 2, &T), Shown::Green(0));
        (0..5).for_each(|_| assert_eq!(c.tick(&T), None));
        assert_eq!(c.decide(1, 2, &T), Shown::Yellow { from: 0, to: 1 });
        assert_eq!(c.tick(&T), None);
        assert_eq!(c.tick(&T), Some(Shown::Green(1)));
        let e = Timing {
            enforce_max_green: true,
            max_green: 8,
            ..T
        };
        let mut c = Controller {
            since: 8,
            ..Controller::default()
        };
        assert_eq!(c.decide(0, 3, &e), Shown::Yellow { from: 0, to: 1 });
    }

    /// Runs `actions` through a controller stepping like the env (a decision, then
    /// `delta` ticks) and returns what was shown at each step.
    fn shown(actions: &[usize], n: usize, t: &Timing) -> Vec<Shown> {
        let mut c = Controller::default();
        let mut out = Vec::new();
        for &a in actions {
            let mut now = c.decide(a, n, t);
            for _ in 0..t.delta {
                out.push(now);
                if let Some(s) = c.tick(t) {
                    now = s;
                }
            }
        }
        out
    }

    proptest! {
        #[test]
        fn yellow_separates_different_greens_and_greens_last_min_green(
            actions in proptest::collection::vec(0usize..4, 1..80),
            yellow in 1u32..4,
            extra in 1u32..6,
            min_green in 1u32..12,
            enforce in any::<bool>(),
        ) {
            let t = Timing {
                delta: yellow + extra,
                yellow,
                min_green,
                max_green: min_green + 10,
                enforce_max_green: enforce,
            };
            let s = shown(&actions, 4, &t);
            let mut green_run = 0u32;
            let mut first = true;
            let mut last_green = 0;
            let mut k = 0;
            while k < s.len() {
                match s[k] {
                    Shown::Green(g) => {
                        prop_assert_eq!(g, last_green, "a green followed another without yellow at {}", k);
                        green_run += 1;
                        k += 1;
                    }
                    Shown::Yellow { from, to } => {
                        prop_assert_eq!(from, last_green);
                        prop_assert_ne!(from, to);
                        // The green before lasted min_green (the first one yellow +
                        // min_green: the counter starts at the episode's start).
                        let need = if first { yellow + min_green } else { min_green };
                        prop_assert!(green_run >= need, "green of {} steps < {}", green_run, need);
                        // Exactly `yellow` steps of this yellow (unless the run ends).
                        let run = s[k..].iter().take_while(|&&x| x == s[k]).count() as u32;
                        prop_assert!(run == yellow || k + run as usize == s.len(), "yellow of {}", run);
                        k += run as usize;
                        last_green = to;
                        green_run = 0;
                        first = false;
                    }
                }
            }
        }
    }
}
