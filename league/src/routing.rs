//! The routing of trajectories from workers to the learner attached to a player.
//!
//! Each attached learner has a bounded queue of trajectory chunks. Uploads go into it without
//! waiting; a full queue refuses the upload with RESOURCE_EXHAUSTED, and the scheduler stops
//! scheduling training matches for a learner whose queue is fuller than
//! `scheduler.learner_backlog_max`, so a slow learner slows the league's training matches, never
//! the coordinator.

use std::collections::HashMap;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};

use proto::v1;
use tokio::sync::mpsc;
use tokio_stream::Stream;
use tonic::Status;
use vocab::{LearnerId, PlayerId};

struct Slot {
    learner_id: LearnerId,
    tx: mpsc::Sender<v1::TrajectoryChunk>,
    /// Taken by the one subscription.
    rx: Option<mpsc::Receiver<v1::TrajectoryChunk>>,
    subscribed: bool,
}

/// An attached learner as the dashboard and metrics see it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct LearnerState {
    /// The player it trains.
    pub player_id: PlayerId,
    /// Its id.
    pub learner_id: LearnerId,
    /// Whether its trajectory stream is open.
    pub subscribed: bool,
    /// Chunks waiting in its queue.
    pub queued_chunks: usize,
    /// The queue's capacity (chunks).
    pub queue_chunks: usize,
}

/// Learners by the player they train.
pub struct Learners {
    queue_chunks: usize,
    slots: Mutex<HashMap<PlayerId, Slot>>,
}

impl std::fmt::Debug for Learners {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Learners")
            .field("queue_chunks", &self.queue_chunks)
            .finish_non_exhaustive()
    }
}

impl Learners {
    /// Queues of `queue_chunks` chunks each.
    pub fn new(queue_chunks: usize) -> Self {
        Self {
            queue_chunks: queue_chunks.max(1),
            slots: Mutex::new(HashMap::new()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<PlayerId, Slot>> {
        self.slots.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Attaches learner `learner_id` to `player_id`; refused while another learner is
    /// subscribed.
    pub fn attach(&self, player_id: &PlayerId, learner_id: LearnerId) -> Result<LearnerId, Status> {
        let mut slots = self.lock();
        if slots.get(player_id).is_some_and(|s| s.subscribed) {
            return Err(Status::failed_precondition(format!(
                "a learner is already attached to {player_id}"
            )));
        }
        let (tx, rx) = mpsc::channel(self.queue_chunks);
        slots.insert(
            player_id.clone(),
            Slot {
                learner_id: learner_id.clone(),
                tx,
                rx: Some(rx),
                subscribed: false,
            },
        );
        Ok(learner_id)
    }

    /// Every attached learner, by player id.
    pub fn snapshot(&self) -> Vec<LearnerState> {
        let mut v: Vec<LearnerState> = self
            .lock()
            .iter()
            .map(|(p, s)| LearnerState {
                player_id: p.clone(),
                learner_id: s.learner_id.clone(),
                subscribed: s.subscribed,
                queued_chunks: self.queue_chunks - s.tx.capacity(),
                queue_chunks: self.queue_chunks,
            })
            .collect();
        v.sort_by(|a, b| a.player_id.cmp(&b.player_id));
        v
    }

    /// Detaches every learner; their subscriptions end once drained.
    pub fn detach_all(&self) {
        self.lock().clear();
    }

    /// The player a learner trains.
    pub fn player_of(&self, learner_id: &LearnerId) -> Option<PlayerId> {
        self.lock()
            .iter()
            .find(|(_, s)| s.learner_id == *learner_id)
            .map(|(p, _)| p.clone())
    }

    /// Whether `player_id` has a subscribed learner whose queue is at most `backlog_max` full.
    pub fn keeping_up(&self, player_id: &PlayerId, backlog_max: f64) -> bool {
        self.lock().get(player_id).is_some_and(|s| {
            let used = self.queue_chunks - s.tx.capacity();
            s.subscribed && (used as f64) <= backlog_max * self.queue_chunks as f64
        })
    }

    /// Hands a chunk to its player's learner without waiting.
    pub fn deliver(&self, chunk: v1::TrajectoryChunk) -> Result<(), Status> {
        let slots = self.lock();
        let Some(slot) = slots.get(chunk.player_id.as_str()).filter(|s| s.subscribed) else {
            return Err(Status::failed_precondition(format!(
                "no learner is subscribed to {}'s trajectories",
                chunk.player_id
            )));
        };
        slot.tx.try_send(chunk).map_err(|e| match e {
            mpsc::error::TrySendError::Full(_) => {
                Status::resource_exhausted("the learner's trajectory queue is full")
            }
            mpsc::error::TrySendError::Closed(_) => {
                Status::failed_precondition("the learner went away")
            }
        })
    }

    /// The trajectory stream of attached learner `learner_id` (once).
    pub(crate) fn subscribe(
        self: &Arc<Self>,
        learner_id: &LearnerId,
    ) -> Result<Subscription, Status> {
        let mut slots = self.lock();
        let (player, slot) = slots
            .iter_mut()
            .find(|(_, s)| s.learner_id == *learner_id)
            .ok_or_else(|| Status::not_found(format!("learner {learner_id} is not attached")))?;
        let rx = slot.rx.take().ok_or_else(|| {
            Status::failed_precondition(format!("learner {learner_id} is already subscribed"))
        })?;
        slot.subscribed = true;
        Ok(Subscription {
            rx,
            learners: Arc::clone(self),
            player_id: player.clone(),
            learner_id: learner_id.clone(),
        })
    }
}

/// A learner's trajectory stream; dropping it (the learner disconnected) detaches the learner.
pub(crate) struct Subscription {
    rx: mpsc::Receiver<v1::TrajectoryChunk>,
    learners: Arc<Learners>,
    player_id: PlayerId,
    learner_id: LearnerId,
}

impl Stream for Subscription {
    type Item = Result<v1::TrajectoryChunk, Status>;
    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        self.rx.poll_recv(cx).map(|c| c.map(Ok))
    }
}

impl Drop for Subscription {
    fn drop(&mut self) {
        let mut slots = self.learners.lock();
        if slots
            .get(&self.player_id)
            .is_some_and(|s| s.learner_id == self.learner_id)
        {
            slots.remove(&self.player_id);
            tracing::info!(player_id = %self.player_id, learner_id = %self.learner_id, "learner detached");
        }
    }
}
