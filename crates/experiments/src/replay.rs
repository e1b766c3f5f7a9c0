//! Recorded trajectories for the replay viewer (`viewer/index.html`): one evaluation
//! episode, step by step, as NDJSON in the format `pherl-replay`, version 1.
//!
//! The episode is the evaluation path's own ([`record_episode_observed`]): the recorder is a
//! [`StepObserver`], so a recording of `(method, seed, trial)` is exactly the run `pherl
//! eval` / `pherl reproduce` measure for that seed and trial.
//!
//! # Format `pherl-replay/1`
//!
//! One JSON object per line; numbers in SI units (m, s, m/s), positions in the network's
//! x/y plane (y up; the env's `scene`: SUMO's lane layout), vehicle angles in
//! SUMO's convention (degrees, 0 = north, clockwise).
//!
//! 1. A header, `{"type": "header", "format": "pherl-replay", "version": 1, ...}`: the
//!    scenario (plan name, kind, id and resolved config), the policy, seed, trial and
//!    episode seed; `network` (`lane_width`, `bounds` `[x0, y0, x1, y1]`, `nodes`, `edges`
//!    and `lanes`, each lane with its `shape`, a polyline of `[x, y]`, including the
//!    internal lanes that cross junctions); `zones` (`id`, `label`, `kind`
//!    `lane_segment` | `leg`, the lane or edge, `shape` and `width`: each zone is the
//!    strip of that width along its shape); `actions` (names, by index),
//!    `neutral_action`, `action_source` (`policy`: the policy's choice; `executed`: under
//!    the simulator's built-in models, the lane change it made in the next step;
//!    `none`); `vehicle` (`length`, `width`); `vehicle_columns`, `flags`, `metrics` (the
//!    names of the per-step metrics) and `blockages` (lane, `start`, `length`, `from`,
//!    `until` or null, `shape`).
//! 2. One line per recorded step `t = 0, 1, ..., steps` (0 = right after reset):
//!    `{"type": "step", "t", "time", "veh": [[id, x, y, angle, lane, pos, speed, action,
//!    flags], ...], "field": [one value per zone], "blocked": [indices of the active
//!    blockages], "metrics": {...}}`. `action` is what the vehicle chose at this step
//!    (executed in the step to `t + 1`; null when it chooses nothing). Flags: 1 =
//!    arrived in the step just executed (shown once, at its last position), 2 = an
//!    active blockage lies ahead on its lane, 4 = the chosen action was illegal
//!    (masked; executed as the neutral action).
//! 3. An end line, `{"type": "end", "frames", "steps", "all_arrived", "metrics": {...}}`
//!    (Table 6.1's metrics of the run). A file without it is truncated.
//!
//! [`validate`] checks a file line by line and names the first bad line;
//! [`inline_html`] embeds one into the viewer as a single self-contained page.

use crate::cache::fnv;
use crate::config::{PolicyKind, ReproduceConfig, Trial};
use crate::error::{ExperimentError, Result};
use crate::metrics::{RunMetrics, run_metrics};
use crate::output::atomic_write;
use crate::protocol::{build_env, prepare};
use crate::record::{EpisodeRecord, Series};
use crate::runner::{StepObserver, record_episode_observed, run_seed};
use pherl_env::config::Control;
use pherl_env::scene::{LANE_WIDTH, Scene, SceneZoneKind, VehiclePose};
use pherl_env::{MultiAgentEnv, ScenarioConfig, ScenarioEnv, StepOut};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Format name in the header.
pub const FORMAT: &str = "pherl-replay";
/// Format version in the header.
pub const VERSION: u64 = 1;
/// Columns of a vehicle row.
pub const VEHICLE_COLUMNS: [&str; 9] = [
    "id", "x", "y", "angle", "lane", "pos", "speed", "action", "flags",
];
/// Flag: the vehicle arrived in the step just executed.
pub const FLAG_ARRIVED: u32 = 1;
/// Flag: an active blockage lies ahead on the vehicle's lane.
pub const FLAG_BLOCKED: u32 = 2;
/// Flag: the chosen action was illegal (executed as the neutral action).
pub const FLAG_ILLEGAL: u32 = 4;
/// Names of the per-step metrics (the runner's [`Series`]).
pub const STEP_METRICS: [&str; 5] = [
    "pheromone_gini",
    "pheromone_entropy",
    "agent_gini",
    "agent_entropy",
    "agents",
];
/// Drawn width of a vehicle (m).
pub const VEHICLE_WIDTH: f64 = 1.8;

/// The viewer page, with an empty data block that [`inline_html`] fills.
pub const VIEWER_HTML: &str = include_str!("../../../viewer/index.html");
/// The viewer's (empty) inline-data block.
const DATA_BLOCK: &str = r#"<script id="pherl-data" type="application/x-ndjson"></script>"#;

/// Appends the decimal digits of `n`.
fn push_uint(s: &mut Vec<u8>, mut n: u64) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    s.extend_from_slice(&buf[i..]);
}

/// `x` rounded to `decimals` places (at most 9), as a JSON number without trailing zeros
/// (null when not finite). The same text as formatting `round(x · 10^d) / 10^d`
/// shortest, without the float formatter (the recorder's hot path).
fn push_num(s: &mut Vec<u8>, x: f64, decimals: u32) {
    if !x.is_finite() {
        s.extend_from_slice("null".as_bytes());
        return;
    }
    let p = 10u64.pow(decimals);
    let scaled = (x * p as f64).round();
    if scaled.abs() >= 9.0e15 {
        s.extend_from_slice(format!("{}", scaled / p as f64).as_bytes());
        return;
    }
    let n = scaled.abs() as u64;
    if scaled < 0.0 && n != 0 {
        s.push(b'-');
    }
    push_uint(s, n / p);
    let mut frac = n % p;
    if frac != 0 {
        let mut digits = decimals;
        while frac % 10 == 0 {
            frac /= 10;
            digits -= 1;
        }
        s.push(b'.');
        let mut lead = 10u64.pow(digits - 1);
        while lead > frac {
            s.push(b'0');
            lead /= 10;
        }
        push_uint(s, frac);
    }
}

fn r(x: f64, decimals: i32) -> Value {
    if x.is_finite() {
        let p = 10f64.powi(decimals);
        json!((x * p).round() / p)
    } else {
        Value::Null
    }
}

fn shape_json(shape: &[[f64; 2]]) -> Value {
    Value::Array(
        shape
            .iter()
            .map(|p| json!([r(p[0], 2), r(p[1], 2)]))
            .collect(),
    )
}

/// What a recording is of (the header's provenance).
#[derive(Debug, Clone)]
pub struct RecordMeta {
    /// Scenario plan name.
    pub scenario: String,
    /// The resolved scenario config the episode ran (method switches and trial applied).
    pub config: ScenarioConfig,
    /// The policy's name: its method (`perl`, `builtin`, ...) or the caller's name for
    /// its own policy (`python` from the Python package).
    pub policy: String,
    /// The policy's tag (`heuristic`, `perl:<hash of the policy file>`, ...).
    pub policy_tag: String,
    /// Checkpoint folder of a learned policy.
    pub checkpoint: Option<PathBuf>,
    /// Evaluation seed.
    pub seed: u64,
    /// Trial index in the plan's grid, if the demand is one of its trials.
    pub trial_index: Option<usize>,
    /// The trial's demand, if one was applied.
    pub trial: Option<Trial>,
    /// The episode seed the env was reset with.
    pub episode_seed: u64,
    /// Hash of everything the recording depends on.
    pub fingerprint: String,
}

/// One vehicle row, kept for the next step (arrivals, executed lane changes).
#[derive(Debug, Clone, Copy)]
struct Row {
    id: u32,
    x: f64,
    y: f64,
    angle: f64,
    lane: u32,
    lane_index: u32,
    pos: f64,
    speed: f64,
    action: Option<u32>,
    flags: u32,
}

#[derive(Debug, Clone, Default)]
struct Frame {
    t: u32,
    time: f64,
    rows: Vec<Row>,
    field: Vec<f32>,
    blocked: Vec<u32>,
    metrics: [f64; 5],
}

/// Where the actions of the recording come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ActionSource {
    Policy,
    /// Built-in models on the highway: the lane change of the next step.
    Executed,
    None,
}

impl ActionSource {
    fn name(self) -> &'static str {
        match self {
            ActionSource::Policy => "policy",
            ActionSource::Executed => "executed",
            ActionSource::None => "none",
        }
    }
}

/// Records an episode as `pherl-replay/1` NDJSON, one frame behind (a frame is written
/// once the next one is known, for arrivals and executed lane changes).
pub struct Recorder {
    text: Vec<u8>,
    scene: Scene,
    meta: RecordMeta,
    source: ActionSource,
    pending: Option<Frame>,
    /// Per vehicle: index of its row in `pending`.
    pending_row: Vec<Option<usize>>,
    spare: Frame,
    poses: Vec<VehiclePose>,
    active_blockages: Vec<u32>,
    frames: u32,
}

impl Recorder {
    /// A recorder for the next episode of `env` (run it with
    /// [`record_episode_observed`]); the header is written at the first step, once the
    /// episode's blockages are drawn.
    pub fn new(env: &ScenarioEnv, meta: &RecordMeta) -> Self {
        let highway = matches!(env, ScenarioEnv::Highway(_));
        let source = match (env.control(), highway) {
            (Control::Agents, _) => ActionSource::Policy,
            (Control::Builtin, true) => ActionSource::Executed,
            (Control::Builtin, false) => ActionSource::None,
        };
        Recorder {
            text: Vec::with_capacity(1 << 20),
            scene: Scene::of(env),
            meta: meta.clone(),
            source,
            pending: None,
            pending_row: Vec::new(),
            spare: Frame::default(),
            poses: Vec::new(),
            active_blockages: Vec::new(),
            frames: 0,
        }
    }

    fn write_header(&mut self, env: &ScenarioEnv) {
        // The format's name and version first, so `head -c 80` tells what a file is.
        let header = header_json(env, &self.scene, &self.meta, self.source).to_string();
        let lead = format!(r#"{{"type":"header","format":"{FORMAT}","version":{VERSION},"#);
        self.text.extend_from_slice(lead.as_bytes());
        self.text
            .extend_from_slice(header.strip_prefix('{').unwrap_or(&header).as_bytes());
        self.text.push(b'\n');
        self.pending_row = vec![None; env.spec().num_slots.max(env.vehicle_count())];
    }

    fn frame_of(
        &mut self,
        env: &ScenarioEnv,
        out: &StepOut,
        actions: Option<&[u32]>,
        series: &Series,
    ) -> Frame {
        let spec = env.spec();
        let a_n = spec.action_count;
        let mut f = std::mem::take(&mut self.spare);
        f.rows.clear();
        f.t = out.step;
        f.time = env.sim_time();
        f.field.clear();
        f.field.extend_from_slice(env.field().values());
        self.scene.active_blockages(env, &mut self.active_blockages);
        f.blocked.clear();
        f.blocked.extend_from_slice(&self.active_blockages);
        let last = |v: &Vec<f64>| v.last().copied().unwrap_or(f64::NAN);
        f.metrics = [
            last(&series.pheromone_gini),
            last(&series.pheromone_entropy),
            last(&series.agent_gini),
            last(&series.agent_entropy),
            series.agents.last().map_or(f64::NAN, |&a| f64::from(a)),
        ];
        // Arrivals of the step just executed, at their last position.
        for (s, &done) in out.terminated.iter().enumerate() {
            if !done {
                continue;
            }
            if let (Some(p), Some(Some(i))) = (&self.pending, self.pending_row.get(s)) {
                let mut row = p.rows[*i];
                row.action = None;
                row.flags = FLAG_ARRIVED;
                f.rows.push(row);
            }
        }
        self.scene
            .vehicle_poses(env, &self.active_blockages, &mut self.poses);
        for v in &self.poses {
            let s = v.id as usize;
            let active = out.active.get(s).copied().unwrap_or(false);
            let mut flags = 0;
            if v.blocked {
                flags |= FLAG_BLOCKED;
            }
            let action = match (self.source, actions) {
                (ActionSource::None, _) | (_, None) => None,
                (_, Some(a)) if active => a.get(s).copied(),
                _ => None,
            };
            if let (ActionSource::Policy, Some(a)) = (self.source, action) {
                let legal = out
                    .action_mask
                    .get(s * a_n + a as usize)
                    .copied()
                    .unwrap_or(false);
                if !legal {
                    flags |= FLAG_ILLEGAL;
                }
            }
            f.rows.push(Row {
                id: v.id,
                x: v.x,
                y: v.y,
                angle: v.angle,
                lane: v.lane,
                lane_index: v.lane_index,
                pos: v.pos,
                speed: v.speed,
                action,
                flags,
            });
        }
        f
    }

    /// Writes the pending frame, resolving executed lane changes against `next`.
    fn flush_pending(&mut self, next: Option<&Frame>) {
        let Some(mut p) = self.pending.take() else {
            return;
        };
        if self.source == ActionSource::Executed {
            let mut next_lane = vec![None; self.pending_row.len()];
            if let Some(n) = next {
                for row in n.rows.iter().filter(|r| r.flags & FLAG_ARRIVED == 0) {
                    if let Some(slot) = next_lane.get_mut(row.id as usize) {
                        *slot = Some(row.lane_index);
                    }
                }
            }
            let (stay, left, right) = (
                pherl_env::obs::STAY,
                pherl_env::obs::LEFT,
                pherl_env::obs::RIGHT,
            );
            for row in p.rows.iter_mut().filter(|r| r.flags & FLAG_ARRIVED == 0) {
                row.action = Some(match next_lane.get(row.id as usize).copied().flatten() {
                    Some(l) if l > row.lane_index => left,
                    Some(l) if l < row.lane_index => right,
                    _ => stay,
                });
            }
        }
        write_frame(&mut self.text, &p);
        self.frames += 1;
        for slot in &mut self.pending_row {
            *slot = None;
        }
        self.spare = p;
    }

    fn set_pending(&mut self, f: Frame) {
        for (i, row) in f.rows.iter().enumerate() {
            if row.flags & FLAG_ARRIVED == 0 {
                if let Some(slot) = self.pending_row.get_mut(row.id as usize) {
                    *slot = Some(i);
                }
            }
        }
        self.pending = Some(f);
    }

    /// Frames written or pending.
    pub fn frames(&self) -> u32 {
        self.frames + u32::from(self.pending.is_some())
    }

    /// Writes the last frame and the end line; returns the whole NDJSON text.
    pub fn finish(mut self, record: &EpisodeRecord, metrics: &RunMetrics) -> String {
        self.flush_pending(None);
        let end = json!({
            "type": "end",
            "frames": self.frames,
            "steps": record.steps,
            "all_arrived": record.all_arrived,
            "metrics": metrics,
        });
        self.text.extend_from_slice(end.to_string().as_bytes());
        self.text.push(b'\n');
        // Only JSON text and ASCII digits were written.
        String::from_utf8(self.text)
            .unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
    }
}

impl StepObserver for Recorder {
    fn observe(
        &mut self,
        env: &ScenarioEnv,
        out: &StepOut,
        actions: Option<&[u32]>,
        series: &Series,
    ) {
        if self.text.is_empty() {
            self.write_header(env);
        }
        let f = self.frame_of(env, out, actions, series);
        self.flush_pending(Some(&f));
        self.set_pending(f);
    }
}

fn write_frame(s: &mut Vec<u8>, f: &Frame) {
    s.extend_from_slice(r#"{"type":"step","t":"#.as_bytes());
    push_uint(s, u64::from(f.t));
    s.extend_from_slice(r#","time":"#.as_bytes());
    push_num(s, f.time, 3);
    s.extend_from_slice(r#","veh":["#.as_bytes());
    for (i, v) in f.rows.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        s.push(b'[');
        push_uint(s, u64::from(v.id));
        s.push(b',');
        push_num(s, v.x, 2);
        s.push(b',');
        push_num(s, v.y, 2);
        s.push(b',');
        push_num(s, v.angle, 1);
        s.push(b',');
        push_uint(s, u64::from(v.lane));
        s.push(b',');
        push_num(s, v.pos, 2);
        s.push(b',');
        push_num(s, v.speed, 2);
        match v.action {
            Some(a) => {
                s.push(b',');
                push_uint(s, u64::from(a));
            }
            None => s.extend_from_slice(",null".as_bytes()),
        }
        s.push(b',');
        push_uint(s, u64::from(v.flags));
        s.push(b']');
    }
    s.extend_from_slice(r#"],"field":["#.as_bytes());
    for (i, &x) in f.field.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        push_num(s, f64::from(x), 4);
    }
    s.extend_from_slice(r#"],"blocked":["#.as_bytes());
    for (i, b) in f.blocked.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        push_uint(s, u64::from(*b));
    }
    s.extend_from_slice(r#"],"metrics":{"#.as_bytes());
    for (i, (name, &x)) in STEP_METRICS.iter().zip(&f.metrics).enumerate() {
        if i > 0 {
            s.push(b',');
        }
        s.push(b'"');
        s.extend_from_slice(name.as_bytes());
        s.extend_from_slice(b"\":");
        push_num(s, x, 5);
    }
    s.extend_from_slice("}}\n".as_bytes());
}

fn vehicle_length(cfg: &ScenarioConfig) -> f64 {
    cfg.scenario().vehicle().length
}

/// The header's fields after `type`, `format` and `version`, which [`Recorder::new`]
/// writes first.
fn header_json(env: &ScenarioEnv, scene: &Scene, meta: &RecordMeta, source: ActionSource) -> Value {
    let spec = env.spec();
    let nodes: Vec<Value> = scene
        .nodes
        .iter()
        .map(|n| json!({"id": n.name, "x": r(n.x, 2), "y": r(n.y, 2), "junction": n.junction}))
        .collect();
    let lanes: Vec<Value> = scene
        .lanes
        .iter()
        .map(|l| {
            json!({
                "id": l.id,
                "edge": l.edge,
                "index": l.index,
                "length": r(l.length, 3),
                "speed": r(l.speed, 3),
                "internal": l.internal(),
                "connection": l.connection,
                "shape": shape_json(&l.shape),
            })
        })
        .collect();
    let edges: Vec<Value> = scene
        .edges
        .iter()
        .map(|e| {
            json!({"id": e.name, "from": e.from, "to": e.to, "length": r(e.length, 3),
                   "speed": r(e.speed, 3), "lanes": e.lanes})
        })
        .collect();
    let zones: Vec<Value> = scene
        .zones
        .iter()
        .map(|z| match &z.kind {
            SceneZoneKind::LaneSegment {
                lane,
                lane_index,
                segment,
                start,
                end,
            } => json!({"id": z.id, "label": z.label, "kind": "lane_segment",
                       "lane": lane, "lane_index": lane_index, "segment": segment,
                       "start": r(*start, 3), "end": r(*end, 3),
                       "shape": shape_json(&z.shape), "width": z.width}),
            SceneZoneKind::Leg { edge } => {
                json!({"id": z.id, "label": z.label, "kind": "leg", "edge": edge,
                       "shape": shape_json(&z.shape), "width": z.width})
            }
        })
        .collect();
    let blockages: Vec<Value> = scene
        .blockages(env)
        .iter()
        .map(|b| {
            json!({"lane": b.lane, "start": r(b.start, 3), "length": r(b.length, 3),
                   "from": r(b.from, 3), "until": b.until.map(|u| r(u, 3)),
                   "shape": shape_json(&b.shape)})
        })
        .collect();
    let bounds = scene.bounds;
    json!({
        "created_by": format!("pherl {}", env!("CARGO_PKG_VERSION")),
        "scenario": {
            "name": meta.scenario,
            "kind": meta.config.kind(),
            "id": meta.config.scenario_id(),
            "config": meta.config,
        },
        "policy": {
            "name": meta.policy,
            "tag": meta.policy_tag,
            "checkpoint": meta.checkpoint.as_ref().map(|p| p.display().to_string()),
        },
        "seed": meta.seed,
        "trial": meta.trial.map(|t| json!({"index": meta.trial_index,
            "vehicles": t.vehicles, "depart_speed": t.depart_speed})),
        "episode_seed": meta.episode_seed,
        "fingerprint": meta.fingerprint,
        "step_length": env.step_length(),
        "max_steps": spec.max_steps,
        "network": {
            "lane_width": LANE_WIDTH,
            "bounds": bounds.map(|x| r(x, 2)),
            "nodes": nodes,
            "edges": edges,
            "lanes": lanes,
        },
        "zones": zones,
        "actions": spec.action_names,
        "neutral_action": spec.neutral_action,
        "action_source": source.name(),
        "vehicle": {"length": vehicle_length(&meta.config), "width": VEHICLE_WIDTH},
        "vehicle_columns": VEHICLE_COLUMNS,
        "flags": {"arrived": FLAG_ARRIVED, "blocked": FLAG_BLOCKED, "illegal": FLAG_ILLEGAL},
        "metrics": STEP_METRICS,
        "blockages": blockages,
    })
}

/// Which demand a recording runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrialChoice {
    /// The scenario's own demand, as the config writes it (episode seed of trial 0).
    AsConfigured,
    /// Trial `k` of the plan's grid: the very run `eval` measures for `(seed, k)`.
    Index(usize),
    /// This demand; the episode seed is that of the grid trial with the same values, or
    /// of trial 0 when none matches.
    Params(Trial),
}

/// What to record.
#[derive(Debug, Clone)]
pub struct RecordRequest<'a> {
    /// Scenario plan name (needed when the config holds several).
    pub scenario: Option<&'a str>,
    /// The method.
    pub method: PolicyKind,
    /// Training output of a learned method (default:
    /// `{output}/checkpoints/{scenario}/{method}`).
    pub checkpoint: Option<&'a Path>,
    /// Evaluation seed.
    pub seed: u64,
    /// The demand.
    pub trial: TrialChoice,
    /// Keep an existing complete recording at the output path whose fingerprint is this
    /// run's (resume) instead of recording again.
    pub reuse: bool,
}

/// What [`record`] wrote.
#[derive(Debug, Clone)]
pub struct RecordSummary {
    /// The NDJSON file.
    pub path: PathBuf,
    /// Frames (steps + 1).
    pub frames: u32,
    /// Steps the episode ran.
    pub steps: u32,
    /// File size (bytes).
    pub bytes: u64,
    /// Seconds spent running and recording the episode (policy loading excluded).
    pub record_s: f64,
    /// Every vehicle arrived.
    pub all_arrived: bool,
    /// The run's fingerprint (the header's).
    pub fingerprint: String,
    /// The file was already there, complete, with this fingerprint (nothing recorded).
    pub reused: bool,
}

/// The fingerprint a recording of `req` would carry (for resume in `reproduce`).
fn replay_fingerprint(
    config: &ScenarioConfig,
    method: PolicyKind,
    tag: &str,
    seed: u64,
    trial: Option<&Trial>,
    episode_seed: u64,
) -> String {
    fnv(json!({
        "format": FORMAT, "version": VERSION, "scenario": config, "method": method,
        "policy": tag, "seed": seed, "trial": trial, "episode_seed": episode_seed,
    })
    .to_string())
}

/// The fingerprint of a recording of a policy the caller drives (`policy` names it),
/// reset with `episode_seed`, on `config` as given.
pub fn external_fingerprint(config: &ScenarioConfig, policy: &str, episode_seed: u64) -> String {
    fnv(json!({
        "format": FORMAT, "version": VERSION, "scenario": config, "policy": policy,
        "episode_seed": episode_seed,
    })
    .to_string())
}

/// Records one evaluation episode of `req` into `out` (NDJSON, written atomically).
pub fn record(cfg: &ReproduceConfig, req: &RecordRequest<'_>, out: &Path) -> Result<RecordSummary> {
    cfg.validate()?;
    let plan = cfg.plan(req.scenario)?;
    let default_dir = cfg
        .output
        .join("checkpoints")
        .join(&plan.name)
        .join(req.method.name());
    let dir = req.checkpoint.unwrap_or(&default_dir);
    let prepared = prepare(plan, req.method, Some(dir))?;
    let (trial_index, trial) = match req.trial {
        TrialChoice::AsConfigured => (None, None),
        TrialChoice::Index(k) => {
            let t = plan.trials.get(k).ok_or_else(|| {
                ExperimentError::invalid(
                    "trial",
                    k,
                    format!("0..{} (the scenario's trials)", plan.trials.len()),
                )
            })?;
            (Some(k), Some(*t))
        }
        TrialChoice::Params(t) => {
            t.apply(&plan.scenario)
                .validate()
                .map_err(|e| ExperimentError::Parse {
                    path: "trial".into(),
                    message: e.to_string(),
                })?;
            (plan.trials.iter().position(|x| *x == t), Some(t))
        }
    };
    let mut env = build_env(plan, req.method, trial.as_ref())?;
    let base = req.method.scenario_config(&plan.scenario);
    let config = trial.map_or(base.clone(), |t| t.apply(&base));
    let episode_seed = run_seed(req.seed, trial_index.unwrap_or(0));
    let meta = RecordMeta {
        scenario: plan.name.clone(),
        fingerprint: replay_fingerprint(
            &config,
            req.method,
            &prepared.tag,
            req.seed,
            trial.as_ref(),
            episode_seed,
        ),
        config,
        policy: req.method.name().to_string(),
        policy_tag: prepared.tag.clone(),
        checkpoint: req.method.is_learned().then(|| dir.to_path_buf()),
        seed: req.seed,
        trial_index,
        trial,
        episode_seed,
    };
    if req.reuse && recorded_fingerprint(out).as_deref() == Some(meta.fingerprint.as_str()) {
        let text = std::fs::read_to_string(out).map_err(|e| ExperimentError::io(out, e))?;
        let info = validate(&text).map_err(|e| ExperimentError::Corrupt {
            path: out.into(),
            reason: e.to_string(),
        })?;
        return Ok(RecordSummary {
            path: out.to_path_buf(),
            frames: info.frames as u32,
            steps: info.frames.saturating_sub(1) as u32,
            bytes: text.len() as u64,
            record_s: 0.0,
            all_arrived: info.all_arrived,
            fingerprint: meta.fingerprint,
            reused: true,
        });
    }
    let t0 = Instant::now();
    let mut policy = prepared.policy.clone();
    let rec = record_text(&mut env, &meta, &mut policy, &cfg.metrics);
    atomic_write(out, rec.text.as_bytes())?;
    Ok(RecordSummary {
        path: out.to_path_buf(),
        frames: rec.frames,
        steps: rec.episode.steps,
        bytes: rec.text.len() as u64,
        record_s: t0.elapsed().as_secs_f64(),
        all_arrived: rec.episode.all_arrived,
        fingerprint: meta.fingerprint,
        reused: false,
    })
}

/// A recorded episode: the `pherl-replay/1` text and what it holds.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The NDJSON text (header, one line per frame, end line).
    pub text: String,
    /// Frames (steps + 1).
    pub frames: u32,
    /// The episode as the evaluation path records it.
    pub episode: EpisodeRecord,
}

/// Records one episode of `env` (reset with `meta.episode_seed`) driven by `policy`, any
/// [`crate::EvalPolicy`] — a method's, or the caller's own (the Python package's
/// `pherl.record` passes one that calls back into Python); the end line's metrics are
/// computed under `metrics`.
pub fn record_text(
    env: &mut ScenarioEnv,
    meta: &RecordMeta,
    policy: &mut dyn crate::EvalPolicy,
    metrics: &crate::config::MetricConfig,
) -> Recording {
    let mut rec = Recorder::new(env, meta);
    let episode = record_episode_observed(env, policy, meta.episode_seed, &[], &mut rec);
    let run = run_metrics(&episode, &metrics.options());
    let frames = rec.frames();
    let text = rec.finish(&episode, &run);
    Recording {
        text,
        frames,
        episode,
    }
}

/// The fingerprint in the header of the complete recording at `path`, if it is one (a
/// missing, unreadable, malformed or truncated file gives `None`).
pub fn recorded_fingerprint(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let info = validate(&text).ok()?;
    info.fingerprint
}

/// A replay file's first bad line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct ReplayError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong there.
    pub message: String,
}

/// A JSON value as a message shows it: `none` where it is missing.
fn shown<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(|| "none".to_string(), |v| v.to_string())
}

/// One `veh` row (`VEHICLE_COLUMNS`): an id, finite coordinates, angle, position and
/// speed, a lane of the header's network, an action of its list (or null) and known flags.
fn check_row(row: &[Value], lanes: usize, actions: usize) -> std::result::Result<(), String> {
    let int_below = |k: usize, below: u64| row[k].as_u64().filter(|&x| x < below);
    if row[0].as_u64().is_none() {
        return Err(format!("id must be a whole number, got {}", row[0]));
    }
    for k in [1, 2, 3, 5, 6] {
        if !row[k].as_f64().is_some_and(f64::is_finite) {
            return Err(format!(
                "{} must be a number, got {}",
                VEHICLE_COLUMNS[k], row[k]
            ));
        }
    }
    if int_below(4, lanes as u64).is_none() {
        return Err(format!(
            "lane must index one of the header's {lanes} network.lanes, got {}",
            row[4]
        ));
    }
    if !row[7].is_null() && int_below(7, actions as u64).is_none() {
        return Err(format!(
            "action must be null or index one of the header's {actions} actions, got {}",
            row[7]
        ));
    }
    let known = u64::from(FLAG_ARRIVED | FLAG_BLOCKED | FLAG_ILLEGAL);
    if row[8].as_u64().is_none_or(|f| f & !known != 0) {
        return Err(format!("flags must be a sum of 1, 2 and 4, got {}", row[8]));
    }
    Ok(())
}

/// What a valid replay file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayInfo {
    /// Step lines (frames).
    pub frames: usize,
    /// Scenario plan name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// The header's fingerprint.
    pub fingerprint: Option<String>,
    /// The end line's `all_arrived`.
    pub all_arrived: bool,
}

/// Checks `text` as a `pherl-replay/1` file: the header, one step line per frame with
/// consecutive `t`, rows of the header's columns and one field value per zone, and the
/// end line; the error names the first bad line.
pub fn validate(text: &str) -> std::result::Result<ReplayInfo, ReplayError> {
    let bad = |line: usize, message: String| ReplayError { line, message };
    // One final newline ends the last line; any other empty line is an error.
    let body = text.strip_suffix('\n').unwrap_or(text);
    let mut lines = body.split('\n').enumerate().map(|(i, l)| (i + 1, l));
    let (_, first) = lines.next().unwrap_or((1, ""));
    if first.trim().is_empty() {
        return Err(bad(1, "empty file: expected a pherl-replay header".into()));
    }
    let header: Value = serde_json::from_str(first)
        .map_err(|e| bad(1, format!("the header is not valid JSON ({e})")))?;
    if header.get("type").and_then(Value::as_str) != Some("header") {
        return Err(bad(1, "expected the header (\"type\": \"header\")".into()));
    }
    match header.get("format").and_then(Value::as_str) {
        Some(FORMAT) => {}
        other => {
            return Err(bad(
                1,
                format!("format is {}, expected \"{FORMAT}\"", shown(other)),
            ));
        }
    }
    match header.get("version").and_then(Value::as_u64) {
        Some(VERSION) => {}
        other => {
            return Err(bad(
                1,
                format!(
                    "version {} is not supported (this pherl reads version {VERSION})",
                    shown(other)
                ),
            ));
        }
    }
    let count = |key: &str| header.get(key).and_then(Value::as_array).map(Vec::len);
    let zones = count("zones").ok_or_else(|| bad(1, "the header has no zones".into()))?;
    let columns = count("vehicle_columns")
        .ok_or_else(|| bad(1, "the header has no vehicle_columns".into()))?;
    let lanes = header
        .pointer("/network/lanes")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    if lanes == 0 {
        return Err(bad(1, "the header has no network.lanes".into()));
    }
    let actions = count("actions").unwrap_or(0);
    if actions == 0 {
        return Err(bad(1, "the header has no actions".into()));
    }
    if columns != VEHICLE_COLUMNS.len() {
        return Err(bad(
            1,
            format!("vehicle_columns must be {VEHICLE_COLUMNS:?}"),
        ));
    }
    let blockages = count("blockages").unwrap_or(0);
    let mut frames = 0usize;
    let mut last_line = 1;
    let mut ended = false;
    let mut all_arrived = false;
    for (n, line) in lines {
        if line.trim().is_empty() {
            return Err(bad(n, "empty line".into()));
        }
        if ended {
            return Err(bad(n, "text after the end line".into()));
        }
        last_line = n;
        let v: Value = serde_json::from_str(line).map_err(|e| {
            let hint = if e.is_eof() {
                " — the file looks truncated"
            } else {
                ""
            };
            bad(n, format!("not valid JSON ({e}){hint}"))
        })?;
        match v.get("type").and_then(Value::as_str) {
            Some("step") => {
                let t = v.get("t").and_then(Value::as_u64);
                if t != Some(frames as u64) {
                    return Err(bad(
                        n,
                        format!("expected step t = {frames}, found {}", shown(v.get("t"))),
                    ));
                }
                let veh = v
                    .get("veh")
                    .and_then(Value::as_array)
                    .ok_or_else(|| bad(n, "step without a veh array".into()))?;
                for (i, row) in veh.iter().enumerate() {
                    let row = row
                        .as_array()
                        .filter(|r| r.len() == columns)
                        .ok_or_else(|| {
                            bad(
                                n,
                                format!(
                                    "veh[{i}] is not a row of {columns} values (vehicle_columns)"
                                ),
                            )
                        })?;
                    check_row(row, lanes, actions).map_err(|m| bad(n, format!("veh[{i}]: {m}")))?;
                }
                match v.get("blocked").and_then(Value::as_array) {
                    Some(b) => {
                        if let Some(x) = b
                            .iter()
                            .find(|x| x.as_u64().is_none_or(|k| k >= blockages as u64))
                        {
                            return Err(bad(
                                n,
                                format!(
                                    "blocked holds {x}, not the index of one of the header's \
                                     {blockages} blockages"
                                ),
                            ));
                        }
                    }
                    None => return Err(bad(n, "step without a blocked array".into())),
                }
                if !v.get("metrics").is_some_and(Value::is_object) {
                    return Err(bad(n, "step without a metrics object".into()));
                }
                let field = v.get("field").and_then(Value::as_array).map(Vec::len);
                if field != Some(zones) {
                    return Err(bad(
                        n,
                        format!(
                            "field has {} values, expected one per zone ({zones})",
                            shown(field)
                        ),
                    ));
                }
                frames += 1;
            }
            Some("end") => {
                let f = v.get("frames").and_then(Value::as_u64);
                if f != Some(frames as u64) {
                    return Err(bad(
                        n,
                        format!(
                            "the end line counts {} frames, the file holds {frames}",
                            shown(v.get("frames"))
                        ),
                    ));
                }
                ended = true;
                all_arrived = v.get("all_arrived").and_then(Value::as_bool) == Some(true);
            }
            other => return Err(bad(n, format!("unknown line type {}", shown(other)))),
        }
    }
    if !ended {
        return Err(bad(
            last_line + 1,
            format!("the file ends after {frames} steps without its end line — it is truncated"),
        ));
    }
    let s = |p: &str| {
        header
            .pointer(p)
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string()
    };
    Ok(ReplayInfo {
        frames,
        scenario: s("/scenario/name"),
        policy: s("/policy/name"),
        fingerprint: header
            .get("fingerprint")
            .and_then(Value::as_str)
            .map(str::to_string),
        all_arrived,
    })
}

/// The viewer page with `ndjson` inlined: one self-contained file that opens from
/// `file://` (browsers refuse `fetch()` there). `<` is written as `\u003c` (it can occur
/// only inside JSON strings), so the data can never close its script block.
pub fn inline_html(ndjson: &str) -> String {
    let data = ndjson.replace('<', "\\u003c");
    let block =
        format!("<script id=\"pherl-data\" type=\"application/x-ndjson\">\n{data}</script>");
    VIEWER_HTML.replacen(DATA_BLOCK, &block, 1)
}

/// Whether the viewer page holds its inline-data block exactly once.
pub fn viewer_has_data_block() -> bool {
    VIEWER_HTML.matches(DATA_BLOCK).count() == 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::record_episode;
    use pherl_env::make_env;

    const HW: &str = "
seeds: [0, 1]
methods: [builtin, heuristic]
scenarios:
  - name: hw
    scenario: {kind: highway, lanes: 3, length: 1000, max_agents: 30, max_steps: 400,
               demand: {vehicles: 30}, blockage: {start_time_min: 5, start_time_max: 10}}
    trials: [{vehicles: 12, depart_speed: 10}, {vehicles: 30, depart_speed: 20}]
    learn: {algorithm: ppo, total_steps: 1000}
  - name: x
    scenario: {kind: intersection, max_agents_per_flow: 10, max_steps: 400,
               demand: {vehicles_per_flow: 10}}
    trials: [{vehicles: 10, depart_speed: 15}]
    learn: {algorithm: td3, total_steps: 1000}
";

    fn cfg() -> ReproduceConfig {
        ReproduceConfig::from_yaml_str(HW, "test").unwrap()
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pherl-replay-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn req(scenario: &str, method: PolicyKind, seed: u64, trial: TrialChoice) -> RecordRequest<'_> {
        RecordRequest {
            scenario: Some(scenario),
            method,
            checkpoint: None,
            seed,
            trial,
            reuse: false,
        }
    }

    fn lines(path: &Path) -> Vec<Value> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn recording_is_the_evaluation_run_step_by_step() {
        let cfg = cfg();
        let out = tmp("hw-heuristic.ndjson");
        let s = record(
            &cfg,
            &req("hw", PolicyKind::Heuristic, 1, TrialChoice::Index(1)),
            &out,
        )
        .unwrap();
        let v = lines(&out);
        let (header, end) = (&v[0], v.last().unwrap());
        let steps = &v[1..v.len() - 1];
        assert_eq!(header["format"], FORMAT);
        assert_eq!(header["version"], VERSION);
        assert_eq!(header["trial"]["index"], 1);
        assert_eq!(header["actions"], json!(["stay", "left", "right"]));
        assert_eq!(steps.len() as u32, s.frames);
        assert_eq!(s.frames, s.steps + 1);
        assert_eq!(end["frames"], s.frames);
        assert!(s.all_arrived && end["all_arrived"] == true);
        for (t, line) in steps.iter().enumerate() {
            assert_eq!(line["t"], t);
            assert_eq!(line["field"].as_array().unwrap().len(), 12);
        }
        assert!(
            steps[0]["veh"].as_array().unwrap().is_empty(),
            "reset: no vehicle yet"
        );

        // The same episode as the evaluation path (no observer): the same per-step Gini.
        let plan = cfg.plan(Some("hw")).unwrap();
        let mut env = build_env(plan, PolicyKind::Heuristic, Some(&plan.trials[1])).unwrap();
        let mut policy = crate::policies::HeuristicPolicy;
        let rec = record_episode(&mut env, &mut policy, run_seed(1, 1), &[]);
        assert_eq!(rec.steps, s.steps);
        for (t, g) in rec.series.pheromone_gini.iter().enumerate() {
            let got = steps[t]["metrics"]["pheromone_gini"].as_f64().unwrap();
            assert!((got - g).abs() < 1e-5, "step {t}: {got} vs {g}");
        }

        // Geometry: a straight road along +x, lane 0 rightmost (lowest y), heading east.
        let mut arrived = std::collections::BTreeSet::new();
        let mut blocked = 0;
        for line in steps {
            for row in line["veh"].as_array().unwrap() {
                let r: Vec<f64> = row
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap_or(-1.0))
                    .collect();
                let lane = r[4] as usize;
                assert!(
                    (r[1] - r[5].clamp(0.0, 1000.0)).abs() < 0.02,
                    "x = pos: {row}"
                );
                assert!(
                    (r[2] + (2.5 - lane as f64) * LANE_WIDTH).abs() < 0.02,
                    "{row}"
                );
                assert!((r[3] - 90.0).abs() < 0.1, "heading east: {row}");
                let flags = r[8] as u32;
                if flags & FLAG_ARRIVED != 0 {
                    assert!(arrived.insert(r[0] as u32), "arrives once: {row}");
                    assert!(row[7].is_null());
                } else {
                    assert!(row[7].is_u64(), "an agent on the road acts: {row}");
                }
                blocked += usize::from(flags & FLAG_BLOCKED != 0);
            }
        }
        assert_eq!(arrived.len(), 30, "every vehicle's arrival is shown once");
        assert!(blocked > 0, "some vehicle meets the blockage");
        let b = &header["blockages"][0];
        let active: Vec<bool> = steps
            .iter()
            .map(|l| l["blocked"].as_array().unwrap().contains(&json!(0)))
            .collect();
        let from = b["from"].as_f64().unwrap();
        assert_eq!(active.iter().position(|&a| a), Some(from.ceil() as usize));
        assert_eq!(
            validate(&std::fs::read_to_string(&out).unwrap())
                .unwrap()
                .frames,
            steps.len()
        );
    }

    #[test]
    fn builtin_records_the_lane_changes_the_simulator_made() {
        let cfg = cfg();
        let out = tmp("hw-builtin.ndjson");
        record(
            &cfg,
            &req("hw", PolicyKind::Builtin, 0, TrialChoice::Index(1)),
            &out,
        )
        .unwrap();
        let v = lines(&out);
        assert_eq!(v[0]["action_source"], "executed");
        let steps = &v[1..v.len() - 1];
        let lane_of = |line: &Value, id: u64| {
            line["veh"].as_array().unwrap().iter().find_map(|r| {
                (r[0] == id && r[8].as_u64().unwrap() & 1 == 0).then(|| r[4].as_u64().unwrap())
            })
        };
        let mut changes = 0;
        for w in steps.windows(2) {
            for r in w[0]["veh"].as_array().unwrap() {
                let (id, a) = (r[0].as_u64().unwrap(), &r[7]);
                if r[8].as_u64().unwrap() & u64::from(FLAG_ARRIVED) != 0 {
                    continue;
                }
                let want = match (lane_of(&w[0], id), lane_of(&w[1], id)) {
                    (Some(l0), Some(l1)) if l1 > l0 => 1,
                    (Some(l0), Some(l1)) if l1 < l0 => 2,
                    _ => 0,
                };
                assert_eq!(a.as_u64(), Some(want), "vehicle {id} at t = {}", w[0]["t"]);
                changes += usize::from(want != 0);
            }
        }
        assert!(
            changes > 0,
            "the built-in models change lanes around the blockage"
        );
    }

    #[test]
    fn junction_legs_are_drawn_in_their_real_geometry() {
        let cfg = cfg();
        let out = tmp("x.ndjson");
        let s = record(
            &cfg,
            &req("x", PolicyKind::Heuristic, 0, TrialChoice::AsConfigured),
            &out,
        )
        .unwrap();
        let v = lines(&out);
        let h = &v[0];
        assert_eq!(h["actions"], json!(["yield", "go"]));
        let zones = h["zones"].as_array().unwrap();
        assert_eq!(zones.len(), 4);
        // west_in runs west → east south of the axis, south_in south → north east of it.
        let shape =
            |label: &str| zones.iter().find(|z| z["label"] == label).unwrap()["shape"].clone();
        assert_eq!(shape("west_in"), json!([[-100.0, -1.6], [-4.0, -1.6]]));
        assert_eq!(shape("south_in"), json!([[1.6, -100.0], [1.6, -4.0]]));
        let internal = h["network"]["lanes"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|l| l["internal"] == true)
            .count();
        assert_eq!(internal, 2, "one crossing lane per movement");
        // Vehicles stand on their legs: northbound ones at x = 1.6 heading north (0°).
        let mut seen_north = false;
        for line in &v[1..=s.steps as usize] {
            for r in line["veh"].as_array().unwrap() {
                let (x, y, angle) = (
                    r[1].as_f64().unwrap(),
                    r[2].as_f64().unwrap(),
                    r[3].as_f64().unwrap(),
                );
                if angle.abs() < 0.1 {
                    assert!((x - 1.6).abs() < 0.02, "{r}");
                    seen_north = true;
                } else {
                    assert!((angle - 90.0).abs() < 0.1 && (y + 1.6).abs() < 0.02, "{r}");
                }
            }
        }
        assert!(seen_north);
    }

    #[test]
    fn validate_names_the_first_bad_line() {
        let cfg = cfg();
        let out = tmp("v.ndjson");
        record(
            &cfg,
            &req("hw", PolicyKind::Heuristic, 0, TrialChoice::Index(0)),
            &out,
        )
        .unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        let n = text.lines().count();
        let err = |t: &str| validate(t).unwrap_err();
        // Cut in the middle of a line: that line is bad JSON.
        let cut = &text[..text.len() - text.lines().last().unwrap().len() / 2 - 1];
        let e = err(cut);
        assert_eq!(e.line, n, "{e}");
        assert!(e.message.contains("truncated"), "{e}");
        // Cut at a line boundary: the end line is missing.
        let body: Vec<&str> = text.lines().collect();
        let e = err(&(body[..n - 5].join("\n") + "\n"));
        assert_eq!(e.line, n - 4, "{e}");
        assert!(e.message.contains("without its end line"), "{e}");
        // A damaged line in the middle.
        let mut bad = body.clone();
        bad[6] = "{\"type\":\"step\",\"t\":5,\"veh\":[[1,2";
        let e = err(&(bad.join("\n") + "\n"));
        assert_eq!(e.line, 7, "{e}");
        // Steps out of order, wrong field length, wrong format, empty file.
        let mut bad = body.clone();
        bad.swap(3, 4);
        assert_eq!(err(&bad.join("\n")).line, 4);
        let mut bad = body.clone();
        let fixed = bad[3].replace("\"field\":[", "\"field\":[0.5,");
        bad[3] = &fixed;
        let e = err(&bad.join("\n"));
        assert!(e.line == 4 && e.message.contains("one per zone"), "{e}");
        let e = err(&text.replacen("pherl-replay", "other", 1));
        assert!(e.line == 1 && e.message.contains("format"), "{e}");
        let e = err(&text.replacen("\"version\":1", "\"version\":9", 1));
        assert!(e.line == 1 && e.message.contains("version"), "{e}");
        assert_eq!(err("").line, 1);
        assert_eq!(err("not json\n").line, 1);
        let e = err(&(text.clone() + "\n{}\n"));
        assert_eq!(e.line, n + 1, "{e}");
        assert!(
            validate(text.trim_end()).is_ok(),
            "the final newline is optional"
        );
        // Well-formed lines with values the page cannot show: each named.
        let at = body.iter().position(|l| l.contains("\"veh\":[[")).unwrap();
        let step: Value = serde_json::from_str(body[at]).unwrap();
        let with = |f: &dyn Fn(&mut Value)| {
            let mut v = step.clone();
            f(&mut v);
            let mut lines = body.clone();
            let line = v.to_string();
            lines[at] = &line;
            err(&(lines.join("\n") + "\n"))
        };
        for (col, value, says) in [
            (4, json!(99), "lane must index one of the header's"),
            (
                7,
                json!(99),
                "action must be null or index one of the header's",
            ),
            (8, json!(255), "flags must be a sum of 1, 2 and 4"),
            (1, json!("x"), "x must be a number, got \"x\""),
            (0, json!(-1), "id must be a whole number"),
        ] {
            let e = with(&|v| v["veh"][0][col] = value.clone());
            assert!(e.line == at + 1 && e.message.contains("veh[0]: "), "{e}");
            assert!(e.message.contains(says), "{e}");
        }
        let e = with(&|v| v["blocked"] = json!([99]));
        assert!(e.message.contains("blocked holds 99"), "{e}");
        let e = with(&|v| {
            v.as_object_mut().unwrap().remove("metrics");
        });
        assert!(e.message.contains("without a metrics object"), "{e}");
        let e = with(&|v| v["t"] = json!("x"));
        assert!(e.message.ends_with("found \"x\""), "no Debug form: {e}");
        let e = err(&text.replacen("\"actions\":[", "\"actions\":[],\"was\":[", 1));
        assert!(e.line == 1 && e.message.contains("no actions"), "{e}");
    }

    #[test]
    fn inline_page_embeds_the_data_safely() {
        assert!(viewer_has_data_block());
        let data = "{\"type\":\"header\",\"label\":\"</script><b>\"}\n";
        let page = inline_html(data);
        assert!(!page.contains("</script><b>"));
        assert!(page.contains(r"\u003c/script>\u003cb>"));
        assert_eq!(page.matches("id=\"pherl-data\"").count(), 1);
        assert!(page.contains("window.pherl"));
        // JSON decodes \u003c back to `<`.
        let line = page
            .split("application/x-ndjson\">\n")
            .nth(1)
            .unwrap()
            .lines()
            .next()
            .unwrap();
        let v: Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["label"], "</script><b>");
    }

    #[test]
    fn trials_seeds_and_reuse() {
        let cfg = cfg();
        let out = tmp("r.ndjson");
        let t = Trial {
            vehicles: 30,
            depart_speed: 20.0,
        };
        // Explicit values of grid trial 1 are trial 1.
        let a = record(
            &cfg,
            &req("hw", PolicyKind::Heuristic, 0, TrialChoice::Params(t)),
            &out,
        )
        .unwrap();
        let b_out = tmp("r2.ndjson");
        let b = record(
            &cfg,
            &req("hw", PolicyKind::Heuristic, 0, TrialChoice::Index(1)),
            &b_out,
        )
        .unwrap();
        assert_eq!(a.fingerprint, b.fingerprint);
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            std::fs::read_to_string(&b_out).unwrap()
        );
        let mut again = req("hw", PolicyKind::Heuristic, 0, TrialChoice::Index(1));
        again.reuse = true;
        let c = record(&cfg, &again, &out).unwrap();
        assert!(c.reused && c.frames == a.frames);
        again.seed = 1;
        assert!(
            !record(&cfg, &again, &out).unwrap().reused,
            "another seed records anew"
        );
        let e = record(
            &cfg,
            &req("hw", PolicyKind::Heuristic, 0, TrialChoice::Index(5)),
            &out,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("trial"), "{e}");
        let too_many = Trial {
            vehicles: 500,
            depart_speed: 20.0,
        };
        assert!(
            record(
                &cfg,
                &req(
                    "hw",
                    PolicyKind::Heuristic,
                    0,
                    TrialChoice::Params(too_many)
                ),
                &out
            )
            .is_err()
        );
        let _ = make_env; // the env builder the recorder shares with eval
    }
}
