//! Key expressions, tokens, QoS strings and the attachment against rmw_zenoh's design document
//! (docs/design.md, Jazzy) and sources.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use rosview::msg::{RosString, RosType};
use rosview::rmw::*;

const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

#[test]
fn topic_key_expressions_equal_the_design_doc_examples() {
    assert_eq!(
        topic_key_expr(0, "/chatter", RosString::DDS_NAME, RosString::HASH),
        format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    assert_eq!(
        topic_key_expr(0, "/robot1/chatter", RosString::DDS_NAME, RosString::HASH),
        format!("0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    // rmw_zenoh strips one leading and one trailing slash
    assert_eq!(topic_key_expr(2, "/a/b/", "t", "h"), "2/a/b/t/h");
}

#[test]
fn tokens_equal_the_design_doc_examples() {
    let listener = NodeTokenParts {
        domain_id: 2,
        zid: "aac3178e146ba6f1fc6e6a4085e77f21",
        node_id: 0,
        enclave: "/",
        namespace: "/",
        name: "listener",
    };
    assert_eq!(
        node_token(&listener).unwrap(),
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    );
    let talker = NodeTokenParts {
        zid: "8b20917502ee955ac4476e0266340d5c",
        name: "talker",
        ..listener
    };
    assert_eq!(
        publisher_token(
            &talker,
            10,
            "/chatter",
            RosString::DDS_NAME,
            STRING_HASH,
            &Qos::reliable(7)
        )
        .unwrap(),
        format!(
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
        )
    );
    // a namespaced node: the namespace and the topic mangled
    let ns = NodeTokenParts {
        namespace: "/cell1",
        name: "dqcell_gateway",
        ..talker
    };
    let t = publisher_token(
        &ns,
        3,
        "/cell1/robot_description",
        "std_msgs::msg::dds_::String_",
        STRING_HASH,
        &Qos::latched(1),
    )
    .unwrap();
    assert!(
        t.contains("/MP/%/%cell1/dqcell_gateway/%cell1%robot_description/"),
        "{t}"
    );
    assert!(t.ends_with("/:1:,1:,:,:,,"), "{t}");
}

#[test]
fn qos_strings() {
    assert_eq!(Qos::RMW_ZENOH_DEFAULT.to_keyexpr(), "::,:,:,:,,");
    assert_eq!(Qos::reliable(10).to_keyexpr(), "::,10:,:,:,,");
    assert_eq!(Qos::latched(1).to_keyexpr(), ":1:,1:,:,:,,");
    let sensor = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        history: History::KeepLast,
        depth: 5,
    };
    assert_eq!(sensor.to_keyexpr(), "2::,5:,:,:,,");
    let all = Qos {
        history: History::KeepAll,
        depth: 42,
        ..Qos::RMW_ZENOH_DEFAULT
    };
    assert_eq!(all.to_keyexpr(), "::2,:,:,:,,");
}

#[test]
fn bad_session_ids_are_refused() {
    let base = NodeTokenParts {
        domain_id: 0,
        zid: "",
        node_id: 0,
        enclave: "/",
        namespace: "/",
        name: "n",
    };
    for zid in ["", "ABC", "12/3", "0123456789abcdef0123456789abcdef0", "g1"] {
        let e = node_token(&NodeTokenParts { zid, ..base }).unwrap_err();
        assert_eq!(e, BadSessionId(zid.to_string()));
        assert!(e.to_string().contains("lowercase hexadecimal"));
    }
    assert!(node_token(&NodeTokenParts { zid: "1f", ..base }).is_ok());
}

#[test]
fn attachment_is_33_bytes_with_a_gid_length() {
    let gid: [u8; 16] = core::array::from_fn(|i| i as u8 + 0xa0);
    let a = Attachment {
        sequence: 1,
        source_timestamp_ns: 1_765_980_000_123_456_789,
        gid,
    };
    let b = a.to_bytes();
    assert_eq!(b.len(), 33);
    assert_eq!(&b[..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(&b[8..16], &1_765_980_000_123_456_789i64.to_le_bytes());
    assert_eq!(b[16], 0x10);
    assert_eq!(&b[17..], &gid);
    assert_eq!(Attachment::from_bytes(&b), Some(a));
    assert_eq!(Attachment::from_bytes(&b[..32]), None);
    let mut wrong = b;
    wrong[16] = 15;
    assert_eq!(Attachment::from_bytes(&wrong), None);
}

#[test]
fn distros() {
    assert_eq!("jazzy".parse::<Distro>(), Ok(Distro::Jazzy));
    assert_eq!("humble".parse::<Distro>(), Ok(Distro::Humble));
    let e = "iron".parse::<Distro>().unwrap_err();
    assert!(e.to_string().contains("\"iron\""), "{e}");
    assert_eq!(
        Distro::Humble.type_hash(STRING_HASH),
        "TypeHashNotSupported"
    );
    assert_eq!(Distro::Jazzy.type_hash(STRING_HASH), STRING_HASH);
    assert_eq!(Distro::default(), Distro::Jazzy);
}

#[test]
fn mangling() {
    assert_eq!(mangle("/"), "%");
    assert_eq!(mangle("/a/b_c"), "%a%b_c");
    assert_eq!(mangle("plain"), "plain");
}
