//! Declaring graphs, configs, features and perception as descriptions (serde), including
//! the three thesis scenario shapes, and rejecting unknown keys.
//!
//! The descriptions are fed through serde's own in-memory deserializers
//! (`serde::de::value`), so these tests need no text-format crate; the scenario crates
//! parse the same structs from YAML.

use pherl_pheromone::{
    Deposits, EmptyZone, Feature, FeatureSet, Field, FieldConfig, GraphSpec, Init, MultiInfluencer,
    PadRule, Perception, PerceptionSpec, RowSpec, ZoneGraph, ZoneId, ZoneRef,
};
use serde::Deserialize;
use serde::de::value::{Error as DeError, MapDeserializer, StrDeserializer};

/// Deserialize `T` from a map whose values all have one type.
fn from_map<'de, T: Deserialize<'de>, V: serde::de::IntoDeserializer<'de, DeError>>(
    entries: Vec<(&'de str, V)>,
) -> Result<T, DeError> {
    T::deserialize(MapDeserializer::new(entries.into_iter()))
}

fn from_str<'de, T: Deserialize<'de>>(s: &'de str) -> Result<T, DeError> {
    T::deserialize(StrDeserializer::<DeError>::new(s))
}

#[test]
fn graph_description_by_count() {
    let g: ZoneGraph = from_map(vec![("zones", 5u32)]).unwrap();
    assert_eq!((g.n_zones(), g.n_edges()), (5, 0));
    let err = from_map::<ZoneGraph, _>(vec![("zones", 0u32)]).unwrap_err();
    assert!(err.to_string().contains("no zones"), "{err}");
    let err = from_map::<GraphSpec, _>(vec![("zones", 2u32), ("edgez", 0)]).unwrap_err();
    assert!(err.to_string().contains("unknown field `edgez`"), "{err}");
}

#[test]
fn field_config_description() {
    let c: FieldConfig = from_map::<_, f32>(vec![]).unwrap();
    assert_eq!(c, FieldConfig::default());
    assert_eq!((c.evaporation, c.diffusion, c.update_every), (0.5, 0.5, 1));
    let c: FieldConfig = from_map(vec![("evaporation", 0.1f32), ("diffusion", 0.2)]).unwrap();
    assert_eq!((c.evaporation, c.diffusion), (0.1, 0.2));
    let c: FieldConfig = from_map(vec![
        ("init", "zero"),
        ("empty_zone", "hold"),
        ("multi_influencer", "sequential"),
    ])
    .unwrap();
    assert_eq!(c.init, Init::Zero);
    assert_eq!(c.empty_zone, EmptyZone::Hold);
    assert_eq!(c.multi_influencer, MultiInfluencer::Sequential);

    let err = from_map::<FieldConfig, _>(vec![("evaporaton", 0.1f32)]).unwrap_err();
    assert!(
        err.to_string().contains("unknown field `evaporaton`"),
        "{err}"
    );
    assert!(from_str::<EmptyZone>("evaporate").is_ok());
    assert!(from_str::<EmptyZone>("vanish").is_err());
    assert_eq!(from_str::<Init>("random").unwrap(), Init::Random);
    assert_eq!(from_str::<PadRule>("own").unwrap(), PadRule::Own);
    // A description with an out-of-range factor parses, and Field::new names the field.
    let c: FieldConfig = from_map(vec![("diffusion", 2.0f32)]).unwrap();
    let err = Field::new(from_map(vec![("zones", 1u32)]).unwrap(), c, 0).unwrap_err();
    assert!(
        err.to_string()
            .contains("diffusion (k) = 2 is outside the allowed range [0, 1]"),
        "{err}"
    );
    // An f32 is shown as written, not widened (-0.10000000149011612).
    let c: FieldConfig = from_map(vec![("diffusion", -0.1f32)]).unwrap();
    let err = Field::new(from_map(vec![("zones", 1u32)]).unwrap(), c, 0).unwrap_err();
    assert!(
        err.to_string().contains("diffusion (k) = -0.1 is outside"),
        "{err}"
    );
}

#[test]
fn feature_description_is_validated() {
    let err = from_map::<Feature, _>(vec![("name", "speed"), ("unit", "m/s")]).unwrap_err();
    assert!(err.to_string().contains("unknown field `unit`"), "{err}");
    let err = from_map::<Feature, _>(vec![("min", 0.0f32), ("max", 60.0)]).unwrap_err();
    assert!(err.to_string().contains("missing field `name`"), "{err}");
    // FeatureSet deserializes through the same validation as FeatureSet::try_from.
    let err = FeatureSet::try_from(vec![Feature::positive("speed", 3.0, 1.0)]).unwrap_err();
    assert!(err.to_string().contains("feature `speed`"), "{err}");
    let set = FeatureSet::try_from(vec![
        Feature::positive("speed", 0.0, 20.0),
        Feature::negative("wait", 0.0, 60.0),
    ])
    .unwrap();
    // speed 20 -> +1, wait 60 -> -1: contribution 0.
    assert_eq!(set.contribution(&[20.0, 60.0]).unwrap(), 0.0);
}

/// §4.2.8 single intersection: legs in_n, out_s, in_e, out_w; diffusion incoming leg -> its
/// outgoing leg; an incoming agent perceives own leg, the other incoming leg, and the two
/// outgoing legs; an outgoing agent only its own leg (§4.2.3).
#[test]
fn single_intersection_declared_as_description() {
    let label = |l: &str| ZoneRef::Label(l.to_string());
    let graph = ZoneGraph::from_spec(&GraphSpec {
        zones: pherl_pheromone::ZonesSpec::Labels(
            ["in_n", "out_s", "in_e", "out_w"]
                .map(String::from)
                .to_vec(),
        ),
        edges: vec![
            pherl_pheromone::EdgeSpec(label("in_n"), label("out_s")),
            pherl_pheromone::EdgeSpec(label("in_e"), label("out_w")),
        ],
    })
    .unwrap();
    let row = |z: &str, sees: [&str; 4]| RowSpec {
        zone: label(z),
        sees: sees.map(|s| Some(label(s))).to_vec(),
    };
    let spec = PerceptionSpec {
        width: 4,
        pad: PadRule::Own,
        rows: vec![
            row("in_n", ["in_n", "in_e", "out_s", "out_w"]),
            row("in_e", ["in_e", "in_n", "out_s", "out_w"]),
        ],
    };
    let perception = Perception::from_spec(&graph, &spec).unwrap();
    let values = [0.4, 0.1, -0.2, 0.3];
    let mut out = [0.0; 4];
    perception.read(&values, ZoneId(0), &mut out).unwrap();
    assert_eq!(out, [0.4, -0.2, 0.1, 0.3]);
    perception.read(&values, ZoneId(1), &mut out).unwrap(); // out_s: own only, padded by own
    assert_eq!(out, [0.1; 4]);

    let err = from_map::<PerceptionSpec, _>(vec![("width", 4u32), ("padding", 0)]).unwrap_err();
    assert!(err.to_string().contains("unknown field `padding`"), "{err}");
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
