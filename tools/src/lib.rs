//! Operator tools shared code.
