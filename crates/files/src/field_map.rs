//! An ordered map of field names to values, as a sweep file writes them (`{"controller.kp":
//! 20.0}`): the order written is kept and a field given twice is an error.

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Field → value pairs in the order written (a RON map, each field at most once): a sweep's
/// overrides, a Monte Carlo sweep's distributions.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldMap<V>(pub Vec<(String, V)>);

impl<V> Default for FieldMap<V> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for FieldMap<V> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MapVisitor<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for MapVisitor<V> {
            type Value = FieldMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a map of field names to values, e.g. {\"controller.kp\": 20.0}")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FieldMap<V>, A::Error> {
                let mut pairs: Vec<(String, V)> = Vec::new();
                while let Some((field, value)) = map.next_entry::<String, V>()? {
                    if pairs.iter().any(|(f, _)| *f == field) {
                        return Err(de::Error::custom(format!("{field:?} is set twice")));
                    }
                    pairs.push((field, value));
                }
                Ok(FieldMap(pairs))
            }
        }
        deserializer.deserialize_map(MapVisitor(std::marker::PhantomData))
    }
}

impl<V: Serialize> Serialize for FieldMap<V> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (field, value) in &self.0 {
            map.serialize_entry(field, value)?;
        }
        map.end()
    }
}
