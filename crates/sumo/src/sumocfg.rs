//! SUMO's configuration file (`.sumocfg`) as an input: which network, route and
//! additional files a run reads, and its time frame, as `sumo -c FILE` would.
//!
//! Read: `<configuration>` with options as `<NAME value="…"/>`, in sections (`<input>`,
//! `<time>`, …) or at the top level, as SUMO accepts them:
//! - `net-file`, `route-files`, `additional-files` (lists separated by commas or
//!   spaces; relative paths from the sumocfg's folder);
//! - `begin`, `end`, `step-length` (seconds), `seed`;
//! - options that change no driving (outputs, logs, reports, the GUI, TraCI's port) are
//!   skipped; `time-to-teleport` (s; `-1` or `0`: never) is read;
//!   every other option is warned of: SUMO's driving may differ with it.
//!
//! Errors name the file, the line and the element.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::xml::{El, parse};

/// A `.sumocfg`'s inputs and time frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SumoConfig {
    /// The network (`net-file`).
    pub net: PathBuf,
    /// Route files in order (`route-files`).
    pub routes: Vec<PathBuf>,
    /// Additional files in order (`additional-files`).
    pub additional: Vec<PathBuf>,
    /// `begin` (s).
    pub begin: Option<f64>,
    /// `end` (s).
    pub end: Option<f64>,
    /// `step-length` (s).
    pub step_length: Option<f64>,
    /// `seed`.
    pub seed: Option<u64>,
    /// `time-to-teleport` as given (s; a value <= 0 turns teleports off); none: not
    /// given (SUMO's default is 300 s).
    pub time_to_teleport: Option<f64>,
    /// Options pherl does not follow that may change SUMO's driving, in words.
    pub warnings: Vec<String>,
}

/// Options and sections that change nothing of how SUMO drives.
fn harmless(name: &str) -> bool {
    name.ends_with("-output")
        || name.contains("-output.")
        || name.starts_with("duration-log")
        || name.starts_with("gui")
        || matches!(
            name,
            "remote-port"
                | "num-clients"
                | "no-step-log"
                | "step-log.period"
                | "verbose"
                | "no-warnings"
                | "log"
                | "message-log"
                | "error-log"
                | "print-options"
                | "xml-validation"
                | "xml-validation.net"
                | "xml-validation.routes"
                | "output-prefix"
                | "precision"
                | "human-readable-time"
                | "start"
                | "quit-on-end"
                | "delay"
                | "window-size"
                | "window-pos"
                | "game"
                | "tripinfo-output.write-unfinished"
        )
}

fn seconds(el: &El, v: &str) -> Result<f64> {
    // SUMO also reads `h:m:s`.
    let parts: Vec<&str> = v.trim().split(':').collect();
    let parsed = match parts.as_slice() {
        [s] => s.parse::<f64>().ok(),
        [h, m, s] => match (h.parse::<f64>(), m.parse::<f64>(), s.parse::<f64>()) {
            (Ok(h), Ok(m), Ok(s)) => Some(h * 3600.0 + m * 60.0 + s),
            _ => None,
        },
        _ => None,
    };
    parsed
        .filter(|x| x.is_finite())
        .ok_or_else(|| el.invalid(format!("value=\"{v}\" is not a time in seconds")))
}

/// Reads the configuration `text` of file `name`; relative paths resolve from `dir`
/// (the file's folder).
pub fn read_sumocfg(name: &str, text: &str, dir: &Path) -> Result<SumoConfig> {
    let f = parse(name, text)?;
    let root = El::new(&f, f.doc.root_element());
    if root.tag() != "configuration" {
        return Err(root.invalid("expected a SUMO configuration (<configuration> root element)"));
    }
    let mut cfg = SumoConfig::default();
    let mut net = None;
    let files = |v: &str| -> Vec<PathBuf> {
        v.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| dir.join(s))
            .collect()
    };
    let mut options = Vec::new();
    for el in root.children() {
        if el.opt("value").is_some() {
            options.push(el);
        } else {
            options.extend(el.children());
        }
    }
    for el in options {
        let name = el.tag();
        let Some(v) = el.opt("value") else {
            return Err(el.invalid(format!("option <{name}> without a `value` attribute")));
        };
        match name {
            "net-file" => net = Some(dir.join(v.trim())),
            "route-files" => cfg.routes.extend(files(v)),
            "additional-files" => cfg.additional.extend(files(v)),
            "begin" => cfg.begin = Some(seconds(&el, v)?),
            "end" => cfg.end = Some(seconds(&el, v)?),
            "step-length" => {
                let s = seconds(&el, v)?;
                if s <= 0.0 {
                    return Err(el.invalid(format!("step-length=\"{v}\" must be > 0")));
                }
                cfg.step_length = Some(s);
            }
            "seed" => {
                cfg.seed = Some(v.trim().parse::<u64>().map_err(|_| {
                    el.invalid(format!("seed=\"{v}\" is not a non-negative integer"))
                })?)
            }
            "time-to-teleport" => {
                cfg.time_to_teleport = Some(v.trim().parse::<f64>().ok().filter(|t| t.is_finite()).ok_or_else(|| {
                    el.invalid(format!("time-to-teleport=\"{v}\" is not a number of seconds"))
                })?)
            }
            n if harmless(n) => {}
            n => cfg.warnings.push(format!(
                "{}:{}: option {n}=\"{v}\" is not read by pherl (SUMO's driving may differ with it)",
                f.name,
                el.line()
            )),
        }
    }
    let Some(net) = net else {
        return Err(root.invalid("no <net-file value=\"…\"/>: pherl needs the network"));
    };
    cfg.net = net;
    Ok(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_sections_top_level_options_and_lists() {
        let text = r#"<?xml version="1.0"?>
<configuration>
    <input>
        <net-file value="n.net.xml"/>
        <route-files value="a.rou.xml, b.rou.xml c.rou.xml"/>
        <additional-files value="t.add.xml" />
    </input>
    <time>
        <begin value="57600"/>
        <end value="17:00:00"/>
        <step-length value="0.5"/>
    </time>
    <time-to-teleport value="-1"/>
    <remote-port value="8813"/>
    <output><summary-output value="s.xml"/></output>
    <lateral-resolution value="0.8"/>
</configuration>
"#;
        let c = read_sumocfg("x.sumocfg", text, Path::new("/d")).unwrap();
        assert_eq!(c.net, Path::new("/d/n.net.xml"));
        assert_eq!(
            c.routes,
            ["/d/a.rou.xml", "/d/b.rou.xml", "/d/c.rou.xml"].map(PathBuf::from)
        );
        assert_eq!(c.additional, [PathBuf::from("/d/t.add.xml")]);
        assert_eq!(
            (c.begin, c.end, c.step_length),
            (Some(57600.0), Some(61200.0), Some(0.5))
        );
        assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
        assert!(
            c.warnings[0].contains("x.sumocfg:16") && c.warnings[0].contains("lateral-resolution")
        );
    }

    #[test]
    fn errors_name_file_line_and_element() {
        let e = read_sumocfg(
            "x.sumocfg",
            "<configuration>\n<input/>\n</configuration>",
            Path::new("."),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("x.sumocfg:1:") && e.contains("net-file"),
            "{e}"
        );
        let e = read_sumocfg(
            "x.sumocfg",
            "<configuration>\n<input><net-file value=\"n\"/></input>\n<time>\n<end value=\"soon\"/></time></configuration>",
            Path::new("."),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("x.sumocfg:4:") && e.contains("end") && e.contains("soon"),
            "{e}"
        );
        assert!(read_sumocfg("x", "<net/>", Path::new(".")).is_err());
    }
}
