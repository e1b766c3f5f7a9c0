//! Checkpoints and policy files: [safetensors](https://huggingface.co/docs/safetensors)
//! written atomically (temp file, fsync, rename), loadable from Python.
//!
//! A file holds named f32 tensors — network layers in PyTorch's layout
//! (`actor.layers.0.weight` is `out × in`, as `nn.Linear.weight`), Adam moments (flat,
//! in the crate's internal layout), the TD3 replay buffer — plus a `U8` tensor
//! `__state__` with the JSON run state (scenario id, dims, resolved config, step
//! counters, RNG state, early-stopping state; exact floats stored as bit patterns). The
//! learner's own tensors and scalars are named by the learner ([`crate::Learner::save`]);
//! this module writes and reads them without knowing the algorithm. The
//! header's `__metadata__` records `format`, `kind` (`checkpoint` | `policy`),
//! `scenario_id` and `crc32`: the CRC-32 (IEEE, as Python's `zlib.crc32`) of every byte
//! after the header, so truncation and corruption are detected on load.
//!
//! In Python: `safetensors.torch.load_file("best.safetensors")` gives the tensors;
//! `json.loads(bytes(t["__state__"].tolist()))` the state.

use crate::common::{Algorithm, PheromoneIntegration};
use crate::config::LearnConfig;
use crate::error::LearnError;
use crate::learner::{actor_form, actor_hidden};
use crate::nn::{Activation, Mlp};
use crate::policy::Policy;
pub(crate) use crate::tensors::Tensors;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// `format` of the files this version writes.
/// (`pherl-learn/2`: learners save their own named scalars. A `pherl-learn/1` policy
/// file — the same layout — still loads; a `/1` checkpoint cannot be resumed.)
pub const FORMAT: &str = "pherl-learn/2";
/// The previous format, readable for policy files.
const FORMAT_1: &str = "pherl-learn/1";
/// File name of the full training state in an output directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// File name of the best-evaluated policy in an output directory.
pub const BEST_POLICY_FILE: &str = "best.safetensors";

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
    let bytes: Vec<Vec<u8>> = tensors.0.values().map(|(_, d)| le_bytes(d)).collect();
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
    atomic_write(path, &sorted_header(file))
}

/// `d` as little-endian bytes, into a buffer sized up front (a TD3 checkpoint's replay
/// buffer is up to 5e6 rows, about 400 MB: `flat_map(to_le_bytes).collect()` grew its
/// vector by doubling, element by element, and showed in training profiles).
fn le_bytes(d: &[f32]) -> Vec<u8> {
    let mut out = vec![0u8; d.len() * 4];
    for (o, x) in out.chunks_exact_mut(4).zip(d) {
        o.copy_from_slice(&x.to_le_bytes());
    }
    out
}

/// The same file with its JSON header's keys in sorted order: safetensors writes
/// `__metadata__` from a `HashMap`, so identical runs would otherwise give files that
/// differ in byte order. The header keeps its length (same tokens, reordered; the space
/// padding safetensors aligns the data with is kept), so data offsets are unchanged.
fn sorted_header(mut file: Vec<u8>) -> Vec<u8> {
    let n = u64::from_le_bytes(file[..8].try_into().expect("8 bytes")) as usize;
    let header = &file[8..8 + n];
    let Ok(parsed) =
        serde_json::from_slice::<BTreeMap<String, serde_json::Value>>(header.trim_ascii_end())
    else {
        return file;
    };
    let sorted: BTreeMap<String, serde_json::Value> = parsed
        .into_iter()
        .map(|(k, v)| (k, sort_value(v)))
        .collect();
    let Ok(text) = serde_json::to_vec(&sorted) else {
        return file;
    };
    if text.len() > n {
        return file; // cannot happen (same tokens); keep the valid unsorted file
    }
    file[8..8 + text.len()].copy_from_slice(&text);
    file[8 + text.len()..8 + n].fill(b' ');
    file
}

/// `v` with every object's keys in sorted order.
fn sort_value(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => {
            let sorted: BTreeMap<String, serde_json::Value> =
                m.into_iter().map(|(k, v)| (k, sort_value(v))).collect();
            serde_json::to_value(sorted).expect("a map of JSON values serialises")
        }
        other => other,
    }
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
    let kind = info.get("kind").cloned().unwrap_or_default();
    match info.get("format") {
        Some(f) if f == FORMAT => {}
        Some(f) if f == FORMAT_1 && kind == "policy" => {}
        Some(f) if f == FORMAT_1 => {
            return Err(bad(format!(
                "a `{f}` checkpoint of an older pherl: its learner state cannot be resumed \
                 by this version (`{FORMAT}`); train into a fresh folder"
            )));
        }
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
        let v: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        // A valid checksum proves the bytes are as written, not that they are usable: a
        // crafted (or diverged) file with NaN/inf weights is refused here, not evaluated.
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!(
                "tensor `{name}` holds a non-finite value ({}) at index {i}",
                v[i]
            )));
        }
        tensors.put(name, view.shape().to_vec(), v);
    }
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
        Mlp::new(&sizes, self.activation, actor_form(self.algorithm).0)
    }

    /// Header for a run of `cfg`.
    pub fn for_run(
        cfg: &LearnConfig,
        scenario_id: &str,
        spec: &pherl_env_api::EnvSpec,
        steps: u64,
    ) -> Self {
        let (hidden, activation) = actor_hidden(cfg);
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
        actor_form(h.algorithm).1,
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
    fn format_1_policies_load_format_1_checkpoints_are_refused() {
        let dir = std::env::temp_dir().join(format!("pherl-ckpt-f1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut t = Tensors::default();
        t.put("a", vec![1], vec![1.0]);
        for kind in ["policy", "checkpoint"] {
            let path = dir.join(format!("{kind}.safetensors"));
            write_file(&path, kind, "toy", &t, "{}").unwrap();
            // The same file as pherl-learn/1 wrote it (the CRC covers the data only).
            let mut bytes = std::fs::read(&path).unwrap();
            let (new, old) = (FORMAT.as_bytes(), FORMAT_1.as_bytes());
            let at = bytes.windows(new.len()).position(|w| w == new).unwrap();
            bytes[at..at + old.len()].copy_from_slice(old);
            std::fs::write(&path, &bytes).unwrap();
            match (kind, read_file(&path)) {
                ("policy", r) => assert!(r.is_ok(), "{r:?}"),
                (_, Err(e)) => assert!(e.to_string().contains("fresh folder"), "{e}"),
                (_, Ok(_)) => panic!("a /1 checkpoint was accepted"),
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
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
