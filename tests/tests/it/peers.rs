//! Real peers nobody here wrote (Debian's Chromium, the official Python MCAP
//! reader): tests that need one run it when it is installed. `.ci/run`
//! installs them and sets `OUTRIDER_REQUIRE_PEERS=1`, and then a missing peer
//! fails the test; on a machine with only cargo the test says loudly that it
//! was skipped.

/// `found`, or `None` after a loud skip note; panics when peers are required.
pub fn peer_or_skip<T>(test: &str, found: Result<T, String>) -> Option<T> {
    match found {
        Ok(t) => Some(t),
        Err(why) if std::env::var("OUTRIDER_REQUIRE_PEERS").as_deref() == Ok("1") => {
            panic!("{test}: required peer missing: {why}")
        }
        Err(why) => {
            eprintln!("SKIPPED {test}: {why} (set OUTRIDER_REQUIRE_PEERS=1 to fail instead)");
            None
        }
    }
}
