//! Learning diagnostics on the thesis's scenarios: trains one iteration at a time and
//! evaluates between iterations, printing eval reward (greedy and sampled), mean travel
//! time, illegal-action rate and lane changes per vehicle — next to the random
//! (uniform over legal actions), always-neutral and built-in-model baselines.
//!
//! `cargo run --release -p pherl-bench --example learning_diag -- SCENARIO ALGO ITERS
//! [key=value ...]` with SCENARIO `highway` (configs/highway.yaml defaults),
//! `small-highway` (2 lanes, 20 agents, one blockage) or `intersection`, ALGO `ppo` or
//! `td3`. Keys: `lr`, `vf_clip` (`none` or a number), `kl`, `ent`, `lambda`, `sgd`,
//! `batch`, `mb`, `envs`, `seed`, `eval` (episodes), `every` (iterations between evals),
//! `starts`, `train_every`, `noise`, `hidden` (e.g. `64x64`), `vf_coef`, `norm` (0/1),
//! `grad` (max grad norm), scenario keys `headway`, `vehicles`, `lanes`, `dur_min`,
//! `start_max`, `step_penalty`, `mask_unsafe`, `in_reward` (0/1), `load` (evaluate a policy file instead of training; `id` its
//! scenario id, default SCENARIO).

#![allow(clippy::needless_range_loop)] // slot index drives several arrays

use pherl_env::config::{Control, HighwayConfig, IntersectionConfig, ScenarioConfig};
use pherl_env::{MultiAgentEnv, ScenarioEnv, StepOut, make_env};
use pherl_learn::bench_support::Stepper;
use pherl_learn::{Algorithm, LearnConfig, Policy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Aggregates of evaluation episodes.
#[derive(Default, Debug)]
struct EvalStats {
    reward: f64,
    travel: f64,
    arrived_frac: f64,
    illegal_rate: f64,
    lane_changes: f64,
    refused: f64,
    steps: f64,
}

enum Actor<'a> {
    Greedy(&'a mut Policy),
    Sampled(&'a mut Policy),
    Random,
    Neutral,
    Builtin,
    Heuristic,
}

fn eval(env: &mut ScenarioEnv, actor: &mut Actor, seeds: &[u64]) -> EvalStats {
    let spec = env.spec().clone();
    let (n, a) = (spec.num_slots, spec.action_count);
    let mut out = StepOut::new(&spec);
    let mut actions = vec![spec.neutral_action; n];
    let mut st = EvalStats::default();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for &seed in seeds {
        env.set_control(if matches!(actor, Actor::Builtin) {
            Control::Builtin
        } else {
            Control::Agents
        });
        env.reset(seed, &mut out);
        let mut reward = 0.0;
        while !out.episode_done {
            match actor {
                Actor::Greedy(p) => p.act(&out, &mut actions),
                Actor::Sampled(p) => p.act_stochastic(&out, &mut actions, &mut rng),
                Actor::Random | Actor::Builtin => {
                    for s in 0..n {
                        let legal: Vec<usize> =
                            (0..a).filter(|&k| out.action_mask[s * a + k]).collect();
                        actions[s] = if legal.is_empty() {
                            spec.neutral_action
                        } else {
                            legal[rng.random_range(0..legal.len())] as u32
                        };
                    }
                }
                Actor::Neutral => actions.fill(spec.neutral_action),
                Actor::Heuristic => {
                    for s in 0..n {
                        let v = &out.action_pheromone[s * a..(s + 1) * a];
                        let m = &out.action_mask[s * a..(s + 1) * a];
                        actions[s] = pherl_env::masked_argmax(v, m)
                            .unwrap_or(spec.neutral_action as usize)
                            as u32;
                    }
                }
            }
            env.step(&actions, &mut out);
            reward += out.reward.iter().map(|&r| r as f64).sum::<f64>();
        }
        let recs: Vec<_> = env.trip_records().collect();
        let tts: Vec<f64> = recs.iter().filter_map(|r| r.travel_time()).collect();
        let k = seeds.len() as f64;
        st.reward += reward / k;
        st.travel += tts.iter().sum::<f64>() / tts.len().max(1) as f64 / k;
        st.arrived_frac += tts.len() as f64 / recs.len().max(1) as f64 / k;
        st.lane_changes +=
            recs.iter().map(|r| r.lane_changes as f64).sum::<f64>() / recs.len().max(1) as f64 / k;
        let s = env.stats();
        st.illegal_rate += s.illegal_actions as f64 / s.agent_steps.max(1) as f64 / k;
        st.steps += s.steps as f64 / k;
        st.refused += s.refused_lane_changes as f64 / s.agent_steps.max(1) as f64 / k;
    }
    env.set_control(Control::Agents);
    st
}

fn show(name: &str, s: &EvalStats) {
    println!(
        "{name:>10}: reward {:9.1}  travel {:7.1}s  arrived {:5.3}  illegal {:5.3}  lane-chg/veh {:5.2}  refused {:5.3}  ep-steps {:6.0}",
        s.reward, s.travel, s.arrived_frac, s.illegal_rate, s.lane_changes, s.refused, s.steps
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let scenario = args.next().unwrap_or_else(|| "small-highway".into());
    let algo = args.next().unwrap_or_else(|| "ppo".into());
    let iters: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
    let kv: Vec<(String, String)> = args
        .filter_map(|a| {
            a.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
        })
        .collect();
    let get = |k: &str| kv.iter().find(|(x, _)| x == k).map(|(_, v)| v.clone());
    let f = |k: &str| get(k).map(|v| v.parse::<f64>().expect("number"));

    let scen = match scenario.as_str() {
        "highway" => ScenarioConfig::Highway(HighwayConfig::default()),
        "small-highway" => {
            let mut h = HighwayConfig {
                lanes: 2,
                max_agents: 20,
                ..HighwayConfig::default()
            };
            h.demand.vehicles = 20;
            ScenarioConfig::Highway(h)
        }
        "intersection" => ScenarioConfig::Intersection(IntersectionConfig::default()),
        s => panic!("unknown scenario {s}"),
    };
    let mut scen = scen;
    match &mut scen {
        ScenarioConfig::Highway(h) => {
            if let Some(v) = f("headway") {
                h.demand.headway = v;
            }
            if let Some(v) = f("vehicles") {
                h.demand.vehicles = v as u32;
                h.max_agents = v as u32;
            }
            if let Some(v) = f("lanes") {
                h.lanes = v as u32;
            }
            if let Some(v) = f("dur_min") {
                h.blockage.duration_min = v;
            }
            if let Some(v) = f("start_max") {
                h.blockage.start_time_max = v;
            }
            if let Some(v) = f("step_penalty") {
                h.reward.step_penalty = v as f32;
            }
            if let Some(v) = f("mask_unsafe") {
                h.mask_unsafe_lane_changes = v != 0.0;
            }
            if let Some(v) = f("in_reward") {
                h.pheromone.in_reward = v != 0.0;
            }
        }
        ScenarioConfig::Intersection(c) => {
            if let Some(v) = f("vehicles") {
                c.demand.vehicles_per_flow = v as u32;
                c.max_agents_per_flow = v as u32;
            }
            if let Some(v) = f("headway") {
                c.demand.headway = v;
            }
            if let Some(v) = f("step_penalty") {
                c.reward.step_penalty = v as f32;
            }
        }
        _ => {}
    }
    let alg = if algo == "td3" {
        Algorithm::Td3
    } else {
        Algorithm::Ppo
    };
    let mut cfg = LearnConfig::new(alg);
    cfg.num_envs = f("envs").map_or(4, |v| v as usize);
    cfg.seed = f("seed").map_or(0, |v| v as u64);
    if let Some(v) = f("lr") {
        cfg.ppo.lr = v as f32;
        cfg.td3.lr = v as f32;
    }
    if let Some(v) = get("vf_clip") {
        cfg.ppo.vf_loss_clip = v.parse::<f32>().ok();
    }
    if let Some(v) = f("kl") {
        cfg.ppo.kl_coef = v as f32;
    }
    if let Some(v) = f("ent") {
        cfg.ppo.ent_coef = v as f32;
    }
    if let Some(v) = f("lambda") {
        cfg.ppo.gae_lambda = v as f32;
    }
    if let Some(v) = f("sgd") {
        cfg.ppo.sgd_iters = v as usize;
    }
    if let Some(v) = f("batch") {
        cfg.ppo.train_batch_size = v as usize;
        cfg.td3.steps_per_iteration = v as u64;
    }
    if let Some(v) = f("mb") {
        cfg.ppo.minibatch_size = v as usize;
        cfg.td3.batch_size = v as usize;
    }
    if let Some(v) = f("vf_coef") {
        cfg.ppo.vf_coef = v as f32;
    }
    if let Some(v) = f("norm") {
        cfg.ppo.normalize_advantages = v != 0.0;
    }
    if let Some(v) = f("grad") {
        cfg.ppo.max_grad_norm = Some(v as f32);
        cfg.td3.max_grad_norm = Some(v as f32);
    }
    if let Some(v) = f("starts") {
        cfg.td3.learning_starts = v as u64;
    }
    if let Some(v) = f("train_every") {
        cfg.td3.train_every = v as u64;
    }
    if let Some(v) = f("noise") {
        cfg.td3.exploration_noise = v as f32;
    }
    if let Some(v) = get("hidden") {
        let h: Vec<usize> = v.split('x').map(|x| x.parse().unwrap()).collect();
        cfg.ppo.hidden = h.clone();
        cfg.td3.hidden = h;
    }
    cfg.validate().expect("valid config");
    let n_eval = f("eval").map_or(4, |v| v as usize);
    let every = f("every").map_or(1, |v| v as usize);
    let seeds: Vec<u64> = (0..n_eval as u64).map(|e| 1_000_003 + e * 7919).collect();

    let mut env = make_env(&scen).unwrap();
    show("random", &eval(&mut env, &mut Actor::Random, &seeds));
    show("neutral", &eval(&mut env, &mut Actor::Neutral, &seeds));
    show("builtin", &eval(&mut env, &mut Actor::Builtin, &seeds));
    show("heuristic", &eval(&mut env, &mut Actor::Heuristic, &seeds));

    if let Some(path) = get("load") {
        // Evaluate a trained policy file (e.g. OUT/best.safetensors of `thesis_timing`).
        let id = get("id").unwrap_or_else(|| scenario.clone());
        let mut p = pherl_learn::load_policy_file(std::path::Path::new(&path), &id, env.spec())
            .expect("policy file");
        show(
            "greedy",
            &eval(&mut env, &mut Actor::Greedy(&mut p), &seeds),
        );
        show(
            "sampled",
            &eval(&mut env, &mut Actor::Sampled(&mut p), &seeds),
        );
        return;
    }
    let envs: Vec<ScenarioEnv> = (0..cfg.num_envs)
        .map(|_| make_env(&scen).unwrap())
        .collect();
    let mut st = Stepper::new(envs, &cfg);
    let t0 = std::time::Instant::now();
    let mut steps = 0.0;
    for it in 0..=iters {
        if it % every == 0 || it == iters {
            let mut p = st.policy();
            let g = eval(&mut env, &mut Actor::Greedy(&mut p), &seeds);
            let s = eval(&mut env, &mut Actor::Sampled(&mut p), &seeds);
            println!(
                "-- iter {it} agent-steps {steps} wall {:.1}s",
                t0.elapsed().as_secs_f64()
            );
            show("greedy", &g);
            if alg == Algorithm::Ppo {
                show("sampled", &s);
            }
        }
        if it == iters {
            break;
        }
        let m = st.iteration();
        let g = |k: &str| m.iter().find(|(x, _)| *x == k).map_or(f64::NAN, |x| x.1);
        steps += g("agent_steps");
        if alg == Algorithm::Ppo {
            println!(
                "   it {it}: ent {:.3} kl {:.4} klc {:.3} clip {:.3} vfclip {:.3} vloss {:.2} vmean {:.2} pl {:.4} collect {:.2}s sgd {:.2}s",
                g("entropy"),
                g("kl"),
                g("kl_coef"),
                g("clip_frac"),
                g("vf_clip_frac"),
                g("value_loss"),
                g("value_mean"),
                g("policy_loss"),
                g("collect_s"),
                g("sgd_s")
            );
        } else {
            println!(
                "   it {it}: qloss {:.3} aloss {:.3} q {:.2} updates {} collect {:.2}s sgd {:.2}s",
                g("critic_loss"),
                g("actor_loss"),
                g("q_mean"),
                g("updates"),
                g("collect_s"),
                g("sgd_s")
            );
        }
    }
}
