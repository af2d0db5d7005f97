//! The Zenoh configuration the gateway runs with: its endpoints, no multicast scouting (it
//! never shouts on a network it was not given), TLS from `[gateway.tls]`, and an access
//! control generated from [`remote::NEVER_EXPORTED`] that denies every message on those topics'
//! keys of every cell, in both directions: the same rule as the exporter's, enforced by Zenoh
//! on every link as well.

use serde_json::{Value, json};

use crate::GatewayPlan;

/// Every kind of message Zenoh's access control knows (`zenoh_config::AclMessage`).
pub const ACL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// The key expressions the access control denies: `dqcell/*/<topic>` for every never-exported
/// topic.
#[must_use]
pub fn denied_keys() -> Vec<String> {
    remote::NEVER_EXPORTED
        .iter()
        .map(|t| remote::topic_key("*", t))
        .collect()
}

/// The `access_control` section: everything allowed but every message on [`denied_keys`],
/// ingress and egress, for every peer.
#[must_use]
pub fn access_control() -> Value {
    json!({
        "enabled": true,
        "default_permission": "allow",
        "rules": [{
            "id": "never-exported",
            "messages": ACL_MESSAGES,
            "flows": ["ingress", "egress"],
            "permission": "deny",
            "key_exprs": denied_keys(),
        }],
        "subjects": [{ "id": "everyone" }],
        "policies": [{
            "id": "never-exported-for-everyone",
            "rules": ["never-exported"],
            "subjects": ["everyone"],
        }],
    })
}

/// The Zenoh configuration of `plan`: its `zenoh_config` file (or Zenoh's defaults), then
/// the gateway's own settings over it: peer mode, the endpoints, multicast scouting off, the
/// TLS files (mutual TLS: a peer needs a certificate of the same authority), the access
/// control.
///
/// # Errors
/// The file cannot be read or Zenoh refuses a setting.
pub fn zenoh_config(plan: &GatewayPlan) -> Result<zenoh::Config, String> {
    let mut c = match &plan.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| format!("{path}: {e}"))?,
        None => zenoh::Config::default(),
    };
    let mut set = |key: &str, value: Value| {
        c.insert_json5(key, &value.to_string())
            .map_err(|e| format!("zenoh configuration {key}: {e}"))
    };
    set("mode", json!("peer"))?;
    set("listen/endpoints", json!(plan.listen))?;
    set("connect/endpoints", json!(plan.connect))?;
    set("scouting/multicast/enabled", json!(false))?;
    if let Some(t) = &plan.tls {
        set("transport/link/tls/root_ca_certificate", json!(t.root_ca))?;
        set(
            "transport/link/tls/listen_certificate",
            json!(t.certificate),
        )?;
        set(
            "transport/link/tls/listen_private_key",
            json!(t.private_key),
        )?;
        set(
            "transport/link/tls/connect_certificate",
            json!(t.certificate),
        )?;
        set(
            "transport/link/tls/connect_private_key",
            json!(t.private_key),
        )?;
        set("transport/link/tls/enable_mtls", json!(true))?;
    }
    set("access_control", access_control())?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use zenoh::key_expr::KeyExpr;

    fn denies(key: &str) -> bool {
        let k = KeyExpr::try_from(key).unwrap();
        denied_keys()
            .iter()
            .any(|d| KeyExpr::try_from(d.as_str()).unwrap().intersects(&k))
    }

    #[test]
    fn the_access_control_denies_exactly_the_never_exported_keys_of_every_cell() {
        for cell in ["lwr", "left-arm", "c2"] {
            for t in bus::TOPICS {
                assert_eq!(
                    denies(&remote::topic_key(cell, t.name)),
                    remote::NEVER_EXPORTED.contains(&t.name),
                    "{cell} {}",
                    t.name
                );
            }
            // the cell's token, its description and its command queryables stay reachable
            assert!(!denies(&remote::liveliness_key(cell)));
            assert!(!denies(&remote::info_key(cell)));
            for t in remote::COMMAND_TOPICS {
                assert!(!denies(&remote::command_key(cell, t)));
            }
        }
        // every message kind, both ways, for everyone
        let acl = access_control();
        let rule = &acl["rules"][0];
        assert_eq!(rule["permission"], "deny");
        assert_eq!(
            rule["messages"].as_array().unwrap().len(),
            ACL_MESSAGES.len()
        );
        assert_eq!(rule["flows"], json!(["ingress", "egress"]));
        assert_eq!(acl["default_permission"], "allow");
    }

    #[test]
    fn zenoh_takes_the_generated_configuration() {
        let mut c = zenoh::Config::default();
        c.insert_json5("access_control", &access_control().to_string())
            .unwrap();
        let got = c.get_json("access_control/rules").unwrap();
        let rules: Value = serde_json::from_str(&got).unwrap();
        assert_eq!(rules[0]["key_exprs"], json!(denied_keys()));
    }
}
