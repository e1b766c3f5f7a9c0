//! Import of a SUMO network (`.net.xml`) and demand (`.rou.xml`) into pherl's network
//! description ([`NetworkFile`]).
//!
//! The network is read as SUMO drives it: right of way per link, under the rule
//! [`RightOfWay::Network`] (everything not listed is refused with the element and its
//! line, never dropped silently):
//! - `<edge>` without `function` (or `normal`, `connector`): `id from to priority` and its
//!   `<lane index speed length allow disallow>` children. Lanes closed to passenger cars
//!   (sidewalks, bike and bus lanes) are left out and the lanes beside them re-indexed,
//!   the edge's `source_lane_offset` keeping SUMO's index for the outputs (they are never entered; a closed lane between two open ones is refused, as pherl
//!   would make its neighbours adjacent); an edge with no lane open to cars is left out
//!   with its connections. `function="internal"` edges give the connections' lengths;
//!   `crossing` and `walkingarea` edges are skipped with one warning (no pedestrians).
//! - `<junction>` of every type SUMO writes for road traffic: `priority`,
//!   `priority_stop`, `right_before_left`, `left_before_right`, `allway_stop`,
//!   `unregulated`, `zipper`, `traffic_light`, `traffic_light_unregulated`,
//!   `traffic_light_right_on_red`, `dead_end` (rail signals and crossings are refused).
//!   Its `<request index response foes>` rows become each connection's `response` and
//!   `foes`; a row's index is its link's position in the junction's `intLanes` (the
//!   first internal lane of the connection's `via`), or, in a net without internal
//!   links, the connection's order among the junction's `incLanes`. A row with
//!   `cont="1"` gives its connection an internal junction (`wait_pos`: the end of the
//!   first internal lane of its `via`), where turning traffic waits inside the junction
//!   for the movements it yields to.
//! - `<connection>` between normal edges: `from to fromLane toLane`, its length and
//!   speed (the slowest) from the internal lane(s) of `via` (followed through internal
//!   junctions), its `state`
//!   (`M m = s w Z`, or a light's link with `tl` and `linkIndex`).
//! - `<tlLogic>` with its `<phase duration state>` children and `offset`, of type
//!   `static`, `actuated` (phases' `minDur`/`maxDur`; `<param>`s `max-gap`,
//!   `passing-time`, `detector-gap`, `jam-threshold`, `detector-length`, their per-lane
//!   forms `KEY:LANE`, and `LANE`=`NO_DETECTOR`) or `delay_based` (`detectorRange`,
//!   `minTimeloss`, `extendMaxDur`): pherl places the detectors where SUMO does and
//!   decides as SUMO's controllers (`pherl_traffic::signals::actuated`,
//!   `pherl_traffic::signals::delay_based`). `show-detectors`, `freq`,
//!   `inactive-threshold` (read only with `next`) change nothing; `file` (detector
//!   output) is not written, with a warning; a key SUMO does not read is ignored with a
//!   warning; phases' `earliestEnd`/`latestEnd` with the `coordinated` and `cycleTime`
//!   params (`pherl_traffic::signals::coordination`). Refused, naming the element and
//!   line: `NEMA` programs, phases with `next`, `earliestEnd`/`latestEnd` on static
//!   programs, `earlyTarget`/`finalTarget`, `<condition>`,
//!   `<assignment>`, `<function>`, non-numeric `minDur`/`maxDur`, `linkMinDur:`/
//!   `linkMaxDur:` and `vTypes` params, custom detectors (`LANE`=detector id).
//! - `<location netOffset>` is undone (node coordinates come back as netconvert was
//!   given them); `<type>`, `<roundabout>`, `<param>` carry nothing pherl uses and are
//!   skipped.
//!
//! Demand: see [`import_routes`].

use std::collections::HashMap;

use pherl_traffic::{
    ConnectionDesc, EdgeDesc, LinkState, Network, NetworkDesc, NodeDesc, PhaseDesc, ProgramKind,
    RightOfWay, SignalLink, SignalParams, TrafficLightDesc,
};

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

/// A junction's right-of-way data as read: its incoming and internal lanes, and its
/// rows by index (`response`, `foes`, as bit strings, link 0 last).
struct JunctionRows<'a> {
    inc_lanes: Vec<&'a str>,
    int_lanes: Vec<&'a str>,
    /// index -> (response, foes, line, cont)
    rows: HashMap<u32, (&'a str, &'a str, u32, bool)>,
    line: u32,
}

/// An edge as read, before closed lanes are left out.
struct ReadEdge {
    desc: EdgeDesc,
    /// Per SUMO lane index: pherl's index, if the lane is open to passenger cars.
    lane_map: Vec<Option<u32>>,
    line: u32,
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
    // internal lane -> its speed limit
    let mut internal_speed: HashMap<String, f64> = HashMap::new();
    // (internal edge, fromLane) -> via of the connection leaving it
    let mut internal_next: HashMap<(String, u32), String> = HashMap::new();
    let mut conns: Vec<El> = Vec::new();
    let mut junctions: HashMap<String, JunctionRows> = HashMap::new();
    let mut node_ids: HashMap<String, ()> = HashMap::new();
    let mut edges: HashMap<String, ReadEdge> = HashMap::new();
    let mut edge_order: Vec<String> = Vec::new();
    let mut skipped_edges: HashMap<String, &'static str> = HashMap::new();
    let mut pedestrian_edges = 0usize;
    let mut offset = (0.0, 0.0);
    let mut tl_lane_params: Vec<(String, Vec<LaneParam>)> = Vec::new();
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
                // SUMO runs the program loaded last of a light's programs.
                let (tl, lp) = read_tl_logic(&el, &mut warnings)?;
                tl_lane_params.retain(|(t, _)| *t != tl.id);
                tl_lane_params.push((tl.id.clone(), lp));
                if let Some(old) = desc.traffic_lights.iter_mut().find(|t| t.id == tl.id) {
                    warnings.push(format!(
                        "tlLogic `{}` (line {}): a later program replaces the earlier one, as in SUMO",
                        tl.id,
                        el.line()
                    ));
                    *old = tl;
                } else {
                    desc.traffic_lights.push(tl);
                }
            }
            "edge" => match el.opt("function").unwrap_or("normal") {
                "normal" | "connector" => {
                    let e = read_edge(&el, &mut warnings)?;
                    let id = e.desc.id.clone();
                    if e.desc.lanes == 0 {
                        skipped_edges.insert(id, "has no lane open to passenger cars");
                        continue;
                    }
                    if edges.contains_key(&id) {
                        return Err(el.invalid(format!("edge `{id}` is defined twice")));
                    }
                    edge_order.push(id.clone());
                    edges.insert(id, e);
                }
                "internal" => {
                    let id = el.req("id")?;
                    for l in el.children().filter(|l| l.tag() == "lane") {
                        internal_speed.insert(l.req("id")?.to_string(), l.req_f64("speed")?);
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
                "crossing" | "walkingarea" => {
                    pedestrian_edges += 1;
                    skipped_edges.insert(el.req("id")?.to_string(), "is for pedestrians");
                }
                other => {
                    return Err(
                        el.unsupported(format!("edge function `{other}` is not modelled by pherl"))
                    );
                }
            },
            "junction" => {
                let ty = el.opt("type").unwrap_or("priority");
                match ty {
                    "internal" => continue,
                    "dead_end"
                    | "priority"
                    | "priority_stop"
                    | "right_before_left"
                    | "left_before_right"
                    | "allway_stop"
                    | "unregulated"
                    | "zipper"
                    | "traffic_light"
                    | "traffic_light_unregulated"
                    | "traffic_light_right_on_red"
                    | "district" => {}
                    t => {
                        return Err(el.unsupported(format!(
                            "junction type=\"{t}\" is not modelled by pherl (road junctions only: priority, priority_stop, right_before_left, left_before_right, allway_stop, unregulated, zipper, traffic_light, traffic_light_unregulated, traffic_light_right_on_red, dead_end)"
                        )));
                    }
                }
                let id = el.req("id")?.to_string();
                warn_unmodelled(
                    &el,
                    &format!("junction `{id}`"),
                    &[("rightOfWay", &["default"]), ("keepClear", &["1", "true"])],
                    &mut warnings,
                );
                let split = |k: &str| {
                    el.opt(k)
                        .map(|s| s.split_whitespace().collect::<Vec<_>>())
                        .unwrap_or_default()
                };
                let mut rows = HashMap::new();
                for r in el.children() {
                    match r.tag() {
                        "request" => {
                            let index = r
                                .opt_u32("index")?
                                .ok_or_else(|| r.invalid("a request needs `index`"))?;
                            let (resp, foes) = (r.req("response")?, r.req("foes")?);
                            if resp.len() != foes.len()
                                || !resp
                                    .bytes()
                                    .chain(foes.bytes())
                                    .all(|b| b == b'0' || b == b'1')
                            {
                                return Err(r.invalid(
                                    "response and foes must be strings of 0 and 1 of one length",
                                ));
                            }
                            let cont = r.opt("cont") == Some("1");
                            if rows.insert(index, (resp, foes, r.line(), cont)).is_some() {
                                return Err(r.invalid(format!("request index {index} twice")));
                            }
                        }
                        "param" => {}
                        other => {
                            return Err(r.unsupported(format!(
                                "element <{other}> inside a junction is not part of what pherl imports"
                            )));
                        }
                    }
                }
                junctions.insert(
                    id.clone(),
                    JunctionRows {
                        inc_lanes: split("incLanes"),
                        int_lanes: split("intLanes"),
                        rows,
                        line: el.line(),
                    },
                );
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
    for (id, lp) in tl_lane_params {
        if let Some(tl) = desc.traffic_lights.iter_mut().find(|t| t.id == id) {
            resolve_lane_params(name, tl, lp, &edges, &mut warnings)?;
        }
    }
    if pedestrian_edges > 0 {
        warnings.push(format!(
            "{name}: {pedestrian_edges} crossing and walking-area edges skipped: pedestrians are not modelled by pherl"
        ));
    }
    for id in &edge_order {
        let e = &edges[id];
        for (n, what) in [(&e.desc.from, "from"), (&e.desc.to, "to")] {
            if !node_ids.contains_key(n) {
                return Err(crate::SumoError::Invalid {
                    file: name.into(),
                    line: e.line,
                    element: format!("edge id=\"{id}\""),
                    message: format!("`{what}` names an unknown junction `{n}`"),
                });
            }
        }
        desc.edges.push(e.desc.clone());
    }
    // Connections between lanes open to cars, with their request index at their junction.
    // (junction, index, conn, length of the first internal lane when `via` continues
    // through an internal junction)
    let mut links: Vec<(String, Option<u32>, usize, Option<f64>)> = Vec::new();
    for c in &conns {
        let from = c.req("from")?;
        let to = c.req("to")?;
        if to.starts_with(':') || skipped_edges.contains_key(from) || skipped_edges.contains_key(to)
        {
            continue; // a pedestrian or closed edge: never driven
        }
        let fl = c.opt_u32("fromLane")?.unwrap_or(0);
        let tl = c.opt_u32("toLane")?.unwrap_or(0);
        let mut mapped = [0u32; 2];
        let mut closed = false;
        for (k, (e, l, what)) in [(from, fl, "fromLane"), (to, tl, "toLane")]
            .into_iter()
            .enumerate()
        {
            match edges.get(e) {
                None => return Err(c.invalid(format!("unknown edge `{e}`"))),
                Some(re) if l as usize >= re.lane_map.len() => {
                    return Err(c.invalid(format!(
                        "{what}={l}: edge `{e}` has {} lanes",
                        re.lane_map.len()
                    )));
                }
                Some(re) => match re.lane_map[l as usize] {
                    Some(m) => mapped[k] = m,
                    None => closed = true,
                },
            }
        }
        if closed {
            continue; // from or to a lane closed to cars (a bus or bike lane)
        }
        warn_unmodelled(
            c,
            &format!("connection {from} -> {to}"),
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
        let signal = match (c.opt("tl"), c.opt_u32("linkIndex")?) {
            (Some(tl), Some(index)) => Some(SignalLink {
                tl: tl.to_string(),
                index,
            }),
            (Some(_), None) => return Err(c.invalid("`tl` without `linkIndex`")),
            _ => None,
        };
        let state = match c.opt("state").unwrap_or("M") {
            _ if signal.is_some() => None,
            "M" => Some(LinkState::Major),
            "m" => Some(LinkState::Minor),
            "=" => Some(LinkState::Equal),
            "s" => Some(LinkState::Stop),
            "w" => Some(LinkState::AllwayStop),
            "Z" => Some(LinkState::Zipper),
            // Junctions of type unregulated (and lights switched off without signal).
            "O" => Some(LinkState::Major),
            s => {
                return Err(c.unsupported(format!(
                    "state=\"{s}\" without a traffic light (allowed: M m = s w Z O)"
                )));
            }
        };
        let via = c.opt("via");
        let mut first_internal = None;
        // The slowest of its internal lanes (SUMO's turning speeds).
        let mut speed = via.and_then(|v| internal_speed.get(v).copied());
        let length = match via {
            Some(via) => {
                let Some((ie, ii, mut len)) = internal.get(via).cloned() else {
                    return Err(c.invalid(format!("via=\"{via}\" names no internal lane")));
                };
                let first = len;
                let mut key = (ie, ii);
                for _ in 0..16 {
                    let Some(next) = internal_next.get(&key) else {
                        break;
                    };
                    let Some((ne, ni, nl)) = internal.get(next).cloned() else {
                        break;
                    };
                    len += nl;
                    if let Some(&s) = internal_speed.get(next) {
                        speed = Some(speed.map_or(s, |x: f64| x.min(s)));
                    }
                    key = (ne, ni);
                    first_internal = Some(first);
                }
                len
            }
            None => c.opt_f64("length")?.unwrap_or(0.0),
        };
        let junction = edges[from].desc.to.clone();
        let index = junctions.get(&junction).and_then(|j| {
            let via = via?;
            j.int_lanes.iter().position(|l| *l == via).map(|p| p as u32)
        });
        links.push((junction, index, desc.connections.len(), first_internal));
        desc.connections.push(ConnectionDesc {
            length: Some(length),
            speed,
            state,
            signal,
            via: via.map(str::to_string),
            ..ConnectionDesc::new(from, mapped[0], to, mapped[1])
        });
    }
    apply_requests(name, &mut desc, &links, &junctions, &edges)?;
    if let Err(e) = Network::from_desc(&desc) {
        return Err(crate::SumoError::Invalid {
            file: name.into(),
            line: root.line(),
            element: "net".into(),
            message: format!("not a valid pherl network: {e}"),
        });
    }
    Ok(Imported {
        file: NetworkFile {
            right_of_way: RightOfWay::Network,
            network: desc,
            ..NetworkFile::default()
        },
        warnings,
    })
}

/// Sets each connection's `response` and `foes` from its junction's request rows.
/// Links without internal lanes are numbered in `incLanes` order (SUMO's order for
/// nets built with `--no-internal-links`), in file order within a lane.
fn apply_requests(
    name: &str,
    desc: &mut NetworkDesc,
    links: &[(String, Option<u32>, usize, Option<f64>)],
    junctions: &HashMap<String, JunctionRows>,
    edges: &HashMap<String, ReadEdge>,
) -> Result<()> {
    let mut by_junction: HashMap<&str, Vec<(Option<u32>, usize)>> = HashMap::new();
    let first_internal: HashMap<usize, f64> = links
        .iter()
        .filter_map(|&(_, _, ci, f)| f.map(|f| (ci, f)))
        .collect();
    for (j, index, ci, _) in links {
        by_junction
            .entry(j.as_str())
            .or_default()
            .push((*index, *ci));
    }
    let mut order: Vec<&str> = by_junction.keys().copied().collect();
    order.sort_unstable();
    for j in order {
        let list = &by_junction[j];
        let Some(rows) = junctions.get(j) else {
            continue;
        };
        if rows.rows.is_empty() {
            continue; // no rows: the junction's geometry decides (as before)
        }
        // Index -> connection.
        let mut at: HashMap<u32, usize> = HashMap::new();
        if list.iter().all(|(i, _)| i.is_some()) {
            for &(i, ci) in list {
                at.insert(i.expect("checked"), ci);
            }
        } else {
            let lane_pos = |ci: usize| {
                let c = &desc.connections[ci];
                let sumo_lane = edges[&c.from]
                    .lane_map
                    .iter()
                    .position(|m| *m == Some(c.from_lane))
                    .unwrap_or(0);
                let id = format!("{}_{sumo_lane}", c.from);
                rows.inc_lanes
                    .iter()
                    .position(|l| *l == id)
                    .unwrap_or(usize::MAX)
            };
            let mut sorted: Vec<usize> = list.iter().map(|&(_, ci)| ci).collect();
            sorted.sort_by_key(|&ci| (lane_pos(ci), ci));
            for (k, ci) in sorted.into_iter().enumerate() {
                at.insert(k as u32, ci);
            }
        }
        for (&index, &ci) in &at {
            let Some(&(resp, foes, line, cont)) = rows.rows.get(&index) else {
                return Err(crate::SumoError::Invalid {
                    file: name.into(),
                    line: rows.line,
                    element: format!("junction id=\"{j}\""),
                    message: format!(
                        "no <request index=\"{index}\"> for the connection {} -> {}",
                        desc.connections[ci].from, desc.connections[ci].to
                    ),
                });
            };
            let bits = |s: &str| -> Vec<u32> {
                // Link k is the k-th character from the right.
                s.bytes()
                    .rev()
                    .enumerate()
                    .filter(|&(_, b)| b == b'1')
                    .filter_map(|(k, _)| at.get(&(k as u32)).map(|&c| c as u32))
                    .collect()
            };
            let (mut r, mut f) = (bits(resp), bits(foes));
            r.sort_unstable();
            f.sort_unstable();
            // A link SUMO lets yield to a non-foe would make pherl wait for nothing.
            if let Some(x) = r.iter().find(|x| !f.contains(x)) {
                return Err(crate::SumoError::Invalid {
                    file: name.into(),
                    line,
                    element: format!("request index=\"{index}\""),
                    message: format!(
                        "link {index} yields to connection {x}, which is not among its foes"
                    ),
                });
            }
            desc.connections[ci].response = Some(r);
            desc.connections[ci].foes = Some(f);
            // A cont link waits at its internal junction: the end of the first internal
            // lane of its `via` (SUMO's `MSLink::opened`, `isCont()`).
            if cont {
                desc.connections[ci].wait_pos = first_internal.get(&ci).copied();
            }
        }
    }
    Ok(())
}

/// A `<param>` of a tlLogic that may name a lane: `(key, value, line)`; resolved once
/// the edges are known ([`resolve_lane_params`]).
type LaneParam = (String, String, u32);

/// Reads a `<tlLogic>`: static, actuated or delay_based, with SUMO's parameters
/// (`<param>`); what pherl does not model is refused with the element and its line.
fn read_tl_logic(
    el: &El,
    warnings: &mut Vec<String>,
) -> Result<(TrafficLightDesc, Vec<LaneParam>)> {
    let id = el.req("id")?.to_string();
    let kind = match el.opt("type").unwrap_or("static") {
        "static" => ProgramKind::Static,
        "actuated" => ProgramKind::Actuated,
        "delay_based" => ProgramKind::DelayBased,
        "NEMA" => {
            return Err(el.unsupported(
                "type=\"NEMA\": NEMA dual-ring controllers are not modelled by pherl (static, actuated and delay_based programs are)",
            ));
        }
        t => {
            return Err(el.unsupported(format!(
                "type=\"{t}\" is not modelled by pherl (static, actuated and delay_based programs are)"
            )));
        }
    };
    let offset = el.opt_f64("offset")?.unwrap_or(0.0);
    let mut phases = Vec::new();
    let mut params = SignalParams::default();
    let mut lane_params = Vec::new();
    for p in el.children() {
        match p.tag() {
            "phase" => {
                if p.opt("next").is_some() {
                    return Err(
                        p.unsupported("`next`: pherl runs the phases in their order, cyclically")
                    );
                }
                if kind == ProgramKind::Static {
                    for a in ["earliestEnd", "latestEnd"] {
                        if p.opt(a).is_some() {
                            return Err(p.unsupported(format!(
                                "`{a}` on a static program: pherl models coordinated phase ends of actuated and delay_based programs only"
                            )));
                        }
                    }
                }
                for a in ["earlyTarget", "finalTarget"] {
                    if p.opt(a).is_some() {
                        return Err(p.unsupported(format!(
                            "`{a}`: custom switching rules are not modelled by pherl"
                        )));
                    }
                }
                let duration = p.req_f64("duration")?;
                if !(duration.is_finite() && duration > 0.0) {
                    return Err(p.invalid(format!("duration={duration}: must be > 0 s")));
                }
                let state = p.req("state")?.to_string();
                if let Some(c) = state
                    .chars()
                    .find(|c| LinkState::from_signal_char(*c).is_none())
                {
                    return Err(p.invalid(format!(
                        "state=\"{state}\": '{c}' is not a signal state (allowed: G g y Y r R u s o O)"
                    )));
                }
                // SUMO reads minDur/maxDur (and earliestEnd/latestEnd) only for actuated
                // and delay-based programs.
                let (mut min_dur, mut max_dur) = (None, None);
                let (mut earliest_end, mut latest_end) = (None, None);
                if kind != ProgramKind::Static {
                    for (a, slot) in [
                        ("minDur", &mut min_dur),
                        ("maxDur", &mut max_dur),
                        ("earliestEnd", &mut earliest_end),
                        ("latestEnd", &mut latest_end),
                    ] {
                        if let Some(v) = p.opt(a) {
                            let x: f64 = v.trim().parse().map_err(|_| {
                                p.unsupported(format!(
                                    "{a}=\"{v}\": custom expressions (conditions) are not modelled by pherl; give a number of seconds"
                                ))
                            })?;
                            if !(x.is_finite() && x >= 0.0) {
                                return Err(p.invalid(format!("{a}={v}: must be >= 0 s")));
                            }
                            *slot = Some(x);
                        }
                    }
                    if let (Some(lo), Some(hi)) =
                        (min_dur.or(Some(duration)), max_dur.or(Some(duration)))
                        && hi < lo
                    {
                        return Err(p.invalid(format!(
                            "maxDur {hi} is below minDur {lo} (each defaults to duration)"
                        )));
                    }
                }
                phases.push(PhaseDesc {
                    duration,
                    state,
                    min_dur,
                    max_dur,
                    earliest_end,
                    latest_end,
                });
            }
            "param" => {
                let key = p.req("key")?;
                let value = p.req("value")?;
                if kind == ProgramKind::Static {
                    continue; // a static program reads none
                }
                read_tl_param(
                    &p,
                    kind,
                    key,
                    value,
                    &mut params,
                    &mut lane_params,
                    &id,
                    warnings,
                )?;
            }
            t @ ("condition" | "assignment" | "function") => {
                return Err(p.unsupported(format!(
                    "<{t}>: custom switching conditions are not modelled by pherl"
                )));
            }
            other => {
                return Err(p.unsupported(format!(
                    "element <{other}> inside a tlLogic is not part of what pherl imports"
                )));
            }
        }
    }
    if phases.is_empty() {
        return Err(el.invalid("a tlLogic needs at least one phase"));
    }
    let width = phases[0].state.chars().count();
    if let Some(p) = phases.iter().find(|p| p.state.chars().count() != width) {
        return Err(el.invalid(format!(
            "phase state \"{}\" has {} links, the first phase {width}",
            p.state,
            p.state.chars().count()
        )));
    }
    if el.opt("programID").is_some_and(|p| p != "0") {
        warnings.push(format!(
            "tlLogic `{id}` (line {}): program `{}` is run from the start",
            el.line(),
            el.opt("programID").unwrap_or_default()
        ));
    }
    Ok((
        TrafficLightDesc {
            id,
            offset,
            phases,
            kind,
            params,
        },
        lane_params,
    ))
}

/// Reads one `<param key value>` of an actuated or delay-based tlLogic into `params`
/// (SUMO 1.28's keys, `MSActuatedTrafficLightLogic` and `MSDelayBasedTrafficLightLogic`
/// constructors); keys that may name a lane go to `lane_params`.
#[allow(clippy::too_many_arguments)]
fn read_tl_param(
    p: &El,
    kind: ProgramKind,
    key: &str,
    value: &str,
    params: &mut SignalParams,
    lane_params: &mut Vec<LaneParam>,
    id: &str,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let num = || -> Result<f64> {
        value
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| p.invalid(format!("param `{key}`=\"{value}\" is not a number")))
    };
    let actuated = kind == ProgramKind::Actuated;
    match key {
        "max-gap" if actuated => params.max_gap = Some(num()?),
        "passing-time" if actuated => params.passing_time = Some(num()?),
        "detector-gap" if actuated => params.detector_gap = Some(num()?),
        "jam-threshold" if actuated => params.jam_threshold = Some(num()?),
        "detector-length" if actuated => params.detector_length = Some(num()?),
        "detectorRange" if !actuated => params.detector_range = Some(num()?),
        "minTimeloss" if !actuated => params.min_time_loss = Some(num()?),
        "extendMaxDur" if !actuated => {
            params.extend_max_dur = Some(match value.trim() {
                "1" | "true" | "True" | "TRUE" | "yes" | "on" => true,
                "0" | "false" | "False" | "FALSE" | "no" | "off" => false,
                _ => return Err(p.invalid(format!("param `{key}`=\"{value}\" is not a boolean"))),
            })
        }
        "coordinated" => {
            params.coordinated = Some(match value.trim() {
                "1" | "true" | "True" | "TRUE" | "yes" | "on" => true,
                "0" | "false" | "False" | "FALSE" | "no" | "off" => false,
                _ => return Err(p.invalid(format!("param `{key}`=\"{value}\" is not a boolean"))),
            })
        }
        "cycleTime" => params.cycle_time = Some(num()?),
        // Without `next` SUMO never reads the inactive threshold; conditions and detectors
        // that serve no phase are refused or change nothing here.
        "inactive-threshold"
        | "build-all-detectors"
        | "hide-conditions"
        | "show-conditions"
        | "extra-detectors"
        | "show-detectors"
        | "freq" => {}
        "file" => {
            if value != "NUL" {
                warnings.push(format!(
                    "tlLogic `{id}` (line {}): param file=\"{value}\": pherl writes no detector output",
                    p.line()
                ));
            }
        }
        "vTypes" => {
            if !value.trim().is_empty() {
                return Err(p.unsupported(
                    "param `vTypes`: detectors of some vehicle types only are not modelled by pherl",
                ));
            }
        }
        k if k.starts_with("linkMaxDur:") || k.starts_with("linkMinDur:") => {
            return Err(p.unsupported(format!(
                "param `{k}`: per-link green times are not modelled by pherl"
            )));
        }
        _ => lane_params.push((key.to_string(), value.to_string(), p.line())),
    }
    Ok(())
}

/// Resolves the lane-naming parameters of `tl` (`max-gap:LANE`, `jam-threshold:LANE`,
/// `detector-length:LANE`, `LANE` = `NO_DETECTOR`) to pherl's lane names; a custom
/// detector (`LANE` = a detector id) is refused; another key SUMO ignores, with a warning.
fn resolve_lane_params(
    name: &str,
    tl: &mut TrafficLightDesc,
    pending: Vec<LaneParam>,
    edges: &HashMap<String, ReadEdge>,
    warnings: &mut Vec<String>,
) -> Result<()> {
    // SUMO lane id -> pherl's `EDGE_INDEX`, or None for a lane closed to cars.
    let lane = |sumo_id: &str| -> Option<Option<String>> {
        let (e, i) = sumo_id.rsplit_once('_')?;
        let re = edges.get(e)?;
        let m = *re.lane_map.get(i.parse::<usize>().ok()?)?;
        Some(m.map(|m| format!("{e}_{m}")))
    };
    let err = |line: u32, message: String| crate::SumoError::Unsupported {
        file: name.into(),
        line,
        element: format!("param of tlLogic id=\"{}\"", tl.id),
        message,
    };
    for (key, value, line) in pending {
        let actuated = tl.kind == ProgramKind::Actuated;
        let split = ["max-gap:", "jam-threshold:", "detector-length:"]
            .into_iter()
            .find_map(|p| key.strip_prefix(p).map(|l| (p, l)));
        match (split, lane(&key)) {
            (Some((what, l)), _) if actuated => {
                let Some(pl) = lane(l) else {
                    warnings.push(format!(
                        "tlLogic `{}` (line {line}): param `{key}` names no lane; SUMO ignores it",
                        tl.id
                    ));
                    continue;
                };
                let Some(pl) = pl else { continue };
                let x: f64 = value.trim().parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                    crate::SumoError::Invalid {
                        file: name.into(),
                        line,
                        element: format!("param of tlLogic id=\"{}\"", tl.id),
                        message: format!("param `{key}`=\"{value}\" is not a number"),
                    }
                })?;
                let e = tl.params.lanes.entry(pl).or_default();
                match what {
                    "max-gap:" => e.max_gap = Some(x),
                    "jam-threshold:" => e.jam_threshold = Some(x),
                    _ => e.detector_length = Some(x),
                }
            }
            (_, Some(pl)) => {
                if actuated && value == "NO_DETECTOR" {
                    if let Some(pl) = pl {
                        tl.params.lanes.entry(pl).or_default().no_detector = true;
                    }
                } else {
                    return Err(err(
                        line,
                        format!(
                            "param `{key}`=\"{value}\": custom detectors from additional files are not modelled by pherl (it places {} where SUMO does{})",
                            if actuated { "induction loops" } else { "lane-area detectors" },
                            if actuated { "; NO_DETECTOR is honoured" } else { "" }
                        ),
                    ));
                }
            }
            _ => warnings.push(format!(
                "tlLogic `{}` (line {line}): param `{key}` is not one SUMO's {} programs read; ignored as SUMO does",
                tl.id,
                if actuated { "actuated" } else { "delay_based" }
            )),
        }
    }
    Ok(())
}

/// Whether a lane with these `allow` / `disallow` lists is open to passenger cars.
fn open_to_cars(allow: Option<&str>, disallow: Option<&str>) -> bool {
    let has = |s: &str| s.split_whitespace().any(|c| c == "passenger" || c == "all");
    match (allow, disallow) {
        (Some(a), _) => has(a),
        (None, Some(d)) => !has(d),
        (None, None) => true,
    }
}

fn read_edge(el: &El, warnings: &mut Vec<String>) -> Result<ReadEdge> {
    let id = el.req("id")?.to_string();
    // (index, speed, length, line, open to cars)
    let mut lanes: Vec<(u32, f64, f64, u32, bool)> = Vec::new();
    for l in el.children() {
        match l.tag() {
            "lane" => {
                let open = open_to_cars(l.opt("allow"), l.opt("disallow"));
                if open {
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
                }
                lanes.push((
                    l.opt_u32("index")?.unwrap_or(lanes.len() as u32),
                    l.req_f64("speed")?,
                    l.req_f64("length")?,
                    l.line(),
                    open,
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
    // Closed lanes at either side are left out; one between open lanes cannot be.
    let first = lanes.iter().position(|l| l.4);
    let last = lanes.iter().rposition(|l| l.4);
    let mut lane_map = vec![None; lanes.len()];
    if let (Some(a), Some(b)) = (first, last) {
        if let Some(l) = lanes[a..=b].iter().find(|l| !l.4) {
            return Err(el.unsupported(format!(
                "lane {} (line {}) is closed to passenger cars between two open lanes: pherl would make its neighbours adjacent",
                l.0, l.3
            )));
        }
        for (k, m) in lane_map.iter_mut().enumerate().take(b + 1).skip(a) {
            *m = Some((k - a) as u32);
        }
    }
    let open: Vec<_> = lanes.iter().filter(|l| l.4).collect();
    let from = el.req("from")?.to_string();
    let to = el.req("to")?.to_string();
    let priority = el.opt_i32("priority")?.unwrap_or(-1);
    if open.is_empty() {
        return Ok(ReadEdge {
            desc: EdgeDesc {
                id,
                from,
                to,
                length: 1.0,
                speed: 1.0,
                lanes: 0,
                priority,
                source_lane_offset: 0,
            },
            lane_map,
            line: el.line(),
        });
    }
    let speed = open.iter().map(|l| l.1).fold(0.0, f64::max);
    let min_speed = open.iter().map(|l| l.1).fold(f64::INFINITY, f64::min);
    if speed - min_speed > 1e-6 {
        warnings.push(format!(
            "edge `{id}` (line {}): lanes have speeds {min_speed}..{speed} m/s; pherl uses one speed per edge: {speed}",
            el.line()
        ));
    }
    let length = open.iter().map(|l| l.2).sum::<f64>() / open.len() as f64;
    let (lo, hi) = open.iter().fold((f64::INFINITY, 0.0f64), |(a, b), l| {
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
    Ok(ReadEdge {
        desc: EdgeDesc {
            id,
            from,
            to,
            length,
            speed,
            lanes: open.len() as u32,
            priority,
            // The open lanes are SUMO's `first..=last` (checked above).
            source_lane_offset: first.unwrap_or(0) as u32,
        },
        lane_map,
        line: el.line(),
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
