//! League training (`learner --coordinator URL`): PPO on the trajectories the league's workers
//! stream while the learning player plays its scheduled training matches.
//!
//! 1. Attach to the player (LearnerService); the league answers with its newest version and
//!    that version's checkpoint hash, and the learner continues from exactly those weights
//!    (the starting file must hash to it).
//! 2. Subscribe to its trajectories. Each chunk is one side of one training match at one
//!    policy version: the network input, the sampled action, mean, log-std, log-probability,
//!    value, and each step's physics signals, from which [`crate::reward`] computes the reward
//!    here, so reward weights are the learner's alone.
//! 3. A chunk more than `version_lag_max` versions behind the newest published one is dropped
//!    (counted); a younger one enters the update through PPO's clipped ratio against the
//!    log-probability it was drawn with, the clipped importance weight of its own policy.
//!    Chunks of scripted players or of another network shape are dropped (counted).
//! 4. Every `samples_per_update` samples: one PPO update ([`crate::ppo::Ppo::update_batch`]);
//!    every `publish_every` updates the checkpoint is published as a new version, which
//!    training matches play next and which the league rates as a frozen opponent once
//!    superseded. On stopping, the newest weights (published or not) are written to
//!    `policy-latest.safetensors`. The observation normaliser is the starting checkpoint's, frozen: chunks carry
//!    inputs normalised by the version that drew them, and one normaliser keeps every version's
//!    inputs comparable.
//!
//! While an update runs the subscription is not read; the league's bounded queue fills and its
//! scheduler pauses training matches until the learner catches up.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use player::learned::{Checkpoint, Decision, ValueNorm, sha256_hex};
use player::signals::{SIGNALS_DIM, StepSignals};
use proto::authed;
use proto::v1::{self, learner_service_client::LearnerServiceClient};
use serde::Serialize;
use vocab::ReceivedCounts;

use crate::ppo::{Batch, Ppo, PpoConfig, Segment};
use crate::reward::{RewardConfig, RewardTerms};
use crate::train::{RolloutSummary, UpdateLog};

/// Bytes per PublishVersion chunk.
pub const PUBLISH_CHUNK_BYTES: usize = 1 << 20;
/// Largest message the learner decodes (a trajectory chunk of 2,048 steps is about 2 MB).
pub const MESSAGE_BYTES_MAX: usize = 16 << 20;
/// How many returns a resumed checkpoint's critic scale counts as in the running statistics
/// (so the first batches refine it rather than replace it).
pub const RESUMED_RETURNS: f64 = 10_000.0;

/// League training settings.
#[derive(Debug, Clone)]
pub struct LeagueLearnConfig {
    /// Coordinator URL.
    pub coordinator: String,
    /// TLS files for an `https://` coordinator.
    pub tls: proto::ClientTls,
    /// The learner role's bearer token.
    pub token: String,
    /// The learning player's id.
    pub player_id: String,
    /// The starting checkpoint: the player's newest version.
    pub checkpoint: Vec<u8>,
    /// Samples per PPO update (TTRL: 24 steps x 4096 environments; a one-machine league
    /// produces far fewer per second, so the default is 6,144).
    pub samples_per_update: usize,
    /// Publish a version every this many updates.
    pub publish_every: usize,
    /// Oldest data used: at most this many versions behind the newest published one.
    pub version_lag_max: u32,
    /// Stop after this many updates (0: until stopped).
    pub updates: usize,
    /// Control step of the league's arena (s): shaping rates are per second.
    pub control_dt_s: f32,
    /// Rewards.
    pub rewards: RewardConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// Folder for league.jsonl and the published checkpoints.
    pub out: PathBuf,
}

/// One update's line of `league.jsonl`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct LeagueUpdateLog {
    /// The statistics a local run logs (rallies count received serves).
    #[serde(flatten)]
    pub update: UpdateLog,
    /// The newest published version when the update ran.
    pub version: u32,
    /// Samples used in this update, by the version that drew them.
    pub samples_by_version: BTreeMap<u32, u64>,
    /// Chunks dropped as older than the version lag, so far.
    pub dropped_stale_chunks: u64,
    /// Chunks dropped as not this policy's (a scripted side, another shape), so far.
    pub dropped_foreign_chunks: u64,
    /// The version published after this update, if one was.
    pub published: Option<u32>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct LeagueRunSummary {
    /// Updates run.
    pub updates: usize,
    /// Versions published, in order.
    pub published: Vec<u32>,
    /// Samples received per version over the run.
    pub samples_by_version: BTreeMap<u32, u64>,
}

/// What the learner does with a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Train on it.
    Use,
    /// Drawn by a version more than the lag behind the newest published one: dropped.
    Stale,
    /// Not this policy's (a scripted side, another network shape, a version the learner never
    /// published): dropped.
    Foreign,
}

/// The verdict on chunk `c` for a policy of `obs_dim` x `act_dim` whose newest published
/// version is `version`.
pub fn verdict(
    c: &v1::TrajectoryChunk,
    obs_dim: usize,
    act_dim: usize,
    version: u32,
    lag_max: u32,
) -> Verdict {
    let ours = c.obs_dim as usize == obs_dim
        && c.act_dim as usize == act_dim
        && c.log_std.len() == act_dim
        && c.means.len() == c.log_probs.len() * act_dim
        && c.version <= version;
    if !ours {
        Verdict::Foreign
    } else if version - c.version > lag_max {
        Verdict::Stale
    } else {
        Verdict::Use
    }
}

/// A chunk turned into a segment's arrays, with its rewards and counts.
struct Prepared {
    rewards: Vec<f32>,
    terms: RewardTerms,
    counts: ReceivedCounts,
}

/// The rewards of chunk `c` from its signals; None when its signals are unusable. A per-ball
/// policy's (strike-residual) rows are balls ([`prepare_balls`]); every other policy's are
/// control steps, rewarded by [`RewardConfig::terms`].
fn prepare(
    c: &v1::TrajectoryChunk,
    rw: &RewardConfig,
    dt: f32,
    per_ball: bool,
) -> Option<Prepared> {
    let (steps, ad) = (c.log_probs.len(), c.act_dim as usize);
    if c.signals_dim as usize != SIGNALS_DIM || c.signals.len() != steps * SIGNALS_DIM {
        return None;
    }
    if per_ball {
        return prepare_balls(c, rw);
    }
    let zero = vec![0.0; ad];
    let mut out = Prepared {
        rewards: Vec::with_capacity(steps),
        terms: RewardTerms::default(),
        counts: ReceivedCounts::default(),
    };
    for t in 0..steps {
        let s = StepSignals::from_row(&c.signals[t * SIGNALS_DIM..(t + 1) * SIGNALS_DIM])?;
        let a = &c.actions[t * ad..(t + 1) * ad];
        let prev = if t == 0 || c.dones[t - 1] {
            &zero[..]
        } else {
            &c.actions[(t - 1) * ad..t * ad]
        };
        let terms = rw.terms(&s, a, prev, dt, None);
        out.terms.add(&terms);
        out.rewards.push(terms.total());
        out.counts += s.received_counts(rw.contact_tau_m);
    }
    Some(out)
}

/// A strike-residual chunk: each row is one ball the policy decided, its signals folded
/// over the steps until the ball was decided, and its own episode (a chunk with a row that
/// does not end its episode is not a per-ball chunk: None). The reward is
/// `rw.strike_valid_return` when the ball was returned validly, else 0; the counts count
/// balls (every ball, not only serves: `serves` is the balls decided).
fn prepare_balls(c: &v1::TrajectoryChunk, rw: &RewardConfig) -> Option<Prepared> {
    if !c.dones.iter().all(|d| *d) {
        return None;
    }
    let mut out = Prepared {
        rewards: Vec::with_capacity(c.dones.len()),
        terms: RewardTerms::default(),
        counts: ReceivedCounts::default(),
    };
    for row in c.signals.chunks(SIGNALS_DIM) {
        let s = StepSignals::from_row(row)?;
        let r = if s.valid_return {
            rw.strike_valid_return
        } else {
            0.0
        };
        out.terms.table_success += r;
        out.rewards.push(r);
        out.counts += ReceivedCounts {
            serves: 1,
            contacts: u64::from(s.contact),
            valid_returns: u64::from(s.valid_return),
            hits_at_tau: u64::from(s.min_dist_m <= rw.contact_tau_m),
        };
    }
    Some(out)
}

async fn publish(
    client: &mut LearnerServiceClient<tonic::transport::Channel>,
    token: &str,
    learner_id: &str,
    bytes: &[u8],
) -> Result<v1::PlayerVersion> {
    let sha = sha256_hex(bytes);
    let chunks: Vec<v1::PublishChunk> = bytes
        .chunks(PUBLISH_CHUNK_BYTES)
        .enumerate()
        .map(|(i, d)| v1::PublishChunk {
            learner_id: if i == 0 {
                learner_id.into()
            } else {
                String::new()
            },
            checkpoint_sha256: if i == 0 { sha.clone() } else { String::new() },
            data: d.to_vec(),
        })
        .collect();
    let v = client
        .publish_version(authed(tokio_stream::iter(chunks), token)?)
        .await
        .map_err(|s| anyhow::anyhow!("publishing a version: {}", s.message()))?;
    Ok(v.into_inner())
}

/// Runs league training until `cfg.updates` updates are done, the league ends the stream, or
/// `stop` turns true; calls `progress` after every update.
pub async fn run(
    cfg: &LeagueLearnConfig,
    mut stop: tokio::sync::watch::Receiver<bool>,
    mut progress: impl FnMut(&LeagueUpdateLog),
) -> Result<LeagueRunSummary> {
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    let (mut client, att) = attach(cfg).await?;
    let device = Device::default().autodiff();
    let mut ckpt = Checkpoint::from_bytes(&cfg.checkpoint, Some(&att.checkpoint_sha256), &device)
        .map_err(|e| anyhow::anyhow!("the starting checkpoint: {e}"))?;
    let (od, ad) = (ckpt.spec.obs_dim, ckpt.spec.act_dim);
    let per_ball = ckpt.spec.decision() == Decision::PerBall;
    let mut version = att.latest_version;
    tracing::info!(player_id = %cfg.player_id, learner_id = %att.learner_id, version, "attached");
    let mut stream = client
        .subscribe_trajectories(authed(
            v1::SubscribeRequest {
                learner_id: att.learner_id.clone(),
            },
            &cfg.token,
        )?)
        .await
        .map_err(|s| anyhow::anyhow!("subscribing: {}", s.message()))?
        .into_inner();
    let mut ppo = Ppo::new(cfg.ppo.clone());
    if ckpt.value_norm != ValueNorm::default() {
        // The checkpoint's critic already predicts in its learner's units: keep them.
        ppo.resume_value_norm(ckpt.value_norm, RESUMED_RETURNS);
    }
    let mut log = crate::tensorboard::RunLog::create(&cfg.out, "league")?;
    let mut summary = LeagueRunSummary {
        updates: 0,
        published: vec![],
        samples_by_version: BTreeMap::new(),
    };
    let mut dropped = Dropped::default();
    let mut env_steps = 0u64;
    let mut update = 0usize;
    let (mut published_bytes, mut published_at) = (None, 0usize);
    while cfg.updates == 0 || update < cfg.updates {
        let t0 = Instant::now();
        let source = Source {
            cfg,
            dims: (od, ad),
            version,
            per_ball,
        };
        let Some(f) = source
            .fill(&mut stream, &mut stop, &mut dropped, &mut summary)
            .await?
        else {
            break;
        };
        let rollout_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (model, stats) = tokio::task::block_in_place(|| {
            ppo.update_batch(ckpt.model.clone(), &f.batch, &device)
        })?;
        ckpt.model = model;
        ckpt.value_norm = stats.value_norm;
        let update_s = t1.elapsed().as_secs_f64();
        update += 1;
        env_steps += f.batch.len() as u64;
        let at_version = version;
        let mut published = None;
        if cfg.publish_every > 0 && update.is_multiple_of(cfg.publish_every) {
            let (v, bytes) = publish_kept(&mut client, cfg, &att.learner_id, &ckpt).await?;
            version = v;
            published = Some(v);
            (published_bytes, published_at) = (Some(bytes), update);
            summary.published.push(v);
        }
        let (at, timing) = ((update, env_steps), (rollout_s, update_s));
        let versions = (at_version, published);
        let line = update_line(cfg, at, timing, f, &stats, &dropped, versions);
        log.write(&line)?;
        progress(&line);
    }
    summary.updates = update;
    if update > 0 {
        // The newest weights, published or not, stay with the run.
        let bytes = match published_bytes {
            Some(b) if published_at == update => b,
            _ => ckpt.to_bytes()?,
        };
        std::fs::write(cfg.out.join("policy-latest.safetensors"), bytes)?;
    }
    Ok(summary)
}

/// The log line of one league update: `(update, env_steps)` so far, the rollout's and the
/// update's seconds, the version the samples were gathered for and the one published after.
fn update_line(
    cfg: &LeagueLearnConfig,
    (update, env_steps): (usize, u64),
    (rollout_s, update_s): (f64, f64),
    f: Filled,
    stats: &crate::ppo::UpdateStats,
    dropped: &Dropped,
    (version, published): (u32, Option<u32>),
) -> LeagueUpdateLog {
    let n = f.batch.len() as f32;
    LeagueUpdateLog {
        update: UpdateLog::new(
            RolloutSummary {
                update,
                env_steps,
                terms: f.terms.mean_over(n),
                counts: f.counts,
                contact_tau_m: cfg.rewards.contact_tau_m,
                stage: 0,
                samples: n,
                rollout_s,
                update_s,
                predictor_mse: None,
            },
            stats,
        ),
        version,
        samples_by_version: f.by_version,
        dropped_stale_chunks: dropped.stale,
        dropped_foreign_chunks: dropped.foreign,
        published,
    }
}

/// Publishes the current weights as the player's next version and keeps a copy as
/// `policy-vNNNN.safetensors` in the run's folder; the version and the bytes.
async fn publish_kept(
    client: &mut LearnerServiceClient<tonic::transport::Channel>,
    cfg: &LeagueLearnConfig,
    learner_id: &str,
    ckpt: &Checkpoint,
) -> Result<(u32, Vec<u8>)> {
    let bytes = ckpt.to_bytes()?;
    let v = publish(client, &cfg.token, learner_id, &bytes).await?;
    std::fs::write(
        cfg.out
            .join(format!("policy-v{:04}.safetensors", v.version)),
        &bytes,
    )?;
    tracing::info!(version = v.version, sha256 = %v.checkpoint_sha256, "version published");
    Ok((v.version, bytes))
}

/// Connects, attaches to the player, and checks that the starting checkpoint is the player's
/// newest version.
async fn attach(
    cfg: &LeagueLearnConfig,
) -> Result<(
    LearnerServiceClient<tonic::transport::Channel>,
    v1::AttachResponse,
)> {
    let channel = proto::endpoint_with_tls(&cfg.coordinator, &cfg.tls)?
        .connect()
        .await
        .with_context(|| format!("connecting to {}", cfg.coordinator))?;
    let mut client = LearnerServiceClient::new(channel)
        .max_decoding_message_size(MESSAGE_BYTES_MAX)
        .max_encoding_message_size(MESSAGE_BYTES_MAX);
    let att = client
        .attach(authed(
            v1::AttachRequest {
                player_id: cfg.player_id.clone(),
            },
            &cfg.token,
        )?)
        .await
        .map_err(|s| anyhow::anyhow!("attaching to {}: {}", cfg.player_id, s.message()))?
        .into_inner();
    let sha = sha256_hex(&cfg.checkpoint);
    if sha != att.checkpoint_sha256 {
        bail!(
            "the starting checkpoint ({sha}) is not {}'s newest version {} ({}): start from that version's file",
            cfg.player_id,
            att.latest_version,
            att.checkpoint_sha256
        );
    }
    Ok((client, att))
}

/// Chunks dropped so far: too far behind the published version, or not this learner's
/// (another shape, unusable rewards, refused by the batch).
#[derive(Debug, Default)]
struct Dropped {
    stale: u64,
    foreign: u64,
}

/// One update's batch from the trajectory stream, and what it holds.
struct Filled {
    batch: Batch,
    by_version: BTreeMap<u32, u64>,
    terms: RewardTerms,
    counts: ReceivedCounts,
}

/// What a batch is filled against: the run's settings, the policy's (observation, action)
/// sizes, and the version published last.
struct Source<'a> {
    cfg: &'a LeagueLearnConfig,
    dims: (usize, usize),
    version: u32,
    /// The policy decides once per ball (strike-residual): rows are balls.
    per_ball: bool,
}

impl Source<'_> {
    /// Reads chunks until the batch holds `cfg.samples_per_update` samples; None when `stop`
    /// turns true or the league ends the stream first (the partial batch is dropped).
    async fn fill(
        &self,
        stream: &mut tonic::Streaming<v1::TrajectoryChunk>,
        stop: &mut tokio::sync::watch::Receiver<bool>,
        dropped: &mut Dropped,
        summary: &mut LeagueRunSummary,
    ) -> Result<Option<Filled>> {
        let (cfg, (od, ad)) = (self.cfg, self.dims);
        let mut f = Filled {
            batch: Batch::new(od, ad),
            by_version: BTreeMap::new(),
            terms: RewardTerms::default(),
            counts: ReceivedCounts::default(),
        };
        while f.batch.len() < cfg.samples_per_update {
            let chunk = tokio::select! {
                m = stream.message() => m,
                _ = stop.changed() => return Ok(None),
            };
            let c = match chunk {
                Ok(Some(c)) => c,
                Ok(None) => {
                    tracing::warn!("the league ended the trajectory stream");
                    return Ok(None);
                }
                Err(s) => bail!("the trajectory stream failed: {}", s.message()),
            };
            match verdict(&c, od, ad, self.version, cfg.version_lag_max) {
                Verdict::Use => {}
                Verdict::Stale => {
                    dropped.stale += 1;
                    continue;
                }
                Verdict::Foreign => {
                    dropped.foreign += 1;
                    continue;
                }
            }
            let Some(p) = prepare(&c, &cfg.rewards, cfg.control_dt_s, self.per_ball) else {
                dropped.foreign += 1;
                continue;
            };
            let seg = Segment {
                obs: &c.observations,
                actions: &c.actions,
                means: &c.means,
                log_std: &c.log_std,
                log_probs: &c.log_probs,
                values: &c.values,
                rewards: &p.rewards,
                dones: &c.dones,
                // The value of the observation after the chunk (sent by the worker when the
                // rally went on); a chunk without one falls back to its own last value.
                last_value: c
                    .bootstrap_value
                    .or_else(|| c.values.last().copied())
                    .unwrap_or(0.0),
            };
            if let Err(e) = f.batch.push_segment(&seg, cfg.ppo.gamma, cfg.ppo.lambda) {
                tracing::warn!(error = %e, match_id = %c.match_id, "chunk refused");
                dropped.foreign += 1;
                continue;
            }
            let steps = c.log_probs.len() as u64;
            *f.by_version.entry(c.version).or_default() += steps;
            *summary.samples_by_version.entry(c.version).or_default() += steps;
            f.terms.add(&p.terms);
            f.counts += p.counts;
        }
        Ok(Some(f))
    }
}

/// The id of the league player named or identified by `name_or_id`.
pub async fn resolve_player(
    coordinator: &str,
    tls: &proto::ClientTls,
    name_or_id: &str,
) -> Result<String> {
    let channel = proto::endpoint_with_tls(coordinator, tls)?
        .connect()
        .await
        .with_context(|| format!("connecting to {coordinator}"))?;
    let mut c = proto::v1::league_service_client::LeagueServiceClient::new(channel);
    let players = proto::all_players(&mut c, false)
        .await
        .map_err(|s| anyhow::anyhow!("listing players: {}", s.message()))?
        .players;
    players
        .iter()
        .find(|p| p.player_id == name_or_id)
        .or_else(|| players.iter().find(|p| p.name == name_or_id))
        .map(|p| p.player_id.clone())
        .with_context(|| format!("the league has no player '{name_or_id}'"))
}

/// One update as a progress line.
pub fn progress_line(l: &LeagueUpdateLog) -> String {
    let u = &l.update;
    let pct = |x: u64| 100.0 * x as f64 / u.rallies.max(1) as f64;
    format!(
        "[learner] update {:>4}  v{}{}  samples {:>6} {:?}  reward {:>7.3}  received {:>4} contact {:>5.1} % valid {:>5.1} %  kl {:.4} (max {:.4})  ev {:>5.2}  lr {:.1e}  dropped stale {} foreign {}  wait {:.0} s update {:.1} s",
        u.update,
        l.version,
        l.published.map_or(String::new(), |v| format!(" -> v{v}")),
        u.env_steps,
        l.samples_by_version,
        u.mean_reward,
        u.rallies,
        pct(u.contacts),
        pct(u.valid_returns),
        u.kl,
        u.kl_max,
        u.explained_variance,
        u.lr_used,
        l.dropped_stale_chunks,
        l.dropped_foreign_chunks,
        u.rollout_s,
        u.update_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(version: u32, steps: usize, policy: bool) -> v1::TrajectoryChunk {
        let (od, ad) = (4, 2);
        v1::TrajectoryChunk {
            version,
            obs_dim: od,
            act_dim: ad,
            observations: vec![0.1; steps * od as usize],
            actions: vec![0.2; steps * ad as usize],
            means: if policy {
                vec![0.0; steps * ad as usize]
            } else {
                vec![]
            },
            log_std: if policy {
                vec![-1.0; ad as usize]
            } else {
                vec![]
            },
            log_probs: vec![-1.0; steps],
            rewards: vec![0.0; steps],
            dones: (0..steps).map(|t| t + 1 == steps).collect(),
            values: vec![0.0; steps],
            signals_dim: SIGNALS_DIM as u32,
            signals: (0..steps)
                .flat_map(|t| {
                    StepSignals {
                        incoming: true,
                        min_dist_m: 0.1,
                        touch_err_m: player::signals::FAR_M,
                        rally_end: t + 1 == steps,
                        point_lost: t + 1 == steps,
                        received: t + 1 == steps,
                        ..StepSignals::default()
                    }
                    .to_row()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn chunks_older_than_the_lag_or_not_this_policys_are_dropped() {
        // Newest published version 5, lag 1: versions 4 and 5 train, 3 is stale.
        assert_eq!(verdict(&chunk(5, 3, true), 4, 2, 5, 1), Verdict::Use);
        assert_eq!(verdict(&chunk(4, 3, true), 4, 2, 5, 1), Verdict::Use);
        assert_eq!(verdict(&chunk(3, 3, true), 4, 2, 5, 1), Verdict::Stale);
        assert_eq!(verdict(&chunk(3, 3, true), 4, 2, 5, 2), Verdict::Use);
        // A scripted side, another shape, a version never published.
        assert_eq!(verdict(&chunk(5, 3, false), 4, 2, 5, 1), Verdict::Foreign);
        assert_eq!(verdict(&chunk(5, 3, true), 5, 2, 5, 1), Verdict::Foreign);
        assert_eq!(verdict(&chunk(6, 3, true), 4, 2, 5, 1), Verdict::Foreign);
    }

    #[test]
    fn rewards_come_from_the_streamed_signals() {
        let rw = RewardConfig::default();
        let p = prepare(&chunk(1, 3, true), &rw, 0.02, false).unwrap();
        // Contact shaping at 0.1 m on every step, the lost point on the last, and the action
        // rate only between steps of the same rally.
        let shaping = 150.0 * 0.02 * (0.25 / 0.35);
        let size = -0.05 * 2.0 * 0.04;
        let first_rate = -0.05 * 2.0 * 0.04;
        assert!(
            (p.rewards[0] - (shaping + size + first_rate)).abs() < 1e-5,
            "{:?}",
            p.rewards
        );
        assert!((p.rewards[1] - (shaping + size)).abs() < 1e-5);
        assert!((p.rewards[2] - (shaping + size - 20.0)).abs() < 1e-5);
        assert_eq!(p.counts.serves, 1, "one received serve");
        let mut bad = chunk(1, 3, true);
        bad.signals.pop();
        assert!(prepare(&bad, &rw, 0.02, false).is_none());
    }

    #[test]
    fn a_strike_residual_ball_earns_its_valid_return() {
        let rw = RewardConfig::default();
        let ball = |valid: bool, contact: bool| StepSignals {
            contact,
            valid_return: valid,
            min_dist_m: if contact { 0.0 } else { 0.5 },
            rally_end: !valid,
            ..StepSignals::default()
        };
        let rows = [ball(true, true), ball(false, true), ball(false, false)];
        let mut c = chunk(1, 3, true);
        c.dones = vec![true; 3];
        c.signals = rows.iter().flat_map(|r| r.to_row()).collect();
        let p = prepare(&c, &rw, 0.02, true).unwrap();
        assert_eq!(p.rewards, vec![rw.strike_valid_return, 0.0, 0.0]);
        let counts = ReceivedCounts {
            serves: 3,
            contacts: 2,
            valid_returns: 1,
            hits_at_tau: 2,
        };
        assert_eq!(p.counts, counts);
        // A row that does not end its episode is a per-step chunk, not balls.
        c.dones[1] = false;
        assert!(prepare(&c, &rw, 0.02, true).is_none());
    }
}
