//! `pherl replay RUN.ndjson --html OUT.html`: the replay viewer with the recording
//! inlined, one self-contained page that opens from `file://`. A malformed or truncated
//! recording is refused, naming its first bad line.

use anyhow::{Result, bail};
use pherl_experiments::replay::{inline_html, validate};
use std::path::Path;

pub fn run(input: &Path, html: &Path) -> Result<()> {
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
