//! A multi-layer perceptron with batched forward and manual backward over caller-owned
//! scratch buffers: nothing allocates after [`MlpScratch::new`].
//!
//! Layout: for each layer, `n_in × n_out` weights stored input-major (`wt[i·n_out + o]`,
//! the transpose of PyTorch's `weight[o][i]`, so that the inner loops run over outputs
//! contiguously) followed by `n_out` biases. [`Mlp::export_layer`] and
//! [`Mlp::import_layer`] convert to and from PyTorch's layout for checkpoints.
//!
//! ```
//! use pherl_learn::nn::{Activation, Mlp, MlpScratch};
//!
//! // y = 2·x0 + 3·x1 + 1: one linear layer, its weights given in PyTorch's layout.
//! let net = Mlp::new(&[2, 1], Activation::Relu, Activation::Identity);
//! let mut params = vec![0.0; net.num_params()];
//! net.import_layer(&mut params, 0, &[2.0, 3.0], &[1.0]);
//! let mut scratch = MlpScratch::new(&net, 4);
//! scratch.input_mut(1).copy_from_slice(&[1.0, 2.0]);
//! assert_eq!(net.forward(&params, 1, &mut scratch), &[9.0]);
//!
//! // ∂y/∂params (weights input-major, then the bias) and ∂y/∂x for ∂loss/∂y = 1.
//! let (mut grads, mut d_x) = (vec![0.0; net.num_params()], vec![0.0; 2]);
//! net.backward(&params, 1, &mut scratch, &[1.0], Some(&mut grads), Some(&mut d_x));
//! assert_eq!((grads, d_x), (vec![1.0, 2.0, 1.0], vec![2.0, 3.0]));
//! ```

use super::activation::Activation;
use super::init::{LayerInit, init_layer};
use super::kernel::{Init, gemm, gemm_at, gemm_at_acc_wide, gemm_relu, transpose};
use crate::par::Par;
use rand::Rng;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layer {
    n_in: usize,
    n_out: usize,
    /// Offset of the weights in the flat parameter vector.
    w: usize,
    /// Offset of the biases.
    b: usize,
}

/// The architecture of an MLP (sizes and activations); parameters live outside it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mlp {
    layers: Vec<Layer>,
    hidden: Activation,
    output: Activation,
    num_params: usize,
}

/// Per-batch activations and gradients of one [`Mlp`], sized for up to `capacity` rows.
#[derive(Debug, Clone)]
pub struct MlpScratch {
    capacity: usize,
    /// `acts[0]` is the input, `acts[l + 1]` the output of layer `l` (post-activation).
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
    /// Transposed layer input (backward).
    x_t: Vec<f32>,
    /// Transposed weights (backward).
    w_t: Vec<f32>,
}

impl MlpScratch {
    /// Buffers for `mlp` and batches of at most `capacity` rows.
    pub fn new(mlp: &Mlp, capacity: usize) -> Self {
        let mut acts = vec![vec![0.0; capacity * mlp.input_dim()]];
        acts.extend(mlp.layers.iter().map(|l| vec![0.0; capacity * l.n_out]));
        let widest = mlp
            .layers
            .iter()
            .map(|l| l.n_in.max(l.n_out))
            .max()
            .unwrap_or(0);
        MlpScratch {
            capacity,
            acts,
            delta: vec![0.0; capacity * widest],
            delta_prev: vec![0.0; capacity * widest],
            x_t: vec![0.0; capacity * widest],
            w_t: vec![
                0.0;
                mlp.layers
                    .iter()
                    .map(|l| l.n_in * l.n_out)
                    .max()
                    .unwrap_or(0)
            ],
        }
    }

    /// Most rows a batch may have.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The input rows of a batch of `batch` rows, to be filled before `forward`.
    pub fn input_mut(&mut self, batch: usize) -> &mut [f32] {
        let d = self.acts[0].len() / self.capacity.max(1);
        &mut self.acts[0][..batch * d]
    }

    /// The input rows of the last batch.
    pub fn input(&self, batch: usize) -> &[f32] {
        let d = self.acts[0].len() / self.capacity.max(1);
        &self.acts[0][..batch * d]
    }

    /// The output rows of the last `forward` of `batch` rows.
    pub fn output(&self, batch: usize) -> &[f32] {
        let last = self
            .acts
            .last()
            .expect("an MLP has at least its input buffer");
        let d = last.len() / self.capacity.max(1);
        &last[..batch * d]
    }
}

impl Mlp {
    /// An MLP with layer widths `sizes` (input first, output last; at least two),
    /// `hidden` after every layer but the last and `output` after the last.
    pub fn new(sizes: &[usize], hidden: Activation, output: Activation) -> Self {
        assert!(sizes.len() >= 2, "an MLP needs an input and an output size");
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for win in sizes.windows(2) {
            let (n_in, n_out) = (win[0], win[1]);
            layers.push(Layer {
                n_in,
                n_out,
                w: off,
                b: off + n_in * n_out,
            });
            off += n_in * n_out + n_out;
        }
        Mlp {
            layers,
            hidden,
            output,
            num_params: off,
        }
    }

    /// Number of parameters (weights and biases).
    pub fn num_params(&self) -> usize {
        self.num_params
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.layers[0].n_in
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].n_out
    }

    /// Number of linear layers.
    pub fn num_layers(&self) -> usize {
        self.layers.len()
    }

    /// `(n_in, n_out)` of layer `l`.
    pub fn layer_shape(&self, l: usize) -> (usize, usize) {
        (self.layers[l].n_in, self.layers[l].n_out)
    }

    /// Fresh parameters: hidden layers with `hidden_init`, the last with `output_init`.
    pub fn init<R: Rng>(
        &self,
        hidden_init: LayerInit,
        output_init: LayerInit,
        rng: &mut R,
    ) -> Vec<f32> {
        let mut params = vec![0.0; self.num_params];
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let init = if l == last { output_init } else { hidden_init };
            let mut w = vec![0.0; layer.n_in * layer.n_out];
            let mut b = vec![0.0; layer.n_out];
            init_layer(init, layer.n_in, layer.n_out, &mut w, &mut b, rng);
            self.import_layer(&mut params, l, &w, &b);
        }
        params
    }

    /// Layer `l` in PyTorch's layout: (`weight` as `n_out × n_in` row-major, `bias`).
    pub fn export_layer(&self, params: &[f32], l: usize) -> (Vec<f32>, Vec<f32>) {
        let Layer { n_in, n_out, w, b } = self.layers[l];
        let mut weight = vec![0.0; n_in * n_out];
        for i in 0..n_in {
            for o in 0..n_out {
                weight[o * n_in + i] = params[w + i * n_out + o];
            }
        }
        (weight, params[b..b + n_out].to_vec())
    }

    /// Writes layer `l` from PyTorch's layout (`weight` `n_out × n_in`, `bias` `n_out`).
    pub fn import_layer(&self, params: &mut [f32], l: usize, weight: &[f32], bias: &[f32]) {
        let Layer { n_in, n_out, w, b } = self.layers[l];
        assert_eq!(weight.len(), n_in * n_out);
        assert_eq!(bias.len(), n_out);
        for i in 0..n_in {
            for o in 0..n_out {
                params[w + i * n_out + o] = weight[o * n_in + i];
            }
        }
        params[b..b + n_out].copy_from_slice(bias);
    }

    /// Forward pass of the `batch` rows already in `scratch.input_mut(batch)`; returns
    /// the output rows (`batch × output_dim`).
    pub fn forward<'s>(
        &self,
        params: &[f32],
        batch: usize,
        scratch: &'s mut MlpScratch,
    ) -> &'s [f32] {
        assert!(
            batch <= scratch.capacity,
            "batch {batch} exceeds scratch capacity"
        );
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (before, after) = scratch.acts.split_at_mut(l + 1);
            let x = &before[l][..batch * layer.n_in];
            let y = &mut after[0][..batch * layer.n_out];
            let wt = &params[layer.w..layer.b];
            let bias = &params[layer.b..layer.b + layer.n_out];
            let act = if l == last { self.output } else { self.hidden };
            gemm_act(
                act,
                x,
                wt,
                y,
                batch,
                layer.n_in,
                layer.n_out,
                Init::Bias(bias),
            );
        }
        scratch.output(batch)
    }

    /// [`Mlp::forward`] with the batch split in two row blocks run on `par`'s two
    /// threads: every row is computed by the same operations, so the output is
    /// bit-identical to [`Mlp::forward`]'s.
    pub(crate) fn forward_par<'s>(
        &self,
        par: &Par,
        params: &[f32],
        batch: usize,
        scratch: &'s mut MlpScratch,
    ) -> &'s [f32] {
        if par.threads() < 2 || batch < 64 {
            return self.forward(params, batch, scratch);
        }
        assert!(
            batch <= scratch.capacity,
            "batch {batch} exceeds scratch capacity"
        );
        let h = batch / 2 / 8 * 8;
        let widths = std::iter::once(self.input_dim()).chain(self.layers.iter().map(|l| l.n_out));
        let (mut lo, mut hi): (Vec<&mut [f32]>, Vec<&mut [f32]>) = scratch
            .acts
            .iter_mut()
            .zip(widths)
            .map(|(buf, w)| buf[..batch * w].split_at_mut(h * w))
            .unzip();
        par.join(
            || self.forward_rows(params, h, &mut lo),
            || self.forward_rows(params, batch - h, &mut hi),
        );
        scratch.output(batch)
    }

    /// The layers of a forward pass over `rows` rows whose activations are `acts`.
    fn forward_rows(&self, params: &[f32], rows: usize, acts: &mut [&mut [f32]]) {
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (before, after) = acts.split_at_mut(l + 1);
            let y = &mut after[0][..rows * layer.n_out];
            let bias = &params[layer.b..layer.b + layer.n_out];
            let wt = &params[layer.w..layer.b];
            let act = if l == last { self.output } else { self.hidden };
            gemm_act(
                act,
                &before[l][..rows * layer.n_in],
                wt,
                y,
                rows,
                layer.n_in,
                layer.n_out,
                Init::Bias(bias),
            );
        }
    }

    /// Backward pass of the last `forward` (same `params`, `batch`, `scratch`):
    /// `d_out` is ∂loss/∂output (`batch × output_dim`). Adds ∂loss/∂params into `grads`
    /// (when given) and writes ∂loss/∂input into `d_input` (when given).
    pub fn backward(
        &self,
        params: &[f32],
        batch: usize,
        scratch: &mut MlpScratch,
        d_out: &[f32],
        grads: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
    ) {
        self.backward_with(None, params, batch, scratch, d_out, grads, d_input);
    }

    /// [`Mlp::backward`] with each layer's weight gradient and input gradient (which
    /// are independent) on `par`'s two threads; bit-identical to [`Mlp::backward`].
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward_par(
        &self,
        par: &Par,
        params: &[f32],
        batch: usize,
        scratch: &mut MlpScratch,
        d_out: &[f32],
        grads: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
    ) {
        let par = (par.threads() > 1).then_some(par);
        self.backward_with(par, params, batch, scratch, d_out, grads, d_input);
    }

    #[allow(clippy::too_many_arguments)]
    fn backward_with(
        &self,
        par: Option<&Par>,
        params: &[f32],
        batch: usize,
        scratch: &mut MlpScratch,
        d_out: &[f32],
        mut grads: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
    ) {
        let last = self.layers.len() - 1;
        let mut delta = std::mem::take(&mut scratch.delta);
        let mut delta_prev = std::mem::take(&mut scratch.delta_prev);
        let n_out_last = self.layers[last].n_out;
        delta[..batch * n_out_last].copy_from_slice(&d_out[..batch * n_out_last]);
        self.output.backprop(
            &scratch.acts[last + 1][..batch * n_out_last],
            &mut delta[..batch * n_out_last],
        );
        let mut d_input = d_input;
        for l in (0..=last).rev() {
            let layer = self.layers[l];
            let (n_in, n_out) = (layer.n_in, layer.n_out);
            let MlpScratch { acts, x_t, w_t, .. } = &mut *scratch;
            let x = &acts[l][..batch * n_in];
            let d = &delta[..batch * n_out];
            let mut grad_part = |g: &mut [f32]| {
                let (gw, gb) = g[layer.w..layer.b + n_out].split_at_mut(n_in * n_out);
                // gw += xᵀ·d, gb += Σ_rows d (the same bits either way; see kernel.rs).
                if n_out < 16 {
                    gemm_at(x, d, gw, n_in, batch, n_out, Init::Accumulate);
                } else if !gemm_at_acc_wide(x, d, gw, n_in, batch, n_out) {
                    transpose(x, x_t, batch, n_in);
                    gemm(x_t, d, gw, n_in, batch, n_out, Init::Accumulate);
                }
                for dr in d.chunks_exact(n_out) {
                    gb.iter_mut().zip(dr).for_each(|(g, &v)| *g += v);
                }
            };
            if l == 0 && d_input.is_none() {
                if let Some(g) = grads.as_deref_mut() {
                    grad_part(g);
                }
                break;
            }
            let wt = &params[layer.w..layer.b];
            let dx: &mut [f32] = if l == 0 {
                d_input.as_deref_mut().expect("checked above")
            } else {
                &mut delta_prev[..batch * n_in]
            };
            let hidden = self.hidden;
            let mut input_part = || {
                // dx = d·W (W = wtᵀ, PyTorch's n_out × n_in).
                transpose(wt, w_t, n_in, n_out);
                gemm(
                    d,
                    w_t,
                    &mut dx[..batch * n_in],
                    batch,
                    n_out,
                    n_in,
                    Init::Zero,
                );
                if l > 0 {
                    hidden.backprop(&acts[l][..batch * n_in], dx);
                }
            };
            match (par, grads.as_deref_mut()) {
                (Some(par), Some(g)) => {
                    par.join(|| grad_part(g), input_part);
                }
                (None, Some(g)) => {
                    grad_part(g);
                    input_part();
                }
                (_, None) => input_part(),
            }
            if l > 0 {
                std::mem::swap(&mut delta, &mut delta_prev);
            }
        }
        scratch.delta = delta;
        scratch.delta_prev = delta_prev;
    }
}

/// One layer's `y = act(x·wt + init)`: ReLU fused into the product's stores
/// ([`gemm_relu`], the same bits), any other activation applied after it.
#[allow(clippy::too_many_arguments)]
fn gemm_act(
    act: Activation,
    x: &[f32],
    wt: &[f32],
    y: &mut [f32],
    rows: usize,
    n_in: usize,
    n_out: usize,
    init: Init<'_>,
) {
    if act == Activation::Relu {
        gemm_relu(x, wt, y, rows, n_in, n_out, init);
    } else {
        gemm(x, wt, y, rows, n_in, n_out, init);
        act.apply(y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn loss(mlp: &Mlp, p: &[f32], x: &[f32], batch: usize, s: &mut MlpScratch) -> f64 {
        s.input_mut(batch).copy_from_slice(x);
        let y = mlp.forward(p, batch, s);
        // loss = Σ y_k² · (k + 1) / 2, so ∂loss/∂y_k = y_k · (k + 1).
        y.iter()
            .enumerate()
            .map(|(k, &v)| 0.5 * (v as f64).powi(2) * ((k % 3) + 1) as f64)
            .sum()
    }

    #[test]
    fn backward_matches_finite_differences() {
        for (hidden, output) in [
            (Activation::Tanh, Activation::Identity),
            (Activation::Relu, Activation::Tanh),
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mlp = Mlp::new(&[4, 5, 6, 3], hidden, output);
            let mut p = mlp.init(
                LayerInit::XavierUniform(1.0),
                LayerInit::TorchDefault,
                &mut rng,
            );
            let batch = 3;
            let x: Vec<f32> = (0..batch * 4).map(|i| ((i as f32) * 0.37).sin()).collect();
            let mut s = MlpScratch::new(&mlp, 8);
            loss(&mlp, &p, &x, batch, &mut s);
            let y = s.output(batch).to_vec();
            let d_out: Vec<f32> = y
                .iter()
                .enumerate()
                .map(|(k, &v)| v * ((k % 3) + 1) as f32)
                .collect();
            let mut g = vec![0.0; mlp.num_params()];
            let mut dx = vec![0.0; batch * 4];
            mlp.backward(&p, batch, &mut s, &d_out, Some(&mut g), Some(&mut dx));
            let eps = 1e-3f32;
            for k in 0..mlp.num_params() {
                let orig = p[k];
                p[k] = orig + eps;
                let lp = loss(&mlp, &p, &x, batch, &mut s);
                p[k] = orig - eps;
                let lm = loss(&mlp, &p, &x, batch, &mut s);
                p[k] = orig;
                let fd = ((lp - lm) / (2.0 * eps as f64)) as f32;
                assert!(
                    (fd - g[k]).abs() < 2e-3 + 1e-2 * fd.abs(),
                    "param {k}: fd {fd} vs {}",
                    g[k]
                );
            }
            let mut x2 = x.clone();
            for k in 0..x.len() {
                x2[k] = x[k] + eps;
                let lp = loss(&mlp, &p, &x2, batch, &mut s);
                x2[k] = x[k] - eps;
                let lm = loss(&mlp, &p, &x2, batch, &mut s);
                x2[k] = x[k];
                let fd = ((lp - lm) / (2.0 * eps as f64)) as f32;
                assert!(
                    (fd - dx[k]).abs() < 2e-3 + 1e-2 * fd.abs(),
                    "input {k}: fd {fd} vs {}",
                    dx[k]
                );
            }
        }
    }

    #[test]
    fn two_thread_passes_are_bit_identical_to_the_serial_ones() {
        let par = Par::new(2);
        assert_eq!(par.threads(), 2);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mlp = Mlp::new(&[7, 64, 33, 3], Activation::Tanh, Activation::Tanh);
        let p = mlp.init(LayerInit::TorchDefault, LayerInit::TorchDefault, &mut rng);
        let batch = 203;
        let x: Vec<f32> = (0..batch * 7).map(|i| ((i as f32) * 0.37).sin()).collect();
        let d_out: Vec<f32> = (0..batch * 3).map(|i| ((i as f32) * 0.11).cos()).collect();
        let run = |parallel: bool| {
            let mut s = MlpScratch::new(&mlp, 256);
            s.input_mut(batch).copy_from_slice(&x);
            let y = if parallel {
                mlp.forward_par(&par, &p, batch, &mut s).to_vec()
            } else {
                mlp.forward(&p, batch, &mut s).to_vec()
            };
            let mut g = vec![0.5; mlp.num_params()];
            let mut dx = vec![0.0; batch * 7];
            if parallel {
                mlp.backward_par(&par, &p, batch, &mut s, &d_out, Some(&mut g), Some(&mut dx));
            } else {
                mlp.backward(&p, batch, &mut s, &d_out, Some(&mut g), Some(&mut dx));
            }
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (bits(&y), bits(&g), bits(&dx))
        };
        assert_eq!(run(false), run(true));
    }

    #[test]
    fn export_import_round_trip_in_torch_layout() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mlp = Mlp::new(&[2, 3, 1], Activation::Tanh, Activation::Identity);
        let p = mlp.init(
            LayerInit::Orthogonal(1.0),
            LayerInit::Orthogonal(1.0),
            &mut rng,
        );
        let mut q = vec![0.0; p.len()];
        for l in 0..mlp.num_layers() {
            let (w, b) = mlp.export_layer(&p, l);
            mlp.import_layer(&mut q, l, &w, &b);
        }
        assert_eq!(p, q);
        // Torch layout: y = W x + b with W[o][i]; check one output by hand.
        let (w0, b0) = mlp.export_layer(&p, 0);
        let mut s = MlpScratch::new(&mlp, 1);
        s.input_mut(1).copy_from_slice(&[0.5, -1.0]);
        mlp.forward(&p, 1, &mut s);
        let h1 = crate::nn::fast_tanh(w0[2] * 0.5 - w0[3] + b0[1]);
        assert!((s.acts[1][1] - h1).abs() < 1e-6);
    }
}
