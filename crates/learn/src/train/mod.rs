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

mod evaluation;
mod metrics_log;
mod run_state;

pub use evaluation::{EpisodeResult, eval_seed, evaluate_episode, evaluate_episode_with};
pub(crate) use run_state::{RngState, RunState};

use crate::checkpoint::{self, BEST_POLICY_FILE, CHECKPOINT_FILE, PolicyHeader};
use crate::config::LearnConfig;
use crate::config::new_learner;
use crate::error::LearnError;
use crate::learner::Learner;
use crate::rollout::EpisodeTracker;
use crate::tensors::{Scalars, Tensors};
use evaluation::{evaluate, segment_seed};
use metrics_log::{MetricsLog, Reporter, Row};
use pherl_env_api::{EnvSpec, MultiAgentEnv, StepOut, VecEnv, episode_seed};
use pherl_util::{NoProgress, Progress};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use run_state::config_difference;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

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
pub const STRUCTURAL_KEYS: [&str; 11] = [
    "algorithm",
    "pheromone_integration",
    "ppo.hidden",
    "ppo.activation",
    "td3.hidden",
    "td3.activation",
    "td3.discrete",
    "td3.buffer_size",
    "dqn.hidden",
    "dqn.activation",
    "dqn.buffer_size",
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
///
/// The stages: checks of the env, [`start_or_resume`], then segment by segment
/// [`Run::segment`] (iterations, the evaluation at its end, a log row per iteration) and
/// [`Run::save`] (best policy, checkpoint).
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
    let started = start_or_resume::<E>(cfg, &run_cfg, &spec, scenario_id, &ckpt_path, opts)?;
    let resumed_from = started.resumed_from;
    let mut st = started.state;
    st.config = cfg.clone();
    let resolved = format!(
        "# pherl-learn resolved config (scenario `{scenario_id}`)\n{}",
        cfg.to_yaml_string()
    );
    checkpoint::atomic_write(&out_dir.join("config.resolved.yaml"), resolved.as_bytes())?;
    let log = MetricsLog::open(out_dir, resumed_from.map(|_| st.iterations))?;
    if st.stopped_early || st.steps >= cfg.total_steps {
        return Ok(st.summary(resumed_from, t_start));
    }

    let n_eval_envs = cfg.eval_episodes.min(threads).max(1);
    let eval_envs: Vec<E> = std::iter::once(probe)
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
    let mut run = Run {
        cfg,
        spec,
        out_dir,
        scenario_id,
        threads,
        cancel: ctl.cancel,
        t_start,
        learner: started.learner,
        rng: started.rng,
        reporter: Reporter::new(opts.progress, cfg.total_steps, st.steps),
        st,
        tracker: EpisodeTracker::new(cfg.num_envs),
        log,
        last_train_reward: f64::NAN,
        eval_envs,
        pool,
    };
    loop {
        let improved = run.segment(&make_env)?;
        run.save(improved)?;
        if run.st.stopped_early || run.st.steps >= cfg.total_steps {
            break;
        }
    }
    run.reporter.finish();
    Ok(run.st.summary(resumed_from, t_start))
}

/// A run's learner, RNG and state, fresh or restored from a checkpoint.
struct Started<E: MultiAgentEnv> {
    rng: ChaCha8Rng,
    learner: Box<dyn Learner<E>>,
    state: RunState,
    /// The checkpoint's step count, when resumed.
    resumed_from: Option<u64>,
}

/// A fresh run of `cfg`, or the one checkpointed at `ckpt_path`, restored exactly and
/// refused where it belongs to another scenario or config (see [`TrainOptions`]). The
/// learner is built from `run_cfg` (`cfg` on the run's threads).
fn start_or_resume<E: MultiAgentEnv>(
    cfg: &LearnConfig,
    run_cfg: &LearnConfig,
    spec: &EnvSpec,
    scenario_id: &str,
    ckpt_path: &Path,
    opts: TrainOptions<'_>,
) -> Result<Started<E>, LearnError> {
    if !ckpt_path.exists() {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let learner = new_learner::<E>(spec, run_cfg, &mut rng);
        let state = RunState {
            policy: PolicyHeader::for_run(cfg, scenario_id, spec, 0),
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
        return Ok(Started {
            rng,
            learner,
            state,
            resumed_from: None,
        });
    }
    let (kind, mut tensors, state) = checkpoint::read_file(ckpt_path)?;
    if kind != "checkpoint" {
        return Err(LearnError::corrupt(
            ckpt_path,
            format!("a `{kind}` file, not a checkpoint"),
        ));
    }
    let st: RunState = serde_json::from_str(&state)
        .map_err(|e| LearnError::corrupt(ckpt_path, format!("state: {e}")))?;
    st.check_bounds(ckpt_path)?;
    st.policy.check(ckpt_path, scenario_id, spec)?;
    if let Some((field, given, recorded)) =
        config_difference(cfg, &st.config, opts.accept_config_changes)
    {
        return Err(LearnError::ConfigMismatch {
            path: ckpt_path.to_path_buf(),
            field,
            given,
            recorded,
        });
    }
    let rng = st.rng.restore(ckpt_path)?;
    let mut learner = new_learner::<E>(spec, run_cfg, &mut ChaCha8Rng::seed_from_u64(0));
    learner.load(&mut tensors, &st.learner, ckpt_path)?;
    Ok(Started {
        rng,
        learner,
        resumed_from: Some(st.steps),
        state: st,
    })
}

/// One run between its start and its end: what every segment reads and advances.
struct Run<'a, E: MultiAgentEnv> {
    cfg: &'a LearnConfig,
    spec: EnvSpec,
    out_dir: &'a Path,
    scenario_id: &'a str,
    threads: usize,
    cancel: Option<&'a std::sync::atomic::AtomicBool>,
    t_start: Instant,
    learner: Box<dyn Learner<E>>,
    rng: ChaCha8Rng,
    st: RunState,
    tracker: EpisodeTracker,
    reporter: Reporter<'a>,
    log: MetricsLog,
    /// Mean reward of the training episodes that finished in the last iteration with any.
    last_train_reward: f64,
    eval_envs: Vec<E>,
    pool: Option<rayon::ThreadPool>,
}

impl<E: MultiAgentEnv> Run<'_, E> {
    /// One segment: fresh env copies seeded from `(seed, segment)`, whole learner
    /// iterations up to the segment's boundary, each logged, and the evaluation after the
    /// last. Returns whether the evaluation improved on the best so far.
    fn segment<F: Fn(usize) -> E + Sync>(&mut self, make_env: &F) -> Result<bool, LearnError> {
        let cfg = self.cfg;
        let boundary = ((self.st.segments + 1).saturating_mul(cfg.eval_every)).min(cfg.total_steps);
        let envs: Vec<E> = (0..cfg.num_envs).map(make_env).collect();
        let mut venv = VecEnv::new(envs, segment_seed(cfg.seed, self.st.segments), self.threads)
            .map_err(|e| LearnError::Env(e.to_string()))?;
        venv.reset();
        self.tracker.begin_segment();
        loop {
            let t_iter = Instant::now();
            let m = self.learner.iteration(
                &mut venv,
                &mut self.rng,
                &mut self.tracker,
                boundary.saturating_sub(self.st.steps),
            );
            let n = m
                .iter()
                .find(|(k, _)| *k == "agent_steps")
                .map_or(0.0, |x| x.1) as u64;
            self.st.steps += n;
            self.st.iterations += 1;
            if self
                .cancel
                .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
            {
                return Err(LearnError::Cancelled {
                    step: self.st.steps,
                });
            }
            check_losses(&m, self.st.steps)?;
            let (ep_mean, ep_count, reward_sum) = self.tracker.take();
            if ep_count > 0 {
                self.last_train_reward = ep_mean;
            }
            let seg_end = self.st.steps >= boundary;
            let (eval, improved) = if seg_end {
                self.evaluate()
            } else {
                ((f64::NAN, f64::NAN), false)
            };
            let (decisions, shares) = self.tracker.take_choices(self.spec.action_count);
            let mut row: Row = [
                ("iteration", self.st.iterations as f64),
                ("steps", self.st.steps as f64),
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
            for (name, share) in self.spec.action_names.iter().zip(shares) {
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
                    ("wall_s", self.t_start.elapsed().as_secs_f64()),
                ]
                .map(|(k, v)| (k.to_string(), v)),
            );
            self.log.write(self.out_dir, &row)?;
            self.reporter.update(
                self.st.steps,
                cfg.total_steps,
                self.last_train_reward,
                eval.0.is_finite().then_some(eval.0),
            );
            if seg_end {
                return Ok(improved);
            }
        }
    }

    /// The end-of-segment evaluation: its mean and std recorded, the best and the
    /// early-stopping count updated. Returns `((mean, std), improved)`.
    fn evaluate(&mut self) -> ((f64, f64), bool) {
        let cfg = self.cfg;
        let rewards = evaluate(
            &mut self.eval_envs,
            &self.learner.policy(),
            cfg.eval_episodes,
            cfg.seed,
            cfg.eval_stochastic,
            self.pool.as_ref(),
        );
        let k = rewards.len() as f64;
        let mean = rewards.iter().sum::<f64>() / k;
        let std = (rewards.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / k).sqrt();
        let st = &mut self.st;
        st.evaluations.push(Evaluation {
            steps: st.steps,
            iteration: st.iterations,
            mean_reward: mean,
            std_reward: std,
        });
        let improved = st.best_eval_bits.is_none_or(|b| mean > f64::from_bits(b));
        if improved {
            st.best_eval_bits = Some(mean.to_bits());
            st.evals_since_best = 0;
        } else {
            st.evals_since_best += 1;
        }
        if cfg.early_stop_patience > 0 && st.evals_since_best >= cfg.early_stop_patience {
            st.stopped_early = true;
        }
        ((mean, std), improved)
    }

    /// After a segment: the best policy (when the evaluation improved) and the checkpoint
    /// that a resume starts from.
    fn save(&mut self, improved: bool) -> Result<(), LearnError> {
        let (cfg, spec, scenario_id) = (self.cfg, &self.spec, self.scenario_id);
        let st = &mut self.st;
        st.segments += 1;
        if improved {
            let header = PolicyHeader::for_run(cfg, scenario_id, spec, st.steps);
            checkpoint::write_policy(
                &self.out_dir.join(BEST_POLICY_FILE),
                &header,
                &self.learner.policy(),
                st.best_eval_bits.map(f64::from_bits),
            )?;
        }
        let mut tensors = Tensors::default();
        let mut scalars = Scalars::default();
        self.learner.save(&mut tensors, &mut scalars);
        st.learner = scalars;
        st.rng = RngState::of(&self.rng);
        st.policy = PolicyHeader::for_run(cfg, scenario_id, spec, st.steps);
        let state = serde_json::to_string(&*st).expect("run state serialises");
        checkpoint::write_file(
            &self.out_dir.join(CHECKPOINT_FILE),
            "checkpoint",
            scenario_id,
            &tensors,
            &state,
        )
    }
}

/// Refuses an iteration whose losses diverged: any infinite loss, or a NaN one but the
/// actor's (TD3 reports a NaN actor loss on iterations without an actor update).
fn check_losses(m: &[(&str, f64)], step: u64) -> Result<(), LearnError> {
    let diverged = |(k, v): &&(&str, f64)| {
        k.ends_with("loss") && (v.is_infinite() || (v.is_nan() && *k != "actor_loss"))
    };
    match m.iter().find(diverged) {
        Some((k, _)) => Err(LearnError::Diverged {
            step,
            what: k.to_string(),
        }),
        None => Ok(()),
    }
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
    fn a_diverged_loss_stops_training_but_a_skipped_actor_update_does_not() {
        let what = |m: &[(&str, f64)]| match check_losses(m, 7) {
            Err(LearnError::Diverged { step: 7, what }) => Some(what),
            Err(e) => panic!("{e}"),
            Ok(()) => None,
        };
        assert_eq!(
            what(&[("critic_loss", 1.0), ("actor_loss", f64::NAN)]),
            None
        );
        assert_eq!(what(&[("entropy", f64::NAN), ("policy_loss", 0.5)]), None);
        assert_eq!(
            what(&[("entropy", 0.1), ("critic_loss", f64::NAN)]).as_deref(),
            Some("critic_loss")
        );
        assert_eq!(
            what(&[("actor_loss", f64::INFINITY)]).as_deref(),
            Some("actor_loss")
        );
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
