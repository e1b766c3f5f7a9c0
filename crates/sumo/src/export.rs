//! Export of an [`Episode`] to SUMO: plain XML for `netconvert` (nodes, edges,
//! connections), the demand, the blockages as lane closures and a `.sumocfg`.
//!
//! - `STEM.nod.xml`: every node with its coordinates; a node with connections gets the
//!   episode's junction type (`priority` or `right_before_left`), a node without is left
//!   to `netconvert` (`dead_end` for sources and sinks).
//! - `STEM.edg.xml`: every edge with `numLanes`, `speed`, `priority` and its explicit
//!   `length` (so SUMO's lanes are exactly as long as pherl's, whatever the node
//!   distance). An edge with a blockage is split at the blockage's start and end into
//!   `edge#0`, `edge#1`, … (nodes `edge#1`, … between them, straight lane-to-lane
//!   connections of length 0, which netconvert builds as 0.01 m), so that the closure can
//!   cover exactly the blocked stretch.
//! - `STEM.con.xml`: every connection with its explicit `length` (netconvert then adds
//!   no movement of its own from that edge), and a `<delete>` for every movement out of
//!   an edge that pherl does not connect at all.
//! - `STEM.rou.xml`: one `vType` per demand type with its car-following model and
//!   parameters (`carFollowModel accel decel sigma tau length minGap maxSpeed`, IDM's
//!   `delta stepping` and `sigma 0`, `speedFactor 1 speedDev 0`), one
//!   `route` per demand route, and one `vehicle` per departure (id = pherl's vehicle
//!   index) with its exact depart time, lane, speed and front position (a vehicle whose
//!   back starts at the lane start gets `departPos` = its length, not SUMO's `base`,
//!   which is 0.1 m further), in departure order.
//! - `STEM.add.xml` (only with blockages): per blockage a `rerouter` whose interval (from
//!   its start time for its duration, or to the end of the episode) holds a
//!   `closingLaneReroute` of the blocked lane of every piece inside the stretch.
//! - `STEM.sumocfg`: the net (`STEM.net.xml`, built by `netconvert`), routes and
//!   additionals; step length, end time and seed; `time-to-teleport -1`; tripinfo,
//!   lane-change, FCD and statistics outputs.
//!
//! Export runs nothing: [`build_net`] runs `netconvert` when asked.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pherl_traffic::{CarFollowModel, EdgeId, LaneChangeModel, Network, RightOfWay};

use crate::Episode;
use crate::error::{Result, SumoError};
use crate::xml::{comment, esc, num};

/// A stretch of a pherl edge as one SUMO edge.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// SUMO edge id.
    pub name: String,
    /// Start on the pherl edge (m).
    pub start: f64,
    /// End on the pherl edge (m).
    pub end: f64,
}

/// How pherl's edges map to SUMO edges (one piece per edge unless split by blockages).
#[derive(Clone, Debug)]
pub struct Layout {
    /// Per pherl edge (edge order), its pieces in driving order.
    pub pieces: Vec<Vec<Piece>>,
}

impl Layout {
    /// The layout of `ep`: edges split at every blockage start and end strictly inside
    /// them.
    pub fn of(ep: &Episode) -> Layout {
        let net = &ep.network;
        let mut cuts: Vec<Vec<f64>> = vec![Vec::new(); net.edge_count()];
        for b in &ep.config.blockages {
            if let Some(e) = net.lane(b.lane).edge {
                cuts[e.0 as usize].push(b.start);
                cuts[e.0 as usize].push(b.end());
            }
        }
        let pieces = net
            .edges()
            .iter()
            .zip(cuts)
            .map(|(e, mut c)| {
                c.retain(|&x| x > 0.05 && x < e.length - 0.05);
                c.sort_by(f64::total_cmp);
                c.dedup_by(|a, b| (*a - *b).abs() < 0.05);
                if c.is_empty() {
                    return vec![Piece {
                        name: e.name.clone(),
                        start: 0.0,
                        end: e.length,
                    }];
                }
                let mut bounds = vec![0.0];
                bounds.extend(c);
                bounds.push(e.length);
                bounds
                    .windows(2)
                    .enumerate()
                    .map(|(k, w)| Piece {
                        name: format!("{}#{k}", e.name),
                        start: w[0],
                        end: w[1],
                    })
                    .collect()
            })
            .collect();
        Layout { pieces }
    }

    /// The SUMO edges of a pherl route, in order.
    pub fn route(&self, route: &[EdgeId]) -> Vec<&str> {
        route
            .iter()
            .flat_map(|e| self.pieces[e.0 as usize].iter().map(|p| p.name.as_str()))
            .collect()
    }

    /// The SUMO edge and position there of position `pos` on pherl edge `e`.
    pub fn locate(&self, e: EdgeId, pos: f64) -> (usize, f64) {
        let ps = &self.pieces[e.0 as usize];
        let k = ps.iter().rposition(|p| pos >= p.start - 1e-9).unwrap_or(0);
        (k, pos - ps[k].start)
    }
}

/// SUMO's junction type for a pherl right-of-way rule (`Network`, per-link rows, has
/// none: [`export`] refuses such networks; `priority` is netconvert's default).
pub fn junction_type(rule: RightOfWay) -> &'static str {
    match rule {
        RightOfWay::Priority | RightOfWay::Network => "priority",
        RightOfWay::RightBeforeLeft => "right_before_left",
    }
}

/// The three plain-XML network files as text.
#[derive(Clone, Debug)]
pub struct PlainXml {
    /// `.nod.xml`.
    pub nodes: String,
    /// `.edg.xml`.
    pub edges: String,
    /// `.con.xml`.
    pub connections: String,
}

const HEADER: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

/// The plain XML of `net` with junctions of type `rule`, edges split as `layout` says.
pub fn plain_xml(net: &Network, rule: RightOfWay, layout: &Layout) -> PlainXml {
    let jt = junction_type(rule);
    let mut nodes = format!("{HEADER}<nodes>\n");
    for n in net.nodes() {
        let ty = if n.connections.is_empty() {
            String::new()
        } else {
            format!(" type=\"{jt}\"")
        };
        let _ = writeln!(
            nodes,
            "    <node id=\"{}\" x=\"{}\" y=\"{}\"{ty}/>",
            esc(&n.name),
            num(n.x),
            num(n.y)
        );
    }
    let mut edges = format!("{HEADER}<edges>\n");
    let mut conns = format!("{HEADER}<connections>\n");
    for (ei, e) in net.edges().iter().enumerate() {
        let ps = &layout.pieces[ei];
        let (a, b) = (
            &net.nodes()[e.from.0 as usize],
            &net.nodes()[e.to.0 as usize],
        );
        let node_at = |k: usize| -> String {
            if k == 0 {
                a.name.clone()
            } else if k == ps.len() {
                b.name.clone()
            } else {
                ps[k].name.clone()
            }
        };
        for (k, p) in ps.iter().enumerate().skip(1) {
            let f = p.start / e.length;
            let _ = writeln!(
                nodes,
                "    <node id=\"{}\" x=\"{}\" y=\"{}\" type=\"priority\"/>",
                esc(&p.name),
                num(a.x + f * (b.x - a.x)),
                num(a.y + f * (b.y - a.y))
            );
            for lane in 0..net.lane_count(EdgeId(ei as u32)) {
                let _ = writeln!(
                    conns,
                    "    <connection from=\"{}\" to=\"{}\" fromLane=\"{lane}\" toLane=\"{lane}\" length=\"0\"/>",
                    esc(&ps[k - 1].name),
                    esc(&p.name)
                );
            }
        }
        for (k, p) in ps.iter().enumerate() {
            let _ = writeln!(
                edges,
                "    <edge id=\"{}\" from=\"{}\" to=\"{}\" numLanes=\"{}\" speed=\"{}\" priority=\"{}\" length=\"{}\"/>",
                esc(&p.name),
                esc(&node_at(k)),
                esc(&node_at(k + 1)),
                net.lane_count(EdgeId(ei as u32)),
                num(e.speed),
                e.priority,
                num(p.end - p.start)
            );
        }
    }
    edges.push_str("</edges>\n");
    let last = |e: EdgeId| {
        layout.pieces[e.0 as usize]
            .last()
            .expect("a piece")
            .name
            .as_str()
    };
    let first = |e: EdgeId| layout.pieces[e.0 as usize][0].name.as_str();
    for c in net.connections() {
        let (f, t) = (net.lane(c.from_lane), net.lane(c.to_lane));
        let (fe, te) = (f.edge.expect("road lane"), t.edge.expect("road lane"));
        let _ = writeln!(
            conns,
            "    <connection from=\"{}\" to=\"{}\" fromLane=\"{}\" toLane=\"{}\" length=\"{}\"/>",
            esc(last(fe)),
            esc(first(te)),
            f.index,
            t.index,
            num(c.length)
        );
    }
    // Movements netconvert would guess but pherl does not have.
    for n in net.nodes() {
        for &i in &n.incoming {
            // netconvert guesses movements only for an edge without explicit ones.
            if n.outgoing.iter().any(|&o| net.connected(i, o)) {
                continue;
            }
            for &o in &n.outgoing {
                {
                    let _ = writeln!(
                        conns,
                        "    <delete from=\"{}\" to=\"{}\"/>",
                        esc(last(i)),
                        esc(first(o))
                    );
                }
            }
        }
    }
    conns.push_str("</connections>\n");
    nodes.push_str("</nodes>\n");
    PlainXml {
        nodes,
        edges,
        connections: conns,
    }
}

/// The `.rou.xml` of `ep` (see the module doc).
pub fn routes_xml(ep: &Episode, layout: &Layout) -> String {
    let d = &ep.demand;
    let mut s = format!("{HEADER}<routes>\n");
    let lc = match ep.config.lane_change_model {
        LaneChangeModel::Builtin => String::new(),
        // No lane changing of its own: what pherl does without commands.
        LaneChangeModel::Commanded | LaneChangeModel::None => {
            " lcStrategic=\"-1\" lcCooperative=\"-1\" lcSpeedGain=\"0\" lcKeepRight=\"0\"".into()
        }
    };
    for (i, t) in d.types.iter().enumerate() {
        // IDM does not dawdle; its own parameters follow the common ones.
        let (sigma, idm) = match t.car_follow {
            CarFollowModel::Krauss => (t.sigma.unwrap_or(ep.config.sigma), String::new()),
            CarFollowModel::Idm { delta, stepping } => (
                0.0,
                format!(" delta=\"{}\" stepping=\"{}\"", num(delta), num(stepping)),
            ),
        };
        let _ = writeln!(
            s,
            "    <vType id=\"{}\" vClass=\"passenger\" carFollowModel=\"{}\" accel=\"{}\" decel=\"{}\" sigma=\"{}\" tau=\"{}\"{idm} length=\"{}\" minGap=\"{}\" maxSpeed=\"{}\" speedFactor=\"1\" speedDev=\"0\" laneChangeModel=\"LC2013\"{lc}/>",
            type_name(i),
            t.car_follow.sumo_name(),
            num(t.accel),
            num(t.decel),
            num(sigma),
            num(t.tau),
            num(t.length),
            num(t.min_gap),
            num(t.max_speed)
        );
    }
    for (i, r) in d.routes.iter().enumerate() {
        let _ = writeln!(
            s,
            "    <route id=\"r{i}\" edges=\"{}\"/>",
            esc(&layout.route(r).join(" "))
        );
    }
    let mut order: Vec<usize> = (0..d.departures.len()).collect();
    order.sort_by(|&a, &b| {
        d.departures[a]
            .time
            .total_cmp(&d.departures[b].time)
            .then(a.cmp(&b))
    });
    for i in order {
        let dep = &d.departures[i];
        let route = &d.routes[dep.route.0 as usize];
        let (pos, embedded) = match dep.pos {
            // pherl's "back at the lane start"; SUMO's `base` would put the front at
            // length + 0.1 m.
            None => (num(d.types[dep.vtype.0 as usize].length), None),
            Some(p) => {
                let (k, local) = layout.locate(route[0], p);
                if k == 0 {
                    (num(p), None)
                } else {
                    let mut edges = layout.route(route);
                    edges.drain(..k);
                    (num(local), Some(edges.join(" ")))
                }
            }
        };
        let route_attr = if embedded.is_some() {
            String::new()
        } else {
            format!(" route=\"r{}\"", dep.route.0)
        };
        let head = format!(
            "    <vehicle id=\"{i}\" type=\"{}\"{route_attr} depart=\"{}\" departLane=\"{}\" departSpeed=\"{}\" departPos=\"{pos}\"",
            type_name(dep.vtype.0 as usize),
            num(dep.time),
            dep.lane,
            num(dep.speed)
        );
        match embedded {
            None => {
                let _ = writeln!(s, "{head}/>");
            }
            Some(edges) => {
                let _ = writeln!(
                    s,
                    "{head}>\n        <route edges=\"{}\"/>\n    </vehicle>",
                    esc(&edges)
                );
            }
        }
    }
    s.push_str("</routes>\n");
    s
}

/// SUMO's id of pherl vehicle type `i`.
pub fn type_name(i: usize) -> String {
    if i == 0 {
        "pherl".into()
    } else {
        format!("pherl{i}")
    }
}

/// The `.add.xml` with the blockages as lane closures, `None` without blockages.
pub fn additional_xml(ep: &Episode, layout: &Layout) -> Option<String> {
    if ep.config.blockages.is_empty() {
        return None;
    }
    let net = &ep.network;
    let mut s = format!("{HEADER}<additional>\n");
    for (i, b) in ep.config.blockages.iter().enumerate() {
        let lane = net.lane(b.lane);
        let e = lane.edge.expect("blockages are on road lanes");
        let ps = &layout.pieces[e.0 as usize];
        let closed: Vec<&Piece> = ps
            .iter()
            .filter(|p| p.start >= b.start - 0.06 && p.end <= b.end() + 0.06)
            .collect();
        let upto = ps
            .iter()
            .take_while(|p| p.start < b.end() - 0.06)
            .map(|p| esc(&p.name))
            .collect::<Vec<_>>()
            .join(" ");
        // SUMO applies a closure only at an interval begin that falls on a step (a
        // fractional begin is silently never reached): round both ends up to steps,
        // which is when pherl's blockage switches (active at a step start t >= from).
        let dt = ep.config.step_length;
        let on_step = |t: f64| ((t / dt) - 1e-9).ceil().max(0.0) * dt;
        let begin = on_step(b.from);
        let end = on_step(b.until.unwrap_or(ep.end_time())).max(begin + dt);
        let _ = writeln!(
            s,
            "    <!-- pherl blockage {i}: lane {} from {} m to {} m, from t = {} s {} -->",
            crate::lane_name(&net.edge(e).name, lane.index),
            num(b.start),
            num(b.end()),
            num(b.from),
            match b.until {
                Some(u) => format!("until t = {} s", num(u)),
                None => "to the end".to_string(),
            }
        );
        let _ = writeln!(s, "    <rerouter id=\"blockage{i}\" edges=\"{upto}\">");
        let _ = writeln!(
            s,
            "        <interval begin=\"{}\" end=\"{}\">",
            num(begin),
            num(end)
        );
        for p in closed {
            let _ = writeln!(
                s,
                "            <closingLaneReroute id=\"{}\" allow=\"authority\"/>",
                esc(&crate::lane_name(&p.name, lane.index))
            );
        }
        s.push_str("        </interval>\n    </rerouter>\n");
    }
    s.push_str("</additional>\n");
    Some(s)
}

/// The files of an export (names relative to `dir`).
#[derive(Clone, Debug)]
pub struct ExportFiles {
    /// Folder.
    pub dir: PathBuf,
    /// Common stem of the file names.
    pub stem: String,
    /// What the export cannot match exactly (printed by the CLI and `compare`).
    pub notes: Vec<String>,
    /// Whether there is an `.add.xml`.
    pub has_additional: bool,
}

impl ExportFiles {
    /// `dir/STEM.EXT`.
    pub fn path(&self, ext: &str) -> PathBuf {
        self.dir.join(self.file(ext))
    }
    /// `STEM.EXT`.
    pub fn file(&self, ext: &str) -> String {
        format!("{}.{ext}", self.stem)
    }
    /// The `netconvert` arguments that build `STEM.net.xml` (run in `dir`).
    pub fn netconvert_args(&self) -> Vec<String> {
        vec![
            "--node-files".into(),
            self.file("nod.xml"),
            "--edge-files".into(),
            self.file("edg.xml"),
            "--connection-files".into(),
            self.file("con.xml"),
            "-o".into(),
            self.file("net.xml"),
        ]
    }
}

/// The `.sumocfg` for `files`.
pub fn sumocfg(ep: &Episode, files: &ExportFiles) -> String {
    let add = if files.has_additional {
        format!(
            "\n        <additional-files value=\"{}\"/>",
            esc(&files.file("add.xml"))
        )
    } else {
        String::new()
    };
    // SUMO's seed is an int.
    let seed = ep.config.seed % (i32::MAX as u64);
    format!(
        "{HEADER}<!-- pherl episode `{}` (seed {}): build {} with netconvert from the .nod, .edg and .con files, then run sumo -c {} -->\n<configuration>\n    <input>\n        <net-file value=\"{}\"/>\n        <route-files value=\"{}\"/>{add}\n    </input>\n    <time>\n        <begin value=\"0\"/>\n        <end value=\"{}\"/>\n        <step-length value=\"{}\"/>\n    </time>\n    <processing>\n        <time-to-teleport value=\"-1\"/>\n    </processing>\n    <random_number>\n        <seed value=\"{seed}\"/>\n    </random_number>\n    <output>\n        <tripinfo-output value=\"{}\"/>\n        <tripinfo-output.write-unfinished value=\"true\"/>\n        <lanechange-output value=\"{}\"/>\n        <fcd-output value=\"{}\"/>\n        <statistic-output value=\"{}\"/>\n    </output>\n    <report>\n        <no-step-log value=\"true\"/>\n    </report>\n</configuration>\n",
        comment(&ep.name),
        ep.seed,
        comment(&files.file("net.xml")),
        comment(&files.file("sumocfg")),
        esc(&files.file("net.xml")),
        esc(&files.file("rou.xml")),
        num(ep.end_time()),
        num(ep.config.step_length),
        esc(&files.file("tripinfo.xml")),
        esc(&files.file("lanechange.xml")),
        esc(&files.file("fcd.xml")),
        esc(&files.file("stats.xml")),
    )
}

/// What SUMO runs differently from pherl on this episode, in words.
pub fn notes(ep: &Episode) -> Vec<String> {
    let mut n = Vec::new();
    if !ep.config.blockages.is_empty() {
        n.push(
            "blockage: SUMO closes the lane over the blocked stretch (closingLaneReroute: vehicles plan to leave it \
             from the start of the edge and must not enter it); pherl's blockage is a standing obstacle at the \
             stretch's start"
                .into(),
        );
    }
    // IDM does not dawdle: only Krauss types draw.
    let krauss = ep
        .demand
        .types
        .iter()
        .any(|t| t.car_follow == CarFollowModel::Krauss);
    if krauss
        && (ep.config.sigma > 0.0 || ep.demand.types.iter().any(|t| t.sigma.unwrap_or(0.0) > 0.0))
    {
        n.push(
            "sigma > 0: the two simulators draw different random numbers, so the runs agree only statistically".into(),
        );
    }
    if matches!(ep.config.lane_change_model, LaneChangeModel::Builtin)
        && ep.network.edges().iter().any(|e| {
            let id = ep.network.edge_by_name(&e.name).expect("own edge");
            ep.network.lane_count(id) > 1
        })
    {
        n.push("lane changing: SUMO's LC2013 vs pherl's built-in rule model".into());
    }
    n
}

/// Writes the export of `ep` to `dir` (created if missing) with file stem `stem`, a plain
/// file name: the files are `dir/stem.*`, so a stem with a path in it (`../../x`) is
/// refused rather than written outside `dir`.
pub fn export(ep: &Episode, dir: &Path, stem: &str) -> Result<ExportFiles> {
    if stem.is_empty() || stem.contains(['/', '\\']) || stem == "." || stem == ".." {
        return Err(SumoError::Other(format!(
            "the file stem must be a plain file name without `/` (the files are DIR/STEM.*), got `{stem}`"
        )));
    }
    if ep.right_of_way() == RightOfWay::Network || !ep.network.traffic_lights().is_empty() {
        return Err(SumoError::Other(
            "a network with per-link right of way or traffic lights (imported from SUMO) is not exported: run SUMO on its own files (`pherl sumo compare FILE.sumocfg`)".into(),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| SumoError::io(dir, e))?;
    let layout = Layout::of(ep);
    let plain = plain_xml(&ep.network, ep.right_of_way(), &layout);
    let add = additional_xml(ep, &layout);
    let files = ExportFiles {
        dir: dir.to_path_buf(),
        stem: stem.to_string(),
        notes: notes(ep),
        has_additional: add.is_some(),
    };
    let write = |ext: &str, text: &str| {
        let p = files.path(ext);
        std::fs::write(&p, text).map_err(|e| SumoError::io(&p, e))
    };
    write("nod.xml", &plain.nodes)?;
    write("edg.xml", &plain.edges)?;
    write("con.xml", &plain.connections)?;
    write("rou.xml", &routes_xml(ep, &layout))?;
    if let Some(a) = &add {
        write("add.xml", a)?;
    } else {
        let p = files.path("add.xml");
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| SumoError::io(&p, e))?;
        }
    }
    write("sumocfg", &sumocfg(ep, &files))?;
    Ok(files)
}

/// Runs `netconvert` on an export; returns the path of `STEM.net.xml`.
pub fn build_net(files: &ExportFiles, netconvert: &Path) -> Result<PathBuf> {
    let args = files.netconvert_args();
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    crate::tools::run(netconvert, &args, &files.dir)?;
    Ok(files.path("net.xml"))
}
