//! Batched inference: one policy network answering the forward passes of every player that
//! runs it in a worker's arenas, so the arenas share one matrix product per step instead of one
//! each.
//!
//! A [`BatchedNet`] owns a thread. A player sends its network input and blocks for the answer;
//! the thread takes the first waiting request, every other request already queued (up to
//! [`BATCH_ROWS_MAX`]), runs the actor (and the critic, when a request wants values) on all of
//! them at once, and answers each. No request waits for company: a batch is whatever arrived
//! while the previous one ran. A row's outputs have the same bits alone or in a batch of any
//! size (tested in `policy.rs`), so batching never changes a match and replays stay exact.
//! The thread ends when the last handle is dropped.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;

use burn::prelude::*;

use crate::learned::Checkpoint;

/// Most rows in one batched forward pass.
pub const BATCH_ROWS_MAX: usize = 256;

struct Request {
    x: Vec<f32>,
    value: bool,
    reply: mpsc::SyncSender<Option<(Vec<f32>, f32)>>,
}

/// Batches answered and rows in them.
#[derive(Debug, Default)]
pub struct BatchStats {
    /// Forward passes run.
    pub batches: AtomicU64,
    /// Rows answered.
    pub rows: AtomicU64,
}

/// A handle to a network served in batches; clones share the network and its thread.
#[derive(Clone)]
pub struct BatchedNet {
    tx: mpsc::Sender<Request>,
    obs_dim: usize,
    stats: Arc<BatchStats>,
}

impl std::fmt::Debug for BatchedNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchedNet")
            .field("obs_dim", &self.obs_dim)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl BatchedNet {
    /// Serves `ckpt`'s network from a new thread.
    pub fn spawn(ckpt: Arc<Checkpoint>) -> std::io::Result<Self> {
        let (tx, rx) = mpsc::channel::<Request>();
        let stats = Arc::new(BatchStats::default());
        let obs_dim = ckpt.spec.obs_dim;
        let served = Arc::clone(&stats);
        std::thread::Builder::new()
            .name("policy-batch".into())
            .spawn(move || serve(&ckpt, &rx, &served))?;
        Ok(Self { tx, obs_dim, stats })
    }

    /// The mean action (and the value when `value`) of one normalised input; None when the
    /// input has the wrong size, the output is not finite or the server is gone.
    pub fn forward(&self, x: Vec<f32>, value: bool) -> Option<(Vec<f32>, f32)> {
        if x.len() != self.obs_dim {
            return None;
        }
        let (reply, answer) = mpsc::sync_channel(1);
        self.tx.send(Request { x, value, reply }).ok()?;
        answer.recv().ok().flatten()
    }

    /// Batches and rows answered so far.
    pub fn stats(&self) -> (u64, u64) {
        (
            self.stats.batches.load(Ordering::Relaxed),
            self.stats.rows.load(Ordering::Relaxed),
        )
    }
}

fn serve(ckpt: &Checkpoint, rx: &mpsc::Receiver<Request>, stats: &BatchStats) {
    let device = ckpt.model.log_std().device();
    let (od, ad) = (ckpt.spec.obs_dim, ckpt.spec.act_dim);
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        while batch.len() < BATCH_ROWS_MAX {
            match rx.try_recv() {
                Ok(r) => batch.push(r),
                Err(_) => break,
            }
        }
        let n = batch.len();
        let x: Vec<f32> = batch.iter().flat_map(|r| r.x.iter().copied()).collect();
        let input = Tensor::<2>::from_data(TensorData::new(x, [n, od]), &device);
        let read = |t: Tensor<2>| -> Vec<f32> { t.into_data().try_to_vec().unwrap_or_default() };
        let values = if batch.iter().any(|r| r.value) {
            read(ckpt.value(input.clone()).unsqueeze_dim(1))
        } else {
            vec![0.0; n]
        };
        let means = read(ckpt.model.mean(input));
        stats.batches.fetch_add(1, Ordering::Relaxed);
        stats.rows.fetch_add(n as u64, Ordering::Relaxed);
        for (i, r) in batch.into_iter().enumerate() {
            let answer = means.get(i * ad..(i + 1) * ad).and_then(|m| {
                let v = values.get(i).copied()?;
                (m.iter().all(|x| x.is_finite()) && v.is_finite()).then(|| (m.to_vec(), v))
            });
            // A player that went away no longer waits.
            let _ = r.reply.send(answer);
        }
    }
}
