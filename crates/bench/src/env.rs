//! Agent-steps per second of a random policy on each scenario, single environment and
//! vectorised over 2 threads (`pherl bench env`; the criterion bench `env_step` shares
//! the case builders; moved here from `pherl_env::bench`). An agent-step is one action of one active agent; the time
//! includes the simulator step, the field update, observation, mask and reward
//! building, and episode resets.

use std::time::Instant;

use pherl_env::config::{GridConfig, HighwayConfig, IntersectionConfig, ScenarioConfig};
use pherl_env::{EnvError, MultiAgentEnv, ScenarioEnv, StepOut, VecEnv, make_env, make_vec_env};

/// One benchmark case.
#[derive(Debug, Clone)]
pub struct BenchCase {
    /// Case name, e.g. `highway-3l-100a/single`.
    pub name: String,
    /// The scenario.
    pub config: ScenarioConfig,
    /// Environment copies (1 = a single env stepped directly).
    pub copies: usize,
    /// Threads stepping the copies.
    pub threads: usize,
}

/// Result of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvBenchResult {
    /// Case name.
    pub case: String,
    /// Agent-steps per second (all threads together).
    pub agent_steps_per_sec: f64,
    /// Agent-steps per second per thread.
    pub agent_steps_per_sec_per_thread: f64,
    /// Environment steps per second (all copies together).
    pub env_steps_per_sec: f64,
    /// Agent-steps measured.
    pub agent_steps: u64,
    /// Wall time measured (s).
    pub seconds: f64,
    /// CPU time of the process over the measurement (s, all threads; `None` where
    /// `/proc/self/stat` is unavailable). Robust to other processes sharing the cores.
    pub cpu_seconds: Option<f64>,
    /// Agent-steps per CPU-second: the per-core rate, independent of machine load.
    pub agent_steps_per_cpu_sec: Option<f64>,
    /// Threads used.
    pub threads: usize,
    /// Copies stepped.
    pub copies: usize,
}

/// The highway of the benchmark target: 3 lanes, 1000 m, 100 agents, one blockage.
pub fn highway_case_config() -> ScenarioConfig {
    ScenarioConfig::Highway(HighwayConfig::default())
}

/// The benchmark cases: each scenario (thesis defaults), single and 8 copies on 2 threads.
pub fn cases() -> Vec<BenchCase> {
    let scen = [
        ("highway-3l-1000m-100a", highway_case_config()),
        (
            "intersection-100a",
            ScenarioConfig::Intersection(IntersectionConfig::default()),
        ),
        ("grid-2x2-100a", ScenarioConfig::Grid(GridConfig::default())),
    ];
    let mut v = Vec::new();
    for (name, config) in scen {
        v.push(BenchCase {
            name: format!("{name}/single"),
            config: config.clone(),
            copies: 1,
            threads: 1,
        });
        v.push(BenchCase {
            name: format!("{name}/vec8-2threads"),
            config,
            copies: 8,
            threads: 2,
        });
    }
    v
}

/// A tiny deterministic generator for the random policy (xorshift64*), so that the
/// policy costs next to nothing.
#[derive(Debug, Clone)]
pub struct FastRng(u64);

impl FastRng {
    /// Seeded generator (seed 0 is remapped).
    pub fn new(seed: u64) -> Self {
        FastRng(seed | 1)
    }
    /// Uniform in `0..n`.
    #[inline]
    pub fn below(&mut self, n: u32) -> u32 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (((x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 32) * u64::from(n)) >> 32) as u32
    }
}

/// Fills `actions` uniformly at random (legal or not) for the active slots of `out`.
#[inline]
pub fn random_policy(
    rng: &mut FastRng,
    out: &StepOut,
    action_count: usize,
    actions: &mut [u32],
) -> u64 {
    let mut n = 0;
    for (a, &act) in actions.iter_mut().zip(&out.active) {
        if act {
            *a = rng.below(action_count as u32);
            n += 1;
        }
    }
    n
}

/// Runs one random-policy episode of `env` from `seed`; returns the agent-steps taken.
pub fn run_episode(
    env: &mut ScenarioEnv,
    out: &mut StepOut,
    actions: &mut [u32],
    rng: &mut FastRng,
    seed: u64,
) -> u64 {
    let a = env.spec().action_count;
    env.reset(seed, out);
    let mut n = 0;
    while !out.episode_done {
        n += random_policy(rng, out, a, actions);
        env.step(actions, out);
    }
    n
}

/// CPU time (user + system) of this process so far, from `/proc/self/stat` (Linux).
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces):
    // state is field 3, utime field 14, stime field 15 (1-based).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // Clock ticks per second: 100 on every Linux configuration in practice (USER_HZ).
    Some((utime + stime) / 100.0)
}

/// Runs `case` for at least `min_seconds` (whole episodes for a single env).
pub fn run_case(case: &BenchCase, min_seconds: f64) -> Result<EnvBenchResult, EnvError> {
    let mut rng = FastRng::new(0x5EED);
    let start;
    let cpu0;
    let mut agent_steps = 0u64;
    let mut env_steps = 0u64;
    if case.copies <= 1 {
        let mut env = make_env(&case.config)?;
        let spec = env.spec().clone();
        let mut out = StepOut::new(&spec);
        let mut actions = vec![0u32; spec.num_slots];
        run_episode(&mut env, &mut out, &mut actions, &mut rng, 0); // warm-up
        cpu0 = process_cpu_seconds();
        start = Instant::now();
        let mut seed = 1;
        loop {
            agent_steps += run_episode(&mut env, &mut out, &mut actions, &mut rng, seed);
            env_steps += u64::from(out.step);
            seed += 1;
            if start.elapsed().as_secs_f64() >= min_seconds {
                break;
            }
        }
    } else {
        let mut v = make_vec_env(&case.config, case.copies, 1, case.threads)?;
        let spec = v.spec().clone();
        let a = spec.action_count;
        let n = spec.num_slots;
        let mut actions = vec![0u32; n * v.len()];
        v.reset();
        let step = |v: &mut VecEnv<ScenarioEnv>, actions: &mut [u32], rng: &mut FastRng| {
            let mut k = 0;
            for (i, o) in v.outs().iter().enumerate() {
                if !o.episode_done {
                    k += random_policy(rng, o, a, &mut actions[i * n..(i + 1) * n]);
                }
            }
            v.step(actions);
            k
        };
        for _ in 0..200 {
            step(&mut v, &mut actions, &mut rng);
        }
        cpu0 = process_cpu_seconds();
        start = Instant::now();
        loop {
            for _ in 0..50 {
                agent_steps += step(&mut v, &mut actions, &mut rng);
                env_steps += v.len() as u64;
            }
            if start.elapsed().as_secs_f64() >= min_seconds {
                break;
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let cpu_seconds = match (cpu0, process_cpu_seconds()) {
        (Some(a), Some(b)) if b > a => Some(b - a),
        _ => None,
    };
    let rate = agent_steps as f64 / seconds;
    Ok(EnvBenchResult {
        case: case.name.clone(),
        agent_steps_per_sec: rate,
        agent_steps_per_sec_per_thread: rate / case.threads.max(1) as f64,
        env_steps_per_sec: env_steps as f64 / seconds,
        agent_steps,
        seconds,
        cpu_seconds,
        agent_steps_per_cpu_sec: cpu_seconds.map(|c| agent_steps as f64 / c),
        threads: case.threads,
        copies: case.copies,
    })
}

/// Runs every case of [`cases`] for at least `min_seconds_per_case` each.
pub fn run_env_benchmarks(min_seconds_per_case: f64) -> Result<Vec<EnvBenchResult>, EnvError> {
    cases()
        .iter()
        .map(|c| run_case(c, min_seconds_per_case))
        .collect()
}

impl EnvBenchResult {
    /// One JSON object (one line): `case`, `agent_steps_per_sec` and the other fields.
    pub fn to_json_line(&self) -> String {
        format!(
            "{{\"case\":\"{}\",\"agent_steps_per_sec\":{:.1},\"agent_steps_per_sec_per_thread\":{:.1},\"agent_steps_per_cpu_sec\":{},\"env_steps_per_sec\":{:.1},\"agent_steps\":{},\"seconds\":{:.3},\"cpu_seconds\":{},\"threads\":{},\"copies\":{}}}",
            self.case,
            self.agent_steps_per_sec,
            self.agent_steps_per_sec_per_thread,
            json_opt(self.agent_steps_per_cpu_sec, 1),
            self.env_steps_per_sec,
            self.agent_steps,
            self.seconds,
            json_opt(self.cpu_seconds, 3),
            self.threads,
            self.copies
        )
    }
}

fn json_opt(x: Option<f64>, decimals: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.decimals$}"),
        _ => "null".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_benchmark_runs_every_case() {
        for c in cases() {
            let r = run_case(&c, 0.0).unwrap();
            assert!(r.agent_steps > 0, "{}", r.case);
            assert!(r.to_json_line().starts_with("{\"case\":"));
        }
    }

    #[test]
    fn fast_rng_is_uniform_enough() {
        let mut r = FastRng::new(3);
        let mut h = [0u32; 3];
        for _ in 0..30_000 {
            h[r.below(3) as usize] += 1;
        }
        assert!(h.iter().all(|&c| (9_000..11_000).contains(&c)), "{h:?}");
    }
}
