//! The signalized test network both the env tests and the allocation test run the
//! `signals` scenario on (shared by `#[path]`: they are separate test crates).

use pherl_traffic::*;

/// A `rows`×`cols` one-lane grid (150 m legs, 13.9 m/s) whose junctions are lights
/// `J{r}_{c}` running `phases` over two links each (index 0: the row's road, 1: the
/// column's).
pub fn signalized_grid(rows: u32, cols: u32, phases: &[(&str, f64)]) -> Network {
    let mut desc = Network::grid_desc(rows, cols, 150.0, 13.9).unwrap();
    let lights: Vec<String> = desc
        .nodes
        .iter()
        .map(|n| n.id.clone())
        .filter(|n| n.starts_with('J'))
        .collect();
    for id in lights {
        desc.traffic_lights.push(TrafficLightDesc {
            id,
            phases: phases
                .iter()
                .map(|&(s, d)| PhaseDesc {
                    duration: d,
                    state: s.into(),
                    ..PhaseDesc::default()
                })
                .collect(),
            ..TrafficLightDesc::default()
        });
    }
    let to_node: std::collections::HashMap<String, String> = desc
        .edges
        .iter()
        .map(|e| (e.id.clone(), e.to.clone()))
        .collect();
    for c in &mut desc.connections {
        c.signal = Some(SignalLink {
            tl: to_node[&c.from].clone(),
            index: u32::from(c.from.starts_with('c')),
        });
    }
    Network::from_desc(&desc).unwrap()
}
