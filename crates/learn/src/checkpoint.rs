//! Checkpoints and policy files: [safetensors](https://huggingface.co/docs/safetensors)
//! written atomically (temp file, fsync, rename), loadable from Python.
//!
//! A file holds named f32 tensors — network layers in PyTorch's layout
//! (`actor.layers.0.weight` is `out × in`, as `nn.Linear.weight`), Adam moments (flat,
//! in the crate's internal layout), the TD3 replay buffer — plus a `U8` tensor
//! `__state__` with the JSON run state (scenario id, dims, resolved config, step
//! counters, RNG state, early-stopping state; exact floats stored as bit patterns). The
//! header's `__metadata__` records `format`, `kind` (`checkpoint` | `policy`),
//! `scenario_id` and `crc32`: the CRC-32 (IEEE, as Python's `zlib.crc32`) of every byte
//! after the header, so truncation and corruption are detected on load.
//!
//! In Python: `safetensors.torch.load_file("best.safetensors")` gives the tensors;
//! `json.loads(bytes(t["__state__"].tolist()))` the state.

use crate::config::{Algorithm, LearnConfig, PheromoneIntegration};
use crate::error::LearnError;
use crate::nn::{Activation, Mlp};
use crate::policy::Policy;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// `format` of the files this version writes.
pub const FORMAT: &str = "pherl-learn/1";
/// File name of the full training state in an output directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// File name of the best-evaluated policy in an output directory.
pub const BEST_POLICY_FILE: &str = "best.safetensors";

/// Named tensors of one file (name → shape, f32 data).
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Tensors(pub BTreeMap<String, (Vec<usize>, Vec<f32>)>);

impl Tensors {
    /// Adds a tensor.
    pub fn put(&mut self, name: impl Into<String>, shape: Vec<usize>, data: Vec<f32>) {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.0.insert(name.into(), (shape, data));
    }

    /// Takes a tensor that must hold exactly `len` values.
    pub fn take(&mut self, path: &Path, name: &str, len: usize) -> Result<Vec<f32>, LearnError> {
        let (_, data) = self
            .0
            .remove(name)
            .ok_or_else(|| LearnError::corrupt(path, format!("tensor `{name}` is missing")))?;
        if data.len() != len {
            return Err(LearnError::corrupt(
                path,
                format!("tensor `{name}` has {} values, expected {len}", data.len()),
            ));
        }
        Ok(data)
    }

    /// Stores an MLP's layers under `prefix.layers.{l}.weight|bias` (PyTorch layout).
    pub fn put_mlp(&mut self, prefix: &str, mlp: &Mlp, params: &[f32]) {
        for l in 0..mlp.num_layers() {
            let (n_in, n_out) = mlp.layer_shape(l);
            let (w, b) = mlp.export_layer(params, l);
            self.put(format!("{prefix}.layers.{l}.weight"), vec![n_out, n_in], w);
            self.put(format!("{prefix}.layers.{l}.bias"), vec![n_out], b);
        }
    }

    /// Reads an MLP's layers written by [`Tensors::put_mlp`].
    pub fn take_mlp(
        &mut self,
        path: &Path,
        prefix: &str,
        mlp: &Mlp,
    ) -> Result<Vec<f32>, LearnError> {
        let mut params = vec![0.0; mlp.num_params()];
        for l in 0..mlp.num_layers() {
            let (n_in, n_out) = mlp.layer_shape(l);
            let w = self.take(path, &format!("{prefix}.layers.{l}.weight"), n_in * n_out)?;
            let b = self.take(path, &format!("{prefix}.layers.{l}.bias"), n_out)?;
            mlp.import_layer(&mut params, l, &w, &b);
        }
        Ok(params)
    }
}

/// CRC-32 (IEEE 802.3, reflected, as zlib).
pub(crate) fn crc32(bytes: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    let mut c = !0u32;
    for &b in bytes {
        c = table[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

/// Writes `tensors` and `state` (JSON) to `path` atomically.
pub(crate) fn write_file(
    path: &Path,
    kind: &str,
    scenario_id: &str,
    tensors: &Tensors,
    state: &str,
) -> Result<(), LearnError> {
    let bytes: Vec<Vec<u8>> = tensors
        .0
        .values()
        .map(|(_, d)| d.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let mut views: Vec<(String, TensorView<'_>)> = Vec::with_capacity(bytes.len() + 1);
    for ((name, (shape, _)), b) in tensors.0.iter().zip(&bytes) {
        let v = TensorView::new(Dtype::F32, shape.clone(), b)
            .map_err(|e| LearnError::corrupt(path, e.to_string()))?;
        views.push((name.clone(), v));
    }
    let state_view = TensorView::new(Dtype::U8, vec![state.len()], state.as_bytes())
        .map_err(|e| LearnError::corrupt(path, e.to_string()))?;
    views.push(("__state__".into(), state_view));
    // The CRC covers the data section, which safetensors lays out in a fixed order
    // independent of the metadata: serialise once to learn it, then with the CRC.
    let meta = |crc: &str| {
        HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("kind".to_string(), kind.to_string()),
            ("scenario_id".to_string(), scenario_id.to_string()),
            ("crc32".to_string(), crc.to_string()),
        ])
    };
    let draft = safetensors::serialize(
        views.iter().map(|(n, v)| (n.as_str(), v.clone())),
        Some(meta("00000000")),
    )
    .map_err(|e| LearnError::corrupt(path, e.to_string()))?;
    let data_start = 8 + u64::from_le_bytes(draft[..8].try_into().expect("8 bytes")) as usize;
    let crc = format!("{:08x}", crc32(&draft[data_start..]));
    let file = safetensors::serialize(
        views.iter().map(|(n, v)| (n.as_str(), v.clone())),
        Some(meta(&crc)),
    )
    .map_err(|e| LearnError::corrupt(path, e.to_string()))?;
    atomic_write(path, &file)
}

/// Writes `bytes` to `path` atomically and durably (`pherl_util::atomic_write`: temp
/// file beside it, fsync, rename, fsync of the folder).
pub(crate) fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    pherl_util::atomic_write(path, bytes).map_err(|e| LearnError::io(path, e))
}

/// Reads a file written by [`write_file`]: its kind, tensors and state JSON.
pub(crate) fn read_file(path: &Path) -> Result<(String, Tensors, String), LearnError> {
    let bytes = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    let bad = |r: String| LearnError::corrupt(path, r);
    let (n, meta) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| bad(format!("unreadable (truncated?): {e}")))?;
    let info = meta.metadata().clone().unwrap_or_default();
    match info.get("format") {
        Some(f) if f == FORMAT => {}
        Some(f) => return Err(bad(format!("format `{f}`, this version reads `{FORMAT}`"))),
        None => {
            return Err(bad(
                "a safetensors file, but not written by pherl-learn".into()
            ));
        }
    }
    let data = &bytes[8 + n..];
    if data.len() != meta.data_len() {
        return Err(bad(format!(
            "data section has {} bytes, the header says {} (truncated)",
            data.len(),
            meta.data_len()
        )));
    }
    let want = info.get("crc32").cloned().unwrap_or_default();
    let got = format!("{:08x}", crc32(data));
    if want != got {
        return Err(bad(format!(
            "checksum mismatch (crc32 {got}, header says {want}): the file is corrupt"
        )));
    }
    let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
    let mut tensors = Tensors::default();
    let mut state = None;
    for (name, view) in st.iter() {
        if name == "__state__" {
            state = Some(
                String::from_utf8(view.data().to_vec())
                    .map_err(|_| bad("state is not UTF-8".into()))?,
            );
            continue;
        }
        if view.dtype() != Dtype::F32 {
            return Err(bad(format!(
                "tensor `{name}` is {:?}, expected F32",
                view.dtype()
            )));
        }
        let v = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        tensors.put(name, view.shape().to_vec(), v);
    }
    let kind = info.get("kind").cloned().unwrap_or_default();
    Ok((
        kind,
        tensors,
        state.ok_or_else(|| bad("no __state__ tensor".into()))?,
    ))
}

/// The contents of a checkpoint or policy file, for inspection and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct FileContents {
    /// `checkpoint` or `policy`.
    pub kind: String,
    /// Every f32 tensor by name: (shape, values).
    pub tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    /// The run state as JSON.
    pub state_json: String,
}

/// Reads and verifies (format, checksum) a file written by this crate.
pub fn read_contents(path: &Path) -> Result<FileContents, LearnError> {
    let (kind, tensors, state_json) = read_file(path)?;
    Ok(FileContents {
        kind,
        tensors: tensors.0,
        state_json,
    })
}

/// The policy description stored in every file (what `load_policy` needs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct PolicyHeader {
    pub scenario_id: String,
    pub algorithm: Algorithm,
    pub obs_dim: usize,
    pub action_count: usize,
    pub neutral_action: u32,
    pub hidden: Vec<usize>,
    pub activation: Activation,
    pub integration: PheromoneIntegration,
    pub pheromone_scale: f32,
    /// Agent-steps trained when written.
    pub steps: u64,
}

impl PolicyHeader {
    /// The actor's architecture.
    pub fn actor(&self) -> Mlp {
        let mut sizes = vec![self.obs_dim];
        sizes.extend(&self.hidden);
        sizes.push(self.action_count);
        let out = match self.algorithm {
            Algorithm::Ppo => Activation::Identity,
            Algorithm::Td3 => Activation::Tanh,
        };
        Mlp::new(&sizes, self.activation, out)
    }

    /// Header for a run of `cfg`.
    pub fn for_run(
        cfg: &LearnConfig,
        scenario_id: &str,
        spec: &pherl_env_api::EnvSpec,
        steps: u64,
    ) -> Self {
        let (hidden, activation) = match cfg.algorithm {
            Algorithm::Ppo => (cfg.ppo.hidden.clone(), cfg.ppo.activation),
            Algorithm::Td3 => (cfg.td3.hidden.clone(), cfg.td3.activation),
        };
        PolicyHeader {
            scenario_id: scenario_id.to_string(),
            algorithm: cfg.algorithm,
            obs_dim: spec.observation.dim(),
            action_count: spec.action_count,
            neutral_action: spec.neutral_action,
            hidden,
            activation,
            integration: cfg.pheromone_integration,
            pheromone_scale: if cfg.pheromone_integration == PheromoneIntegration::None {
                0.0
            } else {
                cfg.pheromone_scale
            },
            steps,
        }
    }

    /// Errors unless the header fits `scenario_id` and `spec`.
    pub fn check(
        &self,
        path: &Path,
        scenario_id: &str,
        spec: &pherl_env_api::EnvSpec,
    ) -> Result<(), LearnError> {
        if self.scenario_id != scenario_id {
            return Err(LearnError::ScenarioMismatch {
                path: path.into(),
                expected: scenario_id.into(),
                found: self.scenario_id.clone(),
            });
        }
        for (what, expected, found) in [
            ("observation dim", spec.observation.dim(), self.obs_dim),
            ("action count", spec.action_count, self.action_count),
        ] {
            if expected != found {
                return Err(LearnError::SpecMismatch {
                    path: path.into(),
                    what,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}

#[derive(Serialize, Deserialize)]
struct PolicyFileState {
    policy: PolicyHeader,
    eval_reward: Option<f64>,
}

/// Writes a policy-only file (`best.safetensors`).
pub(crate) fn write_policy(
    path: &Path,
    header: &PolicyHeader,
    policy: &Policy,
    eval_reward: Option<f64>,
) -> Result<(), LearnError> {
    let mut t = Tensors::default();
    t.put_mlp("actor", &policy.net, &policy.params);
    let state = serde_json::to_string(&PolicyFileState {
        policy: header.clone(),
        eval_reward,
    })
    .expect("serialisable");
    write_file(path, "policy", &header.scenario_id, &t, &state)
}

/// Reads the policy header from a state JSON of either kind of file.
fn header_of(path: &Path, state: &str) -> Result<PolicyHeader, LearnError> {
    #[derive(Deserialize)]
    struct Any {
        policy: PolicyHeader,
    }
    serde_json::from_str::<Any>(state)
        .map(|a| a.policy)
        .map_err(|e| LearnError::corrupt(path, format!("state: {e}")))
}

/// Loads the greedy policy of a file (policy or checkpoint), checking scenario and dims.
pub fn load_policy_file(
    path: &Path,
    expected_scenario_id: &str,
    spec: &pherl_env_api::EnvSpec,
) -> Result<Policy, LearnError> {
    let (_, mut tensors, state) = read_file(path)?;
    let h = header_of(path, &state)?;
    h.check(path, expected_scenario_id, spec)?;
    let net = h.actor();
    let params = tensors.take_mlp(path, "actor", &net)?;
    Ok(Policy::new(
        h.algorithm,
        net,
        params,
        spec.neutral_action,
        h.integration,
        h.pheromone_scale,
    ))
}

/// Loads the policy of a training output directory: `best.safetensors` (the best
/// evaluation) if present, else the latest `checkpoint.safetensors`.
pub fn load_policy(
    dir: &Path,
    expected_scenario_id: &str,
    spec: &pherl_env_api::EnvSpec,
) -> Result<Policy, LearnError> {
    for name in [BEST_POLICY_FILE, CHECKPOINT_FILE] {
        let p = dir.join(name);
        if p.exists() {
            return load_policy_file(&p, expected_scenario_id, spec);
        }
    }
    Err(LearnError::NoPolicy { dir: dir.into() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_zlib() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_and_damage_detection() {
        let dir = std::env::temp_dir().join(format!("pherl-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.safetensors");
        let mut t = Tensors::default();
        t.put("a", vec![2, 2], vec![1.0, 2.0, 3.0, f32::MIN_POSITIVE]);
        t.put("b", vec![1], vec![-0.0]);
        write_file(&path, "checkpoint", "toy", &t, "{\"k\":1}").unwrap();
        let (kind, back, state) = read_file(&path).unwrap();
        assert_eq!((kind.as_str(), state.as_str()), ("checkpoint", "{\"k\":1}"));
        assert_eq!(back.0.get("a"), t.0.get("a"));
        assert_eq!(back.0["b"].1[0].to_bits(), (-0.0f32).to_bits());
        let bytes = std::fs::read(&path).unwrap();
        // Truncated anywhere: a clear error, never a panic.
        for cut in [0, 5, 8, 40, bytes.len() / 2, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let e = read_file(&path).unwrap_err();
            assert!(matches!(e, LearnError::Corrupt { .. }), "cut {cut}: {e}");
        }
        // One flipped bit in the data: checksum mismatch.
        let mut flipped = bytes.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0x10;
        std::fs::write(&path, &flipped).unwrap();
        let e = read_file(&path).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        std::fs::write(&path, b"not a checkpoint at all").unwrap();
        assert!(read_file(&path).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Scalars of a learner that its tensors do not hold.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct LearnerScalars {
    /// PPO's adaptive KL coefficient (f32 bits).
    pub kl_coef_bits: u32,
    /// Adam step counters, one per optimiser.
    pub adam_t: Vec<u64>,
    /// TD3: agent-steps collected.
    pub td3_steps: u64,
    /// TD3: gradient steps taken.
    pub td3_updates: u64,
    /// TD3: agent-steps not yet paid for by updates.
    pub td3_credit: u64,
    /// TD3: next replay row to overwrite.
    pub replay_pos: usize,
    /// TD3: replay rows stored.
    pub replay_len: usize,
}

fn put_adam(t: &mut Tensors, name: &str, a: &crate::nn::Adam) {
    t.put(format!("adam.{name}.m"), vec![a.m.len()], a.m.clone());
    t.put(format!("adam.{name}.v"), vec![a.v.len()], a.v.clone());
}

fn take_adam(
    t: &mut Tensors,
    path: &Path,
    name: &str,
    a: &mut crate::nn::Adam,
    step: u64,
) -> Result<(), LearnError> {
    let n = a.m.len();
    a.m = t.take(path, &format!("adam.{name}.m"), n)?;
    a.v = t.take(path, &format!("adam.{name}.v"), n)?;
    a.t = step;
    Ok(())
}

/// PPO's networks and optimiser state.
pub(crate) fn save_ppo(p: &crate::ppo::Ppo, t: &mut Tensors) -> LearnerScalars {
    t.put_mlp("actor", &p.actor, &p.actor_params);
    t.put_mlp("critic", &p.critic, &p.critic_params);
    put_adam(t, "actor", &p.actor_opt);
    put_adam(t, "critic", &p.critic_opt);
    LearnerScalars {
        kl_coef_bits: p.kl_coef.to_bits(),
        adam_t: vec![p.actor_opt.t, p.critic_opt.t],
        ..Default::default()
    }
}

/// Restores what [`save_ppo`] wrote.
pub(crate) fn load_ppo(
    p: &mut crate::ppo::Ppo,
    t: &mut Tensors,
    s: &LearnerScalars,
    path: &Path,
) -> Result<(), LearnError> {
    let steps = adam_steps(path, s, 2)?;
    p.actor_params = t.take_mlp(path, "actor", &p.actor)?;
    p.critic_params = t.take_mlp(path, "critic", &p.critic)?;
    take_adam(t, path, "actor", &mut p.actor_opt, steps[0])?;
    take_adam(t, path, "critic", &mut p.critic_opt, steps[1])?;
    p.kl_coef = f32::from_bits(s.kl_coef_bits);
    Ok(())
}

fn adam_steps(path: &Path, s: &LearnerScalars, n: usize) -> Result<Vec<u64>, LearnError> {
    if s.adam_t.len() != n {
        return Err(LearnError::corrupt(
            path,
            format!("{} optimiser step counters, expected {n}", s.adam_t.len()),
        ));
    }
    Ok(s.adam_t.clone())
}

/// TD3's networks, targets, optimisers and replay buffer.
pub(crate) fn save_td3(p: &crate::td3::Td3, t: &mut Tensors) -> LearnerScalars {
    t.put_mlp("actor", &p.actor, &p.actor_params);
    t.put_mlp("actor_target", &p.actor, &p.actor_target);
    t.put_mlp("q1", &p.critic, &p.q1_params);
    t.put_mlp("q1_target", &p.critic, &p.q1_target);
    t.put_mlp("q2", &p.critic, &p.q2_params);
    t.put_mlp("q2_target", &p.critic, &p.q2_target);
    put_adam(t, "actor", &p.actor_opt);
    put_adam(t, "q1", &p.q1_opt);
    put_adam(t, "q2", &p.q2_opt);
    let r = &p.replay;
    let n = r.len();
    t.put("replay.obs", vec![n, r.obs_dim], r.obs.clone());
    t.put("replay.actions", vec![n, r.act_dim], r.actions.clone());
    t.put("replay.rewards", vec![n], r.rewards.clone());
    t.put("replay.next_obs", vec![n, r.obs_dim], r.next_obs.clone());
    t.put("replay.terminated", vec![n], r.terminated.clone());
    LearnerScalars {
        adam_t: vec![p.actor_opt.t, p.q1_opt.t, p.q2_opt.t],
        td3_steps: p.steps,
        td3_updates: p.updates,
        td3_credit: p.credit,
        replay_pos: r.pos,
        replay_len: n,
        ..Default::default()
    }
}

/// Restores what [`save_td3`] wrote.
pub(crate) fn load_td3(
    p: &mut crate::td3::Td3,
    t: &mut Tensors,
    s: &LearnerScalars,
    path: &Path,
) -> Result<(), LearnError> {
    let steps = adam_steps(path, s, 3)?;
    p.actor_params = t.take_mlp(path, "actor", &p.actor)?;
    p.actor_target = t.take_mlp(path, "actor_target", &p.actor)?;
    p.q1_params = t.take_mlp(path, "q1", &p.critic)?;
    p.q1_target = t.take_mlp(path, "q1_target", &p.critic)?;
    p.q2_params = t.take_mlp(path, "q2", &p.critic)?;
    p.q2_target = t.take_mlp(path, "q2_target", &p.critic)?;
    take_adam(t, path, "actor", &mut p.actor_opt, steps[0])?;
    take_adam(t, path, "q1", &mut p.q1_opt, steps[1])?;
    take_adam(t, path, "q2", &mut p.q2_opt, steps[2])?;
    let n = s.replay_len;
    if n > p.replay.capacity
        || (n < p.replay.capacity && s.replay_pos != 0)
        || s.replay_pos >= p.replay.capacity.max(1)
    {
        return Err(LearnError::corrupt(
            path,
            "replay buffer size or position out of range",
        ));
    }
    let (d, a) = (p.replay.obs_dim, p.replay.act_dim);
    p.replay.obs = t.take(path, "replay.obs", n * d)?;
    p.replay.actions = t.take(path, "replay.actions", n * a)?;
    p.replay.rewards = t.take(path, "replay.rewards", n)?;
    p.replay.next_obs = t.take(path, "replay.next_obs", n * d)?;
    p.replay.terminated = t.take(path, "replay.terminated", n)?;
    p.replay.pos = s.replay_pos;
    p.steps = s.td3_steps;
    p.updates = s.td3_updates;
    p.credit = s.td3_credit;
    Ok(())
}
