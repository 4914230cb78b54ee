//! The byte-stream side: the frame accumulator (resync after garbage,
//! overflow, arbitrary chunking) and the replay window against a model.

use std::collections::BTreeSet;

use crate::support::common::*;
use proptest::prelude::*;
use shared_msgs::frame::{self, FrameAccumulator, LinkAccumulator, ReplayWindow};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::*;

/// Feeds `bytes` and collects the decoded messages and the number of rejected frames.
fn receive(acc: &mut LinkAccumulator, bytes: &[u8]) -> (Vec<Message>, usize) {
    let key = test_key();
    let mut ok = Vec::new();
    let mut rejected = 0;
    acc.feed(bytes, |f| match frame::decode(&key, f) {
        Ok((_, m)) => ok.push(m),
        Err(_) => rejected += 1,
    });
    (ok, rejected)
}

fn stream_of(msgs: &[Message]) -> Vec<u8> {
    let key = test_key();
    msgs.iter()
        .enumerate()
        .flat_map(|(i, m)| encode_vec(&key, &header_for(m, 1, i as u32), m))
        .collect()
}

#[test]
fn resyncs_at_the_next_delimiter_after_garbage() {
    let msgs = sample_messages();
    let mut stream = vec![0x55, 0x13, 0xff, 0x01];
    let frames = stream_of(&msgs);
    stream.extend_from_slice(&frames[..frames.len() / 2]);
    // A frame cut short by garbage, then a clean restart.
    stream.extend_from_slice(&[0xde, 0xad, 0xbe, 0xef, 0x00]);
    stream.extend_from_slice(&frames);
    let mut acc = LinkAccumulator::new();
    let (ok, rejected) = receive(&mut acc, &stream);
    // Everything after the resync arrives intact, in order; the first half may
    // or may not contain whole frames, but nothing garbled decodes.
    assert!(ok.ends_with(&msgs), "{} decoded", ok.len());
    assert!(rejected >= 1);
    assert_eq!(acc.overflows(), 0);
}

#[test]
fn overlong_run_is_discarded_and_counted_then_resyncs() {
    let msgs = sample_messages();
    let mut stream = vec![0x42; 3 * MAX_WIRE_FRAME];
    stream.push(0);
    stream.extend_from_slice(&stream_of(&msgs));
    let mut acc = LinkAccumulator::new();
    let (ok, rejected) = receive(&mut acc, &stream);
    assert_eq!(ok, msgs);
    assert_eq!(rejected, 0);
    assert_eq!(acc.overflows(), 1);
}

#[test]
fn empty_frames_are_skipped() {
    let mut acc = FrameAccumulator::<8>::new();
    assert!(acc.push(0).is_none());
    assert!(acc.push(0).is_none());
    assert!(acc.push(7).is_none());
    assert_eq!(acc.pending(), 1);
    assert_eq!(acc.push(0), Some(&[7u8][..]));
    assert_eq!(acc.pending(), 0);
}

#[test]
fn frame_of_exactly_capacity_is_kept_one_more_overflows() {
    let mut acc = FrameAccumulator::<4>::new();
    for b in [1, 2, 3, 4] {
        assert!(acc.push(b).is_none());
    }
    assert_eq!(acc.push(0), Some(&[1u8, 2, 3, 4][..]));
    for b in [1, 2, 3, 4, 5] {
        assert!(acc.push(b).is_none());
    }
    assert!(acc.push(0).is_none());
    assert_eq!(acc.overflows(), 1);
    assert!(acc.push(9).is_none());
    assert_eq!(acc.push(0), Some(&[9u8][..]));
}

/// `clear` drops a partial frame and ends a discarded over-long run: the
/// next bytes start a fresh frame.
#[test]
fn clear_drops_the_partial_frame_and_any_overflow_run() {
    let mut acc = FrameAccumulator::<4>::new();
    acc.feed(&[1, 2], |_| unreachable!("no delimiter yet"));
    acc.clear();
    assert_eq!(acc.pending(), 0);
    acc.feed(&[3], |_| unreachable!("no delimiter yet"));
    assert_eq!(
        acc.push(0),
        Some(&[3u8][..]),
        "the bytes before clear are gone"
    );
    // Inside an over-long run, clear resynchronises without waiting for a delimiter.
    acc.feed(&[1, 2, 3, 4, 5, 6], |_| unreachable!("overflowed"));
    acc.clear();
    acc.feed(&[8], |_| unreachable!("no delimiter yet"));
    assert_eq!(acc.push(0), Some(&[8u8][..]));
    assert_eq!(acc.overflows(), 1);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Arbitrary bytes into the accumulator and the decoder never panic, and
    /// no yielded frame exceeds the buffer or contains a delimiter.
    #[test]
    fn arbitrary_stream_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let key = test_key();
        let mut acc = FrameAccumulator::<64>::new();
        for &b in &bytes {
            if let Some(f) = acc.push(b) {
                prop_assert!(!f.is_empty() && f.len() <= 64 && !f.contains(&0));
                let _ = frame::decode(&key, f);
            }
        }
    }

    /// Valid frames survive any chunking of the stream, and garbage injected
    /// between frames (ended by a delimiter) costs no valid frame.
    #[test]
    fn frames_survive_chunking_and_interleaved_garbage(
        chunk in 1usize..50,
        garbage in proptest::collection::vec(proptest::collection::vec(1u8..=255, 0..40), 9),
    ) {
        let key = test_key();
        let msgs = sample_messages();
        let mut stream = Vec::new();
        for (i, (m, g)) in msgs.iter().zip(&garbage).enumerate() {
            stream.extend_from_slice(g);
            stream.push(0);
            stream.extend(encode_vec(&key, &header_for(m, 1, i as u32), m));
        }
        let mut acc = LinkAccumulator::new();
        let mut got = Vec::new();
        for c in stream.chunks(chunk) {
            acc.feed(c, |f| if let Ok((_, m)) = frame::decode(&key, f) { got.push(m) });
        }
        prop_assert_eq!(got, msgs);
    }

    /// The replay window accepts exactly the seqs a set-based model accepts:
    /// not seen before and within 64 of the highest accepted.
    #[test]
    fn replay_window_matches_model(seqs in proptest::collection::vec(0u32..300, 0..400)) {
        let mut w = ReplayWindow::new();
        let mut seen = BTreeSet::new();
        for s in seqs {
            let top = seen.iter().next_back().copied();
            let fresh = !seen.contains(&s) && top.is_none_or(|t: u32| s + 64 > t);
            prop_assert_eq!(w.check(s), fresh, "seq {} top {:?}", s, top);
            prop_assert_eq!(w.check_and_accept(s), fresh);
            if fresh {
                seen.insert(s);
            }
            prop_assert_eq!(w.highest(), seen.iter().next_back().copied());
        }
    }
}

#[test]
fn replay_window_basics() {
    let mut w = ReplayWindow::new();
    assert!(w.check(0) && w.check(u32::MAX));
    w.accept(100);
    assert!(!w.check(100), "duplicate refused");
    assert!(w.check(101), "new advances");
    assert!(w.check(99) && w.check(37), "in window, unseen");
    assert!(!w.check(36), "64 behind is outside the window");
    w.accept(99);
    assert!(!w.check(99), "in-window duplicate refused");
    // Accepting a seq that fails the check (exactly the window behind) changes nothing.
    let before = w;
    w.accept(100 - 64);
    assert_eq!(w, before);
    w.accept(1000);
    assert_eq!(w.highest(), Some(1000));
    assert!(!w.check(100) && !w.check(936));
    assert!(w.check(937));
    w.accept(u32::MAX);
    assert!(!w.check(u32::MAX));
    w.reset();
    assert!(w.check(5) && w.highest().is_none());
}
