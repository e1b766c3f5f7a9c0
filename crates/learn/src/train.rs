//! The training loop: vectorised envs, evaluation on separate seeds, early stopping
//! (§6.4.1: 5 evaluations without improvement), atomic checkpoints, bit-identical
//! resume, metrics as CSV and JSON lines, progress display.
//!
//! **Segments.** A run is cut into segments of `eval_every` agent-steps. Each segment
//! builds fresh env copies (`make_env(i)`) seeded from `(seed, segment)`, runs whole
//! learner iterations until the segment's step count is reached, evaluates, and writes
//! a checkpoint. Episodes still running at a segment's end are cut there (PPO
//! bootstraps them; TD3's transitions are complete). Because a segment starts from the
//! checkpointed learner state and freshly seeded envs, a run killed and resumed from its
//! last checkpoint computes exactly what the uninterrupted run computes — without
//! serialising the simulator.
//!
//! **Evaluation** runs `eval_episodes` greedy (or, with `eval_stochastic`, sampled PPO)
//! episodes with the same seeds every time
//! (derived from `seed`, disjoint from training episodes), in parallel across env copies;
//! the score is the mean over episodes of the episode reward summed over all agents
//! (RLlib's `episode_reward_mean`). The best-scoring policy is saved as
//! `best.safetensors`.
//!
//! Files in the output directory: `checkpoint.safetensors`, `best.safetensors`,
//! `config.resolved.yaml`, `metrics.csv`, `metrics.jsonl`.

use crate::checkpoint::{self, BEST_POLICY_FILE, CHECKPOINT_FILE, MAX_STEPS, PolicyHeader};
use crate::config::LearnConfig;
use crate::config::new_learner;
use crate::error::LearnError;
use crate::policy::Policy;
use crate::rollout::EpisodeTracker;
use crate::tensors::{Scalars, Tensors};
use pherl_env_api::{EnvSpec, MultiAgentEnv, StepOut, VecEnv, episode_seed};
use pherl_util::{NoProgress, Progress};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// One logged row of `metrics.csv` / `metrics.jsonl`.
type Row = Vec<(String, f64)>;

/// Options of a training call that never change its results.
#[derive(Clone, Copy)]
pub struct TrainOptions<'a> {
    /// Where progress goes (the `pherl` command line shows a bar or lines; the default,
    /// [`NoProgress`], shows nothing). One job, `train`, counted in agent-steps.
    pub progress: &'a dyn Progress,
    /// On resume, accept a config that differs from the checkpoint's in any key but the
    /// [`STRUCTURAL_KEYS`] (the user asked for it: `pherl train --force`, which records the
    /// change). Off by default: any difference but `total_steps` and `threads` is refused.
    pub accept_config_changes: bool,
}

/// Learner keys that cannot change on resume, even with
/// [`TrainOptions::accept_config_changes`]: they fix the algorithm, the method, the
/// networks' shapes and the replay buffer the checkpoint holds.
pub const STRUCTURAL_KEYS: [&str; 8] = [
    "algorithm",
    "pheromone_integration",
    "ppo.hidden",
    "ppo.activation",
    "td3.hidden",
    "td3.activation",
    "td3.discrete",
    "td3.buffer_size",
];

impl Default for TrainOptions<'_> {
    fn default() -> Self {
        TrainOptions {
            progress: &NoProgress,
            accept_config_changes: false,
        }
    }
}

/// How a training call shares the machine with others: never changes its results (see
/// [`train_with`]). The default uses `cfg.threads` and cannot be cancelled.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunControl<'a> {
    /// Threads for env stepping, evaluation episodes and SGD, in place of the config's
    /// `threads` (0: the config's). Not recorded: the checkpoint and
    /// `config.resolved.yaml` keep the config's value, so a run is byte-identical
    /// whichever thread count it ran on.
    pub threads: usize,
    /// Checked after every learner iteration: once it is set, training returns
    /// [`LearnError::Cancelled`]. The last checkpoint stays; a later call resumes from it.
    pub cancel: Option<&'a std::sync::atomic::AtomicBool>,
}

impl std::fmt::Debug for TrainOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainOptions").finish_non_exhaustive()
    }
}

/// One evaluation during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Agent-steps trained when it ran.
    pub steps: u64,
    /// Iterations done when it ran.
    pub iteration: u64,
    /// Mean over episodes of the episode reward summed over agents.
    pub mean_reward: f64,
    /// Standard deviation of the same over episodes.
    pub std_reward: f64,
}

/// What a training call did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Agent-steps trained in total (including before a resume).
    pub steps: u64,
    /// Learner iterations in total.
    pub iterations: u64,
    /// Every evaluation of the run, in order.
    pub evaluations: Vec<Evaluation>,
    /// Best mean evaluation reward.
    pub best_eval_reward: Option<f64>,
    /// Stopped by the early-stopping rule.
    pub stopped_early: bool,
    /// Step count of the checkpoint this call resumed from.
    pub resumed_from: Option<u64>,
    /// Wall-clock seconds of this call.
    pub wall_s: f64,
}

/// RNG state as stored in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct RngState {
    seed: String,
    stream: u64,
    word_pos: String,
}

impl RngState {
    fn of(rng: &ChaCha8Rng) -> Self {
        RngState {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    fn restore(&self, path: &Path) -> Result<ChaCha8Rng, LearnError> {
        let bad = || LearnError::corrupt(path, "RNG state unreadable");
        let mut seed = [0u8; 32];
        if self.seed.len() != 64 {
            return Err(bad());
        }
        for (k, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * k..2 * k + 2], 16).map_err(|_| bad())?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|_| bad())?);
        Ok(rng)
    }
}

/// Everything of a run but its tensors, as stored in `checkpoint.safetensors`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RunState {
    policy: PolicyHeader,
    config: LearnConfig,
    steps: u64,
    iterations: u64,
    segments: u64,
    rng: RngState,
    evaluations: Vec<Evaluation>,
    best_eval_bits: Option<u64>,
    evals_since_best: u32,
    stopped_early: bool,
    learner: Scalars,
}

impl RunState {
    /// Refuses counters no run can have reached, however valid the file's checksum (a
    /// crafted `steps = 2^64 - 1` would end the run at once as "done", or overflow):
    /// steps and iterations within `total_steps`' bound, a segment has at least one
    /// iteration and at most one evaluation, and the policy header agrees.
    fn check_bounds(&self, path: &Path) -> Result<(), LearnError> {
        let evaluations = self.evaluations.len() as u64;
        for (field, value, max) in [
            ("steps", self.steps, MAX_STEPS),
            ("iterations", self.iterations, MAX_STEPS),
            ("segments", self.segments, self.iterations),
            ("evaluations", evaluations, self.segments),
            (
                "evals_since_best",
                u64::from(self.evals_since_best),
                evaluations,
            ),
        ] {
            if value > max {
                return Err(LearnError::corrupt(
                    path,
                    format!("state field `{field}` is {value}, at most {max} is possible"),
                ));
            }
        }
        if self.policy.steps != self.steps {
            return Err(LearnError::corrupt(
                path,
                format!(
                    "state field `policy.steps` is {}, but `steps` is {}",
                    self.policy.steps, self.steps
                ),
            ));
        }
        Ok(())
    }
}

/// Result of one greedy episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    /// Reward summed over all agents and steps.
    pub reward: f64,
    /// Steps until the episode ended.
    pub steps: u32,
}

/// Runs one evaluation episode of `env` from `seed` with `policy` acting greedily.
pub fn evaluate_episode<E: MultiAgentEnv>(
    env: &mut E,
    policy: &mut Policy,
    seed: u64,
) -> EpisodeResult {
    evaluate_episode_with(env, policy, seed, false)
}

/// Like [`evaluate_episode`]; with `stochastic` a PPO policy samples its actions
/// ([`Policy::act_stochastic`]) from an RNG seeded by `seed`.
pub fn evaluate_episode_with<E: MultiAgentEnv>(
    env: &mut E,
    policy: &mut Policy,
    seed: u64,
    stochastic: bool,
) -> EpisodeResult {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5341_4D50_4C45_4421);
    let spec = env.spec().clone();
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; spec.num_slots];
    env.reset(seed, &mut out);
    let mut reward = 0.0;
    // The env promises to end by `max_steps`; the cap guards against one that does not.
    while !out.episode_done && out.step <= spec.max_steps {
        if stochastic {
            policy.act_stochastic(&out, &mut actions, &mut rng);
        } else {
            policy.act(&out, &mut actions);
        }
        env.step(&actions, &mut out);
        reward += out.reward.iter().map(|&r| r as f64).sum::<f64>();
    }
    EpisodeResult {
        reward,
        steps: out.step,
    }
}

/// Seed of evaluation episode `e` of a run seeded `seed` (the same every evaluation).
pub fn eval_seed(seed: u64, e: usize) -> u64 {
    episode_seed(seed ^ 0x4556_414C_5345_4544, usize::MAX, e as u64)
}

/// Base seed of training segment `k`'s env copies.
fn segment_seed(seed: u64, k: u64) -> u64 {
    episode_seed(seed ^ 0x5345_474D_454E_5453, usize::MAX - 1, k)
}

/// Rewards of `episodes` greedy episodes, episode `e` run by copy `e % envs.len()`.
fn evaluate<E: MultiAgentEnv>(
    envs: &mut [E],
    policy: &Policy,
    episodes: usize,
    seed: u64,
    stochastic: bool,
    pool: Option<&rayon::ThreadPool>,
) -> Vec<f64> {
    let p = envs.len();
    let work = |(j, env): (usize, &mut E)| -> Vec<(usize, f64)> {
        let mut pol = policy.clone();
        (j..episodes)
            .step_by(p)
            .map(|e| {
                let r = evaluate_episode_with(env, &mut pol, eval_seed(seed, e), stochastic);
                (e, r.reward)
            })
            .collect()
    };
    let parts: Vec<Vec<(usize, f64)>> = match pool {
        Some(pool) => pool.install(|| envs.par_iter_mut().enumerate().map(work).collect()),
        None => envs.iter_mut().enumerate().map(work).collect(),
    };
    let mut rewards = vec![0.0; episodes];
    for (e, r) in parts.into_iter().flatten() {
        rewards[e] = r;
    }
    rewards
}

/// First field (dotted path) where two configs differ, ignoring `total_steps` and
/// `threads` (which may change on resume), with both values as JSON; with `structural_only`,
/// only a difference in one of the [`STRUCTURAL_KEYS`] counts.
fn config_difference(
    given: &LearnConfig,
    recorded: &LearnConfig,
    structural_only: bool,
) -> Option<(String, String, String)> {
    fn diff(
        path: &str,
        a: &serde_json::Value,
        b: &serde_json::Value,
        structural_only: bool,
    ) -> Option<(String, String, String)> {
        if structural_only && !path.is_empty() && STRUCTURAL_KEYS.contains(&path) {
            return (a != b).then(|| (path.to_string(), a.to_string(), b.to_string()));
        }
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                for (k, va) in x {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    if matches!(p.as_str(), "total_steps" | "threads") {
                        continue;
                    }
                    match y.get(k) {
                        Some(vb) => {
                            if let Some(d) = diff(&p, va, vb, structural_only) {
                                return Some(d);
                            }
                        }
                        None if !structural_only => {
                            return Some((p, va.to_string(), "(absent)".into()));
                        }
                        None => {}
                    }
                }
                None
            }
            _ if a != b && !structural_only => {
                Some((path.to_string(), a.to_string(), b.to_string()))
            }
            _ => None,
        }
    }
    let a = serde_json::to_value(given).ok()?;
    let b = serde_json::to_value(recorded).ok()?;
    diff("", &a, &b, structural_only)
}

/// Appends metric rows to `metrics.csv` and `metrics.jsonl`.
struct MetricsLog {
    csv: std::fs::File,
    jsonl: std::fs::File,
    header_written: bool,
}

impl MetricsLog {
    /// Opens the logs, keeping only rows of iterations `≤ keep` (a resume discards rows a
    /// killed run wrote after its last checkpoint); `None` starts them afresh.
    fn open(dir: &Path, keep: Option<u64>) -> Result<Self, LearnError> {
        let csv_path = dir.join("metrics.csv");
        let jsonl_path = dir.join("metrics.jsonl");
        let mut header_written = false;
        for (path, is_csv) in [(&csv_path, true), (&jsonl_path, false)] {
            let kept = match (keep, std::fs::read_to_string(path)) {
                (Some(k), Ok(text)) => {
                    let mut lines = text.lines();
                    let mut kept = String::new();
                    if is_csv && let Some(h) = lines.next() {
                        kept.push_str(h);
                        kept.push('\n');
                        header_written = true;
                    }
                    for line in lines {
                        if row_iteration(line, is_csv).is_some_and(|it| it <= k) {
                            kept.push_str(line);
                            kept.push('\n');
                        }
                    }
                    kept
                }
                _ => String::new(),
            };
            checkpoint::atomic_write(path, kept.as_bytes())?;
        }
        let open = |p: &Path| {
            std::fs::OpenOptions::new()
                .append(true)
                .open(p)
                .map_err(|e| LearnError::io(p, e))
        };
        Ok(MetricsLog {
            csv: open(&csv_path)?,
            jsonl: open(&jsonl_path)?,
            header_written,
        })
    }

    fn write(&mut self, dir: &Path, row: &Row) -> Result<(), LearnError> {
        let mut csv = String::new();
        if !self.header_written {
            csv.push_str(
                &row.iter()
                    .map(|(k, _)| k.as_str())
                    .collect::<Vec<_>>()
                    .join(","),
            );
            csv.push('\n');
            self.header_written = true;
        }
        let cell = |v: f64| {
            if v.is_finite() {
                format!("{v}")
            } else {
                String::new()
            }
        };
        csv.push_str(
            &row.iter()
                .map(|(_, v)| cell(*v))
                .collect::<Vec<_>>()
                .join(","),
        );
        csv.push('\n');
        let json: serde_json::Map<String, serde_json::Value> = row
            .iter()
            .map(|(k, v)| {
                (
                    k.clone(),
                    serde_json::Number::from_f64(*v)
                        .map_or(serde_json::Value::Null, serde_json::Value::Number),
                )
            })
            .collect();
        let line = format!("{}\n", serde_json::Value::Object(json));
        self.csv
            .write_all(csv.as_bytes())
            .map_err(|e| LearnError::io(dir.join("metrics.csv"), e))?;
        self.jsonl
            .write_all(line.as_bytes())
            .map_err(|e| LearnError::io(dir.join("metrics.jsonl"), e))?;
        Ok(())
    }
}

/// The `iteration` column of a logged row (the first CSV cell / the JSON field).
fn row_iteration(line: &str, is_csv: bool) -> Option<u64> {
    if is_csv {
        line.split(',').next()?.parse().ok()
    } else {
        serde_json::from_str::<serde_json::Value>(line)
            .ok()?
            .get("iteration")?
            .as_f64()
            .map(|v| v as u64)
    }
}

/// Training's progress reports: rate, rewards and evaluations as the status line of one
/// `train` job of the caller's [`Progress`].
struct Reporter<'a> {
    progress: &'a dyn Progress,
    start: Instant,
    start_steps: u64,
}

impl<'a> Reporter<'a> {
    fn new(progress: &'a dyn Progress, total: u64, steps: u64) -> Self {
        progress.start("train", "agent-steps", total, steps);
        Reporter {
            progress,
            start: Instant::now(),
            start_steps: steps,
        }
    }

    fn update(&mut self, steps: u64, _total: u64, train_reward: f64, eval: Option<f64>) {
        let rate = (steps - self.start_steps) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        // The mean over the training episodes finished so far: `n/a` before the first.
        let mean = if train_reward.is_nan() {
            "n/a".to_string()
        } else {
            format!("{train_reward:.3}")
        };
        let mut msg = format!("{rate:.0} steps/s  mean reward {mean}");
        if let Some(e) = eval {
            msg.push_str(&format!("  eval {e:.3}"));
        }
        self.progress.update(steps, &msg, eval.is_some());
    }

    fn finish(&self) {
        self.progress.finish();
    }
}

/// Refuses a scenario whose first episode (base seed's first episode seed, every agent
/// taking the neutral action) ends without any agent: training would wait forever for
/// agent-steps (e.g. `max_steps: 1`, or a road shorter than one step of the insertion
/// speed). Stops at the first agent, so a usual scenario costs a step or two.
fn check_agents_appear<E: MultiAgentEnv>(
    mut env: E,
    spec: &EnvSpec,
    seed: u64,
) -> Result<(), LearnError> {
    let mut out = StepOut::new(spec);
    let neutral = vec![spec.neutral_action; spec.num_slots];
    env.reset(episode_seed(seed, 0, 0), &mut out);
    loop {
        if out.active.iter().any(|&a| a) {
            return Ok(());
        }
        if out.episode_done {
            return Err(LearnError::Env(format!(
                "no agent appears in a whole episode (the first of learn.seed {seed}, every \
                 agent neutral, over after {} steps): training would collect no agent-steps; \
                 give the scenario a longer max_steps, a longer road or more demand",
                out.step
            )));
        }
        env.step(&neutral, &mut out);
    }
}

fn check_spec(spec: &EnvSpec) -> Result<(), LearnError> {
    let bad = |m: String| Err(LearnError::Env(m));
    if spec.observation.dim() == 0 {
        return bad("the observation space is empty".into());
    }
    if spec.action_count == 0 || spec.neutral_action as usize >= spec.action_count {
        return bad(format!(
            "neutral action {} is not one of {} actions",
            spec.neutral_action, spec.action_count
        ));
    }
    if spec.num_slots == 0 {
        return bad("the env has no agent slots".into());
    }
    Ok(())
}

/// Trains `cfg.algorithm` on copies of `make_env(i)` and writes checkpoints, the best
/// policy and metrics to `out_dir`; resumes bit-identically if `out_dir` holds a
/// checkpoint (which must come from the same scenario and config, except
/// `total_steps` and `threads`).
pub fn train<E, F>(
    make_env: F,
    cfg: &LearnConfig,
    out_dir: &Path,
    scenario_id: &str,
    opts: TrainOptions<'_>,
) -> Result<TrainSummary, LearnError>
where
    E: MultiAgentEnv,
    F: Fn(usize) -> E + Sync,
{
    train_with(
        make_env,
        cfg,
        out_dir,
        scenario_id,
        opts,
        RunControl::default(),
    )
}

/// [`train()`] under `ctl`: on `ctl.threads` threads instead of `cfg.threads`, and
/// cancellable (for several trainings at once, as `pherl reproduce` runs them). The files
/// it writes are the same bytes [`train()`] writes (but the timings in `metrics.*`).
pub fn train_with<E, F>(
    make_env: F,
    cfg: &LearnConfig,
    out_dir: &Path,
    scenario_id: &str,
    opts: TrainOptions<'_>,
    ctl: RunControl<'_>,
) -> Result<TrainSummary, LearnError>
where
    E: MultiAgentEnv,
    F: Fn(usize) -> E + Sync,
{
    let t_start = Instant::now();
    cfg.validate()?;
    std::fs::create_dir_all(out_dir).map_err(|e| LearnError::io(out_dir, e))?;
    let probe = make_env(0);
    let spec = probe.spec().clone();
    check_spec(&spec)?;
    // `num_envs` copies of the probe's slots, refused before a learner's buffers or any
    // copy are built where there are too many.
    pherl_env_api::vec_env::check_size(cfg.num_envs, spec.num_slots)
        .map_err(|e| LearnError::Env(format!("num_envs: {e}")))?;
    check_agents_appear(make_env(0), &spec, cfg.seed)?;
    // The config the learner is built from: `cfg` on `ctl.threads` threads. `cfg` itself
    // is what gets recorded.
    let mut run_cfg = cfg.clone();
    if ctl.threads > 0 {
        run_cfg.threads = ctl.threads;
    }
    let threads = if run_cfg.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        run_cfg.threads
    };
    let ckpt_path = out_dir.join(CHECKPOINT_FILE);

    // Fresh start or resume.
    let (mut rng, mut learner, mut st, resumed_from) = if ckpt_path.exists() {
        let (kind, mut tensors, state) = checkpoint::read_file(&ckpt_path)?;
        if kind != "checkpoint" {
            return Err(LearnError::corrupt(
                &ckpt_path,
                format!("a `{kind}` file, not a checkpoint"),
            ));
        }
        let st: RunState = serde_json::from_str(&state)
            .map_err(|e| LearnError::corrupt(&ckpt_path, format!("state: {e}")))?;
        st.check_bounds(&ckpt_path)?;
        st.policy.check(&ckpt_path, scenario_id, &spec)?;
        if let Some((field, given, recorded)) =
            config_difference(cfg, &st.config, opts.accept_config_changes)
        {
            return Err(LearnError::ConfigMismatch {
                path: ckpt_path,
                field,
                given,
                recorded,
            });
        }
        let rng = st.rng.restore(&ckpt_path)?;
        let mut learner = new_learner::<E>(&spec, &run_cfg, &mut ChaCha8Rng::seed_from_u64(0));
        learner.load(&mut tensors, &st.learner, &ckpt_path)?;
        let from = st.steps;
        (rng, learner, st, Some(from))
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let learner = new_learner::<E>(&spec, &run_cfg, &mut rng);
        let st = RunState {
            policy: PolicyHeader::for_run(cfg, scenario_id, &spec, 0),
            config: cfg.clone(),
            steps: 0,
            iterations: 0,
            segments: 0,
            rng: RngState::of(&rng),
            evaluations: Vec::new(),
            best_eval_bits: None,
            evals_since_best: 0,
            stopped_early: false,
            learner: Scalars::default(),
        };
        (rng, learner, st, None)
    };
    st.config = cfg.clone();
    let resolved = format!(
        "# pherl-learn resolved config (scenario `{scenario_id}`)\n{}",
        cfg.to_yaml_string()
    );
    checkpoint::atomic_write(&out_dir.join("config.resolved.yaml"), resolved.as_bytes())?;
    let mut log = MetricsLog::open(out_dir, resumed_from.map(|_| st.iterations))?;
    let summary = |st: &RunState, t: Instant| TrainSummary {
        steps: st.steps,
        iterations: st.iterations,
        evaluations: st.evaluations.clone(),
        best_eval_reward: st.best_eval_bits.map(f64::from_bits),
        stopped_early: st.stopped_early,
        resumed_from,
        wall_s: t.elapsed().as_secs_f64(),
    };
    if st.stopped_early || st.steps >= cfg.total_steps {
        return Ok(summary(&st, t_start));
    }

    let n_eval_envs = cfg.eval_episodes.min(threads).max(1);
    let mut eval_envs: Vec<E> = std::iter::once(probe)
        .chain((1..n_eval_envs).map(&make_env))
        .collect();
    let pool = if threads > 1 && n_eval_envs > 1 {
        Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| LearnError::Env(e.to_string()))?,
        )
    } else {
        None
    };
    let mut tracker = EpisodeTracker::new(cfg.num_envs);
    let mut reporter = Reporter::new(opts.progress, cfg.total_steps, st.steps);
    let mut last_train_reward = f64::NAN;

    loop {
        // One segment: fresh env copies, iterations up to the boundary, evaluation, checkpoint.
        let boundary = ((st.segments + 1).saturating_mul(cfg.eval_every)).min(cfg.total_steps);
        let envs: Vec<E> = (0..cfg.num_envs).map(&make_env).collect();
        let mut venv = VecEnv::new(envs, segment_seed(cfg.seed, st.segments), threads)
            .map_err(|e| LearnError::Env(e.to_string()))?;
        venv.reset();
        tracker.begin_segment();
        let mut improved = false;
        loop {
            let t_iter = Instant::now();
            let m = learner.iteration(
                &mut venv,
                &mut rng,
                &mut tracker,
                boundary.saturating_sub(st.steps),
            );
            let n = m
                .iter()
                .find(|(k, _)| *k == "agent_steps")
                .map_or(0.0, |x| x.1) as u64;
            st.steps += n;
            st.iterations += 1;
            if ctl
                .cancel
                .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
            {
                return Err(LearnError::Cancelled { step: st.steps });
            }
            for (k, v) in &m {
                if k.ends_with("loss") && v.is_infinite()
                    || (k.ends_with("loss") && v.is_nan() && *k != "actor_loss")
                {
                    return Err(LearnError::Diverged {
                        step: st.steps,
                        what: k.to_string(),
                    });
                }
            }
            let (ep_mean, ep_count, reward_sum) = tracker.take();
            if ep_count > 0 {
                last_train_reward = ep_mean;
            }
            let seg_end = st.steps >= boundary;
            let mut eval = (f64::NAN, f64::NAN);
            if seg_end {
                let rewards = evaluate(
                    &mut eval_envs,
                    &learner.policy(),
                    cfg.eval_episodes,
                    cfg.seed,
                    cfg.eval_stochastic,
                    pool.as_ref(),
                );
                let k = rewards.len() as f64;
                let mean = rewards.iter().sum::<f64>() / k;
                let std = (rewards.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / k).sqrt();
                st.evaluations.push(Evaluation {
                    steps: st.steps,
                    iteration: st.iterations,
                    mean_reward: mean,
                    std_reward: std,
                });
                if st.best_eval_bits.is_none_or(|b| mean > f64::from_bits(b)) {
                    st.best_eval_bits = Some(mean.to_bits());
                    st.evals_since_best = 0;
                    improved = true;
                } else {
                    st.evals_since_best += 1;
                }
                if cfg.early_stop_patience > 0 && st.evals_since_best >= cfg.early_stop_patience {
                    st.stopped_early = true;
                }
                eval = (mean, std);
            }
            let (decisions, shares) = tracker.take_choices(spec.action_count);
            let mut row: Row = [
                ("iteration", st.iterations as f64),
                ("steps", st.steps as f64),
                ("episodes", ep_count as f64),
                ("train_episode_reward", ep_mean),
                ("reward_per_agent_step", reward_sum / n.max(1) as f64),
            ]
            .into_iter()
            .chain(m)
            .map(|(k, v)| (k.to_string(), v))
            .collect();
            // The actions the learner chose while training (exploration included), at
            // decisions with more than one legal action.
            row.push(("decisions".into(), decisions as f64));
            for (name, share) in spec.action_names.iter().zip(shares) {
                row.push((format!("share_{name}"), share));
            }
            row.extend(
                [
                    ("eval_reward_mean", eval.0),
                    ("eval_reward_std", eval.1),
                    (
                        "steps_per_s",
                        n as f64 / t_iter.elapsed().as_secs_f64().max(1e-9),
                    ),
                    ("wall_s", t_start.elapsed().as_secs_f64()),
                ]
                .map(|(k, v)| (k.to_string(), v)),
            );
            log.write(out_dir, &row)?;
            reporter.update(
                st.steps,
                cfg.total_steps,
                last_train_reward,
                eval.0.is_finite().then_some(eval.0),
            );
            if seg_end {
                break;
            }
        }
        st.segments += 1;
        if improved {
            let header = PolicyHeader::for_run(cfg, scenario_id, &spec, st.steps);
            checkpoint::write_policy(
                &out_dir.join(BEST_POLICY_FILE),
                &header,
                &learner.policy(),
                st.best_eval_bits.map(f64::from_bits),
            )?;
        }
        let mut tensors = Tensors::default();
        let mut scalars = Scalars::default();
        learner.save(&mut tensors, &mut scalars);
        st.learner = scalars;
        st.rng = RngState::of(&rng);
        st.policy = PolicyHeader::for_run(cfg, scenario_id, &spec, st.steps);
        let state = serde_json::to_string(&st).expect("run state serialises");
        checkpoint::write_file(&ckpt_path, "checkpoint", scenario_id, &tensors, &state)?;
        if st.stopped_early || st.steps >= cfg.total_steps {
            break;
        }
    }
    reporter.finish();
    Ok(summary(&st, t_start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Algorithm;
    use crate::toy::Corridor;

    /// Records every status line, as the command line's progress display receives them.
    #[derive(Default)]
    struct Lines(std::sync::Mutex<Vec<String>>);

    impl Progress for Lines {
        fn update(&self, _done: u64, status: &str, _important: bool) {
            self.0.lock().unwrap().push(status.to_string());
        }
    }

    #[test]
    fn the_status_line_says_n_a_until_an_episode_has_finished() {
        let lines = Lines::default();
        let mut r = Reporter::new(&lines, 10, 0);
        // No training episode has finished yet: the mean is undefined, not `NaN`.
        r.update(5, 10, f64::NAN, None);
        r.update(10, 10, -1.5, Some(2.0));
        let got = lines.0.lock().unwrap();
        assert!(
            got[0].contains("mean reward n/a") && !got[0].contains("NaN"),
            "{}",
            got[0]
        );
        assert!(
            got[1].contains("mean reward -1.500") && got[1].contains("eval 2.000"),
            "{}",
            got[1]
        );
    }

    #[test]
    fn a_forged_checkpoint_with_a_valid_checksum_is_refused() {
        let dir = std::env::temp_dir().join(format!("pherl-learn-forged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut cfg = LearnConfig::new(Algorithm::Ppo);
        cfg.num_envs = 1;
        cfg.threads = 1;
        cfg.eval_episodes = 1;
        cfg.total_steps = 128;
        cfg.eval_every = 128;
        cfg.ppo.hidden = vec![8];
        cfg.ppo.train_batch_size = 128;
        cfg.ppo.minibatch_size = 64;
        cfg.ppo.sgd_iters = 1;
        let env = |_: usize| Corridor::new(4, 6, 2, 40);
        let opts = TrainOptions {
            progress: &NoProgress,
            accept_config_changes: false,
        };
        train(env, &cfg, &dir, "corridor", opts).unwrap();
        let path = dir.join(CHECKPOINT_FILE);
        let (kind, tensors, state) = checkpoint::read_file(&path).unwrap();
        let good: serde_json::Value = serde_json::from_str(&state).unwrap();
        // More steps to train, so that a resume would use the forged counters.
        cfg.total_steps = 256;
        for (field, value) in [
            ("steps", u64::MAX),
            ("iterations", u64::MAX),
            ("segments", u64::MAX),
            ("evals_since_best", u64::from(u32::MAX)),
        ] {
            let mut forged = good.clone();
            forged[field] = value.into();
            // Written by pherl's own writer: the checksum is valid.
            checkpoint::write_file(&path, &kind, "corridor", &tensors, &forged.to_string())
                .unwrap();
            let e = train(env, &cfg, &dir, "corridor", opts)
                .expect_err(field)
                .to_string();
            assert!(
                e.contains(&format!("`{field}`")) && e.contains("not a valid pherl checkpoint"),
                "{field}: {e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
