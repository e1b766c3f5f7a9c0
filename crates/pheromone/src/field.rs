//! The pheromone field (§4.2.1, §4.2.6, Algorithm 1 lines 12–20): one `f32` per zone in
//! `[-1, 1]`, its initialisation, and the update `deposit -> evaporate (eq. 4.4) -> diffuse
//! (eq. 4.5)`. The field owns its scratch buffers, so an update allocates nothing.

use std::fmt;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{PheromoneError, Result, check_range};
use crate::features::FeatureSet;
use crate::graph::{ZoneGraph, ZoneId};

/// How the field's values are set at construction and at every [`Field::reset`] (§4.2.1).
///
/// # Reading of §4.2.1
///
/// §4.2.1 asks for "a random uniform distribution. With a mean of 0 and a standard deviation
/// of 1". No uniform distribution satisfies both that and the field's range: a uniform with
/// standard deviation 1 is `U[-√3, √3] ≈ U[-1.73, 1.73]`, yet every pheromone value is in
/// `[-1, 1]` (the observation space in Tables 6.3/6.7 is `[-1, 1]`, and §5.4.6 resets to
/// "random values within specified ranges"). [`Init::Random`] therefore draws from
/// **`U[-1, 1)`**: mean 0 and the field's range, with standard deviation `1/√3 ≈ 0.577`
/// instead of 1. We keep the range rather than the standard deviation because the range is
/// an invariant the rest of the method relies on (observations, eq. 4.4 convexity, Gini's
/// `(v + 1)/2` mapping in §6.3.1).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Each zone independently from `U[-1, 1)`, drawn from `ChaCha8Rng::seed_from_u64(seed)`
    /// in zone-id order (24-bit resolution: `2 * (next_u32() >> 8) / 2^24 - 1`).
    #[default]
    Random,
    /// All zones 0 (the variant discussed in §6.5.1).
    Zero,
    /// Given values, one per zone, each in `[-1, 1]`.
    Values(Vec<f32>),
}

/// What evaporation (eq. 4.4) does in a zone where no agent deposited this update.
///
/// Eq. 4.4 needs `C_mean`, the mean of an empty set in such a zone. The default,
/// [`EmptyZone::Evaporate`], is our thesis-faithful reading: §4.2.6 says pheromone
/// "continue\[s\] to dissipate with the passage of time" and that for a signal "to persist,
/// local agents must continually ... deposit pheromone in that zone", i.e. an unvisited
/// zone decays.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmptyZone {
    /// `C_mean = 0`: `P' = (1 - j) P`, decaying toward the neutral value 0 (default).
    #[default]
    Evaporate,
    /// `P' = P`: no deposit, no evaporation; the zone keeps its value.
    Hold,
    /// `C_mean = x` for a declared `x ∈ [-1, 1]`: `P' = (1 - j) P + j x` (e.g. `+1` to read
    /// an empty zone as free-flowing).
    Deposit(f32),
}

/// How diffusion (eq. 4.5) combines several influencers of one affected zone.
///
/// Both rules read every influencer from the same snapshot (the field after evaporation),
/// so no zone's result depends on the order in which zones are processed (§4.2.6:
/// "computed in parallel to avoid race conditions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MultiInfluencer {
    /// `P_a = (1 - k) P_a + k * mean(P_i over influencers i)` — eq. 4.5 applied once with
    /// the influencers' mean; with one influencer it is eq. 4.5 exactly (default).
    #[default]
    MeanOfInfluencers,
    /// Eq. 4.5 applied once per influencer, in edge-declaration order, to the running value
    /// of `P_a`, each reading `P_i` from the snapshot:
    /// `P_a <- (1 - k) P_a + k P_i1`, then `P_a <- (1 - k) P_a + k P_i2`, ... — later
    /// influencers weigh more; the result depends on declaration order, not zone ids.
    Sequential,
}

/// Parameters of a [`Field`] (thesis defaults: Tables 6.5, 6.9, 6.13).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// Evaporation factor `j ∈ [0, 1]` of eq. 4.4 (default 0.5).
    pub evaporation: f32,
    /// Diffusion factor `k ∈ [0, 1]` of eq. 4.5 (default 0.5).
    pub diffusion: f32,
    /// Update the field every this many steps, `>= 1` (default 1; Algorithm 1 line 12).
    pub update_every: u32,
    /// Initial values (default random, §4.2.1).
    pub init: Init,
    /// Rule for zones without agents (default evaporate toward 0).
    pub empty_zone: EmptyZone,
    /// Rule for zones with several influencers (default mean of influencers).
    pub multi_influencer: MultiInfluencer,
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig {
            evaporation: 0.5,
            diffusion: 0.5,
            update_every: 1,
            init: Init::Random,
            empty_zone: EmptyZone::Evaporate,
            multi_influencer: MultiInfluencer::MeanOfInfluencers,
        }
    }
}

impl FieldConfig {
    /// Check every parameter against its range for a graph of `n_zones` zones.
    pub fn validate(&self, n_zones: usize) -> Result<()> {
        self.validate_keys(n_zones).map_err(|(_, e)| e)
    }

    /// As [`validate`](Self::validate), with the config key of the offending parameter
    /// (`evaporation`, `diffusion`, `update_every`, `empty_zone.deposit`, `init.values`
    /// or `init.values[i]`), for a caller that embeds these keys in its own config and
    /// reports key paths.
    pub fn validate_keys(
        &self,
        n_zones: usize,
    ) -> std::result::Result<(), (String, PheromoneError)> {
        fn at(key: &'static str) -> impl Fn(PheromoneError) -> (String, PheromoneError) {
            move |e| (key.to_string(), e)
        }
        check_range("pheromone evaporation (j)", self.evaporation, 0.0, 1.0)
            .map_err(at("evaporation"))?;
        check_range("pheromone diffusion (k)", self.diffusion, 0.0, 1.0)
            .map_err(at("diffusion"))?;
        if self.update_every == 0 {
            return Err(("update_every".into(), PheromoneError::ZeroUpdateEvery));
        }
        if let EmptyZone::Deposit(x) = self.empty_zone {
            check_range("pheromone empty_zone deposit", x, -1.0, 1.0)
                .map_err(at("empty_zone.deposit"))?;
        }
        if let Init::Values(v) = &self.init {
            if v.len() != n_zones {
                return Err((
                    "init.values".into(),
                    PheromoneError::LengthMismatch {
                        what: "pheromone init values (one per zone)",
                        expected: n_zones,
                        got: v.len(),
                    },
                ));
            }
            for (i, &x) in v.iter().enumerate() {
                check_range(&format!("pheromone init value of zone {i}"), x, -1.0, 1.0)
                    .map_err(|e| (format!("init.values[{i}]"), e))?;
            }
        }
        Ok(())
    }

    /// Whether the field updates at simulation step `step`: `step % update_every == 0`
    /// (Algorithm 1 line 12, read as `t mod f == 0`; the literal `if t mod f` would skip
    /// every multiple of `f` and, with the thesis's `f = 1`, never update).
    #[inline]
    pub fn should_update(&self, step: u64) -> bool {
        self.update_every != 0 && step % u64::from(self.update_every) == 0
    }
}

/// This update's deposits: per agent its zone and either raw features or a contribution.
///
/// Slices are flat so callers can reuse buffers: `zones[a]` is agent `a`'s zone id.
#[derive(Debug, Clone, Copy)]
pub enum Deposits<'a> {
    /// Raw features, `values` row-major `agents × features.len()`; mapped by eq. 4.1,
    /// eq. 4.2, eq. 4.3.
    Features {
        /// How to map the features.
        features: &'a FeatureSet,
        /// Zone of each agent.
        zones: &'a [u32],
        /// Feature rows, `zones.len() * features.len()` numbers.
        values: &'a [f32],
    },
    /// Pre-computed contributions in `[-1, 1]` (clamped), one per agent.
    Contributions {
        /// Zone of each agent.
        zones: &'a [u32],
        /// Contribution of each agent.
        values: &'a [f32],
    },
}

impl<'a> Deposits<'a> {
    /// No agent deposits (every zone follows the [`EmptyZone`] rule).
    pub fn none() -> Self {
        Deposits::Contributions {
            zones: &[],
            values: &[],
        }
    }

    /// Raw features of each agent (row-major), mapped by `features`.
    pub fn features(features: &'a FeatureSet, zones: &'a [u32], values: &'a [f32]) -> Self {
        Deposits::Features {
            features,
            zones,
            values,
        }
    }

    /// Pre-computed contributions of each agent.
    pub fn contributions(zones: &'a [u32], values: &'a [f32]) -> Self {
        Deposits::Contributions { zones, values }
    }
}

/// One pheromone value per zone of a [`ZoneGraph`], with its update rules.
#[derive(Debug, Clone)]
pub struct Field {
    graph: ZoneGraph,
    config: FieldConfig,
    values: Vec<f32>,
    /// Diffusion double buffer.
    next: Vec<f32>,
    /// Deposit scratch: sum of contributions per zone.
    sum: Vec<f64>,
    /// Deposit scratch: number of depositing agents per zone.
    count: Vec<u32>,
    ticks: u64,
    updates: u64,
}

impl Field {
    /// A field over `graph`, validated against `config`, initialised with `seed`.
    pub fn new(graph: ZoneGraph, config: FieldConfig, seed: u64) -> Result<Self> {
        let n = graph.n_zones();
        config.validate(n)?;
        let mut field = Field {
            graph,
            config,
            values: vec![0.0; n],
            next: vec![0.0; n],
            sum: vec![0.0; n],
            count: vec![0; n],
            ticks: 0,
            updates: 0,
        };
        field.reset(seed);
        Ok(field)
    }

    /// Re-initialise the values (per [`Init`]) from `ChaCha8Rng::seed_from_u64(seed)` and
    /// clear the tick counter and the last deposit counts.
    pub fn reset(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.reset_with_rng(&mut rng);
    }

    /// As [`reset`](Self::reset), drawing from a caller-supplied RNG.
    pub fn reset_with_rng<R: RngCore + ?Sized>(&mut self, rng: &mut R) {
        match &self.config.init {
            Init::Random => {
                for v in &mut self.values {
                    let u = (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
                    *v = 2.0 * u - 1.0;
                }
            }
            Init::Zero => self.values.fill(0.0),
            Init::Values(init) => self.values.copy_from_slice(init),
        }
        self.count.fill(0);
        self.ticks = 0;
        self.updates = 0;
    }

    /// The zone graph.
    pub fn graph(&self) -> &ZoneGraph {
        &self.graph
    }

    /// The (validated) configuration.
    pub fn config(&self) -> &FieldConfig {
        &self.config
    }

    /// Number of zones.
    pub fn n_zones(&self) -> usize {
        self.values.len()
    }

    /// All values, indexed by zone id; each in `[-1, 1]`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The value of one zone (`None` for an unknown zone).
    pub fn value(&self, zone: ZoneId) -> Option<f32> {
        self.values.get(zone.index()).copied()
    }

    /// Overwrite all values; each must be in `[-1, 1]`, one per zone.
    pub fn set_values(&mut self, values: &[f32]) -> Result<()> {
        if values.len() != self.values.len() {
            return Err(PheromoneError::LengthMismatch {
                what: "pheromone values (one per zone)",
                expected: self.values.len(),
                got: values.len(),
            });
        }
        for (i, &x) in values.iter().enumerate() {
            check_range(&format!("pheromone value of zone {i}"), x, -1.0, 1.0)?;
        }
        self.values.copy_from_slice(values);
        Ok(())
    }

    /// Agents per zone counted by the last update's deposit (zeros before the first).
    pub fn agent_counts(&self) -> &[u32] {
        &self.count
    }

    /// Number of [`tick`](Self::tick) calls since the last reset.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Number of updates applied since the last reset.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// See [`FieldConfig::should_update`].
    pub fn should_update(&self, step: u64) -> bool {
        self.config.should_update(step)
    }

    /// Count one step; update (as [`update`](Self::update)) if the 1-based step count is a
    /// multiple of `update_every`. Returns whether it updated. Deposits of skipped steps
    /// are ignored unchecked.
    pub fn tick(&mut self, deposits: Deposits<'_>) -> Result<bool> {
        let step = self.ticks + 1;
        if !self.config.should_update(step) {
            self.ticks = step;
            return Ok(false);
        }
        self.update(deposits)?;
        self.ticks = step;
        Ok(true)
    }

    /// One full update (Algorithm 1 lines 13–20): deposit, evaporate (eq. 4.4), diffuse
    /// (eq. 4.5). On error the field is unchanged. Allocates nothing.
    pub fn update(&mut self, deposits: Deposits<'_>) -> Result<()> {
        self.deposit(deposits)?;
        self.evaporate();
        self.diffuse();
        self.updates += 1;
        Ok(())
    }

    /// Deposition (§4.2.5): per-zone sum and count of agent contributions into scratch.
    /// Touches only scratch, so an error leaves the values unchanged.
    fn deposit(&mut self, deposits: Deposits<'_>) -> Result<()> {
        self.sum.fill(0.0);
        self.count.fill(0);
        let n = self.values.len() as u32;
        let bad_zone = |a: usize, z: u32| PheromoneError::UnknownZone {
            context: format!("pheromone deposit: agent {a}"),
            zone: u64::from(z),
            n_zones: n as usize,
        };
        let result = match deposits {
            Deposits::Contributions { zones, values } => {
                if zones.len() != values.len() {
                    Err(PheromoneError::LengthMismatch {
                        what: "pheromone deposit: contributions (one per agent in `zones`)",
                        expected: zones.len(),
                        got: values.len(),
                    })
                } else {
                    let mut r = Ok(());
                    for (a, (&z, &c)) in zones.iter().zip(values).enumerate() {
                        if z >= n {
                            r = Err(bad_zone(a, z));
                            break;
                        }
                        if c.is_nan() {
                            r = Err(PheromoneError::NaN {
                                what: "pheromone contribution",
                                index: a,
                            });
                            break;
                        }
                        self.sum[z as usize] += f64::from(c.clamp(-1.0, 1.0));
                        self.count[z as usize] += 1;
                    }
                    r
                }
            }
            Deposits::Features {
                features,
                zones,
                values,
            } => {
                let nf = features.len();
                if zones.len().checked_mul(nf) != Some(values.len()) {
                    Err(PheromoneError::LengthMismatch {
                        what: "pheromone deposit: feature values (agents × features)",
                        expected: zones.len().saturating_mul(nf),
                        got: values.len(),
                    })
                } else {
                    let mut r = Ok(());
                    for (a, (&z, row)) in zones.iter().zip(values.chunks_exact(nf)).enumerate() {
                        if z >= n {
                            r = Err(bad_zone(a, z));
                            break;
                        }
                        if let Some(i) = row.iter().position(|x| x.is_nan()) {
                            r = Err(PheromoneError::NaN {
                                what: "pheromone feature value",
                                index: a * nf + i,
                            });
                            break;
                        }
                        self.sum[z as usize] += f64::from(features.contribution_unchecked(row));
                        self.count[z as usize] += 1;
                    }
                    r
                }
            }
        };
        if result.is_err() {
            self.count.fill(0);
        }
        result
    }

    /// Evaporation with deposit, eq. 4.4: `P' = (1 - j) P + j C_mean`, empty zones per
    /// [`EmptyZone`]. Result clamped to `[-1, 1]` (only f32 rounding can leave it).
    fn evaporate(&mut self) {
        let j = self.config.evaporation;
        let keep = 1.0 - j;
        let empty = self.config.empty_zone;
        for ((p, &s), &c) in self.values.iter_mut().zip(&self.sum).zip(&self.count) {
            let c_mean = if c > 0 {
                (s / f64::from(c)) as f32
            } else {
                match empty {
                    EmptyZone::Evaporate => 0.0,
                    EmptyZone::Hold => continue,
                    EmptyZone::Deposit(x) => x,
                }
            };
            *p = (keep * *p + j * c_mean).clamp(-1.0, 1.0);
        }
    }

    /// Diffusion, eq. 4.5: `P_affected = (1 - k) P_affected + k P_influencer` over the CSR
    /// edges, all read from the snapshot `values` and written to `next` (double buffer).
    fn diffuse(&mut self) {
        let k = self.config.diffusion;
        let keep = 1.0 - k;
        let (offsets, sources) = self.graph.csr();
        let snap = &self.values;
        let rule = self.config.multi_influencer;
        for (a, out) in self.next.iter_mut().enumerate() {
            let group = &sources[offsets[a] as usize..offsets[a + 1] as usize];
            let p = snap[a];
            *out = match (group.len(), rule) {
                (0, _) => p,
                (1, _) => (keep * p + k * snap[group[0] as usize]).clamp(-1.0, 1.0),
                (m, MultiInfluencer::MeanOfInfluencers) => {
                    let s: f32 = group.iter().map(|&i| snap[i as usize]).sum();
                    (keep * p + k * (s / m as f32)).clamp(-1.0, 1.0)
                }
                (_, MultiInfluencer::Sequential) => group
                    .iter()
                    .fold(p, |acc, &i| keep * acc + k * snap[i as usize])
                    .clamp(-1.0, 1.0),
            };
        }
        std::mem::swap(&mut self.values, &mut self.next);
    }
}

/// Text view of the field (the thesis's `show()`, §5.4.6): one line per zone with id,
/// label, value and a bar from -1 to +1 centred on 0.
impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const HALF: usize = 10;
        let w = self
            .graph
            .zones()
            .filter_map(|z| self.graph.label(z).map(str::len))
            .max()
            .unwrap_or(0)
            // Longer labels overflow their column (a width past u16::MAX would panic).
            .clamp(5, 48);
        writeln!(
            f,
            "pheromone field: {} zones, j = {}, k = {}, {} updates",
            self.values.len(),
            self.config.evaporation,
            self.config.diffusion,
            self.updates
        )?;
        writeln!(
            f,
            "{:>5} {:<w$}  {:>6}  -1{:^17}+1",
            "zone", "label", "value", "0"
        )?;
        for (i, &v) in self.values.iter().enumerate() {
            let label = self.graph.label(ZoneId(i as u32)).unwrap_or("-");
            let n = ((v.abs() * HALF as f32).round() as usize).min(HALF);
            let (left, right) = if v < 0.0 { (n, 0) } else { (0, n) };
            writeln!(
                f,
                "{i:>5} {label:<w$}  {v:>+6.3}  [{:>HALF$}|{:<HALF$}]",
                "#".repeat(left),
                "#".repeat(right),
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::Feature;

    fn close(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    /// The worked 3-zone example used by most tests below.
    ///
    /// Zones A = 0, B = 1, C = 2. Edges (influencer -> affected), in this order:
    /// B -> A, C -> A, C -> B. So A has influencers [B, C], B has [C], C has none.
    /// Start P = [0.2, -0.4, 0.6]. Agents: two in A with contributions 1.0 and 0.0
    /// (C_mean = 0.5), one in B with -0.8 (C_mean = -0.8), none in C.
    fn example(config: FieldConfig) -> Field {
        let mut b = ZoneGraph::builder();
        let a = b.zone("A");
        let bb = b.zone("B");
        let c = b.zone("C");
        b.edge(bb, a).edge(c, a).edge(c, bb);
        let config = FieldConfig {
            init: Init::Values(vec![0.2, -0.4, 0.6]),
            ..config
        };
        Field::new(b.build().unwrap(), config, 0).unwrap()
    }
    const ZONES: [u32; 3] = [0, 0, 1];
    const CONTRIB: [f32; 3] = [1.0, 0.0, -0.8];

    fn run(config: FieldConfig) -> Vec<f32> {
        let mut f = example(config);
        f.update(Deposits::contributions(&ZONES, &CONTRIB)).unwrap();
        f.values().to_vec()
    }

    #[test]
    fn display_survives_a_label_wider_than_any_format_width() {
        // Format widths stop at u16::MAX; the column is capped, the label printed whole.
        let long = "z".repeat(70_000);
        let mut b = ZoneGraph::builder();
        b.zone(&long);
        let f = Field::new(b.build().unwrap(), FieldConfig::default(), 0).unwrap();
        let text = f.to_string();
        assert!(
            text.contains(&long) && text.lines().count() == 3,
            "{}",
            &text[..200]
        );
    }

    #[test]
    fn full_update_default_rules_by_hand() {
        // j = k = 0.5, empty = Evaporate, multi = MeanOfInfluencers.
        // eq. 4.4: A = .5*.2 + .5*.5 = .35; B = .5*-.4 + .5*-.8 = -.6; C = .5*.6 + .5*0 = .3
        // eq. 4.5 from snapshot [.35, -.6, .3]:
        //   A = .5*.35 + .5*mean(-.6, .3) = .175 - .075 = .1
        //   B = .5*-.6 + .5*.3 = -.15 ; C unchanged = .3
        assert!(close(&run(FieldConfig::default()), &[0.1, -0.15, 0.3]));
    }

    #[test]
    fn sequential_multi_influencer_by_hand() {
        // Same evaporation -> [.35, -.6, .3]. A: B first then C (declaration order):
        //   .5*.35 + .5*-.6 = -.125 ; .5*-.125 + .5*.3 = .0875
        let cfg = FieldConfig {
            multi_influencer: MultiInfluencer::Sequential,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.0875, -0.15, 0.3]));
    }

    #[test]
    fn empty_zone_rules_by_hand() {
        // Hold: C keeps .6 -> snapshot [.35, -.6, .6]
        //   A = .175 + .5*mean(-.6, .6) = .175 ; B = -.3 + .3 = 0 ; C = .6
        let cfg = FieldConfig {
            empty_zone: EmptyZone::Hold,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.175, 0.0, 0.6]));
        // Deposit(1): C = .3 + .5 = .8 -> snapshot [.35, -.6, .8]
        //   A = .175 + .5*mean(-.6, .8) = .175 + .05 = .225 ; B = -.3 + .4 = .1 ; C = .8
        let cfg = FieldConfig {
            empty_zone: EmptyZone::Deposit(1.0),
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.225, 0.1, 0.8]));
        // No agents at all with Evaporate and k = 0: pure decay P' = (1 - j) P.
        let mut f = example(FieldConfig {
            diffusion: 0.0,
            ..Default::default()
        });
        f.update(Deposits::none()).unwrap();
        assert!(close(f.values(), &[0.1, -0.2, 0.3]));
    }

    #[test]
    fn evaporation_extremes_j0_j1() {
        // j = 0: evaporation is identity -> [.2, -.4, .6]; then k = .5:
        //   A = .1 + .5*mean(-.4, .6) = .15 ; B = -.2 + .3 = .1 ; C = .6
        let cfg = FieldConfig {
            evaporation: 0.0,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.15, 0.1, 0.6]));
        // j = 1, k = 0: P' = C_mean = [.5, -.8, 0 (empty, Evaporate)].
        let cfg = FieldConfig {
            evaporation: 1.0,
            diffusion: 0.0,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.5, -0.8, 0.0]));
    }

    #[test]
    fn diffusion_extremes_k0_k1() {
        // k = 0: only evaporation -> [.35, -.6, .3].
        let cfg = FieldConfig {
            diffusion: 0.0,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[0.35, -0.6, 0.3]));
        // k = 1: affected zones take the influencers' (mean) value from the snapshot:
        //   A = mean(-.6, .3) = -.15 ; B = .3 ; C = .3
        let cfg = FieldConfig {
            diffusion: 1.0,
            ..Default::default()
        };
        assert!(close(&run(cfg), &[-0.15, 0.3, 0.3]));
    }

    #[test]
    fn feature_deposits_match_contribution_deposits() {
        // speed on [0, 20]: 20 -> 1.0, 10 -> 0.0, 2 -> 2*(2-10)/20 = -0.8 : same as CONTRIB.
        let set = FeatureSet::new(vec![Feature::positive("speed", 0.0, 20.0)]).unwrap();
        let mut f = example(FieldConfig::default());
        f.update(Deposits::features(&set, &ZONES, &[20.0, 10.0, 2.0]))
            .unwrap();
        assert!(close(f.values(), &[0.1, -0.15, 0.3]));
        assert_eq!(f.agent_counts(), &[2, 1, 0]);
    }

    #[test]
    fn errors_leave_the_field_unchanged() {
        let mut f = example(FieldConfig::default());
        let before = f.values().to_vec();
        let err = f
            .update(Deposits::contributions(&[0, 3], &[0.1, 0.2]))
            .unwrap_err();
        assert!(
            matches!(
                err,
                PheromoneError::UnknownZone {
                    zone: 3,
                    n_zones: 3,
                    ..
                }
            ),
            "{err}"
        );
        let err = f
            .update(Deposits::contributions(&[0, 1], &[0.1]))
            .unwrap_err();
        assert!(matches!(
            err,
            PheromoneError::LengthMismatch {
                expected: 2,
                got: 1,
                ..
            }
        ));
        let err = f
            .update(Deposits::contributions(&[0], &[f32::NAN]))
            .unwrap_err();
        assert!(matches!(err, PheromoneError::NaN { index: 0, .. }));
        let set = FeatureSet::new(vec![
            Feature::positive("s", 0.0, 1.0),
            Feature::positive("a", 0.0, 1.0),
        ])
        .unwrap();
        let err = f
            .update(Deposits::features(&set, &[0, 1], &[0.1, 0.2, 0.3]))
            .unwrap_err();
        assert!(matches!(
            err,
            PheromoneError::LengthMismatch {
                expected: 4,
                got: 3,
                ..
            }
        ));
        let err = f
            .update(Deposits::features(
                &set,
                &[0, 1],
                &[0.1, 0.2, 0.3, f32::NAN],
            ))
            .unwrap_err();
        assert!(matches!(err, PheromoneError::NaN { index: 3, .. }));
        assert_eq!(f.values(), &before[..]);
        assert_eq!(f.updates(), 0);
    }

    #[test]
    fn out_of_range_contributions_are_clamped() {
        // Contribution 7 in A clamps to 1; j = 1, k = 0 -> A = 1.
        let cfg = FieldConfig {
            evaporation: 1.0,
            diffusion: 0.0,
            ..Default::default()
        };
        let mut f = example(cfg);
        f.update(Deposits::contributions(&[0], &[7.0])).unwrap();
        assert_eq!(f.values()[0], 1.0);
    }

    #[test]
    fn config_validation_names_the_parameter() {
        let g = || {
            let mut b = ZoneGraph::builder();
            b.add_zones(2);
            b.build().unwrap()
        };
        let err = Field::new(
            g(),
            FieldConfig {
                evaporation: 1.5,
                ..Default::default()
            },
            0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("evaporation (j) = 1.5"), "{err}");
        assert!(err.to_string().contains("[0, 1]"), "{err}");
        let err = Field::new(
            g(),
            FieldConfig {
                diffusion: -0.1,
                ..Default::default()
            },
            0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("diffusion (k)"), "{err}");
        assert!(
            Field::new(
                g(),
                FieldConfig {
                    diffusion: f32::NAN,
                    ..Default::default()
                },
                0
            )
            .is_err()
        );
        assert_eq!(
            Field::new(
                g(),
                FieldConfig {
                    update_every: 0,
                    ..Default::default()
                },
                0
            )
            .unwrap_err(),
            PheromoneError::ZeroUpdateEvery
        );
        assert!(
            Field::new(
                g(),
                FieldConfig {
                    init: Init::Values(vec![0.0]),
                    ..Default::default()
                },
                0
            )
            .is_err()
        );
        assert!(
            Field::new(
                g(),
                FieldConfig {
                    init: Init::Values(vec![0.0, 1.5]),
                    ..Default::default()
                },
                0
            )
            .is_err()
        );
        assert!(
            Field::new(
                g(),
                FieldConfig {
                    empty_zone: EmptyZone::Deposit(2.0),
                    ..Default::default()
                },
                0
            )
            .is_err()
        );
        let mut f = Field::new(g(), FieldConfig::default(), 0).unwrap();
        assert!(f.set_values(&[0.0, -1.01]).is_err());
        assert!(f.set_values(&[0.0]).is_err());
        f.set_values(&[0.25, -1.0]).unwrap();
        assert_eq!(f.values(), &[0.25, -1.0]);
    }

    #[test]
    fn random_init_is_seeded_and_in_range() {
        let mut b = ZoneGraph::builder();
        b.add_zones(1000);
        let g = b.build().unwrap();
        let f1 = Field::new(g.clone(), FieldConfig::default(), 42).unwrap();
        let f2 = Field::new(g.clone(), FieldConfig::default(), 42).unwrap();
        let f3 = Field::new(g.clone(), FieldConfig::default(), 43).unwrap();
        assert_eq!(f1.values(), f2.values());
        assert_ne!(f1.values(), f3.values());
        assert!(f1.values().iter().all(|v| (-1.0..1.0).contains(v)));
        // U[-1, 1): mean 0, std 1/sqrt(3) = 0.577; 1000 samples: se(mean) = 0.018.
        let mean = f1.values().iter().sum::<f32>() / 1000.0;
        let var = f1.values().iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 1000.0;
        assert!(mean.abs() < 0.08, "mean {mean}");
        assert!((var.sqrt() - 0.577).abs() < 0.04, "std {}", var.sqrt());
        // Reset with the same seed reproduces the values.
        let mut f4 = f3.clone();
        f4.reset(42);
        assert_eq!(f4.values(), f1.values());
        let z = Field::new(
            g,
            FieldConfig {
                init: Init::Zero,
                ..Default::default()
            },
            42,
        )
        .unwrap();
        assert!(z.values().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn tick_updates_every_n_steps() {
        let mut f = example(FieldConfig {
            update_every: 3,
            ..Default::default()
        });
        let start = f.values().to_vec();
        assert!(!f.tick(Deposits::none()).unwrap());
        assert!(!f.tick(Deposits::none()).unwrap());
        assert_eq!(f.values(), &start[..]);
        assert!(f.tick(Deposits::contributions(&ZONES, &CONTRIB)).unwrap());
        assert!(close(f.values(), &[0.1, -0.15, 0.3]));
        assert_eq!((f.ticks(), f.updates()), (3, 1));
        assert!(f.should_update(0) && f.should_update(6) && !f.should_update(7));
        f.reset(0);
        assert_eq!((f.ticks(), f.updates()), (0, 0));
        assert_eq!(f.values(), &start[..]);
    }

    #[test]
    fn display_shows_labels_values_and_bars() {
        let f = example(FieldConfig::default());
        let s = f.to_string();
        assert!(s.contains("3 zones"), "{s}");
        // B = -0.4 -> 4 '#' left of the centre bar.
        let line_b = s.lines().find(|l| l.contains(" B ")).unwrap();
        assert!(line_b.contains("-0.400"), "{s}");
        assert!(line_b.contains("####|"), "{s}");
        assert!(!line_b.contains("#####"), "{s}");
        let line_c = s.lines().find(|l| l.contains(" C ")).unwrap();
        assert!(
            line_c.contains("+0.600") && line_c.contains("|######"),
            "{s}"
        );
    }
}
