//! Runs `reproduce` on a config file: `cargo run --release -p pherl-experiments
//! --example reproduce -- CONFIG.yaml [OUT_DIR]` (what `pherl reproduce` calls).
//!
//! Progress is a callback (`pherl_util::Progress`); this one prints each job as it
//! starts (`pherl` draws bars instead).

struct JobLines;

impl pherl_util::Progress for JobLines {
    fn start(&self, what: &str, unit: &str, total: u64, done: u64) {
        eprintln!("{what}: {total} {unit} ({done} done)");
    }
    fn message(&self, line: &str) {
        eprintln!("{line}");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: reproduce CONFIG.yaml [OUT_DIR]");
        std::process::exit(2);
    };
    let run = || -> pherl_experiments::Result<()> {
        let cfg = pherl_experiments::ReproduceConfig::from_file(std::path::Path::new(path))?;
        let out = args
            .get(2)
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| cfg.output.clone());
        let s = pherl_experiments::reproduce(&cfg, &out, &JobLines)?;
        println!(
            "{} runs ({} computed) in {:.1} s; report: {}",
            s.runs_total,
            s.runs_computed,
            s.wall_s,
            s.report.display()
        );
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
