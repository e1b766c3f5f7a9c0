//! Dotted-key overrides on a config's YAML tree: `scenarios.highway.learn.total_steps`
//! names a key through maps, and through lists by an element's `name` (the config's
//! scenario plans), its index (`trials.2`) or `*` (every element). The tree is a
//! [`Tree`] parsed from the YAML text; the typed parser checks the result, so a key the
//! config does not know is refused there, with the parser's list of keys.

use super::tree::Tree;

/// Why an override could not be applied (the caller names the key and the file).
#[derive(Debug, Clone, PartialEq)]
pub enum OverrideError {
    /// A list segment matches no element (`scenarios.hihgway`: no plan of that name).
    NoElement {
        /// The dotted path up to and including the segment.
        at: String,
        /// The names (or index range) the list has.
        have: String,
    },
    /// The path goes through a scalar (`scenarios.*.name.x`).
    NotAMap {
        /// The dotted path of the scalar.
        at: String,
    },
    /// An empty segment (`a..b`, a trailing dot) or an empty key.
    Malformed,
}

impl std::fmt::Display for OverrideError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OverrideError::NoElement { at, have } => {
                write!(f, "`{at}` matches no element of the list (it has {have})")
            }
            OverrideError::NotAMap { at } => {
                write!(f, "`{at}` is a value, not a map or a list")
            }
            OverrideError::Malformed => {
                write!(f, "a key is segments joined by dots, none of them empty")
            }
        }
    }
}

/// Sets `key` (dotted, see the module doc) to `value` in `root`, creating missing map
/// keys on the way (the typed parser then refuses those the config does not have).
pub fn apply(root: &mut Tree, key: &str, value: &Tree) -> Result<(), OverrideError> {
    let segments: Vec<&str> = key.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(OverrideError::Malformed);
    }
    set_at(root, &segments, 0, value)
}

fn path_of(segments: &[&str], upto: usize) -> String {
    segments[..=upto].join(".")
}

fn set_at(node: &mut Tree, segments: &[&str], i: usize, value: &Tree) -> Result<(), OverrideError> {
    let seg = segments[i];
    let last = i + 1 == segments.len();
    if *node == Tree::Null {
        // `pheromone: null` or an absent intermediate map: start one.
        *node = Tree::Map(Vec::new());
    }
    match node {
        Tree::Map(map) => {
            let at = match map.iter().position(|(k, _)| k == seg) {
                Some(at) => at,
                None => {
                    map.push((seg.to_string(), Tree::Null));
                    map.len() - 1
                }
            };
            if last {
                map[at].1 = value.clone();
                return Ok(());
            }
            set_at(&mut map[at].1, segments, i + 1, value)
        }
        Tree::Seq(items) => {
            let picked = select(items, seg);
            if picked.is_empty() {
                return Err(OverrideError::NoElement {
                    at: path_of(segments, i),
                    have: describe(items),
                });
            }
            for k in picked {
                if last {
                    items[k] = value.clone();
                } else {
                    set_at(&mut items[k], segments, i + 1, value)?;
                }
            }
            Ok(())
        }
        _ => Err(OverrideError::NotAMap {
            at: path_of(segments, i.saturating_sub(1)),
        }),
    }
}

/// The indices of `items` that `seg` names: `*` all; a number that index; else the
/// elements whose `name` is `seg`.
fn select(items: &[Tree], seg: &str) -> Vec<usize> {
    if seg == "*" {
        return (0..items.len()).collect();
    }
    let by_name: Vec<usize> = items
        .iter()
        .enumerate()
        .filter(|(_, v)| v.get("name").and_then(Tree::as_str) == Some(seg))
        .map(|(k, _)| k)
        .collect();
    if !by_name.is_empty() {
        return by_name;
    }
    match seg.parse::<usize>() {
        Ok(k) if k < items.len() => vec![k],
        _ => Vec::new(),
    }
}

fn describe(items: &[Tree]) -> String {
    let names: Vec<String> = items
        .iter()
        .filter_map(|v| v.get("name").and_then(Tree::as_str))
        .map(|n| format!("`{n}`"))
        .collect();
    match (items.len(), names.len() == items.len()) {
        (0, _) => "no elements".to_string(),
        (_, true) => format!("{}, or `*` for all", names.join(", ")),
        (n, false) => format!("indices 0 to {}, or `*` for all", n - 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn t(v: serde_json::Value) -> Tree {
        Tree::from(v)
    }

    fn base() -> Tree {
        t(json!({
            "seeds": [0, 1],
            "scenarios": [
                {"name": "highway", "scenario": {"kind": "highway"}, "trials": [{"vehicles": 1}, {"vehicles": 2}]},
                {"name": "grid", "scenario": {"kind": "grid", "pheromone": null}},
            ]
        }))
    }

    #[test]
    fn maps_lists_by_name_index_and_star() {
        let mut v = base();
        apply(
            &mut v,
            "scenarios.*.scenario.pheromone.evaporation",
            &t(json!(0.25)),
        )
        .unwrap();
        apply(&mut v, "scenarios.highway.trials.1.vehicles", &t(json!(7))).unwrap();
        apply(&mut v, "scenarios.1.scenario.kind", &t(json!("x"))).unwrap();
        apply(&mut v, "seeds", &t(json!([3]))).unwrap();
        // Keys keep their order (json! sorts them); a new key goes last in its map.
        assert_eq!(
            v.to_json(),
            concat!(
                r#"{"scenarios":["#,
                r#"{"name":"highway","scenario":{"kind":"highway","pheromone":{"evaporation":0.25}},"trials":[{"vehicles":1},{"vehicles":7}]},"#,
                r#"{"name":"grid","scenario":{"kind":"x","pheromone":{"evaporation":0.25}}}],"seeds":[3]}"#
            )
        );
        apply(&mut v, "scenarios.grid.scenario.extra", &t(json!(1))).unwrap();
        assert!(
            v.to_json()
                .ends_with(r#""pheromone":{"evaporation":0.25},"extra":1}}],"seeds":[3]}"#)
        );
    }

    #[test]
    fn refuses_what_it_cannot_reach() {
        let mut v = base();
        let e = apply(&mut v, "scenarios.hihgway.learn", &t(json!(1))).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`scenarios.hihgway` matches no element of the list (it has `highway`, `grid`, or `*` for all)"
        );
        let e = apply(&mut v, "scenarios.highway.name.x", &t(json!(1))).unwrap_err();
        assert!(
            matches!(e, OverrideError::NotAMap { ref at } if at == "scenarios.highway.name"),
            "{e}"
        );
        assert_eq!(
            apply(&mut v, "a..b", &t(json!(1))),
            Err(OverrideError::Malformed)
        );
        assert_eq!(
            apply(&mut v, "", &t(json!(1))),
            Err(OverrideError::Malformed)
        );
        let e = apply(&mut v, "seeds.5", &t(json!(1))).unwrap_err();
        assert!(e.to_string().contains("indices 0 to 1"), "{e}");
    }
}
