//! The worker's checkpoint cache: checkpoints by content hash in a folder, fetched from the
//! coordinator once (FetchCheckpoint, streamed) and verified on every read, so a corrupt or
//! truncated file is fetched again instead of being used.

use std::path::{Path, PathBuf};

use player::learned::sha256_hex;
use proto::v1::{self, worker_service_client::WorkerServiceClient};
use tonic::Status;
use tonic::transport::Channel;

/// Largest checkpoint the cache accepts (bytes), as the coordinator stores.
pub const CHECKPOINT_BYTES_MAX: u64 = 256 * 1024 * 1024;

/// Checkpoints in a folder, named by their SHA-256.
#[derive(Debug, Clone)]
pub struct CheckpointCache {
    dir: PathBuf,
}

impl CheckpointCache {
    /// A cache in `dir` (created when first written).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The default folder: `$XDG_CACHE_HOME/tt-league/checkpoints`, else
    /// `$HOME/.cache/tt-league/checkpoints`, else one under the temporary folder.
    pub fn default_dir() -> PathBuf {
        std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cache")))
            .unwrap_or_else(std::env::temp_dir)
            .join("tt-league")
            .join("checkpoints")
    }

    fn path(&self, sha: &str) -> PathBuf {
        self.dir.join(sha)
    }

    /// The cached bytes of `sha`, if present and intact (a file that fails its hash is removed).
    pub fn local(&self, sha: &str) -> Option<Vec<u8>> {
        if !proto::is_sha256_hex(sha) {
            return None;
        }
        let bytes = std::fs::read(self.path(sha)).ok()?;
        if sha256_hex(&bytes) == sha {
            Some(bytes)
        } else {
            tracing::warn!(%sha, "cached checkpoint failed its hash; fetching it again");
            let _ = std::fs::remove_file(self.path(sha));
            None
        }
    }

    /// Stores bytes under their SHA-256 (written to a name unique to this process and thread,
    /// then renamed, so neither a crash nor a concurrent reader sees a partial file); returns
    /// the hash.
    pub fn put(&self, bytes: &[u8]) -> std::io::Result<String> {
        let sha = sha256_hex(bytes);
        std::fs::create_dir_all(&self.dir)?;
        let tmp = self.dir.join(format!(
            "{sha}.part-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&tmp, bytes)?;
        std::fs::rename(&tmp, self.path(&sha))?;
        Ok(sha)
    }

    /// The bytes of `sha`: from the folder, else fetched from the coordinator, verified and
    /// stored (written to a temporary name, then renamed, so a crash leaves no partial file).
    pub async fn fetch(
        &self,
        client: &mut WorkerServiceClient<Channel>,
        token: &str,
        sha: &str,
    ) -> Result<Vec<u8>, Status> {
        if !proto::is_sha256_hex(sha) {
            return Err(Status::invalid_argument(format!(
                "'{sha}' is not a SHA-256 in lowercase hex"
            )));
        }
        if let Some(b) = self.local(sha) {
            return Ok(b);
        }
        let req = proto::authed(
            v1::FetchCheckpointRequest {
                checkpoint_sha256: sha.to_string(),
            },
            token,
        )?;
        let mut stream = client.fetch_checkpoint(req).await?.into_inner();
        let mut bytes = Vec::new();
        let mut total = None;
        while let Some(c) = stream.message().await? {
            if total.is_none() {
                if c.total_bytes > CHECKPOINT_BYTES_MAX {
                    return Err(Status::resource_exhausted(format!(
                        "checkpoint of {} bytes exceeds {CHECKPOINT_BYTES_MAX}",
                        c.total_bytes
                    )));
                }
                total = Some(c.total_bytes);
                bytes.reserve(c.total_bytes as usize);
            }
            bytes.extend_from_slice(&c.data);
            if bytes.len() as u64 > total.unwrap_or(0) {
                return Err(Status::data_loss("checkpoint stream longer than announced"));
            }
        }
        if sha256_hex(&bytes) != sha {
            return Err(Status::data_loss(format!(
                "checkpoint {sha} arrived with other bytes"
            )));
        }
        if let Err(e) = self.put(&bytes) {
            // The bytes are good; only the cache missed them.
            tracing::warn!(%sha, error = %e, "checkpoint not cached");
        }
        Ok(bytes)
    }
}
