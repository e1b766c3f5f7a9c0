//! `pherl`: the command line of Pheromone-Enhanced Reinforcement Learning, as a library
//! entry point ([`run`]) that the `pherl` binary (`main.rs`) and the Python package's
//! `python -m pherl` / `pherl` console script both call.
//!
//! Owns argument parsing and reporting only; every subcommand calls into a library crate
//! (`pherl-pheromone`, `pherl-traffic`, `pherl-env`, `pherl-learn`, `pherl-experiments`)
//! and turns its typed errors into one clear message.

mod cmd;
mod config_file;
mod out_lock;
mod paths;
mod progress;
mod run_config;

use clap::{Parser, Subcommand};

/// Pheromone-Enhanced Reinforcement Learning: a native traffic simulator, the pheromone
/// field, PPO and TD3, and the thesis's scenarios, from one YAML file.
#[derive(Parser)]
#[command(name = "pherl", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the pheromone field on its own from a YAML description (thesis §4.2) and print
    /// the field and its distribution metrics as it evolves.
    Demo(cmd::demo::Args),
    /// Train the shared policy of a scenario (PPO on the highway, TD3 at junctions by
    /// default); resumes from the checkpoint in --out if there is one.
    Train(cmd::train::Args),
    /// Evaluate one method on one scenario under the protocol (seeds × trials, §6.4).
    Eval(cmd::eval::Args),
    /// Record one evaluation episode step by step for the replay viewer (NDJSON,
    /// `pherl-replay/1`): vehicles, actions, the field, blockages, per-step metrics.
    Record(cmd::record::Args),
    /// Turn a recording into one self-contained HTML page (the viewer with the data
    /// inlined) that opens from file://; rejects a malformed file naming the line.
    Replay(cmd::replay::Args),
    /// Reproduce the thesis's evaluation (chapter 6): train, evaluate the four methods on
    /// every scenario, write report.md, raw results and plots.
    Reproduce(cmd::reproduce::Args),
    /// A sweep: many reproduce runs from a base config and axes of overrides (grid or
    /// random), each cell in its own folder, then one table with CIs and plots.
    /// Resumable; with --ray the cells run as Ray tasks (needs `pip install 'pherl[ray]'`).
    Sweep(cmd::sweep::Args),
    /// The bridge to SUMO: export a scenario, import a SUMO network, compare with SUMO.
    Sumo {
        #[command(subcommand)]
        what: cmd::sumo::SumoWhat,
    },
    /// Plain simulation (built-in driver) of a network description (`pherl sumo import`),
    /// a SUMO .net.xml or a SUMO .sumocfg, with SUMO's tripinfo and FCD outputs.
    Sim(cmd::sim::Args),
    /// Measure throughput of the hot paths.
    Bench {
        #[command(subcommand)]
        what: cmd::bench::BenchWhat,
    },
}

impl Command {
    /// `(what it is, path)` of the files the command reads and of those it writes, for
    /// the commands whose output could be one of their inputs.
    fn files(&self) -> (paths::Files<'_>, paths::Files<'_>) {
        match self {
            Command::Eval(a) => a.files(),
            Command::Record(a) => a.files(),
            Command::Replay(a) => a.files(),
            Command::Sim(a) => a.files(),
            Command::Sumo { what } => what.files(),
            Command::Demo(_)
            | Command::Train(_)
            | Command::Reproduce(_)
            | Command::Sweep(_)
            | Command::Bench { .. } => (vec![], vec![]),
        }
    }
}

/// Runs the command line `args` (the program name first, as `std::env::args_os` gives
/// it) and returns its exit status: what `pherl ARGS...` does. `--help`, `--version` and
/// usage errors print as clap prints them and return clap's status (0 or 2) instead of
/// exiting, so that a host process (Python) decides what to do with it. The status is
/// 0 on success, 1 on an error (printed to stderr as `error: ...`), 2 on a usage error
/// and 141 on a broken pipe (`pherl ... | head`).
pub fn run<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    quiet_on_broken_pipe();
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(2);
        }
    };
    // Refuses a command whose output file is one of its input files or another of its
    // outputs (`paths::refuse_overwriting`).
    let (inputs, outputs) = cli.command.files();
    if let Err(e) = paths::refuse_overwriting(&inputs, &outputs) {
        eprintln!("error: {}", error_text(&e));
        return 1;
    }
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(&a),
        Command::Train(a) => cmd::train::run(&a),
        Command::Eval(a) => cmd::eval::run(&a),
        Command::Record(a) => cmd::record::run(&a),
        Command::Replay(a) => cmd::replay::run(&a),
        Command::Reproduce(a) => cmd::reproduce::run(&a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Sumo { what } => cmd::sumo::run(what),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Bench { what } => cmd::bench::run(what),
    };
    match result {
        Ok(()) => 0,
        Err(e) if is_broken_pipe(&e) => BROKEN_PIPE_EXIT,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            1
        }
    }
}

/// The error and its causes on one line, `a: b: c`, skipping a cause whose text the
/// message already holds (library errors often embed their source's text). The YAML
/// parser's hints meant for programmers are reworded for users.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = chain_text(e);
    for (from, to) in [
        (
            ", set DuplicateKeyPolicy in Options if acceptable",
            " (each key may appear once)",
        ),
        (
            "invalid boolean (strict mode expects true/false)",
            "invalid boolean: write true or false (YAML 1.1's yes/no/on/off/y/n are not booleans here)",
        ),
        (
            "invalid boolean\n",
            "invalid boolean: write true or false, unquoted\n",
        ),
        (
            "invalid u32\n",
            "invalid u32: expected a whole number from 0 to 4294967295\n",
        ),
        (
            "invalid u64\n",
            "invalid u64: expected a whole number from 0 to 18446744073709551615\n",
        ),
        (
            "invalid usize\n",
            "invalid usize: expected a whole number from 0\n",
        ),
        (
            "multiple YAML documents detected; use from_str_multiple or from_str_multiple_with_options",
            "several YAML documents (a `---` line starts another); a config is one document",
        ),
        (
            "cannot deserialize null into string; use Option<String>",
            "a value is missing (null where text is expected)",
        ),
        (
            "budget breached: ",
            "over one of the YAML reader's limits (a guard against alias bombs): ",
        ),
    ] {
        text = text.replace(from, to);
    }
    shorten_long_numbers(&text)
}

/// Rewrites every number of 22 or more digits (how `{}` prints an f64 of 1e21 or more, up
/// to 309 digits for 1e308, or a tiny one as `0.000…0002`) in scientific notation, `1e300`,
/// `2e-16`: a message stays readable whatever the user typed. A number is a run of digits
/// with at most one `.` between digits; `1..=100000` is two numbers.
fn shorten_long_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        out.push_str(&rest[..start]);
        let num = &rest[start..];
        let int = num.find(|c: char| !c.is_ascii_digit()).unwrap_or(num.len());
        let frac = match num[int..].strip_prefix('.') {
            Some(f) if f.starts_with(|c: char| c.is_ascii_digit()) => {
                1 + f.find(|c: char| !c.is_ascii_digit()).unwrap_or(f.len())
            }
            _ => 0,
        };
        let token = &num[..int + frac];
        let digits = token.len() - usize::from(frac > 0);
        match token.parse::<f64>() {
            Ok(x) if digits >= 22 => out.push_str(&format!("{x:e}")),
            _ => out.push_str(token),
        }
        rest = &num[token.len()..];
    }
    out.push_str(rest);
    out
}

fn chain_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

/// The exit status after the reader of stdout went away (`pherl ... | head -1`): what a
/// shell reports for a process ended by SIGPIPE (128 + 13), with nothing printed.
const BROKEN_PIPE_EXIT: u8 = 141;

/// Whether a BrokenPipe I/O error is anywhere in `e`'s chain.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Makes `println!`'s panic on a closed stdout ("failed printing to stdout: Broken pipe")
/// a quiet exit, from any thread and any subcommand; every other panic is reported as
/// before.
fn quiet_on_broken_pipe() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(quiet_on_broken_pipe_hook);
}

fn quiet_on_broken_pipe_hook() {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let text = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.starts_with("failed printing to std") && text.contains("Broken pipe") {
            std::process::exit(i32::from(BROKEN_PIPE_EXIT));
        }
        default_hook(info);
    }));
}

#[cfg(test)]
mod tests {
    use super::{error_text, shorten_long_numbers};

    #[test]
    fn parser_messages_meant_for_programmers_are_reworded() {
        let say = |m: &str| error_text(&anyhow::anyhow!("{m}"));
        assert_eq!(
            say("line 1 column 39: invalid u32\n --> <input>:1:39"),
            "line 1 column 39: invalid u32: expected a whole number from 0 to 4294967295\n --> <input>:1:39"
        );
        assert!(say("x: invalid boolean\n").contains("write true or false, unquoted"));
        let strict = say("x: invalid boolean (strict mode expects true/false)\n");
        assert!(
            strict.contains("YAML 1.1") && !strict.contains("unquoted"),
            "{strict}"
        );
        let docs = say(
            "multiple YAML documents detected; use from_str_multiple or from_str_multiple_with_options",
        );
        assert!(
            docs.contains("a config is one document") && !docs.contains("from_str"),
            "{docs}"
        );
        assert!(!say("cannot deserialize null into string; use Option<String>").contains("Option"));
    }

    #[test]
    fn long_numbers_are_shortened_and_short_ones_kept() {
        let huge = format!("got {}", 1e300_f64);
        assert_eq!(huge.len(), 4 + 301);
        assert_eq!(shorten_long_numbers(&huge), "got 1e300");
        let kept = "steps must be in 1..=100000, got 4000000000 (pid 12345)";
        assert_eq!(shorten_long_numbers(kept), kept);
        assert_eq!(
            shorten_long_numbers("x 1000000000000000000000000 y"),
            "x 1e24 y"
        );
        // A tiny bound: the whole number, not its digits after the point alone.
        let tiny = format!("must be in [0, {}), got 10", 2e-16_f64 * 0.99999);
        assert_eq!(
            shorten_long_numbers(&tiny),
            "must be in [0, 1.99998e-16), got 10"
        );
        assert_eq!(
            shorten_long_numbers("in [0, 0.2), 1..=5"),
            "in [0, 0.2), 1..=5"
        );
    }
}
