//! Agent features and their contribution to the field (§4.2.5, eq. 4.1, eq. 4.2,
//! eq. 4.3): each feature is mapped from its declared bounds to `[-1, 1]`, signed, and
//! the features are summed and rescaled into one contribution in `[-1, 1]` per agent.
//!
//! # Reading of eq. 4.1 and eq. 4.2
//!
//! The thesis chains a "standardization" (eq. 4.1) and a min-max normalisation (eq. 4.2),
//! and states the result lies in `[-1, 1]` (§6.4.1, Tables 6.3/6.7). Taken literally:
//!
//! 1. eq. 4.1 with the declared bounds: `z = (X - (max + min)/2) / (max - min)`, which puts
//!    `X ∈ [min, max]` at `z ∈ [-0.5, 0.5]` (it is a centring, not a true standardisation:
//!    only the bounds are known, §4.2.5);
//! 2. eq. 4.2 applied to `z` over *its* range `[-0.5, 0.5]`: `(z + 0.5) / 1 ∈ [0, 1]`;
//! 3. that `[0, 1]` value is stretched to the stated range `[-1, 1]` by `2u - 1`.
//!
//! Steps 2 and 3 together are `2z`, so the mapped feature is
//! `f = 2 (X - (max + min)/2) / (max - min) = (2X - max - min) / (max - min)`:
//! `min -> -1`, midpoint `-> 0`, `max -> +1`. A [`Sign::Negative`] feature (waiting time,
//! §4.2.5: it "inversely correlates") is negated, so its `max` maps to `-1`.
//!
//! Inputs outside `[min, max]` are clamped to the bounds first (±∞ clamps too); NaN is an
//! error. Eq. 4.3 sums the `n` mapped features; the sum lies in `[-n, n]`, so it is divided
//! by `n` to give a contribution in `[-1, 1]` (the range the field requires, §6.4.1).

use serde::Deserialize;

use crate::error::{PheromoneError, Result};

/// Whether a feature raises (speed, acceleration) or lowers (waiting time) the pheromone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sign {
    /// Larger values mean a better (less congested) zone: `max -> +1`.
    #[default]
    Positive,
    /// Larger values mean a worse zone: `max -> -1`.
    Negative,
}

/// One agent feature with its known bounds (§4.2.5).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feature {
    /// Name, for error messages and display.
    pub name: String,
    /// Smallest value the feature takes; maps to -1 (or +1 if negative).
    pub min: f32,
    /// Largest value the feature takes; maps to +1 (or -1 if negative).
    pub max: f32,
    /// Direction of the feature's effect; positive by default.
    #[serde(default)]
    pub sign: Sign,
}

impl Feature {
    /// A positively-counting feature on `[min, max]`.
    pub fn positive(name: impl Into<String>, min: f32, max: f32) -> Self {
        Feature {
            name: name.into(),
            min,
            max,
            sign: Sign::Positive,
        }
    }

    /// A negatively-counting feature on `[min, max]`.
    pub fn negative(name: impl Into<String>, min: f32, max: f32) -> Self {
        Feature {
            name: name.into(),
            min,
            max,
            sign: Sign::Negative,
        }
    }
}

/// Standardization with known bounds, eq. 4.1: `(x - (max+min)/2) / (max - min)`.
///
/// For `x ∈ [min, max]` the result lies in `[-0.5, 0.5]`. Requires `min < max`.
#[inline]
pub fn standardize(x: f32, min: f32, max: f32) -> f32 {
    (x - 0.5 * (max + min)) / (max - min)
}

/// Min-max normalisation, eq. 4.2, of a standardized value `z ∈ [-0.5, 0.5]`, followed by
/// the affine stretch of `[0, 1]` onto the field's range `[-1, 1]`: `2 (z + 0.5) - 1 = 2z`.
#[inline]
pub fn min_max_to_signed(z: f32) -> f32 {
    let unit = (z - (-0.5)) / (0.5 - (-0.5)); // eq. 4.2 over z's range
    2.0 * unit - 1.0
}

/// A validated list of features: maps a row of raw agent features to one contribution.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "Vec<Feature>")]
pub struct FeatureSet {
    features: Vec<Feature>,
    /// Hot-loop copy of each feature: `(min, max, sign as ±1)`.
    compact: Vec<(f32, f32, f32)>,
}

impl TryFrom<Vec<Feature>> for FeatureSet {
    type Error = PheromoneError;
    fn try_from(v: Vec<Feature>) -> Result<Self> {
        FeatureSet::new(v)
    }
}

impl FeatureSet {
    /// Validate the features: at least one, each with finite `min < max`.
    pub fn new(features: Vec<Feature>) -> Result<Self> {
        if features.is_empty() {
            return Err(PheromoneError::NoFeatures);
        }
        let mut compact = Vec::with_capacity(features.len());
        for f in &features {
            // Differences of large finite bounds can overflow; require a finite width too.
            if !(f.min.is_finite()
                && f.max.is_finite()
                && f.min < f.max
                && (f.max - f.min).is_finite())
            {
                return Err(PheromoneError::FeatureBounds {
                    name: f.name.clone(),
                    min: f.min,
                    max: f.max,
                });
            }
            let s = match f.sign {
                Sign::Positive => 1.0,
                Sign::Negative => -1.0,
            };
            compact.push((f.min, f.max, s));
        }
        Ok(FeatureSet { features, compact })
    }

    /// Number of features per agent row.
    #[inline]
    pub fn len(&self) -> usize {
        self.features.len()
    }

    /// Always false: a feature set has at least one feature.
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The declared features.
    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// One feature mapped to `[-1, 1]` (eq. 4.1 then 4.2, clamped, signed). `x` must not be NaN.
    #[inline]
    fn map_one(&self, i: usize, x: f32) -> f32 {
        let (min, max, sign) = self.compact[i];
        let x = x.clamp(min, max);
        sign * min_max_to_signed(standardize(x, min, max)).clamp(-1.0, 1.0)
    }

    /// Feature `i` of an agent mapped to `[-1, 1]` (eq. 4.1 then 4.2; clamped; signed).
    pub fn map(&self, i: usize, x: f32) -> Result<f32> {
        if i >= self.features.len() {
            return Err(PheromoneError::LengthMismatch {
                what: "feature index",
                expected: self.features.len(),
                got: i,
            });
        }
        if x.is_nan() {
            return Err(PheromoneError::NaN {
                what: "feature",
                index: i,
            });
        }
        Ok(self.map_one(i, x))
    }

    /// Contribution of one agent, eq. 4.3 rescaled: `(1/n) Σ mapped feature_i ∈ [-1, 1]`.
    pub fn contribution(&self, row: &[f32]) -> Result<f32> {
        if row.len() != self.features.len() {
            return Err(PheromoneError::LengthMismatch {
                what: "agent feature row",
                expected: self.features.len(),
                got: row.len(),
            });
        }
        if let Some(i) = row.iter().position(|x| x.is_nan()) {
            return Err(PheromoneError::NaN {
                what: "feature",
                index: i,
            });
        }
        Ok(self.contribution_unchecked(row))
    }

    /// eq. 4.3 without checks; `row` has `len()` non-NaN entries.
    #[inline]
    pub(crate) fn contribution_unchecked(&self, row: &[f32]) -> f32 {
        let mut sum = 0.0f32;
        for (i, &x) in row.iter().enumerate() {
            sum += self.map_one(i, x);
        }
        (sum / self.features.len() as f32).clamp(-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn eq_4_1_standardizes_to_half_range() {
        // speed on [0, 20]: midpoint 10, width 20.
        assert!(close(standardize(0.0, 0.0, 20.0), -0.5));
        assert!(close(standardize(10.0, 0.0, 20.0), 0.0));
        assert!(close(standardize(15.0, 0.0, 20.0), 0.25)); // (15-10)/20
        assert!(close(standardize(20.0, 0.0, 20.0), 0.5));
    }

    #[test]
    fn eq_4_2_maps_half_range_to_signed_unit() {
        assert!(close(min_max_to_signed(-0.5), -1.0));
        assert!(close(min_max_to_signed(0.0), 0.0));
        assert!(close(min_max_to_signed(0.25), 0.5)); // (0.75) * 2 - 1
        assert!(close(min_max_to_signed(0.5), 1.0));
    }

    #[test]
    fn eq_4_3_contribution_worked_example() {
        // speed [0,20] +, accel [-4,4] +, waiting [0,100] -.
        // Agent: speed 15 -> 2*(15-10)/20 = 0.5
        //        accel -2 -> 2*(-2-0)/8 = -0.5
        //        wait 25  -> 2*(25-50)/100 = -0.5, negated -> +0.5
        // sum = 0.5, divided by 3 features -> 1/6.
        let set = FeatureSet::new(vec![
            Feature::positive("speed", 0.0, 20.0),
            Feature::positive("accel", -4.0, 4.0),
            Feature::negative("wait", 0.0, 100.0),
        ])
        .unwrap();
        assert!(close(set.map(0, 15.0).unwrap(), 0.5));
        assert!(close(set.map(1, -2.0).unwrap(), -0.5));
        assert!(close(set.map(2, 25.0).unwrap(), 0.5));
        assert!(close(
            set.contribution(&[15.0, -2.0, 25.0]).unwrap(),
            1.0 / 6.0
        ));
        // Best case: max speed, max accel, zero waiting -> (1 + 1 + 1)/3 = 1.
        assert!(close(set.contribution(&[20.0, 4.0, 0.0]).unwrap(), 1.0));
        // Worst case -> -1.
        assert!(close(set.contribution(&[0.0, -4.0, 100.0]).unwrap(), -1.0));
    }

    #[test]
    fn out_of_bounds_inputs_are_clamped() {
        let set = FeatureSet::new(vec![Feature::positive("speed", 0.0, 20.0)]).unwrap();
        assert_eq!(set.contribution(&[35.0]).unwrap(), 1.0);
        assert_eq!(set.contribution(&[-3.0]).unwrap(), -1.0);
        assert_eq!(set.contribution(&[f32::INFINITY]).unwrap(), 1.0);
        assert_eq!(set.contribution(&[f32::NEG_INFINITY]).unwrap(), -1.0);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let set = FeatureSet::new(vec![
            Feature::positive("speed", 0.0, 20.0),
            Feature::positive("accel", -4.0, 4.0),
        ])
        .unwrap();
        assert_eq!(
            set.contribution(&[1.0, f32::NAN]),
            Err(PheromoneError::NaN {
                what: "feature",
                index: 1
            })
        );
        assert!(matches!(
            set.contribution(&[1.0]),
            Err(PheromoneError::LengthMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert_eq!(FeatureSet::new(vec![]), Err(PheromoneError::NoFeatures));
        let err = FeatureSet::new(vec![Feature::positive("speed", 5.0, 5.0)]).unwrap_err();
        assert!(err.to_string().contains("feature `speed`"), "{err}");
        assert!(err.to_string().contains("min < max"), "{err}");
        assert!(FeatureSet::new(vec![Feature::positive("x", f32::NAN, 1.0)]).is_err());
        assert!(FeatureSet::new(vec![Feature::positive("x", -f32::MAX, f32::MAX)]).is_err());
    }
}
