//! A YAML value that keeps its maps in written order. A config's order matters to its
//! parser (a scenario's first key is its `kind`), and serde_json's `Value` sorts keys.
//! Read with serde-saphyr, written back as YAML (a cell's config) or as JSON (its hash).

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A YAML/JSON value; maps are key–value pairs in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Tree {
    /// `null` / `~` / an empty value.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// An integer or a float.
    Num(serde_json::Number),
    /// A string.
    Str(String),
    /// A list.
    Seq(Vec<Tree>),
    /// A map, in written order.
    Map(Vec<(String, Tree)>),
}

impl Tree {
    /// The value under `key` of a map.
    pub fn get(&self, key: &str) -> Option<&Tree> {
        match self {
            Tree::Map(m) => m.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The string, if it is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Tree::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The number as `f64`, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Tree::Num(n) => n.as_f64(),
            _ => None,
        }
    }

    /// A float (`Null` for a non-finite one, which JSON cannot hold).
    pub fn float(x: f64) -> Tree {
        serde_json::Number::from_f64(x).map_or(Tree::Null, Tree::Num)
    }

    /// Sets `key` of a map (in place if present, else appended); `None` if not a map.
    pub fn insert(&mut self, key: &str, value: Tree) -> Option<()> {
        let Tree::Map(m) = self else { return None };
        match m.iter_mut().find(|(k, _)| k == key) {
            Some((_, v)) => *v = value,
            None => m.push((key.to_string(), value)),
        }
        Some(())
    }

    /// Removes `key` of a map.
    pub fn remove(&mut self, key: &str) {
        if let Tree::Map(m) = self {
            m.retain(|(k, _)| k != key);
        }
    }

    /// Compact JSON (keys in order).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

impl From<serde_json::Value> for Tree {
    fn from(v: serde_json::Value) -> Tree {
        match v {
            serde_json::Value::Null => Tree::Null,
            serde_json::Value::Bool(b) => Tree::Bool(b),
            serde_json::Value::Number(n) => Tree::Num(n),
            serde_json::Value::String(s) => Tree::Str(s),
            serde_json::Value::Array(a) => Tree::Seq(a.into_iter().map(Tree::from).collect()),
            serde_json::Value::Object(o) => {
                Tree::Map(o.into_iter().map(|(k, v)| (k, v.into())).collect())
            }
        }
    }
}

/// A value as a label: strings bare, the rest as JSON.
impl std::fmt::Display for Tree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tree::Str(s) => f.write_str(s),
            t => f.write_str(&t.to_json()),
        }
    }
}

impl Serialize for Tree {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Tree::Null => s.serialize_unit(),
            Tree::Bool(b) => s.serialize_bool(*b),
            Tree::Num(n) => n.serialize(s),
            Tree::Str(x) => s.serialize_str(x),
            Tree::Seq(items) => {
                let mut q = s.serialize_seq(Some(items.len()))?;
                for i in items {
                    q.serialize_element(i)?;
                }
                q.end()
            }
            Tree::Map(m) => {
                let mut q = s.serialize_map(Some(m.len()))?;
                for (k, v) in m {
                    q.serialize_entry(k, v)?;
                }
                q.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Tree {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Tree, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Tree;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a YAML value")
            }
            fn visit_bool<E>(self, b: bool) -> Result<Tree, E> {
                Ok(Tree::Bool(b))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Tree, E> {
                Ok(Tree::Num(x.into()))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Tree, E> {
                Ok(Tree::Num(x.into()))
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<Tree, E> {
                serde_json::Number::from_f64(x)
                    .map(Tree::Num)
                    .ok_or_else(|| E::custom(format!("{x} is not a finite number")))
            }
            fn visit_str<E>(self, s: &str) -> Result<Tree, E> {
                Ok(Tree::Str(s.to_string()))
            }
            fn visit_string<E>(self, s: String) -> Result<Tree, E> {
                Ok(Tree::Str(s))
            }
            fn visit_unit<E>(self) -> Result<Tree, E> {
                Ok(Tree::Null)
            }
            fn visit_none<E>(self) -> Result<Tree, E> {
                Ok(Tree::Null)
            }
            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Tree, D::Error> {
                Tree::deserialize(d)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Tree, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = a.next_element()? {
                    out.push(x);
                }
                Ok(Tree::Seq(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Tree, A::Error> {
                let mut out: Vec<(String, Tree)> = Vec::new();
                while let Some((k, v)) = a.next_entry::<String, Tree>()? {
                    out.push((k, v));
                }
                Ok(Tree::Map(out))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_order_and_round_trips_through_yaml() {
        let text = "b: 1\na: [x, 2.5, true, null]\nc: {z: 1, y: -2}\n";
        let t: Tree = serde_saphyr::from_str(text).unwrap();
        assert_eq!(
            t.to_json(),
            r#"{"b":1,"a":["x",2.5,true,null],"c":{"z":1,"y":-2}}"#
        );
        let back: Tree = serde_saphyr::from_str(&serde_saphyr::to_string(&t).unwrap()).unwrap();
        assert_eq!(back, t);
        assert_eq!(Tree::Str("0.5".into()).to_string(), "0.5");
        let quoted: Tree =
            serde_saphyr::from_str(&serde_saphyr::to_string(&Tree::Str("0.5".into())).unwrap())
                .unwrap();
        assert_eq!(
            quoted,
            Tree::Str("0.5".into()),
            "a string that looks like a number stays a string"
        );
    }
}
