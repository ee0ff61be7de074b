//! The league's protobuf API (gRPC services for users, workers and learners).
//!
//! Empty for now: the `.proto` files and their tonic code generation (protox, no system protoc)
//! arrive with the league service. Only this crate will know protobuf.
