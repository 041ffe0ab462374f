//! Key order as written: a map type that keeps the order of a TOML table or JSON object,
//! and the declared field names of a serde struct (the column order of the run table).

use serde::de::{self, Deserialize, Deserializer, MapAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;

/// A table's entries in the order they were written. Duplicate keys are refused.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderedMap<V>(pub Vec<(String, V)>);

impl<V> Default for OrderedMap<V> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V2<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for V2<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out: Vec<(String, V)> = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, V>()? {
                    if out.iter().any(|(seen, _)| *seen == k) {
                        return Err(de::Error::custom(format!("duplicate key `{k}`")));
                    }
                    out.push((k, v));
                }
                Ok(OrderedMap(out))
            }
        }
        d.deserialize_map(V2(PhantomData))
    }
}

/// The field names a `Deserialize` struct declares, in declaration order (as serialised,
/// renames applied); `None` for types that are not plain structs (maps, flattened structs).
///
/// Works by handing the type a deserializer that records the field list serde's derive
/// passes to `deserialize_struct` and then stops: no value is built.
pub fn struct_fields<'de, T: Deserialize<'de>>() -> Option<&'static [&'static str]> {
    let mut found = None;
    let _ = T::deserialize(FieldNames { found: &mut found });
    found
}

struct FieldNames<'a> {
    found: &'a mut Option<&'static [&'static str]>,
}

#[derive(Debug)]
struct Stop;

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("field names recorded")
    }
}

impl std::error::Error for Stop {}

impl de::Error for Stop {
    fn custom<T: fmt::Display>(_: T) -> Self {
        Stop
    }
}

impl<'de> Deserializer<'de> for FieldNames<'_> {
    type Error = Stop;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Stop> {
        Err(Stop)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Stop> {
        *self.found = Some(fields);
        Err(Stop)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_keep_their_written_order() {
        let m: OrderedMap<i64> = toml::from_str("z = 1\na = 2\n\"m.k\" = 3\n").unwrap();
        let keys: Vec<&str> = m.0.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["z", "a", "m.k"]);
        let j: OrderedMap<serde_json::Value> =
            serde_json::from_str(r#"{"b": 1, "a": null}"#).unwrap();
        assert_eq!(j.0[0].0, "b");
        assert!(serde_json::from_str::<OrderedMap<i64>>(r#"{"a": 1, "a": 2}"#).is_err());
    }

    #[test]
    fn struct_fields_come_in_declaration_order() {
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        struct S {
            zeta: f64,
            #[serde(rename = "alpha_x")]
            alpha: Option<u8>,
        }
        assert_eq!(struct_fields::<S>(), Some(&["zeta", "alpha_x"][..]));
        assert_eq!(
            struct_fields::<std::collections::BTreeMap<String, f64>>(),
            None
        );
    }
}
