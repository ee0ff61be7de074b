//! A coordinator in the test process for the worker's OS-process tests.

#![allow(dead_code)]

use std::path::Path;

use arena::ArenaConfig;
use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use storage::{NewMatch, Store};

/// A match between `a` and `b` (version 1) under `cfg`, for the store's queue.
pub fn queued(id: &str, a: &str, b: &str, seed: u64, cfg: &ArenaConfig) -> NewMatch {
    NewMatch {
        match_id: id.into(),
        a: storage::PlayerVersion::new(a, 1),
        b: storage::PlayerVersion::new(b, 1),
        seed,
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: cfg.hash(),
        config_toml: toml::to_string(cfg).unwrap(),
        code_revision: "test".into(),
        ..Default::default()
    }
}

/// A coordinator on 127.0.0.1:0 (tokens "w", "l", "a").
pub struct Coordinator {
    /// Its URL.
    pub url: String,
    stop: tokio::sync::oneshot::Sender<()>,
    server: tokio::task::JoinHandle<Result<(), Box<dyn std::error::Error + Send + Sync>>>,
}

impl Coordinator {
    /// Serves `store` (at `db`) with matches of `cfg`; the scheduler is off, so the test
    /// queues its own matches.
    pub async fn start(store: &Store, db: &Path, cfg: &ArenaConfig) -> Self {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let mut lc = LeagueConfig::with_tokens(db, "w", "l", "a");
        lc.scheduler.enabled = false;
        let spec = ArenaSpec {
            version: arena::ARENA_VERSION.into(),
            config_toml: toml::to_string(cfg).unwrap(),
            config_hash: cfg.hash(),
        };
        let league = League::new(store.clone(), lc, spec);
        let (stop, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(league::server::run(listener, league, async {
            let _ = stop_rx.await;
        }));
        Self { url, stop, server }
    }

    /// Stops it and waits for a clean shutdown.
    pub async fn stop(self) {
        self.stop.send(()).unwrap();
        self.server.await.unwrap().unwrap();
    }
}
