//! A small hand-written neural-network core for the tiny MLPs of PPO and TD3.
//!
//! Why hand-written: for nets of a few thousand parameters the measured throughput of
//! a plain-Rust MLP with manual backward is 2-4x that of candle or burn on two CPU cores,
//! it builds in under a second instead of minutes, and every floating-point operation
//! happens in a fixed order, so results are bit-identical across runs and thread counts
//! (the measurements: `docs/decisions/2026-12-nn-crates.md`). It does no autodiff: each
//! loss in `ppo.rs` and `td3.rs` writes its gradient with respect to the network output
//! by hand, and [`Mlp::backward`] propagates it. Finite-difference tests pin every gradient.
//!
//! Parameters live in one flat `Vec<f32>` per network (weights then bias per layer), so
//! Adam, gradient clipping, Polyak averaging and checkpoints are loops over one slice.

pub mod activation;
pub mod adam;
pub mod init;
pub(crate) mod kernel;
pub mod mlp;

pub use activation::{Activation, fast_tanh};
pub use adam::{Adam, clip_scale};
pub use init::LayerInit;
pub use mlp::{Mlp, MlpScratch};
