//! Import of a SUMO network (`.net.xml`) and demand (`.rou.xml`) into pherl's network
//! description ([`NetworkFile`]).
//!
//! The subset read (everything else is refused with the element and its line, never
//! dropped silently):
//! - `<edge>` without `function` (or `function="normal"`): `id from to priority` and its
//!   `<lane index speed length>` children (lanes from the children; the edge's length is
//!   its lanes' length, which netconvert already cut at the junctions; one speed per
//!   edge). `function="internal"` edges give the connections' lengths. Lanes closed to
//!   passenger cars (sidewalks, bus or bike lanes), `crossing` and `walkingarea` edges
//!   are refused.
//! - `<junction>` of type `priority` or `right_before_left` (junctions, one rule for the
//!   whole network, as pherl has), `dead_end` (a plain node); `internal` junctions are
//!   skipped. `traffic_light*`, `zipper`, `allway_stop`, `priority_stop` and every other
//!   type are refused, as is `<tlLogic>`.
//! - `<connection>` between normal edges: `from to fromLane toLane`, its length from the
//!   internal lane(s) of `via` (followed through internal junctions), and `state` (`M`
//!   major, `m` minor, `=` equal) checked against pherl's own right of way: a difference
//!   is reported as a warning.
//! - `<location netOffset>` is undone (node coordinates come back as netconvert was
//!   given them); `<type>`, `<roundabout>`, `<param>` carry nothing pherl uses and are
//!   skipped.
//!
//! Demand: `<vType>` (Krauss, `vClass` passenger), `<route id edges>`, `<vehicle>` and
//! `<flow>` with an explicit route (attribute or child), numeric `depart`/`begin`,
//! `departLane` an index or `first`, `departSpeed` a number, `max`, `desired` or
//! `speedLimit`, `departPos` a number or `base`. `<trip>`, persons, containers,
//! distributions, stops and random flows are refused.

use std::collections::HashMap;

use pherl_traffic::{ConnectionDesc, EdgeDesc, Network, NetworkDesc, NodeDesc, RightOfWay};

use crate::error::Result;
use crate::netfile::NetworkFile;
use crate::xml::{El, parse};

/// An import's result: the description and what was approximated.
#[derive(Clone, Debug)]
pub struct Imported {
    /// pherl's description.
    pub file: NetworkFile,
    /// Things pherl models differently, in words (with lines).
    pub warnings: Vec<String>,
}

fn pedestrians() -> &'static str {
    "pedestrians are not modelled by pherl (build the network without sidewalks and crossings, e.g. netconvert --sidewalks.guess false --crossings.guess false)"
}

/// Reads a `.net.xml` (`name` for messages).
pub fn import_net(name: &str, text: &str) -> Result<Imported> {
    let f = parse(name, text)?;
    let root = El::new(&f, f.doc.root_element());
    if root.tag() != "net" {
        return Err(root.invalid("expected a SUMO network (<net> root element)"));
    }
    let mut warnings = Vec::new();
    let mut desc = NetworkDesc::default();
    // internal lane id -> (internal edge id, index, length)
    let mut internal: HashMap<String, (String, u32, f64)> = HashMap::new();
    // (internal edge, fromLane) -> via of the connection leaving it
    let mut internal_next: HashMap<(String, u32), String> = HashMap::new();
    let mut conns: Vec<El> = Vec::new();
    let mut junction_rule: Vec<(RightOfWay, String, u32)> = Vec::new();
    let mut node_ids: HashMap<String, ()> = HashMap::new();
    let mut edge_lanes: HashMap<String, u32> = HashMap::new();
    let mut edge_lines: Vec<u32> = Vec::new();
    let mut offset = (0.0, 0.0);
    for el in root.children() {
        match el.tag() {
            "location" => {
                if let Some(o) = el.opt("netOffset") {
                    let mut it = o.split(',').map(|v| v.trim().parse::<f64>());
                    match (it.next(), it.next(), it.next()) {
                        (Some(Ok(x)), Some(Ok(y)), None) if x.is_finite() && y.is_finite() => {
                            offset = (x, y)
                        }
                        _ => return Err(el.invalid(format!("netOffset=\"{o}\" is not `x,y`"))),
                    }
                }
            }
            "type" | "roundabout" | "param" => {}
            "tlLogic" => {
                return Err(el.unsupported(
                    "traffic lights are not modelled by pherl (its junctions are unsignalized: priority or right_before_left)",
                ));
            }
            "edge" => match el.opt("function").unwrap_or("normal") {
                "normal" => {
                    let e = read_edge(&el, &mut warnings)?;
                    edge_lanes.insert(e.id.clone(), e.lanes);
                    edge_lines.push(el.line());
                    desc.edges.push(e);
                }
                "internal" => {
                    let id = el.req("id")?;
                    for l in el.children().filter(|l| l.tag() == "lane") {
                        check_lane_classes(&l)?;
                        internal.insert(
                            l.req("id")?.to_string(),
                            (
                                id.to_string(),
                                l.opt_u32("index")?.unwrap_or(0),
                                l.req_f64("length")?,
                            ),
                        );
                    }
                }
                "crossing" | "walkingarea" => return Err(el.unsupported(pedestrians())),
                other => {
                    return Err(
                        el.unsupported(format!("edge function `{other}` is not modelled by pherl"))
                    );
                }
            },
            "junction" => {
                let ty = el.opt("type").unwrap_or("priority");
                let rule = match ty {
                    "internal" => continue,
                    "dead_end" => None,
                    "priority" => Some(RightOfWay::Priority),
                    "right_before_left" => Some(RightOfWay::RightBeforeLeft),
                    t if t.starts_with("traffic_light") => {
                        return Err(el.unsupported(format!(
                            "type=\"{t}\": traffic lights are not modelled by pherl (its junctions are unsignalized: priority or right_before_left)"
                        )));
                    }
                    t => {
                        return Err(el.unsupported(format!(
                            "junction type=\"{t}\" is not modelled by pherl (supported: priority, right_before_left, dead_end)"
                        )));
                    }
                };
                let id = el.req("id")?.to_string();
                warn_unmodelled(
                    &el,
                    &format!("junction `{id}`"),
                    &[("rightOfWay", &["default"]), ("keepClear", &["1", "true"])],
                    &mut warnings,
                );
                let has_int = el.opt("intLanes").is_some_and(|s| !s.trim().is_empty());
                if let Some(r) = rule
                    && has_int
                {
                    junction_rule.push((r, id.clone(), el.line()));
                }
                node_ids.insert(id.clone(), ());
                // Back to the coordinates netconvert was given (undo its normalization).
                desc.nodes.push(NodeDesc {
                    id,
                    x: el.req_f64("x")? - offset.0,
                    y: el.req_f64("y")? - offset.1,
                });
            }
            "connection" => {
                let from = el.req("from")?;
                if from.starts_with(':') {
                    if let Some(via) = el.opt("via") {
                        internal_next.insert(
                            (from.to_string(), el.opt_u32("fromLane")?.unwrap_or(0)),
                            via.to_string(),
                        );
                    }
                } else {
                    warn_unmodelled(
                        &el,
                        &format!("connection {from} -> {}", el.opt("to").unwrap_or("?")),
                        &[
                            ("pass", &["0", "false"]),
                            ("keepClear", &["1", "true"]),
                            ("contPos", &["-1"]),
                            ("visibility", &["4.5"]),
                            ("uncontrolled", &["0", "false"]),
                            ("indirect", &["0", "false"]),
                        ],
                        &mut warnings,
                    );
                    conns.push(el);
                }
            }
            "prohibition" => {
                return Err(el.unsupported("explicit prohibitions are not modelled by pherl"));
            }
            other => {
                return Err(el.unsupported(format!(
                    "element <{other}> is not part of what pherl imports"
                )));
            }
        }
    }
    // One right-of-way rule for the network.
    let rule = junction_rule
        .first()
        .map(|r| r.0)
        .unwrap_or(RightOfWay::Priority);
    if let Some((r, id, line)) = junction_rule.iter().find(|r| r.0 != rule) {
        let (_, id0, line0) = &junction_rule[0];
        return Err(crate::SumoError::Unsupported {
            file: name.to_string(),
            line: *line,
            element: format!("junction id=\"{id}\""),
            message: format!(
                "type {} differs from junction `{id0}` (line {line0}, {}): pherl applies one right-of-way rule to every junction",
                crate::export::junction_type(*r),
                crate::export::junction_type(rule)
            ),
        });
    }
    for (e, &line) in desc.edges.iter().zip(&edge_lines) {
        for (n, what) in [(&e.from, "from"), (&e.to, "to")] {
            if !node_ids.contains_key(n) {
                return Err(crate::SumoError::Invalid {
                    file: name.into(),
                    line,
                    element: format!("edge id=\"{}\"", e.id),
                    message: format!("`{what}` names an unknown junction `{n}`"),
                });
            }
        }
    }
    let mut states = Vec::new();
    for c in &conns {
        let from = c.req("from")?;
        let to = c.req("to")?;
        if to.starts_with(':') {
            continue; // into a crossing or walking area: refused above where it matters
        }
        let fl = c.opt_u32("fromLane")?.unwrap_or(0);
        let tl = c.opt_u32("toLane")?.unwrap_or(0);
        for (e, l, what) in [(from, fl, "fromLane"), (to, tl, "toLane")] {
            match edge_lanes.get(e) {
                None => return Err(c.invalid(format!("unknown edge `{e}`"))),
                Some(&n) if l >= n => {
                    return Err(c.invalid(format!("{what}={l}: edge `{e}` has {n} lanes")));
                }
                _ => {}
            }
        }
        if c.opt("tl").is_some() {
            return Err(c.unsupported(
                "a connection controlled by a traffic light: traffic lights are not modelled by pherl",
            ));
        }
        let state = c.opt("state").unwrap_or("M");
        match state {
            "M" | "m" | "=" => {}
            "Z" => {
                return Err(c.unsupported("state=\"Z\": zipper merging is not modelled by pherl"));
            }
            "w" => {
                return Err(c.unsupported("state=\"w\": all-way stops are not modelled by pherl"));
            }
            "s" => return Err(c.unsupported("state=\"s\": stop signs are not modelled by pherl")),
            s => {
                return Err(c.unsupported(format!(
                    "state=\"{s}\" is not modelled by pherl (unsignalized links only: M, m, =)"
                )));
            }
        }
        let length = match c.opt("via") {
            Some(via) => {
                let Some((ie, ii, mut len)) = internal.get(via).cloned() else {
                    return Err(c.invalid(format!("via=\"{via}\" names no internal lane")));
                };
                let mut key = (ie, ii);
                for _ in 0..16 {
                    let Some(next) = internal_next.get(&key) else {
                        break;
                    };
                    let Some((ne, ni, nl)) = internal.get(next).cloned() else {
                        break;
                    };
                    len += nl;
                    key = (ne, ni);
                }
                len
            }
            None => c.opt_f64("length")?.unwrap_or(0.0),
        };
        states.push((state, c.line(), desc.connections.len()));
        desc.connections.push(ConnectionDesc {
            from: from.to_string(),
            from_lane: fl,
            to: to.to_string(),
            to_lane: tl,
            length: Some(length),
        });
    }
    let net = Network::from_desc(&desc).map_err(|e| crate::SumoError::Invalid {
        file: name.into(),
        line: root.line(),
        element: "net".into(),
        message: format!("not a valid pherl network: {e}"),
    })?;
    for (state, line, ci) in states {
        let c = pherl_traffic::ConnectionId(ci as u32);
        let yields = net.yields_to(c, rule).next().is_some();
        let has_foes = net.foes(c).next().is_some();
        let sumo_yields = state != "M";
        if yields != sumo_yields && (has_foes || sumo_yields) {
            let cd = &desc.connections[ci];
            warnings.push(format!(
                "{name}:{line}: connection {}_{} -> {}_{}: SUMO's state=\"{state}\" {}, pherl's {} rule {}",
                cd.from,
                cd.from_lane,
                cd.to,
                cd.to_lane,
                if sumo_yields { "yields" } else { "has right of way" },
                crate::export::junction_type(rule),
                if yields { "makes it yield" } else { "gives it right of way" },
            ));
        }
    }
    Ok(Imported {
        file: NetworkFile {
            right_of_way: rule,
            network: desc,
            ..NetworkFile::default()
        },
        warnings,
    })
}

fn check_lane_classes(l: &El) -> Result<()> {
    let allow = l.opt("allow");
    let disallow = l.opt("disallow");
    if let Some(a) = allow {
        let set: Vec<&str> = a.split_whitespace().collect();
        if !set.iter().any(|c| *c == "passenger" || *c == "all") {
            if set.iter().all(|c| *c == "pedestrian") {
                return Err(l.unsupported(pedestrians()));
            }
            return Err(l.unsupported(format!(
                "allow=\"{a}\": lanes for vehicle classes other than passenger cars are not modelled by pherl"
            )));
        }
    }
    if let Some(d) = disallow
        && d.split_whitespace().any(|c| c == "passenger" || c == "all")
    {
        return Err(l.unsupported(format!(
            "disallow=\"{d}\": lanes closed to passenger cars are not modelled by pherl"
        )));
    }
    Ok(())
}

fn read_edge(el: &El, warnings: &mut Vec<String>) -> Result<EdgeDesc> {
    let id = el.req("id")?.to_string();
    let mut lanes: Vec<(u32, f64, f64, u32)> = Vec::new();
    for l in el.children() {
        match l.tag() {
            "lane" => {
                check_lane_classes(&l)?;
                warn_unmodelled(
                    &l,
                    &format!("lane `{}`", l.opt("id").unwrap_or("?")),
                    &[
                        ("changeLeft", &["all"]),
                        ("changeRight", &["all"]),
                        ("endOffset", &["0"]),
                        ("acceleration", &["0", "false"]),
                    ],
                    warnings,
                );
                lanes.push((
                    l.opt_u32("index")?.unwrap_or(lanes.len() as u32),
                    l.req_f64("speed")?,
                    l.req_f64("length")?,
                    l.line(),
                ));
            }
            "param" | "stopOffset" | "neigh" => {}
            other => {
                return Err(l.unsupported(format!(
                    "element <{other}> inside an edge is not part of what pherl imports"
                )));
            }
        }
    }
    if lanes.is_empty() {
        return Err(el.invalid("an edge without lanes"));
    }
    lanes.sort_by_key(|l| l.0);
    for (k, l) in lanes.iter().enumerate() {
        if l.0 != k as u32 {
            return Err(el.invalid(format!("lane indices must be 0..{}", lanes.len())));
        }
    }
    let speed = lanes.iter().map(|l| l.1).fold(0.0, f64::max);
    let min_speed = lanes.iter().map(|l| l.1).fold(f64::INFINITY, f64::min);
    if speed - min_speed > 1e-6 {
        warnings.push(format!(
            "edge `{id}` (line {}): lanes have speeds {min_speed}..{speed} m/s; pherl uses one speed per edge: {speed}",
            el.line()
        ));
    }
    let length = lanes.iter().map(|l| l.2).sum::<f64>() / lanes.len() as f64;
    let (lo, hi) = lanes.iter().fold((f64::INFINITY, 0.0f64), |(a, b), l| {
        (a.min(l.2), b.max(l.2))
    });
    if hi - lo > 0.1 {
        warnings.push(format!(
            "edge `{id}` (line {}): lanes are {lo:.2}..{hi:.2} m long; pherl uses one length per edge: {length:.2}",
            el.line()
        ));
    }
    if length.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        || speed.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return Err(el.invalid("lanes must have a positive length and speed"));
    }
    Ok(EdgeDesc {
        id,
        from: el.req("from")?.to_string(),
        to: el.req("to")?.to_string(),
        length,
        speed,
        lanes: lanes.len() as u32,
        priority: el.opt_i32("priority")?.unwrap_or(-1),
    })
}

/// Warns of each attribute in `attrs` that `el` sets to other than SUMO's default (the
/// `(name, defaults)` pairs, numbers compared as numbers, so `1.00` is `1`; an empty
/// list: any value): SUMO drives differently with it, pherl does not model it, and a
/// silent drop would hide that.
pub(crate) fn warn_unmodelled(
    el: &El,
    what: &str,
    attrs: &[(&str, &[&str])],
    warnings: &mut Vec<String>,
) {
    let same = |v: &str, d: &str| {
        v == d || matches!((v.parse::<f64>(), d.parse::<f64>()), (Ok(a), Ok(b)) if a == b)
    };
    for (name, defaults) in attrs {
        if let Some(v) = el.opt(name)
            && !defaults.iter().any(|d| same(v.trim(), d))
        {
            warnings.push(format!(
                "{what} (line {}): {name}=\"{v}\" is not modelled by pherl and is ignored",
                el.line()
            ));
        }
    }
}

pub use crate::routes::import_routes;
