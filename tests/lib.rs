//! Whole-system tests live in `tests/tests/it/` (one test binary); this crate holds no code of its own.
