//! Cross-crate integration tests (coordinator, workers and storage end to end).
//!
//! Empty for now: the arena's own black-box tests live in `arena/tests/it`.
