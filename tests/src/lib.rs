//! Cross-crate integration tests: a coordinator (`league serve`) and workers (`league worker`)
//! as OS processes on 127.0.0.1, on real SQLite files in temporary folders. The tests live in
//! `tests/tests/`; this crate has no code of its own.
