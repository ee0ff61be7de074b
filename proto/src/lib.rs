//! The league's protobuf API (`proto/tt/league/v1/league.proto`): messages and tonic clients and
//! servers for `LeagueService` (users), `WorkerService` (workers) and `LearnerService` (learners).
//! Only this crate knows protobuf; other crates convert at the edge.

#![allow(missing_debug_implementations)] // generated code
#![allow(clippy::all)] // generated code

/// Generated messages and services, package `tt.league.v1`.
pub mod v1 {
    tonic::include_proto!("tt.league.v1");
}

/// The encoded file descriptor set, for gRPC server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/league_descriptor.bin"));

/// Whether `s` has the API's checkpoint-hash form: a SHA-256 in 64 lowercase hex digits.
pub fn is_sha256_hex(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|c| matches!(c, b'0'..=b'9' | b'a'..=b'f'))
}

#[cfg(test)]
mod tests {
    use super::v1;
    use prost::Message;

    #[test]
    fn messages_round_trip() {
        let m = v1::Match {
            match_id: "m1".into(),
            sides: vec![v1::MatchSide {
                player_id: "p".into(),
                version: 3,
                kind: Some(v1::PlayerKind {
                    kind: Some(v1::player_kind::Kind::Planner(v1::PlannerParams {
                        skill_noise: 0.5,
                        shots: v1::ShotPolicy::Placed as i32,
                    })),
                }),
            }],
            seed: 42,
            score: vec![11, 7],
            ..Default::default()
        };
        let back = v1::Match::decode(m.encode_to_vec().as_slice()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn descriptor_names_the_three_services() {
        let fds = prost_types::FileDescriptorSet::decode(super::FILE_DESCRIPTOR_SET).unwrap();
        let services: Vec<&str> = fds
            .file
            .iter()
            .flat_map(|f| f.service.iter())
            .filter_map(|s| s.name.as_deref())
            .collect();
        assert_eq!(
            services,
            ["LeagueService", "WorkerService", "LearnerService"]
        );
    }
}

/// Serves per evaluation job. The league cuts an evaluation of `n` serves into
/// `ceil(n / EVAL_SERVES_PER_JOB)` jobs, job `k` seeded `seed + k`, and `league eval` cuts a
/// local evaluation the same way, so both give the same counts for the same seed.
pub const EVAL_SERVES_PER_JOB: u32 = 50;
