//! Distribution metrics of §6.3: the Gini index (eq. 6.4), Shannon entropy in bits
//! (eq. 6.5), and the streaming cumulative mean and rate of change used to report them
//! over an episode. Works on any non-negative vector (pheromone values after the
//! `(v + 1)/2` mapping, or agent counts per zone).

use crate::error::{PheromoneError, Result};

fn check_non_negative<T: Copy + Into<f64>>(xs: &[T]) -> Result<()> {
    for (i, &x) in xs.iter().enumerate() {
        let x: f64 = x.into();
        if x.is_nan() {
            return Err(PheromoneError::NaN {
                what: "metric input",
                index: i,
            });
        }
        if x < 0.0 {
            return Err(PheromoneError::Negative {
                what: "metric input",
                index: i,
                value: x,
            });
        }
    }
    Ok(())
}

/// Gini index, eq. 6.4: `Σ_i Σ_j |x_i - x_j| / (2 n² x̄)`, of a non-negative vector.
///
/// Computed in `O(n log n)` from the sorted values as `Σ_i (2i - n - 1) x_(i) / (n Σ x)`
/// (the same quantity; allocates one sorted copy). Lies in `[0, (n-1)/n] ⊂ [0, 1]`.
/// Defined as 0 (perfect equality) for an empty or all-zero vector. Negative, NaN or
/// infinite inputs are errors.
pub fn gini<T: Copy + Into<f64>>(xs: &[T]) -> Result<f64> {
    check_non_negative(xs)?;
    let mut sorted: Vec<f64> = xs.iter().map(|&x| x.into()).collect();
    if let Some(i) = sorted.iter().position(|x| x.is_infinite()) {
        return Err(PheromoneError::NaN {
            what: "metric input (infinite)",
            index: i,
        });
    }
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let total: f64 = sorted.iter().sum();
    if sorted.is_empty() || total == 0.0 {
        return Ok(0.0);
    }
    let weighted: f64 = sorted
        .iter()
        .enumerate()
        .map(|(i, &x)| (2.0 * (i as f64 + 1.0) - n - 1.0) * x)
        .sum();
    Ok((weighted / (n * total)).clamp(0.0, 1.0))
}

/// Map pheromone values from `[-1, 1]` to `[0, 1]` by `(v + 1)/2` (§6.3.1), clamping.
fn to_unit(values: &[f32]) -> Result<Vec<f64>> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if v.is_nan() {
                Err(PheromoneError::NaN {
                    what: "pheromone value",
                    index: i,
                })
            } else {
                Ok(((f64::from(v) + 1.0) / 2.0).clamp(0.0, 1.0))
            }
        })
        .collect()
}

/// Gini index (eq. 6.4) of pheromone values, first mapped from `[-1, 1]` to `[0, 1]` by
/// `(v + 1)/2` as §6.3.1 prescribes.
pub fn field_gini(values: &[f32]) -> Result<f64> {
    gini(&to_unit(values)?)
}

/// Shannon entropy in bits, eq. 6.5: `-Σ p_i log2 p_i` with `p_i = x_i / Σ x` and
/// `0 · log 0 = 0`. Lies in `[0, log2 n]`. Defined as 0 for an empty or all-zero vector
/// (no mass, no uncertainty). Negative, NaN or infinite inputs are errors.
pub fn shannon_entropy<T: Copy + Into<f64>>(xs: &[T]) -> Result<f64> {
    check_non_negative(xs)?;
    let total: f64 = xs.iter().map(|&x| x.into()).sum();
    if total.is_infinite() {
        return Err(PheromoneError::NaN {
            what: "metric input (infinite sum)",
            index: 0,
        });
    }
    if total == 0.0 {
        return Ok(0.0);
    }
    let h: f64 = xs
        .iter()
        .map(|&x| {
            let p = x.into() / total;
            if p > 0.0 { -p * p.log2() } else { 0.0 }
        })
        .sum();
    Ok(h.clamp(0.0, (xs.len() as f64).log2()))
}

/// Shannon entropy (eq. 6.5) of pheromone values, first mapped to `[0, 1]` by `(v + 1)/2`.
pub fn field_entropy(values: &[f32]) -> Result<f64> {
    shannon_entropy(&to_unit(values)?)
}

/// Cumulative (running) mean of a series (§6.3: "cumulative mean Gini index").
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningMean {
    n: u64,
    mean: f64,
}

impl RunningMean {
    /// An empty mean.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a sample; returns the mean of all samples so far.
    pub fn push(&mut self, x: f64) -> f64 {
        self.n += 1;
        self.mean += (x - self.mean) / self.n as f64;
        self.mean
    }

    /// Mean so far (`None` before any sample).
    pub fn mean(&self) -> Option<f64> {
        (self.n > 0).then_some(self.mean)
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.n
    }
}

/// Rate of change of a series per step (§6.3: "rate of change of Gini index and Shannon
/// entropy"): the last difference `x_t - x_{t-1}` and the mean rate `(x_t - x_0) / t`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RateOfChange {
    first: Option<f64>,
    last: Option<f64>,
    steps: u64,
    rate: Option<f64>,
}

impl RateOfChange {
    /// An empty series.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a sample; returns `x - previous` (`None` for the first sample).
    pub fn push(&mut self, x: f64) -> Option<f64> {
        self.rate = self.last.map(|prev| x - prev);
        if self.first.is_none() {
            self.first = Some(x);
        } else {
            self.steps += 1;
        }
        self.last = Some(x);
        self.rate
    }

    /// The latest one-step difference.
    pub fn last_rate(&self) -> Option<f64> {
        self.rate
    }

    /// Mean rate over the whole series, `(last - first) / steps` (`None` with < 2 samples).
    pub fn mean_rate(&self) -> Option<f64> {
        match (self.first, self.last) {
            (Some(a), Some(b)) if self.steps > 0 => Some((b - a) / self.steps as f64),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    /// eq. 6.4 literally, O(n²): the reference the fast formula is checked against.
    fn gini_pairwise(xs: &[f64]) -> f64 {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let s: f64 = xs
            .iter()
            .flat_map(|a| xs.iter().map(move |b| (a - b).abs()))
            .sum();
        s / (2.0 * n * n * mean)
    }

    #[test]
    fn gini_by_hand() {
        // All equal -> 0.
        assert_eq!(gini(&[0.5f64, 0.5, 0.5]).unwrap(), 0.0);
        // One non-zero of n = 3: pairs |3-0| x 4 = 12; 2 n² x̄ = 2*9*1 = 18 -> 2/3 = (n-1)/n.
        assert!(close(gini(&[0.0f64, 0.0, 3.0]).unwrap(), 2.0 / 3.0));
        assert!(close(gini(&[0u32, 7, 0, 0]).unwrap(), 3.0 / 4.0));
        // [1, 2, 3]: Σ|xi-xj| = 2*(1 + 2 + 1) = 8; 2*9*2 = 36 -> 2/9.
        assert!(close(gini(&[3.0f32, 1.0, 2.0]).unwrap(), 2.0 / 9.0));
        assert!(close(gini_pairwise(&[3.0, 1.0, 2.0]), 2.0 / 9.0));
        // Defined cases.
        assert_eq!(gini::<f64>(&[]).unwrap(), 0.0);
        assert_eq!(gini(&[0.0f64, 0.0]).unwrap(), 0.0);
    }

    #[test]
    fn field_gini_maps_to_unit_first() {
        // [0.2, -0.4, 0.6] -> [0.6, 0.3, 0.8]; Σ|xi-xj| = 2*(.3 + .2 + .5) = 2;
        // 2 n² x̄ = 18 * (1.7/3) = 10.2 -> 2/10.2 = 0.19608.
        assert!((field_gini(&[0.2, -0.4, 0.6]).unwrap() - 2.0 / 10.2).abs() < 1e-6);
        // All -1 -> all 0 -> defined 0; single +1 among -1s -> (n-1)/n.
        assert_eq!(field_gini(&[-1.0, -1.0]).unwrap(), 0.0);
        assert!(close(field_gini(&[-1.0, -1.0, -1.0, 1.0]).unwrap(), 0.75));
    }

    #[test]
    fn entropy_by_hand() {
        assert!(close(
            shannon_entropy(&[1.0f64, 1.0, 1.0, 1.0]).unwrap(),
            2.0
        ));
        assert_eq!(shannon_entropy(&[1.0f64, 0.0, 0.0]).unwrap(), 0.0);
        // p = [.25, .25, .5]: .25*2 + .25*2 + .5*1 = 1.5 bits.
        assert!(close(shannon_entropy(&[1u32, 1, 2]).unwrap(), 1.5));
        assert_eq!(shannon_entropy::<f64>(&[]).unwrap(), 0.0);
        assert_eq!(shannon_entropy(&[0.0f64, 0.0]).unwrap(), 0.0);
        // Field values [1, 1, -1] -> [1, 1, 0] -> 1 bit.
        assert!(close(field_entropy(&[1.0, 1.0, -1.0]).unwrap(), 1.0));
    }

    #[test]
    fn metric_inputs_are_checked() {
        assert!(matches!(
            gini(&[1.0f64, -0.5]),
            Err(PheromoneError::Negative { index: 1, .. })
        ));
        assert!(matches!(gini(&[f64::NAN]), Err(PheromoneError::NaN { .. })));
        assert!(gini(&[f64::INFINITY]).is_err());
        assert!(shannon_entropy(&[-1.0f64]).is_err());
        assert!(shannon_entropy(&[f64::INFINITY, 1.0]).is_err());
        assert!(field_gini(&[f32::NAN]).is_err());
    }

    #[test]
    fn running_mean_and_rate() {
        let mut m = RunningMean::new();
        assert_eq!(m.mean(), None);
        let got: Vec<f64> = [1.0, 2.0, 3.0, 6.0]
            .into_iter()
            .map(|x| m.push(x))
            .collect();
        assert_eq!(got, vec![1.0, 1.5, 2.0, 3.0]);
        assert_eq!(m.count(), 4);

        let mut r = RateOfChange::new();
        assert_eq!(r.push(1.0), None);
        assert_eq!(r.mean_rate(), None);
        assert_eq!(r.push(3.0), Some(2.0));
        assert_eq!(r.push(2.0), Some(-1.0));
        assert_eq!(r.last_rate(), Some(-1.0));
        assert_eq!(r.mean_rate(), Some(0.5)); // (2 - 1) / 2 steps
    }
}
