//! Declaring graphs, configs, features and perception from text (serde), including the
//! three thesis scenario shapes, and rejecting unknown keys.

use pherl_pheromone::{
    Deposits, EmptyZone, FeatureSet, Field, FieldConfig, GraphSpec, Init, MultiInfluencer, PadRule,
    Perception, PerceptionSpec, ZoneGraph, ZoneId,
};

#[test]
fn graph_from_json_with_labels_and_ids() {
    let g: ZoneGraph = serde_json::from_str(
        r#"{"zones": ["in_n", "out_s", "in_e", "out_w"], "edges": [["in_n", "out_s"], [2, "out_w"]]}"#,
    )
    .unwrap();
    assert_eq!(g.n_zones(), 4);
    assert_eq!(g.influencers(ZoneId(1)), &[0]);
    assert_eq!(g.influencers(ZoneId(3)), &[2]);

    let g: ZoneGraph = serde_json::from_str(r#"{"zones": 5}"#).unwrap();
    assert_eq!((g.n_zones(), g.n_edges()), (5, 0));
}

#[test]
fn graph_errors_from_json() {
    let err = serde_json::from_str::<GraphSpec>(r#"{"zones": 2, "edgez": []}"#).unwrap_err();
    assert!(err.to_string().contains("unknown field `edgez`"), "{err}");
    let err = serde_json::from_str::<ZoneGraph>(r#"{"zones": 2, "edges": [[0, 2]]}"#).unwrap_err();
    assert!(err.to_string().contains("zone 2 does not exist"), "{err}");
    let err = serde_json::from_str::<ZoneGraph>(r#"{"zones": ["a"], "edges": [["a", "b"]]}"#)
        .unwrap_err();
    assert!(err.to_string().contains("no zone is labelled `b`"), "{err}");
    let err = serde_json::from_str::<ZoneGraph>(r#"{"zones": 0}"#).unwrap_err();
    assert!(err.to_string().contains("no zones"), "{err}");
}

#[test]
fn field_config_from_json() {
    let c: FieldConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(c, FieldConfig::default());
    assert_eq!((c.evaporation, c.diffusion, c.update_every), (0.5, 0.5, 1));

    let c: FieldConfig = serde_json::from_str(
        r#"{"evaporation": 0.1, "init": {"values": [0.5, -0.5]}, "empty_zone": {"deposit": 1.0},
            "multi_influencer": "sequential", "update_every": 3}"#,
    )
    .unwrap();
    assert_eq!(c.init, Init::Values(vec![0.5, -0.5]));
    assert_eq!(c.empty_zone, EmptyZone::Deposit(1.0));
    assert_eq!(c.multi_influencer, MultiInfluencer::Sequential);
    let c: FieldConfig = serde_json::from_str(r#"{"init": "zero", "empty_zone": "hold"}"#).unwrap();
    assert_eq!((c.init, c.empty_zone), (Init::Zero, EmptyZone::Hold));

    let err = serde_json::from_str::<FieldConfig>(r#"{"evaporaton": 0.1}"#).unwrap_err();
    assert!(
        err.to_string().contains("unknown field `evaporaton`"),
        "{err}"
    );
}

#[test]
fn features_from_json_are_validated() {
    let f: FeatureSet = serde_json::from_str(
        r#"[{"name": "speed", "min": 0, "max": 20}, {"name": "wait", "min": 0, "max": 60, "sign": "negative"}]"#,
    )
    .unwrap();
    assert_eq!(f.len(), 2);
    // speed 20 -> +1, wait 60 -> -1: contribution 0.
    assert_eq!(f.contribution(&[20.0, 60.0]).unwrap(), 0.0);
    let err = serde_json::from_str::<FeatureSet>(r#"[{"name": "speed", "min": 3, "max": 1}]"#)
        .unwrap_err();
    assert!(err.to_string().contains("feature `speed`"), "{err}");
    let err =
        serde_json::from_str::<FeatureSet>(r#"[{"name": "s", "min": 0, "max": 1, "unit": "m/s"}]"#)
            .unwrap_err();
    assert!(err.to_string().contains("unknown field `unit`"), "{err}");
}

/// §4.2.8 single intersection: legs in_n, out_s, in_e, out_w; diffusion incoming leg -> its
/// outgoing leg; an incoming agent perceives own leg, the other incoming leg, and the two
/// outgoing legs; an outgoing agent only its own leg (§4.2.3).
#[test]
fn single_intersection_declared_in_json() {
    let graph: ZoneGraph = serde_json::from_str(
        r#"{"zones": ["in_n", "out_s", "in_e", "out_w"], "edges": [["in_n", "out_s"], ["in_e", "out_w"]]}"#,
    )
    .unwrap();
    let spec: PerceptionSpec = serde_json::from_str(
        r#"{"width": 4, "pad": "own", "rows": [
            {"zone": "in_n", "sees": ["in_n", "in_e", "out_s", "out_w"]},
            {"zone": "in_e", "sees": ["in_e", "in_n", "out_s", "out_w"]}]}"#,
    )
    .unwrap();
    let perception = Perception::from_spec(&graph, &spec).unwrap();
    let values = [0.4, 0.1, -0.2, 0.3];
    let mut out = [0.0; 4];
    perception.read(&values, ZoneId(0), &mut out).unwrap();
    assert_eq!(out, [0.4, -0.2, 0.1, 0.3]);
    perception.read(&values, ZoneId(1), &mut out).unwrap(); // out_s: own, padded by own
    assert_eq!(out, [0.1; 4]);

    let err =
        serde_json::from_str::<PerceptionSpec>(r#"{"width": 4, "padding": "own"}"#).unwrap_err();
    assert!(err.to_string().contains("unknown field `padding`"), "{err}");
    let spec: PerceptionSpec =
        serde_json::from_str(r#"{"width": 2, "pad": {"value": -1.0}}"#).unwrap();
    assert_eq!(spec.pad, PadRule::Value(-1.0));
}

/// §4.2.8 2×2 grid: 12 legs; every other leg of the local intersection diffuses into each
/// incoming leg. Here only the shape: an incoming leg with three influencers takes
/// `(1-k) P + k mean(P_others)` (default rule).
#[test]
fn grid_incoming_leg_with_three_influencers() {
    let mut b = ZoneGraph::builder();
    let inc = b.zone("in");
    let others: Vec<ZoneId> = (0..3).map(|i| b.zone(format!("leg{i}"))).collect();
    for &o in &others {
        b.edge(o, inc);
    }
    let graph = b.build().unwrap();
    let config = FieldConfig {
        evaporation: 0.0,
        init: Init::Values(vec![0.9, 0.3, -0.3, 0.6]),
        ..Default::default()
    };
    let mut field = Field::new(graph, config, 0).unwrap();
    field.update(Deposits::none()).unwrap();
    // j = 0: no evaporation. in = 0.5*0.9 + 0.5*mean(0.3, -0.3, 0.6) = 0.45 + 0.1 = 0.55.
    assert!((field.values()[0] - 0.55).abs() < 1e-6);
    assert_eq!(&field.values()[1..], &[0.3, -0.3, 0.6]);
}
