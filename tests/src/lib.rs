//! End-to-end tests live in `tests.rs` and its modules; this library is empty on purpose.
