//! `pherl replay RUN.ndjson --html OUT.html`: the replay viewer with the recording
//! inlined, one self-contained page that opens from `file://`. A malformed or truncated
//! recording is refused, naming its first bad line.

use crate::paths::Files;
use anyhow::{Result, bail};
use pherl_experiments::replay::{inline_html, validate};
use std::path::PathBuf;

/// The arguments of `pherl replay`.
#[derive(clap::Args)]
pub struct Args {
    /// A recording written by `pherl record`.
    pub input: PathBuf,
    /// The page to write.
    #[arg(long)]
    pub html: PathBuf,
}

impl Args {
    /// `(what it is, path)` of the files it reads and of those it writes.
    pub fn files(&self) -> (Files<'_>, Files<'_>) {
        (
            vec![("the recording", self.input.as_path())],
            vec![("--html", self.html.as_path())],
        )
    }
}

pub fn run(args: &Args) -> Result<()> {
    let (input, html) = (&args.input, &args.html);
    let text = crate::config_file::read_data_text(input, "recording")?;
    let info = match validate(&text) {
        Ok(info) => info,
        Err(e) => bail!("{}: {e}", input.display()),
    };
    let page = inline_html(&text);
    pherl_experiments::output::atomic_write(html, page.as_bytes())?;
    println!(
        "wrote {} ({} frames of {} under {}, {:.2} MB): open it in a browser",
        html.display(),
        info.frames,
        info.scenario,
        info.policy,
        page.len() as f64 / 1e6
    );
    Ok(())
}
