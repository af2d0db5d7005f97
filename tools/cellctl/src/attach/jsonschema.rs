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

/// The JSON Schema of a value shaped like `fullest`, the fullest value of its kind: as
/// [`schema_of`], except that every array holds 0 up to as many items as `fullest`'s (for JSON
/// whose arrays are cut to what a message uses, as the bridge's `/joints`: give a sample with
/// every array at its capacity).
#[must_use]
pub fn schema_up_to(fullest: &Value) -> Value {
    let mut s = schema_of(fullest);
    arrays_from_zero(&mut s);
    s
}

fn arrays_from_zero(s: &mut Value) {
    let Value::Object(m) = s else {
        return;
    };
    if m.get("type").and_then(Value::as_str) == Some("array") {
        m.insert("minItems".into(), json!(0));
    }
    for key in ["properties", "items"] {
        match m.get_mut(key) {
            Some(Value::Object(props)) if key == "properties" => {
                props.values_mut().for_each(arrays_from_zero);
            }
            Some(item) if key == "items" => arrays_from_zero(item),
            _ => {}
        }
    }
}

/// The schema of message type `T`: its fields as [`Decode::json`] writes them, titled with the
/// iceoryx2 type name. [`Decode::json`] writes every array whole (`[f64; MAX_JOINTS]` as
/// `MAX_JOINTS` numbers whatever `n` says), so the default message has every array at its
/// length, and the schema fixes each array's length to it; the tests check it against messages
/// of every topic made from arbitrary bytes.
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

    /// Byte patterns a message is made from in the tests below: every field's bytes the same
    /// byte, so counts (`n`) far beyond the capacity, and floats that are finite (0x01: 7.7e-304,
    /// 0x3f: 4.8e-4, 0x40: 32.5, 0x7f: 1.4e306; 0xff would be NaN, which `serde_json` writes
    /// as `null`).
    const PATTERNS: [u8; 5] = [0x00, 0x01, 0x3f, 0x40, 0x7f];

    /// The errors of `v` against `schema`, by an independent validator (`jsonschema`).
    fn violations(schema: &Value, v: &Value) -> Vec<String> {
        let validator = ::jsonschema::validator_for(schema).unwrap();
        validator.iter_errors(v).map(|e| e.to_string()).collect()
    }

    fn every_message_of<T: bus::Topic + Decode>() -> usize {
        let schema = message_schema::<T>();
        let size = T::default().to_bytes().len();
        let mut checked = 0;
        for p in PATTERNS {
            let m = T::from_bytes(&vec![p; size]).unwrap();
            let v = m.json();
            let errors = violations(&schema, &v);
            assert!(errors.is_empty(), "{} from 0x{p:02x}: {errors:?}", T::NAME);
            checked += 1;
        }
        // and the validator does refuse: a field missing, an array one too long
        let mut v = T::default().json();
        let first = v.as_object().unwrap().keys().next().unwrap().clone();
        v.as_object_mut().unwrap().remove(&first);
        assert!(!violations(&schema, &v).is_empty(), "{}", T::NAME);
        checked
    }

    #[test]
    fn messages_of_every_topic_validate_against_their_schema() {
        let mut checked = 0;
        for t in bus::TOPICS {
            checked += crate::with_topic!(t.name, T => every_message_of::<T>(),
                _ => panic!("no type for {}", t.name));
        }
        assert_eq!(checked, bus::TOPICS.len() * PATTERNS.len());
        // a state with 7 joints (the issue's `/joints` of 7 values) against the state's schema
        let s = bus::RobotState {
            n: 7,
            ..bus::RobotState::default()
        };
        let schema = message_schema::<bus::RobotState>();
        assert!(violations(&schema, &s.json()).is_empty());
        let mut long = s.json();
        long["q"].as_array_mut().unwrap().push(json!(0.0));
        assert!(!violations(&schema, &long).is_empty());
    }

    #[test]
    fn arrays_up_to_the_fullest_sample() {
        let fullest = json!({"a": [1.0, 2.0, 3.0], "b": {"c": [[1, 2], [3, 4]]}, "k": 1});
        let s = schema_up_to(&fullest);
        assert_eq!(s["properties"]["a"]["minItems"], 0);
        assert_eq!(s["properties"]["a"]["maxItems"], 3);
        let c = &s["properties"]["b"]["properties"]["c"];
        assert_eq!(c["minItems"], 0);
        assert_eq!(c["items"]["minItems"], 0);
        assert_eq!(c["items"]["maxItems"], 2);
        for ok in [
            json!({"a": [], "b": {"c": []}, "k": 0}),
            json!({"a": [1.0], "b": {"c": [[1]]}, "k": 0}),
            fullest.clone(),
        ] {
            assert!(violations(&s, &ok).is_empty(), "{ok}");
        }
        for bad in [
            json!({"a": [1.0, 2.0, 3.0, 4.0], "b": {"c": []}, "k": 0}),
            json!({"a": [], "b": {"c": [[1, 2, 3]]}, "k": 0}),
            json!({"a": [], "b": {"c": []}}),
        ] {
            assert!(!violations(&s, &bad).is_empty(), "{bad}");
        }
        // schema_of keeps the sample's lengths
        assert_eq!(schema_of(&fullest)["properties"]["a"]["minItems"], 3);
    }
}
