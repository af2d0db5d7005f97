//! Encoding the state, the reference and the wrench allocates nothing once the view's buffer
//! has grown: a counting global allocator (model's) counts this thread's allocations.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]
// The counting allocator is the only unsafe code in the tests; see its SAFETY note.

mod common;

#[path = "../../model/tests/common/counting_alloc.rs"]
mod counting_alloc;

use bus::{CompliantReference, Header, RobotState, WrenchState};
use common::chain;
use counting_alloc::count;
use rosview::{RosSettings, RosView};

#[test]
fn encoding_does_not_allocate_after_the_first_message() {
    let c = chain("lwr4plus.toml");
    let mut v = RosView::new(RosSettings::new("c1"), &c).unwrap();
    let mut data = model::ChainData::new(&c);
    let q = [0.1, -0.4, 0.3, -1.2, 0.5, 0.8, -0.2];
    let x = *model::kinematics::forward_kinematics(&c, &mut data, &q).unwrap();
    let s = RobotState {
        header: Header::new(1, 5_000_000_000, true),
        n: 7,
        q,
        pose: x.to_array(),
        ..Default::default()
    };
    let r = CompliantReference {
        header: Header::new(1, 5_000_000_000, true),
        x: x.to_array(),
        goal: x.to_array(),
        ..Default::default()
    };
    let w = WrenchState {
        header: Header::new(1, 5_000_000_000, true),
        compensated: [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
        ..Default::default()
    };
    let mut bytes = 0;
    let mut all = |v: &mut RosView| {
        v.encode_state(&s, 1, |e| bytes += e.payload.len()).unwrap();
        v.encode_reference(&r, 1, |e| bytes += e.payload.len())
            .unwrap();
        bytes += v.encode_wrench(&w, 1).unwrap().payload.len();
    };
    // the first round grows the buffer to the largest message
    all(&mut v);
    let (n, ()) = count(|| all(&mut v));
    assert_eq!(n, 0, "allocations while encoding");
    assert!(bytes > 0);
    // the counter does count
    let (n, _) = count(|| rosview::cdr::encode(&rosview::msg::RosString { data: "x" }).unwrap());
    assert!(n >= 1);
}
