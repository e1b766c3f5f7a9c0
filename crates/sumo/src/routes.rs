//! Import of SUMO demand (`.rou.xml`, and the demand parts of additional files) into
//! pherl's network description ([`NetworkFile`]): vehicle types, routes, vehicles and
//! flows, checked against the file's network, read as `sumo` reads them. The network
//! itself is [`crate::import::import_net`]'s.
//!
//! Read (everything else is refused with the file, line and element):
//! - `<vType>`: Krauss, SUMO 1.28's defaults of its `vClass` (passenger when none). Road
//!   vehicles (passenger, private, taxi, bus, coach, delivery, truck, trailer, emergency,
//!   motorcycle, moped, evehicle, army, authority, vip, hov, custom1/2) drive as pherl's
//!   cars do, on the lanes open to cars; a vehicle of any other class (bicycle,
//!   pedestrian, rail, ship…) is refused where it is used, not where its type is defined.
//! - `<vTypeDistribution>` (`<vType probability>` children, or `vTypes`/`probabilities`):
//!   each vehicle takes the member picked by a hash of its id (weighted by the
//!   probabilities; deterministic, the same on every run), a flow the member of the
//!   flow's id (pherl's flow has one type).
//! - `<route id edges>`; `<routeDistribution>` (children `<route … probability>` or
//!   `<route refId>`, or `routes`/`probabilities`), top level or inside a vehicle: picked
//!   per vehicle by a hash of its id, as for types.
//! - `<vehicle>`, `<flow>` and `<trip>`: the route from a `route` attribute or child, or
//!   routed as SUMO does from `from`/`to` (and `via`, in order) by free-flow travel time
//!   ([`pherl_traffic::Router`]); `fromTaz`/`toTaz` (where `from`/`to` are not given)
//!   with a `<taz>` read before (its `edges`, or `<tazSource>`/`<tazSink>` children of
//!   weight > 0): the source and sink edges of the fastest of their combinations (SUMO
//!   joins a TAZ's edges to one virtual source and sink at no cost and routes through
//!   them, which picks that combination too; ties go to the first in the file). An
//!   unreachable destination is an error, as in SUMO.
//! - `<flow>`: `begin`, `end`, `number`, `period` or `vehsPerHour`, or `probability`: a
//!   Bernoulli draw each second from `begin` up to `end` (or the run's end), from a RNG
//!   seeded with the run's seed and the flow's id ([`RouteReader::seed`]; without a
//!   seed a random flow is refused).
//! - `departLane`: an index, `first` (0: lanes closed to cars are not modelled), `best`
//!   and none (SUMO's default): `BEST_LANE`, the best lane with the most room at
//!   insertion; `free`, `allowed`, `random`, `random_free` (pherl inserts on one given
//!   lane, chosen here once): among the lanes with the most connections toward the
//!   route's next edge (every lane on a one-edge route), the one picked by a hash of the
//!   vehicle's id, which spreads successive vehicles over the equally good lanes as
//!   SUMO's least-occupied choice does (a flow: by its id, one lane for all of it).
//! - `departSpeed`: a number, `max`/`desired` (the lane's limit capped at the type's
//!   maxSpeed: pherl has no speed factor), `speedLimit`, `random` (uniform in
//!   `[0, max]` by a hash of the id), `avg` and `last` (`max`: what SUMO gives on an
//!   empty lane).
//! - `departPos`: a number (negative: from the edge's end), `base`, `random`, `free`,
//!   `random_free` (uniform along the edge by a hash of the id; SUMO's `free` retries
//!   random places until one is free, pherl's insertion waits at the one place), `last`
//!   (`base`: behind the queue).
//! - `<taz>`; `<routes>` nested in an additional file; outputs and detectors of
//!   additional files (`e1Detector`, `inductionLoop`, `e2Detector`, `laneAreaDetector`,
//!   `e3Detector`, `entryExitDetector`, `edgeData`, `laneData`, `routeProbe`, `poly`,
//!   `poi`) change no driving and are skipped.
//!
//! `speedDev`/`speedFactor`, and attributes that change SUMO's driving that pherl has no
//! model of, are warned of. Persons, containers, stops, rerouters and other
//! infrastructure are refused.

use std::collections::HashMap;

use pherl_traffic::{BEST_LANE, CarFollowModel, EdgeId, Network, Router};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::import::warn_unmodelled;
use crate::netfile::{FlowDesc, NetworkFile, RouteDesc, TypeDesc, VehicleDesc};
use crate::xml::{El, parse};

/// Reads a `.rou.xml` (`name` for messages) into `file`'s demand, checking the routes
/// against its network. Returns warnings. Random flows need a seed: use a
/// [`RouteReader`] with [`RouteReader::seed`] (which also keeps TAZs and distributions
/// from one file to the next).
pub fn import_routes(name: &str, text: &str, file: &mut NetworkFile) -> Result<Vec<String>> {
    RouteReader::new(file)?.read(name, text, file)
}

/// What a type means to the import: its speed cap, length, and why a vehicle of it
/// cannot be driven (a class pherl does not drive).
#[derive(Clone, Debug)]
struct TypeInfo {
    max_speed: f64,
    length: f64,
    refused: Option<String>,
}

#[derive(Clone, Debug, Default)]
struct Taz {
    sources: Vec<EdgeId>,
    sinks: Vec<EdgeId>,
}

/// Reads SUMO demand files one after another into one [`NetworkFile`], keeping what
/// later files may refer to (types, distributions, routes, TAZs) and the router.
pub struct RouteReader {
    net: Network,
    router: Router,
    seed: Option<u64>,
    end: Option<f64>,
    types: HashMap<String, TypeInfo>,
    type_dists: HashMap<String, Vec<(String, f64)>>,
    routes: HashMap<String, Vec<EdgeId>>,
    route_dists: HashMap<String, Vec<(String, f64)>>,
    tazs: HashMap<String, Taz>,
    routed: HashMap<(Vec<u32>, u64), String>,
    anon: usize,
    need_default: bool,
}

/// FNV-1a of `salt` then `s`, mixed (splitmix64): a stable per-id draw.
fn hash(salt: &str, s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in salt.bytes().chain([0u8]).chain(s.bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// A uniform number in `[0, 1)` from [`hash`].
fn unit(salt: &str, s: &str) -> f64 {
    (hash(salt, s) >> 11) as f64 / (1u64 << 53) as f64
}

/// The member of a weighted list picked by `u` in `[0, 1)`.
fn pick(members: &[(String, f64)], u: f64) -> &str {
    let total: f64 = members.iter().map(|m| m.1).sum();
    let mut x = u * total;
    for (m, w) in members {
        if x < *w {
            return m;
        }
        x -= w;
    }
    &members[members.len() - 1].0
}

/// SUMO 1.28's defaults of a vehicle class (length, minGap, maxSpeed, accel, decel,
/// speedDev), for the classes pherl drives; `None` for the others.
fn class_defaults(c: &str) -> Option<(f64, f64, f64, f64, f64, f64)> {
    Some(match c {
        "passenger" | "private" | "evehicle" | "vip" | "hov" | "custom1" | "custom2" => {
            (5.0, 2.5, 55.56, 2.6, 4.5, 0.1)
        }
        "taxi" => (5.0, 2.5, 55.56, 2.6, 4.5, 0.05),
        "army" | "authority" => (5.0, 2.5, 55.56, 2.6, 4.5, 0.0),
        "bus" => (12.0, 2.5, 27.78, 1.2, 4.0, 0.0),
        "coach" => (14.0, 2.5, 27.78, 2.0, 4.0, 0.05),
        "delivery" => (6.5, 2.5, 55.56, 2.6, 4.5, 0.05),
        "emergency" => (6.5, 2.5, 55.56, 2.6, 4.5, 0.0),
        "truck" => (7.1, 2.5, 36.11, 1.3, 4.0, 0.05),
        "trailer" => (16.5, 2.5, 36.11, 1.1, 4.0, 0.05),
        "motorcycle" => (2.2, 2.5, 55.56, 6.0, 10.0, 0.1),
        "moped" => (2.1, 2.5, 16.67, 1.1, 7.0, 0.1),
        _ => return None,
    })
}

/// A list attribute (`a b c` or `a,b,c`).
fn list(s: &str) -> Vec<&str> {
    s.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|x| !x.is_empty())
        .collect()
}

/// Members of a distribution from `names`/`probabilities` attributes.
fn weighted(el: &El, names: &str, probs: Option<&str>) -> Result<Vec<(String, f64)>> {
    let n = list(names);
    let p: Vec<f64> = match probs {
        None => vec![1.0; n.len()],
        Some(p) => list(p)
            .iter()
            .map(|x| x.parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| el.invalid(format!("probabilities=\"{p}\" are not numbers")))?,
    };
    if p.len() != n.len() {
        return Err(el.invalid(format!("{} names but {} probabilities", n.len(), p.len())));
    }
    Ok(n.into_iter().map(String::from).zip(p).collect())
}

fn check_dist(el: &El, m: &[(String, f64)]) -> Result<()> {
    if m.is_empty() {
        return Err(el.invalid("a distribution without members"));
    }
    if m.iter().any(|x| !(x.1.is_finite() && x.1 >= 0.0)) || m.iter().all(|x| x.1 == 0.0) {
        return Err(el.invalid("probabilities must be >= 0, and one > 0"));
    }
    Ok(())
}

/// How a vehicle element departs (a flow's for all of its vehicles).
struct Depart {
    lane: u32,
    speed: f64,
    pos: Option<f64>,
}

impl RouteReader {
    /// A reader for demand on `file`'s network (its types and routes known).
    pub fn new(file: &NetworkFile) -> Result<RouteReader> {
        let net = Network::from_desc(&file.network)?;
        let mut routes = HashMap::new();
        for r in &file.routes {
            let ids = r.edges.iter().filter_map(|e| net.edge_by_name(e)).collect();
            routes.insert(r.id.clone(), ids);
        }
        Ok(RouteReader {
            router: Router::new(&net),
            types: file
                .vehicle_types
                .iter()
                .map(|t| {
                    (
                        t.id.clone(),
                        TypeInfo {
                            max_speed: t.max_speed,
                            length: t.length,
                            refused: None,
                        },
                    )
                })
                .collect(),
            net,
            seed: None,
            end: None,
            type_dists: HashMap::new(),
            routes,
            route_dists: HashMap::new(),
            tazs: HashMap::new(),
            routed: HashMap::new(),
            anon: 0,
            need_default: false,
        })
    }

    /// The seed of random flows' draws (`probability`): the run's seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = Some(seed);
        self
    }

    /// The end of the run (s): random flows without an `end` stop there, and none
    /// draws past it.
    pub fn end(mut self, end: f64) -> Self {
        self.end = Some(end);
        self
    }

    /// Reads one routes or additional file (`name` for messages) into `file`. Returns
    /// warnings.
    pub fn read(&mut self, name: &str, text: &str, file: &mut NetworkFile) -> Result<Vec<String>> {
        let f = parse(name, text)?;
        let root = El::new(&f, f.doc.root_element());
        if !matches!(
            root.tag(),
            "routes" | "additional" | "additionals" | "tazs" | "flows"
        ) {
            return Err(root.invalid(
                "expected SUMO routes (<routes> root element) or additionals (<additional>)",
            ));
        }
        let mut warnings = Vec::new();
        self.children(&root, file, &mut warnings)?;
        if self.need_default && !self.types.contains_key("DEFAULT_VEHTYPE") {
            file.vehicle_types
                .push(TypeDesc::sumo_default("DEFAULT_VEHTYPE"));
            self.types.insert(
                "DEFAULT_VEHTYPE".into(),
                TypeInfo {
                    max_speed: 55.56,
                    length: 5.0,
                    refused: None,
                },
            );
            warnings.push(
                "vehicles without a type use SUMO's default passenger car (accel 2.6, decel 4.5, sigma 0.5, without its speed deviation)".into(),
            );
        }
        Ok(warnings)
    }

    fn children(&mut self, root: &El, file: &mut NetworkFile, w: &mut Vec<String>) -> Result<()> {
        for el in root.children() {
            match el.tag() {
                "vType" => self.vtype(&el, file, w).map(|_| ())?,
                "vTypeDistribution" => self.vtype_dist(&el, file, w)?,
                "route" => {
                    let r = self.route(&el, None)?;
                    file.routes.push(r);
                }
                "routeDistribution" => {
                    let id = el.req("id")?.to_string();
                    let m = self.route_dist(&el, &id, file)?;
                    self.route_dists.insert(id, m);
                }
                "vehicle" | "flow" | "trip" => self.vehicle(&el, file)?,
                "taz" => self.taz(&el)?,
                "routes" | "tazs" => self.children(&el, file, w)?,
                "person" | "personFlow" | "container" | "containerFlow" => {
                    return Err(el.unsupported(format!("{}s are not modelled by pherl", el.tag())));
                }
                "param"
                | "e1Detector"
                | "inductionLoop"
                | "e2Detector"
                | "laneAreaDetector"
                | "e3Detector"
                | "entryExitDetector"
                | "instantInductionLoop"
                | "edgeData"
                | "laneData"
                | "routeProbe"
                | "poly"
                | "poi" => {}
                "tlLogic" => {
                    return Err(el.unsupported(
                        "traffic light programs in additional files are not read by pherl (the network's own static, actuated and delay_based programs are used): drop the file or put the program in the .net.xml",
                    ));
                }
                "WAUT" | "wautSwitch" | "wautJunction" => {
                    return Err(el.unsupported(
                        "WAUT switching between traffic-light programs is not modelled by pherl (each light runs the program of its .net.xml)",
                    ));
                }
                other => {
                    return Err(el.unsupported(format!(
                        "element <{other}> is not part of what pherl imports (demand: vType, vTypeDistribution, route, routeDistribution, vehicle, trip, flow, taz)"
                    )));
                }
            }
        }
        Ok(())
    }

    fn vtype(&mut self, el: &El, file: &mut NetworkFile, w: &mut Vec<String>) -> Result<String> {
        let (t, info) = read_vtype(el, w)?;
        let id = t.id.clone();
        self.types.insert(id.clone(), info);
        file.vehicle_types.push(t);
        Ok(id)
    }

    fn vtype_dist(&mut self, el: &El, file: &mut NetworkFile, w: &mut Vec<String>) -> Result<()> {
        let id = el.req("id")?.to_string();
        let mut m = match el.opt("vTypes") {
            Some(v) => weighted(el, v, el.opt("probabilities"))?,
            None => Vec::new(),
        };
        for c in el.children() {
            match c.tag() {
                "vType" => {
                    let p = c.opt_f64("probability")?.unwrap_or(1.0);
                    let t = self.vtype(&c, file, w)?;
                    m.push((t, p));
                }
                "param" => {}
                other => {
                    return Err(c.unsupported(format!(
                        "element <{other}> inside a vTypeDistribution is not read"
                    )));
                }
            }
        }
        for (t, _) in &m {
            if !self.types.contains_key(t) {
                return Err(el.invalid(format!("vType `{t}` is not defined before")));
            }
        }
        check_dist(el, &m)?;
        self.type_dists.insert(id, m);
        Ok(())
    }

    fn route(&mut self, el: &El, anon_id: Option<String>) -> Result<RouteDesc> {
        let r = read_route(el, &self.net, anon_id)?;
        let ids = r
            .edges
            .iter()
            .filter_map(|e| self.net.edge_by_name(e))
            .collect();
        self.routes.insert(r.id.clone(), ids);
        Ok(r)
    }

    fn route_dist(
        &mut self,
        el: &El,
        id: &str,
        file: &mut NetworkFile,
    ) -> Result<Vec<(String, f64)>> {
        let mut m = match el.opt("routes") {
            Some(v) => weighted(el, v, el.opt("probabilities"))?,
            None => Vec::new(),
        };
        for (k, c) in el.children().enumerate() {
            match c.tag() {
                "route" => {
                    let p = c.opt_f64("probability")?.unwrap_or(1.0);
                    if let Some(r) = c.opt("refId") {
                        m.push((r.to_string(), p));
                    } else {
                        let rid = c
                            .opt("id")
                            .map_or_else(|| format!("{id}#{k}"), |s| s.to_string());
                        let r = self.route(&c, Some(rid))?;
                        m.push((r.id.clone(), p));
                        file.routes.push(r);
                    }
                }
                "param" => {}
                other => {
                    return Err(c.unsupported(format!(
                        "element <{other}> inside a routeDistribution is not read"
                    )));
                }
            }
        }
        for (r, _) in &m {
            if !self.routes.contains_key(r) {
                return Err(el.invalid(format!("route `{r}` is not defined before")));
            }
        }
        check_dist(el, &m)?;
        Ok(m)
    }

    fn taz(&mut self, el: &El) -> Result<()> {
        let id = el.req("id")?.to_string();
        let mut t = Taz::default();
        let edge = |e: &str| {
            self.net
                .edge_by_name(e)
                .ok_or_else(|| el.invalid(format!("unknown edge `{e}`")))
        };
        if let Some(es) = el.opt("edges") {
            for e in list(es) {
                let e = edge(e)?;
                t.sources.push(e);
                t.sinks.push(e);
            }
        }
        for c in el.children() {
            let to = match c.tag() {
                "tazSource" => &mut t.sources,
                "tazSink" => &mut t.sinks,
                "param" => continue,
                other => {
                    return Err(
                        c.unsupported(format!("element <{other}> inside a taz is not read"))
                    );
                }
            };
            if c.opt_f64("weight")?.unwrap_or(1.0) > 0.0 {
                let e = c.req("id")?;
                to.push(
                    self.net
                        .edge_by_name(e)
                        .ok_or_else(|| c.invalid(format!("unknown edge `{e}`")))?,
                );
            }
        }
        self.tazs.insert(id, t);
        Ok(())
    }

    /// The route of `edges` under a name (one route per distinct edge list and speed
    /// cap; `hint` names a new one).
    fn routed_name(
        &mut self,
        key: (Vec<u32>, u64),
        route: Vec<EdgeId>,
        hint: &str,
        file: &mut NetworkFile,
    ) -> String {
        if let Some(r) = self.routed.get(&key) {
            return r.clone();
        }
        let mut name = format!("{hint}!route");
        while self.routes.contains_key(&name) {
            self.anon += 1;
            name = format!("{hint}!route{}", self.anon);
        }
        file.routes.push(RouteDesc {
            id: name.clone(),
            edges: route
                .iter()
                .map(|e| self.net.edge(*e).name.clone())
                .collect(),
        });
        self.routes.insert(name.clone(), route);
        self.routed.insert(key, name.clone());
        name
    }

    /// Routes `el` from `from`/`to`/`via` or its TAZs; `None` if it has neither.
    fn route_trip(
        &mut self,
        el: &El,
        id: &str,
        vmax: f64,
        file: &mut NetworkFile,
    ) -> Result<Option<String>> {
        for k in [
            "fromJunction",
            "toJunction",
            "fromXY",
            "toXY",
            "fromLonLat",
            "toLonLat",
        ] {
            if el.opt(k).is_some() {
                return Err(el.unsupported(format!(
                    "`{k}`: pherl routes from and to edges (from/to) or TAZs (fromTaz/toTaz)"
                )));
            }
        }
        let edge = |k: &str| -> Result<Option<EdgeId>> {
            match el.opt(k) {
                None => Ok(None),
                Some(e) => self
                    .net
                    .edge_by_name(e)
                    .map(Some)
                    .ok_or_else(|| el.invalid(format!("{k}=\"{e}\": unknown edge"))),
            }
        };
        let (from, to) = (edge("from")?, edge("to")?);
        let via = match el.opt("via") {
            None => Vec::new(),
            Some(v) => list(v)
                .into_iter()
                .map(|e| {
                    self.net
                        .edge_by_name(e)
                        .ok_or_else(|| el.invalid(format!("via: unknown edge `{e}`")))
                })
                .collect::<Result<Vec<_>>>()?,
        };
        let taz = |k: &str, sources: bool| -> Result<Option<Vec<EdgeId>>> {
            match el.opt(k) {
                None => Ok(None),
                Some(t) => match self.tazs.get(t) {
                    None => Err(el.invalid(format!("{k}=\"{t}\": no <taz id=\"{t}\"> read before (give the TAZ file first, e.g. as an additional file)"))),
                    Some(z) => {
                        let v = if sources { &z.sources } else { &z.sinks };
                        if v.is_empty() {
                            return Err(el.invalid(format!("{k}=\"{t}\": the TAZ has no {}", if sources { "source edges" } else { "sink edges" })));
                        }
                        Ok(Some(v.clone()))
                    }
                },
            }
        };
        let froms = match from {
            Some(f) => vec![f],
            None => taz("fromTaz", true)?.unwrap_or_default(),
        };
        let tos = match to {
            Some(t) => vec![t],
            None => taz("toTaz", false)?.unwrap_or_default(),
        };
        if froms.is_empty() && tos.is_empty() && via.is_empty() {
            return Ok(None);
        }
        if froms.is_empty() || tos.is_empty() {
            return Err(
                el.invalid("a trip needs both ends: from and to (edges) or fromTaz and toTaz")
            );
        }
        let mut best: Option<(f64, Vec<EdgeId>)> = None;
        for &f in &froms {
            for &t in &tos {
                if let Some(r) = self.router.route_capped(f, t, &via, vmax) {
                    let c = self.router.travel_time(&r, vmax).unwrap_or(f64::INFINITY);
                    if best.as_ref().is_none_or(|b| c < b.0) {
                        best = Some((c, r));
                    }
                }
            }
        }
        let Some((_, r)) = best else {
            let n = |v: &[EdgeId]| {
                v.iter()
                    .map(|e| format!("'{}'", self.net.edge(*e).name))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let via = if via.is_empty() {
                String::new()
            } else {
                format!(" via {}", n(&via))
            };
            return Err(el.invalid(format!(
                "No connection between edge {} and edge {}{via} found (as SUMO says: the destination cannot be reached)",
                n(&froms),
                n(&tos)
            )));
        };
        let key = (r.iter().map(|e| e.0).collect(), vmax.to_bits());
        Ok(Some(self.routed_name(key, r, id, file)))
    }

    fn vehicle(&mut self, el: &El, file: &mut NetworkFile) -> Result<()> {
        let tag = el.tag();
        let id = el.req("id")?.to_string();
        // Its type (a distribution's member picked by the id).
        let vtype = match el.opt("type") {
            None | Some("DEFAULT_VEHTYPE") => {
                self.need_default = true;
                "DEFAULT_VEHTYPE".to_string()
            }
            Some(t) if self.types.contains_key(t) => t.to_string(),
            Some(t) if self.type_dists.contains_key(t) => {
                pick(&self.type_dists[t], unit("vType", &id)).to_string()
            }
            Some(t) => return Err(el.invalid(format!("type=\"{t}\" is not defined before"))),
        };
        let info = self.types.get(&vtype).cloned().unwrap_or(TypeInfo {
            max_speed: 55.56,
            length: 5.0,
            refused: None,
        });
        if let Some(why) = &info.refused {
            return Err(el.unsupported(format!("type `{vtype}`: {why}")));
        }
        // Its route.
        let mut route = None;
        for c in el.children() {
            match c.tag() {
                "route" => {
                    self.anon += 1;
                    let r = self.route(&c, Some(format!("{id}!route{}", self.anon)))?;
                    route = Some(r.id.clone());
                    file.routes.push(r);
                }
                "routeDistribution" => {
                    self.anon += 1;
                    let did = format!("{id}!dist{}", self.anon);
                    let m = self.route_dist(&c, &did, file)?;
                    route = Some(pick(&m, unit("route", &id)).to_string());
                }
                "param" => {}
                "stop" => return Err(c.unsupported("stops are not modelled by pherl")),
                other => {
                    return Err(c.unsupported(format!(
                        "element <{other}> inside a {tag} is not modelled by pherl"
                    )));
                }
            }
        }
        if route.is_none() {
            route = match el.opt("route") {
                Some(r) if self.routes.contains_key(r) => Some(r.to_string()),
                Some(r) if self.route_dists.contains_key(r) => {
                    Some(pick(&self.route_dists[r], unit("route", &id)).to_string())
                }
                Some(r) => return Err(el.invalid(format!("route=\"{r}\" is not defined before"))),
                None => None,
            };
        }
        if route.is_none() {
            route = self.route_trip(el, &id, info.max_speed, file)?;
        }
        let Some(route) = route else {
            return Err(el.invalid(format!(
                "a {tag} needs a route: a `route` attribute or child, or from/to edges (or fromTaz/toTaz)"
            )));
        };
        let edges = self.routes.get(&route).cloned().unwrap_or_default();
        if edges.is_empty() {
            return Err(el.invalid(format!("route `{route}` has no known edges")));
        }
        let d = self.depart(el, &id, &edges, &info)?;
        if let Some(a) = el.opt("arrivalPos")
            && a != "max"
        {
            return Err(el.unsupported(format!(
                "arrivalPos=\"{a}\": pherl's vehicles leave at the end of their route"
            )));
        }
        let vtype = Some(vtype);
        if tag == "flow" {
            if let Some(p) = el.opt("probability") {
                return self.random_flow(el, id, p, route, vtype, d, file);
            }
            file.flows
                .push(read_flow(el, id, route, vtype, d.lane, d.speed, d.pos)?);
        } else {
            let s = el.req("depart")?;
            let depart = s
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| {
                    el.unsupported(format!(
                        "depart=\"{s}\": pherl needs a departure time in seconds"
                    ))
                })?;
            file.vehicles.push(VehicleDesc {
                id,
                depart,
                route,
                vtype,
                lane: d.lane,
                speed: d.speed,
                pos: d.pos,
            });
        }
        Ok(())
    }

    fn depart(&self, el: &El, id: &str, route: &[EdgeId], info: &TypeInfo) -> Result<Depart> {
        let net = &self.net;
        let e = route[0];
        let name = &net.edge(e).name;
        let lanes = net.lane_count(e);
        let lane = match el.opt("departLane") {
            // SUMO's default for a vehicle without departLane is "best" (observed in
            // SUMO 1.28: every trip starts on a lane of its route's best lanes).
            None | Some("best") => BEST_LANE,
            Some("first") => 0,
            Some(s @ ("free" | "allowed" | "random" | "random_free")) => {
                // Lanes by their number of connections toward the next edge.
                let score = |k: u32| -> usize {
                    let (Some(next), Some(l)) = (route.get(1), net.lane_id(e, k)) else {
                        return 1;
                    };
                    net.lane_connections(l)
                        .filter(|&c| net.lane(net.connection(c).to_lane).edge == Some(*next))
                        .count()
                };
                let scores: Vec<usize> = (0..lanes).map(score).collect();
                let top = scores.iter().copied().max().unwrap_or(0);
                let best: Vec<u32> = (0..lanes).filter(|&k| scores[k as usize] == top).collect();
                let u = unit(&format!("departLane={s}"), id);
                best[((u * best.len() as f64) as usize).min(best.len() - 1)]
            }
            Some(s) => match s.trim().parse::<u32>() {
                Ok(k) => k,
                Err(_) => {
                    return Err(el.unsupported(format!(
                        "departLane=\"{s}\": pherl reads an index, first, best, free, allowed, random or random_free"
                    )));
                }
            },
        };
        if lane != BEST_LANE && lane >= lanes {
            return Err(el.invalid(format!(
                "departLane={lane}: edge `{name}` has {lanes} lanes"
            )));
        }
        let lane_speed = net.edge(e).speed;
        let max = info.max_speed.min(lane_speed);
        let speed = match el.opt("departSpeed") {
            None => 0.0,
            Some("max" | "desired" | "avg" | "last") => max,
            Some("speedLimit") => lane_speed.min(info.max_speed),
            Some("random") => unit("departSpeed", id) * max,
            Some(s) => match s.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => v,
                _ => {
                    return Err(el.unsupported(format!(
                        "departSpeed=\"{s}\": pherl reads a number, max, desired, speedLimit, random, avg or last"
                    )));
                }
            },
        };
        let len = net.edge(e).length;
        let pos = match el.opt("departPos") {
            None | Some("base" | "last") => None,
            Some("random" | "free" | "random_free") => {
                let lo = info.length.min(len);
                Some(lo + unit("departPos", id) * (len - lo))
            }
            Some(s) => match s.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Some(if v < 0.0 { len + v } else { v }),
                _ => {
                    return Err(el.unsupported(format!(
                        "departPos=\"{s}\": pherl reads a number, base, random, free, random_free or last"
                    )));
                }
            },
        };
        Ok(Depart { lane, speed, pos })
    }

    /// A `probability` flow as vehicles `ID.k`: one Bernoulli draw per second from
    /// `begin` while before `end` (and the run's end) and fewer than `number`.
    #[allow(clippy::too_many_arguments)]
    fn random_flow(
        &mut self,
        el: &El,
        id: String,
        p: &str,
        route: String,
        vtype: Option<String>,
        d: Depart,
        file: &mut NetworkFile,
    ) -> Result<()> {
        let Some(seed) = self.seed else {
            return Err(el.unsupported(
                "a random flow (probability) needs a seed, and this import has none: run it with `pherl sim FILE.sumocfg --seed N`, or give number and period",
            ));
        };
        let prob = match p.trim().parse::<f64>() {
            Ok(v) if (0.0..=1.0).contains(&v) => v,
            _ => return Err(el.invalid(format!("probability=\"{p}\" must be in [0, 1]"))),
        };
        for k in ["period", "vehsPerHour"] {
            if el.opt(k).is_some() {
                return Err(el.invalid(format!("probability and {k} together: give one")));
            }
        }
        let begin = el.opt_f64("begin")?.unwrap_or(0.0);
        let end = match (el.opt_f64("end")?, self.end) {
            (Some(e), Some(r)) => e.min(r),
            (Some(e), None) => e,
            (None, Some(r)) => r,
            (None, None) => {
                return Err(el.invalid("a random flow needs an end (or the run's end)"));
            }
        };
        let number = el.opt_u32("number")?.unwrap_or(u32::MAX);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ hash("flow", &id));
        let mut n = 0u32;
        let mut t = begin;
        while t < end && n < number {
            if rng.random::<f64>() < prob {
                if file.vehicles.len() as u64 >= crate::netfile::MAX_VEHICLES {
                    return Err(el.invalid(format!(
                        "more than {} vehicles",
                        crate::netfile::MAX_VEHICLES
                    )));
                }
                file.vehicles.push(VehicleDesc {
                    id: format!("{id}.{n}"),
                    depart: t,
                    route: route.clone(),
                    vtype: vtype.clone(),
                    lane: d.lane,
                    speed: d.speed,
                    pos: d.pos,
                });
                n += 1;
            }
            t += 1.0;
        }
        Ok(())
    }
}

/// vType attributes that change how SUMO drives and that pherl's models do not have:
/// the action step, emergency braking, junction-model impatience and foe-ignoring, and
/// LC2013's lane-change eagerness parameters.
const VTYPE_UNMODELLED: [(&str, &[&str]); 12] = [
    ("actionStepLength", &["1"]),
    ("emergencyDecel", &[]),
    ("apparentDecel", &[]),
    ("impatience", &["0"]),
    ("jmIgnoreFoeProb", &["0"]),
    ("jmIgnoreFoeSpeed", &[]),
    ("jmIgnoreKeepClearTime", &["-1"]),
    ("jmDriveAfterRedTime", &["-1"]),
    ("lcStrategic", &["1"]),
    ("lcCooperative", &["1"]),
    ("lcSpeedGain", &["1"]),
    ("lcKeepRight", &["1"]),
];

fn read_vtype(el: &El, warnings: &mut Vec<String>) -> Result<(TypeDesc, TypeInfo)> {
    let id = el.req("id")?.to_string();
    let class = el.opt("vClass").unwrap_or("passenger");
    let defaults = class_defaults(class);
    let refused = defaults.is_none().then(|| {
        format!(
            "vClass=\"{class}\" (line {}): pherl drives road vehicles (passenger cars, buses, trucks, motorcycles…) on car lanes, not this class",
            el.line()
        )
    });
    let (len, gap, vmax, accel, decel, dev0) = defaults.unwrap_or((5.0, 2.5, 55.56, 2.6, 4.5, 0.1));
    let car_follow = match el.opt("carFollowModel") {
        None | Some("Krauss") => CarFollowModel::Krauss,
        Some("IDM") => {
            let delta = el.opt_f64("delta")?.unwrap_or(4.0);
            if !(delta.is_finite() && delta > 0.0) {
                return Err(el.invalid(format!(
                    "vType `{id}`: delta=\"{delta}\": IDM's acceleration exponent must be > 0 (SUMO's default is 4)"
                )));
            }
            let stepping = el.opt_f64("stepping")?.unwrap_or(0.25);
            if !(stepping.is_finite() && stepping > 0.0) {
                return Err(el.invalid(format!(
                    "vType `{id}`: stepping=\"{stepping}\": IDM's internal step must be > 0 s (SUMO's default is 0.25)"
                )));
            }
            CarFollowModel::Idm { delta, stepping }
        }
        Some(m) => {
            return Err(el.unsupported(format!(
                "carFollowModel=\"{m}\": pherl's car-following models are Krauss and IDM"
            )));
        }
    };
    warn_unmodelled(el, &format!("vType `{id}`"), &VTYPE_UNMODELLED, warnings);
    if let Some(m) = el.opt("laneChangeModel")
        && m != "LC2013"
    {
        warnings.push(format!(
            "vType `{id}` (line {}): laneChangeModel {m}; pherl uses its built-in model",
            el.line()
        ));
    }
    let dev = el.opt_f64("speedDev")?.unwrap_or(dev0);
    let fac = el.opt("speedFactor");
    if dev != 0.0 || fac.is_some_and(|f| f.trim() != "1" && f.trim() != "1.0" && f.trim() != "1.00")
    {
        warnings.push(format!(
            "vType `{id}` (line {}): pherl has no speed factor (every vehicle drives at most at the speed limit); set speedFactor=\"1\" speedDev=\"0\" to match",
            el.line()
        ));
    }
    if refused.is_none() && class != "passenger" {
        warnings.push(format!(
            "vType `{id}` (line {}): vClass {class} drives on the lanes open to passenger cars, with SUMO's {class} defaults",
            el.line()
        ));
    }
    for c in el.children() {
        if c.tag() != "param" {
            return Err(c.unsupported(format!(
                "element <{}> inside a vType is not modelled by pherl",
                c.tag()
            )));
        }
    }
    let d = TypeDesc::sumo_default(&id);
    let t = TypeDesc {
        length: el.opt_f64("length")?.unwrap_or(len),
        min_gap: el.opt_f64("minGap")?.unwrap_or(gap),
        max_speed: el.opt_f64("maxSpeed")?.unwrap_or(vmax),
        accel: el.opt_f64("accel")?.unwrap_or(accel),
        decel: el.opt_f64("decel")?.unwrap_or(decel),
        tau: el.opt_f64("tau")?.unwrap_or(d.tau),
        sigma: el.opt_f64("sigma")?.unwrap_or(d.sigma),
        car_follow,
        id,
    };
    let info = TypeInfo {
        max_speed: t.max_speed,
        length: t.length,
        refused,
    };
    Ok((t, info))
}

fn read_route(el: &El, net: &Network, anon_id: Option<String>) -> Result<RouteDesc> {
    let id = match anon_id {
        Some(a) => a,
        None => el.req("id")?.to_string(),
    };
    if el.opt("repeat").is_some() {
        return Err(el.unsupported("repeated routes are not modelled by pherl"));
    }
    let edges: Vec<String> = el
        .req("edges")?
        .split_whitespace()
        .map(String::from)
        .collect();
    let mut ids = Vec::new();
    for e in &edges {
        ids.push(
            net.edge_by_name(e)
                .ok_or_else(|| el.invalid(format!("unknown edge `{e}`")))?,
        );
    }
    net.validate_route(&ids, 0)
        .map_err(|e| el.invalid(e.to_string()))?;
    Ok(RouteDesc { id, edges })
}

#[allow(clippy::too_many_arguments)]
fn read_flow(
    el: &El,
    id: String,
    route: String,
    vtype: Option<String>,
    lane: u32,
    speed: f64,
    pos: Option<f64>,
) -> Result<FlowDesc> {
    let begin = el.opt_f64("begin")?.unwrap_or(0.0);
    let end = el.opt_f64("end")?;
    let number = el.opt_u32("number")?;
    let period = match (el.opt("period"), el.opt_f64("vehsPerHour")?) {
        (Some(p), _) => match p.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Some(v),
            _ => {
                return Err(el.unsupported(format!(
                    "period=\"{p}\": pherl needs a fixed period in seconds"
                )));
            }
        },
        (None, Some(v)) if v > 0.0 => Some(3600.0 / v),
        (None, Some(_)) => return Err(el.invalid("vehsPerHour must be > 0")),
        (None, None) => None,
    };
    let (number, period) = match (number, period, end) {
        (Some(n), Some(p), _) => (n, p),
        (Some(n), None, Some(e)) => (n, if n > 0 { (e - begin) / n as f64 } else { 0.0 }),
        (None, Some(p), Some(e)) => (((e - begin) / p).ceil().max(0.0) as u32, p),
        _ => {
            return Err(el.invalid(
                "a flow needs number and period, number and end, period (or vehsPerHour) and end, or probability",
            ));
        }
    };
    if number > 100_000 {
        return Err(el.invalid(format!("{number} vehicles: at most 100000 per flow")));
    }
    Ok(FlowDesc {
        id,
        begin,
        number,
        period,
        route,
        vtype,
        lane,
        speed,
        pos,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_follow_the_weights_and_are_stable() {
        let m = vec![("a".to_string(), 3.0), ("b".to_string(), 1.0)];
        let mut n = 0;
        for k in 0..4000 {
            if pick(&m, unit("vType", &format!("v{k}"))) == "a" {
                n += 1;
            }
        }
        assert!((2850..3150).contains(&n), "{n} of 4000");
        assert_eq!(unit("x", "v1"), unit("x", "v1"));
        assert_ne!(unit("x", "v1"), unit("y", "v1"));
        assert!(class_defaults("bus").is_some() && class_defaults("bicycle").is_none());
    }

    /// The vType of `attrs`, read as the route files' reader reads it.
    fn vtype(attrs: &str) -> Result<TypeDesc> {
        let text = format!("<routes>\n<vType id=\"t\" {attrs}/>\n</routes>");
        let file = parse("t.rou.xml", &text)?;
        let el = El::new(
            &file,
            file.doc.root_element().first_element_child().unwrap(),
        );
        read_vtype(&el, &mut Vec::new()).map(|(t, _)| t)
    }

    #[test]
    fn car_follow_models_krauss_and_idm_are_read_others_refused() {
        assert_eq!(vtype("").unwrap().car_follow, CarFollowModel::Krauss);
        assert_eq!(
            vtype("carFollowModel=\"Krauss\"").unwrap().car_follow,
            CarFollowModel::Krauss
        );
        assert_eq!(
            vtype("carFollowModel=\"IDM\"").unwrap().car_follow,
            CarFollowModel::IDM
        );
        assert_eq!(
            vtype("carFollowModel=\"IDM\" delta=\"2\" stepping=\"0.5\"")
                .unwrap()
                .car_follow,
            CarFollowModel::Idm {
                delta: 2.0,
                stepping: 0.5
            }
        );
        let e = vtype("carFollowModel=\"Wiedemann\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("Wiedemann") && e.contains("Krauss and IDM"),
            "{e}"
        );
        let e = vtype("carFollowModel=\"IDM\" delta=\"0\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("delta") && e.contains("> 0"), "{e}");
        let e = vtype("carFollowModel=\"IDM\" stepping=\"-1\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("stepping") && e.contains("> 0"), "{e}");
    }
}
