//! `LearnerService`: learners attach to a player and stream its trajectories, which
//! [`crate::routing`] queues for them.

use std::pin::Pin;
use std::sync::Arc;

use proto::v1::learner_service_server::LearnerService;
use proto::v1::{self, league_event::Event};
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};
use vocab::{LearnerId, PlayerId};

use crate::auth::Role;
use crate::clock::now_ms;
use crate::convert::status_of;
use crate::core::League;
use crate::routing::Learners;

/// The LearnerService implementation.
#[derive(Debug, Clone)]
pub struct LearnerApi {
    league: Arc<League>,
    learners: Arc<Learners>,
}

impl LearnerApi {
    /// Over the league's state and its learner table.
    pub fn new(league: Arc<League>) -> Self {
        let learners = Arc::clone(&league.learners);
        Self { league, learners }
    }
}

type TrajectoryStream = Pin<Box<dyn Stream<Item = Result<v1::TrajectoryChunk, Status>> + Send>>;

#[tonic::async_trait]
impl LearnerService for LearnerApi {
    async fn attach(
        &self,
        req: Request<v1::AttachRequest>,
    ) -> Result<Response<v1::AttachResponse>, Status> {
        self.league.tokens.check(&req, Role::Learner)?;
        let player_id = PlayerId::new(req.into_inner().player_id);
        let players = self.league.store.list_players().await.map_err(status_of)?;
        let p = players
            .iter()
            .find(|p| p.player_id == player_id && !p.retired)
            .ok_or_else(|| Status::not_found(format!("active player '{player_id}' not found")))?;
        let learner_id = self.learners.attach(
            &player_id,
            LearnerId::new(self.league.fresh_id("lr", player_id.as_str())),
        )?;
        let sha = self
            .league
            .store
            .list_versions()
            .await
            .map_err(status_of)?
            .into_iter()
            .find(|v| v.player_id == player_id && v.version == p.latest_version)
            .and_then(|v| v.checkpoint_sha256)
            .map(storage::Sha256::into_string)
            .unwrap_or_default();
        tracing::info!(%player_id, %learner_id, latest_version = p.latest_version, "learner attached");
        Ok(Response::new(v1::AttachResponse {
            learner_id: learner_id.into_string(),
            current_version: p.current_version,
            latest_version: p.latest_version,
            checkpoint_sha256: sha,
        }))
    }

    type SubscribeTrajectoriesStream = TrajectoryStream;

    async fn subscribe_trajectories(
        &self,
        req: Request<v1::SubscribeRequest>,
    ) -> Result<Response<Self::SubscribeTrajectoriesStream>, Status> {
        self.league.tokens.check(&req, Role::Learner)?;
        let sub = self
            .learners
            .subscribe(&LearnerId::new(req.into_inner().learner_id))?;
        Ok(Response::new(Box::pin(sub)))
    }

    async fn publish_version(
        &self,
        req: Request<Streaming<v1::PublishChunk>>,
    ) -> Result<Response<v1::PlayerVersion>, Status> {
        self.league.tokens.check(&req, Role::Learner)?;
        let mut stream = req.into_inner();
        let first = stream
            .message()
            .await?
            .ok_or_else(|| Status::invalid_argument("empty publish stream"))?;
        let player_id = self
            .learners
            .player_of(&LearnerId::from(&first.learner_id))
            .ok_or_else(|| Status::not_found(format!("learner '{}'", first.learner_id)))?;
        let sha = crate::convert::sha256_arg("checkpoint_sha256", &first.checkpoint_sha256)?;
        let mut bytes = first.data;
        while let Some(c) = stream.message().await? {
            if bytes.len() + c.data.len() > storage::CHECKPOINT_BYTES_MAX {
                return Err(Status::resource_exhausted(format!(
                    "checkpoint exceeds {} bytes",
                    storage::CHECKPOINT_BYTES_MAX
                )));
            }
            bytes.extend_from_slice(&c.data);
        }
        if storage::Sha256::of(&bytes) != sha {
            return Err(Status::invalid_argument(
                "the checkpoint's bytes do not match checkpoint_sha256",
            ));
        }
        let now = now_ms();
        self.league
            .store
            .put_checkpoint(&bytes, now)
            .await
            .map_err(status_of)?;
        let test = self.league.cfg.promotion.enabled.then(|| {
            let id = self.league.fresh_id("p", player_id.as_str());
            crate::promotion::test_of(&self.league, storage::PromotionId::new(id))
        });
        let (version, promotion) = self
            .league
            .store
            .publish_version(&player_id, &sha, now, test.as_ref())
            .await
            .map_err(status_of)?;
        let v = v1::PlayerVersion {
            player_id: player_id.into_string(),
            version,
            checkpoint_sha256: sha.into_string(),
            created_ms: now,
        };
        match promotion {
            Some(p) => {
                tracing::info!(player_id = %v.player_id, version, promotion_id = %p, "version published; promotion test started")
            }
            None => {
                tracing::info!(player_id = %v.player_id, version, "version published and current")
            }
        }
        self.league.emit(Event::VersionPublished(v.clone()));
        Ok(Response::new(v))
    }
}
