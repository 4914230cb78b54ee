//! Robustness: arbitrary bytes and arbitrary call sequences never panic the
//! session, and garbage on the line never costs a legitimate frame that
//! follows a delimiter.

use crate::support::session::*;
use proptest::prelude::*;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::session::Event;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..600), 0..8)) {
        let mut s = base(1, 0);
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for (i, c) in chunks.iter().enumerate() {
            s.handle_bytes(i as u64, c);
            while s.poll_event().is_some() {}
            while s.poll_transmit(i as u64, &mut buf).is_some() {}
        }
        prop_assert_eq!(s.stats().delivered, 0);
    }

    /// Random operations at random (also decreasing) instants.
    #[test]
    fn arbitrary_call_sequences_never_panic(ops in prop::collection::vec((0u8..6, any::<u64>(), any::<u32>()), 0..64)) {
        let mut a = base(1, 0);
        let mut b = agent(1, 0);
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for (op, now, x) in ops {
            match op {
                0 => { let _ = a.send(now, action(x)); }
                1 => { let _ = a.send(now, interrupt(x)); }
                2 => { let _ = a.send(now, telemetry(x)); }
                3 => a.handle_timeout(now),
                4 => { while let Some(n) = a.poll_transmit(now, &mut buf) { b.handle_bytes(now, &buf[..n]); } }
                _ => { while let Some(n) = b.poll_transmit(now, &mut buf) { a.handle_bytes(now, &buf[..n]); } }
            }
            let _ = a.poll_timeout();
            while a.poll_event().is_some() {}
            while b.poll_event().is_some() {}
        }
    }

    /// Garbage (ending in a delimiter) between legitimate frames is rejected and
    /// counted; every legitimate message is still delivered exactly once.
    #[test]
    fn garbage_between_frames_costs_nothing(garbage in prop::collection::vec(prop::collection::vec(1u8..=255, 1..300), 5)) {
        let mut a = base(1, 0);
        let mut b = agent(1, 0);
        handshake(&mut a, &mut b, 0);
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for c in 0..5 {
            prop_assert_eq!(a.send(0, action(c)), Ok(()));
        }
        let mut i = 0;
        while let Some(n) = a.poll_transmit(0, &mut buf) {
            if let Some(g) = garbage.get(i) {
                b.handle_bytes(0, g);
                b.handle_bytes(0, &[0]);
            }
            b.handle_bytes(0, &buf[..n]);
            i += 1;
        }
        let got: Vec<u32> = std::iter::from_fn(|| b.poll_event())
            .filter_map(|e| match e { Event::Message(m) => command_of(&m), _ => None })
            .collect();
        prop_assert_eq!(got, vec![0, 1, 2, 3, 4]);
        prop_assert!(b.stats().rejects.total() >= 1);
    }
}
