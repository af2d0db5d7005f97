//! JSON Schemas of the messages as `cellctl` encodes them ([`super::decode::Decode::json`]),
//! generated from the fields, for MCAP channels and Foxglove (schema encoding `jsonschema`).

use serde_json::{Map, Value, json};

use super::decode::Decode;

/// The JSON Schema of a value shaped like `v`: objects with their properties (all required),
/// unsigned integers as `integer` (minimum 0), floats as `number`, fixed-length arrays with
/// their length, strings as `string`.
#[must_use]
pub fn schema_of(v: &Value) -> Value {
    match v {
        Value::Object(fields) => {
            let mut props = Map::new();
            for (k, f) in fields {
                props.insert(k.clone(), schema_of(f));
            }
            let required: Vec<Value> = fields.keys().map(|k| Value::String(k.clone())).collect();
            json!({"type": "object", "properties": props, "required": required})
        }
        Value::Array(items) => {
            let item = items.first().map_or_else(|| json!({}), schema_of);
            json!({
                "type": "array",
                "items": item,
                "minItems": items.len(),
                "maxItems": items.len(),
            })
        }
        Value::Number(n) if n.is_u64() => json!({"type": "integer", "minimum": 0}),
        Value::Number(n) if n.is_i64() => json!({"type": "integer"}),
        Value::Number(_) => json!({"type": "number"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Null => json!({"type": "null"}),
    }
}

/// The schema of message type `T`: its fields as [`Decode::json`] writes them, titled with the
/// iceoryx2 type name.
#[must_use]
pub fn message_schema<T: bus::Topic + Decode>() -> Value {
    let mut s = schema_of(&T::default().json());
    if let Value::Object(m) = &mut s {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(T::TYPE_NAME));
        m.insert(
            "description".into(),
            json!(format!(
                "dqcell topic {} as cellctl encodes it: every field of crates/bus/src/messages.rs \
                 under its name; poses vec8 of a unit dual quaternion, wrenches [f; m]",
                T::NAME
            )),
        );
    }
    s
}

/// The schema of topic `name` (a name of `bus::TOPICS`), as `(type name, schema)`.
#[must_use]
pub fn topic_schema(name: &str) -> Option<(&'static str, Value)> {
    crate::with_topic!(name, T => Some((<T as bus::Layout>::TYPE_NAME, message_schema::<T>())),
        _ => None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks `v` against `schema` (the subset [`schema_of`] writes).
    fn conforms(v: &Value, schema: &Value) -> bool {
        match schema["type"].as_str() {
            Some("object") => {
                let Some(obj) = v.as_object() else {
                    return false;
                };
                let props = schema["properties"].as_object().unwrap();
                obj.len() == props.len()
                    && props
                        .iter()
                        .all(|(k, s)| obj.get(k).is_some_and(|f| conforms(f, s)))
            }
            Some("array") => v.as_array().is_some_and(|a| {
                a.len() as u64 == schema["minItems"].as_u64().unwrap()
                    && a.iter().all(|x| conforms(x, &schema["items"]))
            }),
            Some("integer") => v.is_u64() || v.is_i64(),
            Some("number") => v.is_number(),
            Some("string") => v.is_string(),
            _ => false,
        }
    }

    #[test]
    fn every_topic_has_a_schema_its_messages_conform_to() {
        for t in bus::TOPICS {
            let (type_name, s) = topic_schema(t.name).unwrap();
            assert_eq!(type_name, t.type_name);
            assert_eq!(s["title"], t.type_name);
            assert_eq!(s["type"], "object");
            assert!(s["properties"]["header"]["properties"]["sequence"]["type"] == "integer");
        }
        let m = bus::RobotState {
            pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3],
            n: 7,
            ..bus::RobotState::default()
        };
        let s = message_schema::<bus::RobotState>();
        assert!(conforms(&m.json(), &s));
        assert_eq!(s["properties"]["pose"]["minItems"], 8);
        assert_eq!(s["properties"]["pose"]["items"]["type"], "number");
        assert_eq!(s["properties"]["n"]["type"], "integer");
        // a message missing a field does not conform
        let mut bad = m.json();
        bad.as_object_mut().unwrap().remove("q");
        assert!(!conforms(&bad, &s));
        let status = message_schema::<bus::CellStatus>();
        assert_eq!(status["properties"]["text"]["type"], "string");
    }
}
