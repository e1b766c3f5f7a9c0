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
//! after the header, so truncation and corruption are detected on load. Only a regular
//! file of at most [`MAX_FILE_BYTES`] is read (a symlink to `/dev/zero` is refused before
//! a byte is read), and a valid checksum is not taken for a valid file: every weight must
//! be finite and the policy header's counters within what a run can reach.
//!
//! In Python: `safetensors.torch.load_file("best.safetensors")` gives the tensors;
//! `json.loads(bytes(t["__state__"].tolist()))` the state.

use crate::common::PheromoneIntegration;
use crate::config::{Algorithm, LearnConfig};
use crate::error::LearnError;
use crate::nn::{Activation, Mlp};
use crate::policy::Policy;
pub(crate) use crate::tensors::Tensors;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Write;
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

/// CRC-32 (IEEE 802.3, reflected, as zlib): `crc32fast`, which uses the CPU's
/// carry-less multiply (a 5e6-row replay buffer is about 400 MB per checkpoint).
pub(crate) fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// One entry of a file's data section: name, dtype, shape, bytes.
type Section<'a> = (&'a str, Dtype, Vec<usize>, Cow<'a, [u8]>);

/// Writes `tensors` and `state` (JSON) to `path` atomically.
///
/// The file is what `safetensors::serialize` makes of the same tensors, with its JSON
/// header's keys in sorted order (the crate writes `__metadata__` from a `HashMap`, so
/// identical runs would otherwise give files that differ in byte order). It is streamed
/// from the learner's own arrays: no copy of the data is made (the crate's `serialize`
/// builds the whole file in memory, and the CRC had to be known before the header, so
/// that took a draft, the file and a copy of each array: four copies of up to 400 MB,
/// ten times per grid training). The unit test `streamed_file_equals_safetensors_own`
/// holds it byte for byte to the crate's output.
pub(crate) fn write_file(
    path: &Path,
    kind: &str,
    scenario_id: &str,
    tensors: &Tensors<'_>,
    state: &str,
) -> Result<(), LearnError> {
    // safetensors' order: by dtype, descending (F32 before U8), then by name; the map
    // iterates by name.
    let mut sections: Vec<Section<'_>> = tensors
        .0
        .iter()
        .map(|(name, (shape, d))| (name.as_str(), Dtype::F32, shape.clone(), f32_bytes(d)))
        .collect();
    sections.push((
        "__state__",
        Dtype::U8,
        vec![state.len()],
        Cow::Borrowed(state.as_bytes()),
    ));
    let mut crc = crc32fast::Hasher::new();
    for (_, _, _, b) in &sections {
        crc.update(b);
    }
    let meta = BTreeMap::from([
        ("crc32", format!("{:08x}", crc.finalize())),
        ("format", FORMAT.to_string()),
        ("kind", kind.to_string()),
        ("scenario_id", scenario_id.to_string()),
    ]);
    let mut header = BTreeMap::from([("__metadata__", serde_json::json!(meta))]);
    let mut offset = 0usize;
    for (name, dtype, shape, b) in &sections {
        // Keys in sorted order (whether or not serde_json preserves insertion order).
        let info = serde_json::json!({
            "data_offsets": [offset, offset + b.len()],
            "dtype": dtype,
            "shape": shape,
        });
        offset += b.len();
        header.insert(name, info);
    }
    let mut text = serde_json::to_vec(&header).expect("a map of JSON values serialises");
    // safetensors pads the header with spaces to a multiple of 8 bytes.
    text.resize(text.len().next_multiple_of(8), b' ');
    pherl_util::atomic_write_with(
        path,
        |tmp| {
            let mut f = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(tmp)?);
            f.write_all(&(text.len() as u64).to_le_bytes())?;
            f.write_all(&text)?;
            for (_, _, _, b) in &sections {
                f.write_all(b)?;
            }
            f.flush()
        },
        |e| e,
    )
    .map_err(|e| LearnError::io(path, e))
}

/// `d` as the little-endian bytes a safetensors file holds: the array itself on a
/// little-endian machine, a converted copy elsewhere.
fn f32_bytes(d: &[f32]) -> Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        Cow::Borrowed(bytemuck::cast_slice(d))
    } else {
        Cow::Owned(d.iter().flat_map(|x| x.to_le_bytes()).collect())
    }
}

/// Writes `bytes` to `path` atomically and durably (`pherl_util::atomic_write`: temp
/// file beside it, fsync, rename, fsync of the folder).
pub(crate) fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    pherl_util::atomic_write(path, bytes).map_err(|e| LearnError::io(path, e))
}

/// The largest checkpoint or policy file read (bytes): a 5e6-row TD3 replay buffer makes
/// a checkpoint of about 400 MB, so this is far above any real run's.
pub const MAX_FILE_BYTES: u64 = 64 << 30;

/// The most agent-steps a run counts (`total_steps`' bound in [`LearnConfig::validate`]):
/// a file claiming more was not written by a run.
pub(crate) const MAX_STEPS: u64 = u64::MAX / 4;

/// Reads `path` whole if it is a regular file (a symlink to one is fine) of at most `max`
/// bytes: a folder, a device (`/dev/zero`), a FIFO or a socket is refused before a byte
/// is read, and so is a larger file; a file that grows while read is cut at `max + 1`
/// bytes and refused.
fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>, LearnError> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| LearnError::io(path, e))?;
    if !meta.is_file() {
        return Err(LearnError::corrupt(
            path,
            "not a regular file (a folder, device, FIFO or socket is never read)",
        ));
    }
    let too_big =
        |len: u64| LearnError::corrupt(path, format!("{len} bytes; at most {max} bytes are read"));
    if meta.len() > max {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| LearnError::io(path, e))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| LearnError::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Reads a file written by [`write_file`]: its kind, tensors and state JSON. Only a
/// regular file of at most [`MAX_FILE_BYTES`] is read.
pub(crate) fn read_file(path: &Path) -> Result<(String, Tensors<'static>, String), LearnError> {
    let bytes = read_bounded(path, MAX_FILE_BYTES)?;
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
        tensors: tensors
            .0
            .into_iter()
            .map(|(name, (shape, d))| (name, (shape, d.into_owned())))
            .collect(),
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
        Mlp::new(&sizes, self.activation, self.algorithm.actor_form().0)
    }

    /// Header for a run of `cfg`.
    pub fn for_run(
        cfg: &LearnConfig,
        scenario_id: &str,
        spec: &pherl_env_api::EnvSpec,
        steps: u64,
    ) -> Self {
        let (hidden, activation) = cfg.actor_hidden();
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
    let h = serde_json::from_str::<Any>(state)
        .map(|a| a.policy)
        .map_err(|e| LearnError::corrupt(path, format!("state: {e}")))?;
    // Fields no run writes, however valid the checksum: refused before a network is built.
    if h.steps > MAX_STEPS {
        return Err(LearnError::corrupt(
            path,
            format!(
                "state field `policy.steps` is {}, at most {MAX_STEPS} is possible",
                h.steps
            ),
        ));
    }
    if crate::common::hidden("policy.hidden", &h.hidden).is_err() {
        return Err(LearnError::corrupt(
            path,
            format!(
                "state field `policy.hidden` is {:?}, allowed: at most 8 layers, each 1..=4096 wide",
                h.hidden
            ),
        ));
    }
    Ok(h)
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
        h.algorithm.actor_form().1,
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

    /// What pherl wrote before checkpoints were streamed: `safetensors::serialize`, then
    /// the JSON header's keys sorted in place (same length, same padding).
    fn safetensors_own(kind: &str, scenario_id: &str, t: &Tensors<'_>, state: &str) -> Vec<u8> {
        use safetensors::tensor::TensorView;
        use std::collections::HashMap;
        fn sort_value(v: serde_json::Value) -> serde_json::Value {
            match v {
                serde_json::Value::Object(m) => {
                    let sorted: BTreeMap<String, serde_json::Value> =
                        m.into_iter().map(|(k, v)| (k, sort_value(v))).collect();
                    serde_json::to_value(sorted).unwrap()
                }
                other => other,
            }
        }
        let bytes: Vec<Vec<u8>> =
            t.0.values()
                .map(|(_, d)| d.iter().flat_map(|x| x.to_le_bytes()).collect())
                .collect();
        let mut views: Vec<(String, TensorView<'_>)> =
            t.0.iter()
                .zip(&bytes)
                .map(|((n, (shape, _)), b)| {
                    (
                        n.clone(),
                        TensorView::new(Dtype::F32, shape.clone(), b).unwrap(),
                    )
                })
                .collect();
        views.push((
            "__state__".into(),
            TensorView::new(Dtype::U8, vec![state.len()], state.as_bytes()).unwrap(),
        ));
        let mut data = Vec::new();
        for b in &bytes {
            data.extend_from_slice(b);
        }
        data.extend_from_slice(state.as_bytes());
        let meta = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("kind".to_string(), kind.to_string()),
            ("scenario_id".to_string(), scenario_id.to_string()),
            ("crc32".to_string(), format!("{:08x}", crc32(&data))),
        ]);
        let mut file = safetensors::serialize(views, Some(meta)).unwrap();
        let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
        let parsed: BTreeMap<String, serde_json::Value> =
            serde_json::from_slice(file[8..8 + n].trim_ascii_end()).unwrap();
        let sorted: BTreeMap<String, serde_json::Value> = parsed
            .into_iter()
            .map(|(k, v)| (k, sort_value(v)))
            .collect();
        let text = serde_json::to_vec(&sorted).unwrap();
        file[8..8 + text.len()].copy_from_slice(&text);
        file[8 + text.len()..8 + n].fill(b' ');
        file
    }

    #[test]
    fn streamed_file_equals_safetensors_own() {
        let dir = std::env::temp_dir().join(format!("pherl-ckpt-st-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.safetensors");
        // Header lengths over all residues mod 8 (the padding), empty and scalar-like
        // tensors, names that sort around `__state__`, a borrowed and an owned array.
        let big: Vec<f32> = (0..1000).map(|i| (i as f32).sin()).collect();
        for extra in 0..9 {
            let mut t = Tensors::default();
            t.put("actor.layers.0.weight", vec![4, 250], &big[..]);
            t.put("a".repeat(extra + 1), vec![0], Vec::new());
            t.put("Z_upper", vec![1], vec![f32::MIN_POSITIVE]);
            t.put("_x", vec![2, 1], vec![-0.0, f32::MAX]);
            let state = format!("{{\"k\":{}}}", "1".repeat(extra));
            write_file(&path, "checkpoint", "grid-2x2", &t, &state).unwrap();
            let want = safetensors_own("checkpoint", "grid-2x2", &t, &state);
            assert_eq!(std::fs::read(&path).unwrap(), want, "extra {extra}");
            let (kind, back, st) = read_file(&path).unwrap();
            assert_eq!((kind.as_str(), st.as_str()), ("checkpoint", state.as_str()));
            assert_eq!(back, t);
        }
        std::fs::remove_dir_all(&dir).unwrap();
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
    fn only_regular_files_of_bounded_size_are_read() {
        let dir = std::env::temp_dir().join(format!("pherl-ckpt-size-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // A folder, and a symlink to a device that never ends: refused before any read.
        let e = read_file(&dir).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let link = dir.join("zero.safetensors");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let e = read_file(&link).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        // A regular file over the bound: refused without reading it.
        let big = dir.join("big.safetensors");
        std::fs::write(&big, vec![0u8; 100]).unwrap();
        let e = read_bounded(&big, 99).unwrap_err().to_string();
        assert!(e.contains("100 bytes") && e.contains("at most 99"), "{e}");
        assert_eq!(read_bounded(&big, 100).unwrap().len(), 100);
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
