//! The MLP kernel's speed at each matrix product of a TD3 update (thesis shapes), best
//! of 30 repetitions: `cargo run --release -p pherl-bench --example kernel_shapes`.

fn main() {
    pherl_learn::bench_support::kernel_shapes(30);
}
