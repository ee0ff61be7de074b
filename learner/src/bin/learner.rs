//! `learner`: PPO for the league's learned players.

use std::process::Command;

use anyhow::{Context, Result, bail};
use arena::tools::bench::median;
use clap::{Parser, Subcommand};
use learner::bench::{BenchShape, burn_update_s};
use learner::ppo::PpoConfig;
use serde_json::json;

#[derive(Parser, Debug)]
#[command(
    name = "learner",
    version,
    about = "PPO in burn for the table-tennis league: league training (no subcommand, --coordinator), local training, and the benchmark against PyTorch."
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    /// Without a subcommand: train a league player from the trajectories its training matches
    /// stream (`learner --coordinator URL --player NAME --checkpoint FILE`).
    #[command(flatten)]
    league: LeagueArgs,
}

#[derive(clap::Args, Debug)]
struct LeagueArgs {
    /// Coordinator URL (e.g. http://127.0.0.1:50051, or https:// with --ca).
    #[arg(long)]
    coordinator: Option<String>,
    /// TLS files for an `https://` coordinator.
    #[command(flatten)]
    tls: proto::ClientTls,
    /// The learning player's name or id (a policy player of the league).
    #[arg(long)]
    player: Option<String>,
    /// The player's newest version's checkpoint, to continue from (its hash is checked
    /// against the league's).
    #[arg(long)]
    checkpoint: Option<std::path::PathBuf>,
    /// The learner role's token.
    #[arg(long, env = "LEAGUE_LEARNER_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Samples per PPO update.
    #[arg(long, default_value_t = 6_144)]
    samples_per_update: usize,
    /// Publish a new version every this many updates.
    #[arg(long, default_value_t = 5)]
    publish_every: usize,
    /// Use data at most this many versions behind the newest published one; older is dropped.
    #[arg(long, default_value_t = 1)]
    version_lag_max: u32,
    /// Stop after this many updates (0: until Ctrl-C).
    #[arg(long, default_value_t = 0)]
    updates: usize,
    /// Contact shaping threshold (m).
    #[arg(long, default_value_t = 0.35)]
    contact_tau_m: f32,
    /// Folder for league.jsonl, learning.png and the published checkpoints.
    #[arg(long, default_value = "out/league-learner")]
    out: std::path::PathBuf,
}

async fn league_learn(a: &LeagueArgs) -> Result<()> {
    let (Some(coordinator), Some(player), Some(file)) = (&a.coordinator, &a.player, &a.checkpoint)
    else {
        bail!("league training needs --coordinator, --player and --checkpoint (see --help)");
    };
    let token = a
        .token
        .clone()
        .context("league training needs the learner token (--token or LEAGUE_LEARNER_TOKEN)")?;
    let checkpoint = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let player_id = learner::league::resolve_player(coordinator, &a.tls, player).await?;
    let cfg = learner::league::LeagueLearnConfig {
        coordinator: coordinator.clone(),
        tls: a.tls.clone(),
        token,
        player_id,
        checkpoint,
        samples_per_update: a.samples_per_update,
        publish_every: a.publish_every,
        version_lag_max: a.version_lag_max,
        updates: a.updates,
        control_dt_s: arena::ArenaConfig::default().physics.control_dt_s() as f32,
        rewards: learner::reward::RewardConfig {
            contact_tau_m: a.contact_tau_m,
            ..Default::default()
        },
        ppo: PpoConfig::default(),
        out: a.out.clone(),
    };
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        proto::stop_signal().await;
        let _ = stop_tx.send(true);
    });
    let mut lines = Vec::new();
    let summary = learner::league::run(&cfg, stop_rx, |l| {
        eprintln!("{}", learner::league::progress_line(l));
        lines.push(l.update.clone());
    })
    .await?;
    if !lines.is_empty() {
        learner::train::plot(&lines, &a.out.join("learning.png"))?;
    }
    println!(
        "{} updates, versions published {:?}, samples per version {:?}; log in {}",
        summary.updates,
        summary.published,
        summary.samples_by_version,
        a.out.join("league.jsonl").display()
    );
    Ok(())
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// The learner's default PPO update in burn and in PyTorch (run live), side by side.
    BenchVsTorch(BenchArgs),
    /// Train a policy locally: vectorised arenas in this process, no league.
    Train(TrainArgs),
    /// This PPO on gymnasium's Pendulum-v1 (written in Rust), with the hyperparameters,
    /// network and budget that `learner/bench/sb3_pendulum.py` gives Stable-Baselines3: an
    /// independent reference for the update (`docs/results/ppo.md`).
    Pendulum {
        /// Seeds 0..N, one run each.
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// Environment steps per run.
        #[arg(long, default_value_t = 100_000)]
        timesteps: u64,
        /// JSON lines: one per update and one final evaluation per seed.
        #[arg(long, default_value = "out/pendulum/burn.jsonl")]
        out: std::path::PathBuf,
    },
    /// Draw the learning curves of a run's train.jsonl as a PNG.
    Plot {
        /// The run's log.
        #[arg(long, default_value = "out/train/hierarchical/train.jsonl")]
        log: std::path::PathBuf,
        /// The PNG to write.
        #[arg(long, default_value = "out/train/hierarchical/learning.png")]
        out: std::path::PathBuf,
    },
}

#[derive(clap::Args, Debug)]
struct TrainArgs {
    /// Policy family: hierarchical (per-step residuals on the scripted striker's targets),
    /// strike-residual (one correction of the striker's strike per incoming ball, rewarded by
    /// the referee's valid return), flat-reactive (joint and carriage targets from the
    /// observation alone) or flat-predictive (the same plus an online ball predictor's future
    /// ball position); the flat families train under the contact curriculum, with serves
    /// widening from narrowed to original.
    #[arg(long, default_value = "hierarchical")]
    family: player::learned::PolicyFamily,
    /// The pose a flat family's actions are offsets from: stance (the robot's default pose,
    /// blade face up) or upright (the stance's arm turned so the blade faces the opponent).
    #[arg(long, default_value = "stance")]
    flat_pose: player::learned::FlatPose,
    /// A flat family's actions are clamped to [-B, B] units before scaling (0.25 rad per
    /// joint, 0.3 m / rad of carriage per unit); 1 (TTRL's scale as the whole range) to 8.
    #[arg(long, default_value_t = 1.0)]
    action_bound: f32,
    /// Arenas stepped in parallel (two environments each, both sides the policy).
    #[arg(long, default_value_t = 32)]
    arenas: usize,
    /// Control steps per environment per update (TTRL: 24; per-step families).
    #[arg(long, default_value_t = 24)]
    steps: usize,
    /// Serves each arena plays per update (strike-residual: one sample per received serve).
    #[arg(long, default_value_t = 8)]
    serves_per_arena: u32,
    /// PPO updates.
    #[arg(long, default_value_t = 50)]
    updates: usize,
    /// Hidden layers of actor and critic (TTRL: 512,512,128).
    #[arg(long, default_value = "512,512,128")]
    hidden: String,
    /// Touchpoint shaping: plain (the blade's offset from the ball now) or predictive (also
    /// from the ball predictor's future ball position; a predictor is trained for it).
    #[arg(long, value_enum, default_value_t = Shaping::Plain)]
    shaping: Shaping,
    /// Initial log standard deviation of the policy's Gaussian (rsl_rl's init_noise_std 1.0
    /// is 0).
    #[arg(long, default_value_t = player::learned::INIT_LOG_STD, allow_negative_numbers = true)]
    init_log_std: f64,
    /// Serve condition: original, narrowed (the curriculum's start) or faster.
    #[arg(long, default_value = "narrowed")]
    condition: String,
    /// Seed of arenas and action noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: train.jsonl, policy.safetensors, learning.png (default:
    /// out/train/FAMILY).
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Write a checkpoint every this many updates (0: only at the end).
    #[arg(long, default_value_t = 10)]
    save_every: usize,
    /// Reward weights: a TOML file setting any fields of the reward config (e.g.
    /// `return_velocity = 100.0`); the rest keep their documented defaults (per-step
    /// families).
    #[arg(long)]
    rewards: Option<std::path::PathBuf>,
    /// The contact event's weight once the flat families' curriculum reaches its last, strict
    /// threshold (default: the reward config's `contact_event` throughout).
    #[arg(long)]
    strict_contact_event: Option<f32>,
}

/// Where the touchpoint shaping measures the blade's offset from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Shaping {
    /// The ball now.
    Plain,
    /// The ball now and the ball predictor's future ball position.
    Predictive,
}

/// The reward config of `--rewards`, over the defaults.
fn rewards_of(path: Option<&std::path::Path>) -> Result<learner::reward::RewardConfig> {
    let Some(path) = path else {
        return Ok(learner::reward::RewardConfig::default());
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("reward config {}", path.display()))
}

fn train(a: &TrainArgs) -> Result<()> {
    let hidden: Vec<usize> = a
        .hidden
        .split(',')
        .map(|h| {
            h.trim()
                .parse()
                .context("--hidden takes widths like 512,512,128")
        })
        .collect::<Result<_>>()?;
    let arena = arena::conditions::Conditions::builtin()
        .for_evaluation(&arena::ArenaConfig::default(), &a.condition)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from("out/train").join(a.family.as_str()));
    let family = player::learned::family::of(a.family);
    if family.decision() == player::learned::Decision::PerBall {
        return train_strike(a, hidden, arena, out);
    }
    let cfg = learner::train::TrainConfig {
        curriculum: family
            .contact_curriculum()
            .then(|| learner::train::Curriculum {
                strict_contact_event: a.strict_contact_event,
                ..Default::default()
            }),
        family: a.family,
        arenas: a.arenas,
        steps_per_env: a.steps,
        updates: a.updates,
        hidden,
        arena,
        rewards: rewards_of(a.rewards.as_deref())?,
        flat_pose: a.flat_pose,
        action_bound: a.action_bound,
        predictive_shaping: a.shaping == Shaping::Predictive,
        init_log_std: a.init_log_std,
        ppo: PpoConfig::default(),
        seed: a.seed,
        out: out.clone(),
        save_every: a.save_every,
    };
    eprintln!(
        "[train] {} policy (flat pose {}, action bound {}), {} arenas x 2 sides x {} steps = {} samples per update, {} updates, condition {}, network {:?}, rewards {:?}, strict-stage contact event {:?}",
        cfg.family,
        cfg.flat_pose,
        cfg.action_bound,
        cfg.arenas,
        cfg.steps_per_env,
        2 * cfg.arenas * cfg.steps_per_env,
        cfg.updates,
        a.condition,
        cfg.hidden,
        cfg.rewards,
        a.strict_contact_event
    );
    let started = std::time::Instant::now();
    let mut lines = Vec::new();
    let bytes = learner::train::train(&cfg, |l| {
        eprintln!("{}", progress_line(l, cfg.updates, started, true));
        lines.push(l.clone());
    })?;
    finish_run(&lines, &bytes, &out, started)
}

/// One update's progress line. A per-step run also shows the mean reward, the curriculum's
/// stage and tau, the ball predictor's error and samples/s; a strike-residual run counts its
/// decisions and serves.
fn progress_line(
    l: &learner::train::UpdateLog,
    updates: usize,
    started: std::time::Instant,
    per_step: bool,
) -> String {
    let pct = |n: u64| 100.0 * n as f64 / l.rallies.max(1) as f64;
    let (head, stage, tail) = if per_step {
        (
            format!(
                "steps {:>8}  reward {:>8.3}  rallies {:>4}",
                l.env_steps, l.mean_reward, l.rallies
            ),
            format!("  stage {} tau {:.2} m", l.stage, l.contact_tau_m),
            format!(
                "{}  {:.0} samples/s",
                l.predictor_mse
                    .map_or(String::new(), |m| format!("  predictor mse {m:.4} m^2")),
                l.samples_per_s
            ),
        )
    } else {
        (
            format!("decisions {:>7}  serves {:>4}", l.env_steps, l.rallies),
            String::new(),
            String::new(),
        )
    };
    format!(
        "[train] update {:>4}/{updates}  {head} contact {:>5.1} % valid {:>5.1} %{stage}  kl {:.4} (max {:.4}, {} epochs)  clip {:.2}  ev {:>5.2}  lr {:.1e}{tail}  ({:.0} s)",
        l.update,
        pct(l.contacts),
        pct(l.valid_returns),
        l.kl,
        l.kl_max,
        l.epochs,
        l.clip_fraction,
        l.explained_variance,
        l.lr_used,
        started.elapsed().as_secs_f64()
    )
}

/// Draws a run's learning curves to `learning.png` and prints where its policy is.
fn finish_run(
    lines: &[learner::train::UpdateLog],
    bytes: &[u8],
    out: &std::path::Path,
    started: std::time::Instant,
) -> Result<()> {
    learner::train::plot(lines, &out.join("learning.png"))?;
    println!(
        "policy {} ({} bytes) in {} after {:.0} s; curves in learning.png",
        player::learned::sha256_hex(bytes),
        bytes.len(),
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn train_strike(
    a: &TrainArgs,
    hidden: Vec<usize>,
    arena: arena::ArenaConfig,
    out: std::path::PathBuf,
) -> Result<()> {
    let cfg = learner::strike::StrikeTrainConfig {
        arenas: a.arenas,
        serves_per_arena: a.serves_per_arena,
        updates: a.updates,
        hidden,
        arena,
        init_log_std: a.init_log_std,
        ppo: PpoConfig::default(),
        rewards: learner::reward::RewardConfig::default(),
        seed: a.seed,
        out: out.clone(),
        save_every: a.save_every,
    };
    eprintln!(
        "[train] strike-residual policy, {} arenas x {} serves per update, {} updates, condition {}, network {:?}",
        cfg.arenas, cfg.serves_per_arena, cfg.updates, a.condition, cfg.hidden
    );
    let started = std::time::Instant::now();
    let mut lines = Vec::new();
    let bytes = learner::strike::train_strike(&cfg, |l| {
        eprintln!("{}", progress_line(l, cfg.updates, started, false));
        lines.push(l.clone());
    })?;
    finish_run(&lines, &bytes, &out, started)
}

#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// Fewer repetitions (finishes within a minute); the same sizes.
    #[arg(long)]
    quick: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
    /// Python with torch installed.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Observation features (default: the hierarchical policy's on the 29-joint g1).
    #[arg(long, default_value_t = player::learned::hierarchical_obs_len(29))]
    obs_dim: usize,
    /// Action dimensions (default: the 29 g1 joint residuals and 3 carriage residuals).
    #[arg(long, default_value_t = player::learned::hierarchical_act_len(29))]
    act_dim: usize,
    /// Environments per rollout.
    #[arg(long, default_value_t = 512)]
    envs: usize,
    /// Steps per environment per rollout (TTRL: 24).
    #[arg(long, default_value_t = 24)]
    steps: usize,
}

fn bench(a: &BenchArgs) -> Result<()> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let shape = BenchShape {
        obs_dim: a.obs_dim,
        act_dim: a.act_dim,
        hidden: vec![512, 512, 128],
        envs: a.envs,
        steps: a.steps,
        ppo: PpoConfig::default(),
    };
    let samples = shape.envs * shape.steps;
    let repeats = if a.quick { 1 } else { 5 };
    eprintln!(
        "[bench] network actor+critic {:?} ELU, obs {} act {}, rollout {} x {} = {samples} samples, {} epochs x {} minibatches, clipped value loss, entropy, grad-norm clip {}, Adam; {repeats} timed updates each; {threads} threads",
        shape.hidden,
        shape.obs_dim,
        shape.act_dim,
        shape.envs,
        shape.steps,
        shape.ppo.epochs,
        shape.ppo.minibatches,
        shape.ppo.max_grad_norm
    );
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/ppo_torch.py");
    let hidden = "512,512,128";
    let out = Command::new(&a.python)
        .arg(script)
        .args(["--obs-dim", &shape.obs_dim.to_string()])
        .args(["--act-dim", &shape.act_dim.to_string()])
        .args(["--hidden", hidden])
        .args(["--samples", &samples.to_string()])
        .args(["--epochs", &shape.ppo.epochs.to_string()])
        .args(["--minibatches", &shape.ppo.minibatches.to_string()])
        .args(["--repeats", &repeats.to_string()])
        .args(["--threads", &threads.to_string()])
        .output()
        .with_context(|| format!("running {} {script}", a.python))?;
    if !out.status.success() {
        bail!(
            "the PyTorch side failed (is torch installed? see docs/learner.md):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let torch: serde_json::Value = serde_json::from_str(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .last()
            .unwrap_or(""),
    )
    .context("the PyTorch side printed no JSON")?;
    let torch_sps = torch["torch_samples_per_s"].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "[bench] torch {}: median update {:.2} s",
        torch["torch_version"],
        torch["update_s_median"].as_f64().unwrap_or(f64::NAN)
    );
    let times = burn_update_s(&shape, repeats).map_err(|e| anyhow::anyhow!(e))?;
    let burn_s = median(times.clone());
    let burn_sps = samples as f64 / burn_s;
    let backend = format!("{:?}", burn::prelude::Device::default());
    eprintln!("[bench] burn ({backend}): median update {burn_s:.2} s");
    println!("| side | backend | median update (s) | samples/s |");
    println!("|---|---|---|---|");
    println!(
        "| burn | {backend} | {burn_s:.2} | {burn_sps:.0} |\n| torch | torch {} ({threads} threads) | {:.2} | {torch_sps:.0} |",
        torch["torch_version"].as_str().unwrap_or("?"),
        torch["update_s_median"].as_f64().unwrap_or(f64::NAN)
    );
    let ratio = burn_sps / torch_sps;
    println!("ratio burn/torch = {ratio:.2}");
    if a.json {
        println!(
            "{}",
            json!({
                "burn_samples_per_s": burn_sps, "torch_samples_per_s": torch_sps, "ratio": ratio,
                "burn_backend": backend, "burn_update_s": times, "torch_update_s": torch["update_s"],
                "samples": samples, "obs_dim": shape.obs_dim, "act_dim": shape.act_dim,
                "hidden": shape.hidden, "epochs": shape.ppo.epochs,
                "minibatches": shape.ppo.minibatches, "threads": threads,
            })
        );
    }
    Ok(())
}

/// `learner pendulum`: one run per seed, every update logged, the final returns summarised.
fn pendulum(seeds: u64, timesteps: u64, out: &std::path::Path) -> Result<()> {
    use learner::pendulum::{PendulumRun, train};
    use std::io::Write;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut file =
        std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let run = PendulumRun {
        timesteps,
        ..PendulumRun::default()
    };
    let mut finals = Vec::new();
    for seed in 0..seeds {
        let mut lines = Vec::new();
        let result = train(&run, seed, |l| {
            eprintln!(
                "seed {seed} update {:>3}  steps {:>7}  return {:>8}  kl {:.4}  ev {:.3}  std {:.3}  {:.1} s",
                l.update,
                l.timesteps,
                l.ep_return_mean
                    .map_or("-".to_string(), |r| format!("{r:.1}")),
                l.kl,
                l.explained_variance,
                l.std,
                l.wall_s
            );
            lines.push(serde_json::to_string(l));
        })?;
        for l in lines {
            writeln!(file, "{}", l?)?;
        }
        writeln!(file, "{}", serde_json::to_string(&result)?)?;
        println!("seed {seed}: final return {:.1}", result.final_return);
        finals.push(result.final_return);
    }
    let (mean, half) = learner::pendulum::mean_interval95(&finals);
    println!(
        "final return over {} seeds: {mean:.1} [{:.1}, {:.1}] (95 %, t); log in {}",
        finals.len(),
        mean - half,
        mean + half,
        out.display()
    );
    Ok(())
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| "warn".to_string().into());
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .init();
    let Some(cmd) = cli.cmd else {
        return league_learn(&cli.league).await;
    };
    match cmd {
        Cmd::BenchVsTorch(a) => tokio::task::block_in_place(|| bench(&a)),
        Cmd::Train(a) => tokio::task::block_in_place(|| train(&a)),
        Cmd::Pendulum {
            seeds,
            timesteps,
            out,
        } => tokio::task::block_in_place(|| pendulum(seeds, timesteps, &out)),
        Cmd::Plot { log, out } => {
            let text = std::fs::read_to_string(&log)
                .with_context(|| format!("reading {}", log.display()))?;
            let lines: Vec<learner::train::UpdateLog> = text
                .lines()
                .map(serde_json::from_str)
                .collect::<Result<_, _>>()
                .with_context(|| format!("parsing {}", log.display()))?;
            learner::train::plot(&lines, &out)?;
            println!("{} updates drawn to {}", lines.len(), out.display());
            Ok(())
        }
    }
}
