//! What a learner saves in a checkpoint and loads back: named f32 [`Tensors`] (network
//! layers in PyTorch's layout, optimiser moments, replay buffers) and named integer
//! [`Scalars`] (step counters, floats as bit patterns). Each learner names its own;
//! [`crate::checkpoint`] writes and reads them without knowing which learner they are.

use crate::error::LearnError;
use crate::nn::{Adam, Mlp};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

/// Named tensors of one file (name → shape, f32 data). A learner saving itself lends
/// its large arrays (a TD3 replay buffer: up to 5e6 rows, about 400 MB) instead of
/// copying them; tensors read from a file are owned.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Tensors<'a>(pub BTreeMap<String, (Vec<usize>, Cow<'a, [f32]>)>);

impl<'a> Tensors<'a> {
    /// Adds a tensor (owned, or borrowed from the learner for the time of a save).
    pub fn put(
        &mut self,
        name: impl Into<String>,
        shape: Vec<usize>,
        data: impl Into<Cow<'a, [f32]>>,
    ) {
        let data = data.into();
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
        Ok(data.into_owned())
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

/// Named integers of a learner that its tensors do not hold (step counters; floats as
/// their bit patterns, so they round-trip exactly), stored in the checkpoint's JSON
/// state.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Scalars(pub BTreeMap<String, u64>);

impl Scalars {
    /// Sets `name`.
    pub fn put(&mut self, name: impl Into<String>, value: u64) {
        self.0.insert(name.into(), value);
    }

    /// Sets `name` to the bits of `value`.
    pub fn put_f32(&mut self, name: impl Into<String>, value: f32) {
        self.put(name, u64::from(value.to_bits()));
    }

    /// The value of `name`, which must be there.
    pub fn get(&self, path: &Path, name: &str) -> Result<u64, LearnError> {
        self.0
            .get(name)
            .copied()
            .ok_or_else(|| LearnError::corrupt(path, format!("learner scalar `{name}` is missing")))
    }

    /// The f32 whose bits `name` holds.
    pub fn get_f32(&self, path: &Path, name: &str) -> Result<f32, LearnError> {
        let v = self.get(path, name)?;
        u32::try_from(v).map(f32::from_bits).map_err(|_| {
            LearnError::corrupt(path, format!("learner scalar `{name}` is not f32 bits"))
        })
    }

    /// The value of `name` as a `usize`.
    pub fn get_usize(&self, path: &Path, name: &str) -> Result<usize, LearnError> {
        usize::try_from(self.get(path, name)?).map_err(|_| {
            LearnError::corrupt(path, format!("learner scalar `{name}` is out of range"))
        })
    }
}

/// Stores an Adam optimiser under `name`: moments as tensors `adam.{name}.m|v`, its step
/// counter as the scalar `adam.{name}.t`.
pub fn save_adam<'a>(t: &mut Tensors<'a>, s: &mut Scalars, name: &str, adam: &'a Adam) {
    t.put(format!("adam.{name}.m"), vec![adam.m.len()], &adam.m[..]);
    t.put(format!("adam.{name}.v"), vec![adam.v.len()], &adam.v[..]);
    s.put(format!("adam.{name}.t"), adam.t);
}

/// Restores what [`save_adam`] stored.
pub fn load_adam(
    t: &mut Tensors<'_>,
    s: &Scalars,
    path: &Path,
    name: &str,
    adam: &mut Adam,
) -> Result<(), LearnError> {
    let n = adam.m.len();
    adam.m = t.take(path, &format!("adam.{name}.m"), n)?;
    adam.v = t.take(path, &format!("adam.{name}.v"), n)?;
    adam.t = s.get(path, &format!("adam.{name}.t"))?;
    Ok(())
}
