//! Generalised advantage estimation (Schulman et al. 2016) over per-agent trajectories
//! stored interleaved in one buffer.
//!
//! Agents appear and vanish at any step, so one flat buffer holds the transitions of many
//! agents in collection order. Each transition links to the same agent's next transition
//! (`next[t] > t`) or has none; without one it either **terminated** (the agent arrived:
//! the future is worth 0) or was **cut off** (truncated by the episode's step limit, or
//! by the end of the rollout: the future is worth `bootstrap[t]`, the value of the final
//! observation).

/// `next[t]` of a transition with no successor in the buffer.
pub const NO_NEXT: u32 = u32::MAX;

/// GAE(λ) advantages and λ-returns (`ret = adv + value`) for every transition.
///
/// `δ_t = r_t + γ·V_next − V_t` with `V_next = values[next[t]]`, or 0 if terminal, or
/// `bootstrap[t]` if cut off; `A_t = δ_t + γλ·A_next` (`A_next` = 0 without successor).
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    next: &[u32],
    terminal: &[bool],
    bootstrap: &[f32],
    gamma: f32,
    lambda: f32,
    adv: &mut [f32],
    ret: &mut [f32],
) {
    let n = rewards.len();
    for t in (0..n).rev() {
        let (next_value, next_adv) = if next[t] != NO_NEXT {
            let k = next[t] as usize;
            debug_assert!(k > t, "a successor comes later in the buffer");
            (values[k], adv[k])
        } else if terminal[t] {
            (0.0, 0.0)
        } else {
            (bootstrap[t], 0.0)
        };
        let delta = rewards[t] + gamma * next_value - values[t];
        adv[t] = delta + gamma * lambda * next_adv;
        ret[t] = adv[t] + values[t];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two agents interleaved: A acts at buffer rows 0, 1, 3, 4 and is truncated after its
    /// 4th step (bootstrap V(final obs) = 4); B acts once at row 2 and terminates.
    /// γ = λ = 0.5, so γλ = 0.25.
    ///
    /// A: r = [1, 2, 0, 1], V = [2, 1, 2, 1]
    ///   δ3 = 1 + 0.5·4 − 1 = 2        A3 = 2
    ///   δ2 = 0 + 0.5·1 − 2 = −1.5     A2 = −1.5 + 0.25·2    = −1
    ///   δ1 = 2 + 0.5·2 − 1 = 2        A1 = 2 + 0.25·(−1)    = 1.75
    ///   δ0 = 1 + 0.5·1 − 2 = −0.5     A0 = −0.5 + 0.25·1.75 = −0.0625
    ///   returns = A + V = [1.9375, 2.75, 1, 3]
    /// B: r = 1, V = 0.5, terminal: δ = 1 − 0.5 = 0.5 = A, return 1.
    #[test]
    fn hand_computed_four_steps_with_truncation() {
        let rewards = [1.0, 2.0, 1.0, 0.0, 1.0];
        let values = [2.0, 1.0, 0.5, 2.0, 1.0];
        let next = [1, 3, NO_NEXT, 4, NO_NEXT];
        let terminal = [false, false, true, false, false];
        let bootstrap = [0.0, 0.0, 99.0, 0.0, 4.0];
        let mut adv = [0.0; 5];
        let mut ret = [0.0; 5];
        gae(
            &rewards, &values, &next, &terminal, &bootstrap, 0.5, 0.5, &mut adv, &mut ret,
        );
        assert_eq!(adv, [-0.0625, 1.75, 0.5, -1.0, 2.0]);
        assert_eq!(ret, [1.9375, 2.75, 1.0, 1.0, 3.0]);
    }

    #[test]
    fn lambda_one_gives_discounted_returns() {
        // Monte-Carlo returns when λ = 1: G = r0 + γ r1 + γ² r2 (terminal).
        let mut adv = [0.0; 3];
        let mut ret = [0.0; 3];
        gae(
            &[1.0, 1.0, 1.0],
            &[0.3, 0.2, 0.1],
            &[1, 2, NO_NEXT],
            &[false, false, true],
            &[0.0; 3],
            0.5,
            1.0,
            &mut adv,
            &mut ret,
        );
        assert_eq!(ret, [1.75, 1.5, 1.0]);
    }
}
