//! Import of SUMO demand (`.rou.xml`, and the `<vType>`/`<route>` parts of additional
//! files) into pherl's network description ([`NetworkFile`]): vehicle types, routes,
//! vehicles and flows, checked against the file's network. The network itself is
//! [`crate::import::import_net`]'s.
//!
//! Read: `<vType>` (Krauss, `vClass` passenger), `<route id edges>`, `<vehicle>` and
//! `<flow>` with an explicit route (attribute or child), numeric `depart`/`begin`,
//! `departLane` an index or `first`, `departSpeed` a number, `max`, `desired` or
//! `speedLimit`, `departPos` a number or `base`. `<trip>`, persons, containers,
//! distributions, stops and random flows are refused.

use std::collections::HashMap;

use pherl_traffic::Network;

use crate::error::Result;
use crate::import::warn_unmodelled;
use crate::netfile::{FlowDesc, NetworkFile, RouteDesc, TypeDesc, VehicleDesc};
use crate::xml::{El, parse};

/// Reads a `.rou.xml` (`name` for messages) into `file`'s demand, checking the routes
/// against its network. Returns warnings.
pub fn import_routes(name: &str, text: &str, file: &mut NetworkFile) -> Result<Vec<String>> {
    let f = parse(name, text)?;
    let root = El::new(&f, f.doc.root_element());
    if root.tag() != "routes" && root.tag() != "additional" {
        return Err(root.invalid("expected SUMO routes (<routes> root element)"));
    }
    let net = Network::from_desc(&file.network)?;
    let mut warnings = Vec::new();
    let mut types: HashMap<String, ()> = file
        .vehicle_types
        .iter()
        .map(|t| (t.id.clone(), ()))
        .collect();
    let mut routes: HashMap<String, ()> = file.routes.iter().map(|r| (r.id.clone(), ())).collect();
    let mut anon = 0usize;
    let mut need_default = false;
    for el in root.children() {
        match el.tag() {
            "vType" => {
                let t = read_vtype(&el, &mut warnings)?;
                types.insert(t.id.clone(), ());
                file.vehicle_types.push(t);
            }
            "route" => {
                let r = read_route(&el, &net, None)?;
                routes.insert(r.id.clone(), ());
                file.routes.push(r);
            }
            "vehicle" | "flow" => {
                let is_flow = el.tag() == "flow";
                let id = el.req("id")?.to_string();
                for k in [
                    "from",
                    "to",
                    "fromJunction",
                    "toJunction",
                    "fromTaz",
                    "toTaz",
                ] {
                    if el.opt(k).is_some() && el.opt("route").is_none() {
                        return Err(el.unsupported(format!(
                            "`{k}` without an explicit route: pherl needs routes (run duarouter first)"
                        )));
                    }
                }
                let mut route = el.opt("route").map(|s| s.to_string());
                for c in el.children() {
                    match c.tag() {
                        "route" => {
                            anon += 1;
                            let r = read_route(&c, &net, Some(format!("{id}!route{anon}")))?;
                            route = Some(r.id.clone());
                            routes.insert(r.id.clone(), ());
                            file.routes.push(r);
                        }
                        "param" => {}
                        "stop" => {
                            return Err(c.unsupported("stops are not modelled by pherl"));
                        }
                        other => {
                            return Err(c.unsupported(format!(
                                "element <{other}> inside a {} is not modelled by pherl",
                                el.tag()
                            )));
                        }
                    }
                }
                let Some(route) = route else {
                    return Err(el.unsupported(
                        "no explicit route: pherl needs routes (run duarouter first)",
                    ));
                };
                if !routes.contains_key(&route) {
                    return Err(el.invalid(format!("route=\"{route}\" is not defined before")));
                }
                let vtype = match el.opt("type") {
                    None => {
                        need_default = true;
                        Some("DEFAULT_VEHTYPE".to_string())
                    }
                    Some(t) if types.contains_key(t) => Some(t.to_string()),
                    Some("DEFAULT_VEHTYPE") => {
                        need_default = true;
                        Some("DEFAULT_VEHTYPE".to_string())
                    }
                    Some(t) => {
                        return Err(el.invalid(format!("type=\"{t}\" is not defined before")));
                    }
                };
                let first_edge = file
                    .routes
                    .iter()
                    .rev()
                    .find(|r| r.id == route)
                    .and_then(|r| r.edges.first().cloned())
                    .unwrap_or_default();
                let Some(e) = net.edge_by_name(&first_edge) else {
                    return Err(el.invalid(format!(
                        "route `{route}` starts with an unknown edge `{first_edge}`"
                    )));
                };
                let lane_speed = net.edge(e).speed;
                let tdesc = file
                    .vehicle_types
                    .iter()
                    .find(|t| Some(&t.id) == vtype.as_ref())
                    .cloned()
                    .unwrap_or_else(|| TypeDesc::sumo_default("DEFAULT_VEHTYPE"));
                let lane = match el.opt("departLane") {
                    None | Some("first") => 0,
                    Some(s) => match s.parse::<u32>() {
                        Ok(k) => k,
                        Err(_) => {
                            return Err(el.unsupported(format!(
                                "departLane=\"{s}\": pherl inserts on a given lane (an index or `first`)"
                            )));
                        }
                    },
                };
                if lane >= net.lane_count(e) {
                    return Err(el.invalid(format!(
                        "departLane={lane}: edge `{first_edge}` has {} lanes",
                        net.lane_count(e)
                    )));
                }
                let speed = match el.opt("departSpeed") {
                    None => 0.0,
                    Some("max") | Some("desired") => tdesc.max_speed.min(lane_speed),
                    Some("speedLimit") => lane_speed.min(tdesc.max_speed),
                    Some(s) => match s.parse::<f64>() {
                        Ok(v) if v.is_finite() && v >= 0.0 => v,
                        _ => {
                            return Err(el.unsupported(format!(
                                "departSpeed=\"{s}\": pherl needs a number, max, desired or speedLimit"
                            )));
                        }
                    },
                };
                let pos = match el.opt("departPos") {
                    None | Some("base") => None,
                    Some(s) => match s.parse::<f64>() {
                        Ok(v) if v.is_finite() => {
                            Some(if v < 0.0 { net.edge(e).length + v } else { v })
                        }
                        _ => {
                            return Err(el.unsupported(format!(
                                "departPos=\"{s}\": pherl needs a number or base"
                            )));
                        }
                    },
                };
                if let Some(a) = el.opt("arrivalPos")
                    && a != "max"
                {
                    return Err(el.unsupported(format!(
                        "arrivalPos=\"{a}\": pherl's vehicles leave at the end of their route"
                    )));
                }
                if is_flow {
                    file.flows
                        .push(read_flow(&el, id, route, vtype, lane, speed, pos)?);
                } else {
                    let s = el.req("depart")?;
                    let depart = s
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
                        lane,
                        speed,
                        pos,
                    });
                }
            }
            "trip" => {
                return Err(el.unsupported(
                    "a trip has no explicit route: pherl needs routes (run duarouter first)",
                ));
            }
            "person" | "personFlow" | "container" | "containerFlow" => {
                return Err(el.unsupported(format!("{}s are not modelled by pherl", el.tag())));
            }
            "param" => {}
            other => {
                return Err(el.unsupported(format!(
                    "element <{other}> is not part of what pherl imports"
                )));
            }
        }
    }
    if need_default && !types.contains_key("DEFAULT_VEHTYPE") {
        file.vehicle_types
            .push(TypeDesc::sumo_default("DEFAULT_VEHTYPE"));
        warnings.push(
            "vehicles without a type use SUMO's default passenger car (accel 2.6, decel 4.5, sigma 0.5, without its speed deviation)".into(),
        );
    }
    Ok(warnings)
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

fn read_vtype(el: &El, warnings: &mut Vec<String>) -> Result<TypeDesc> {
    let id = el.req("id")?.to_string();
    if let Some(c) = el.opt("vClass")
        && c != "passenger"
    {
        return Err(el.unsupported(format!("vClass=\"{c}\": pherl models passenger cars only")));
    }
    if let Some(m) = el.opt("carFollowModel")
        && m != "Krauss"
    {
        return Err(el.unsupported(format!(
            "carFollowModel=\"{m}\": pherl's car-following model is Krauss"
        )));
    }
    warn_unmodelled(el, &format!("vType `{id}`"), &VTYPE_UNMODELLED, warnings);
    if let Some(m) = el.opt("laneChangeModel")
        && m != "LC2013"
    {
        warnings.push(format!(
            "vType `{id}` (line {}): laneChangeModel {m}; pherl uses its built-in model",
            el.line()
        ));
    }
    let dev = el.opt_f64("speedDev")?;
    let fac = el.opt("speedFactor");
    if dev.is_none_or(|d| d != 0.0)
        || fac.is_some_and(|f| f.trim() != "1" && f.trim() != "1.0" && f.trim() != "1.00")
    {
        warnings.push(format!(
            "vType `{id}` (line {}): pherl has no speed factor (every vehicle drives at most at the speed limit); set speedFactor=\"1\" speedDev=\"0\" to match",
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
    Ok(TypeDesc {
        length: el.opt_f64("length")?.unwrap_or(d.length),
        min_gap: el.opt_f64("minGap")?.unwrap_or(d.min_gap),
        max_speed: el.opt_f64("maxSpeed")?.unwrap_or(d.max_speed),
        accel: el.opt_f64("accel")?.unwrap_or(d.accel),
        decel: el.opt_f64("decel")?.unwrap_or(d.decel),
        tau: el.opt_f64("tau")?.unwrap_or(d.tau),
        sigma: el.opt_f64("sigma")?.unwrap_or(d.sigma),
        id,
    })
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
    if el.opt("probability").is_some() {
        return Err(el.unsupported(
            "random flows (probability) are not modelled by pherl: give number and period",
        ));
    }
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
                "a flow needs number and period, number and end, or period (or vehsPerHour) and end",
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
