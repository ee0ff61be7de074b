//! `league demo`: a whole league on one machine. It starts a coordinator on a fresh SQLite file,
//! registers `idle`, `tracker` and two `planner` strengths, starts two worker processes, and
//! prints the league status and the leaderboard as the ratings converge. Ctrl-C (or
//! `--matches N`) stops the workers (they finish the matches in hand), then the coordinator.

use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use league::config::LeagueConfig;
use proto::v1;

use player::learned::{Decision, PolicyFamily, family};

use crate::query::{
    Client, admin, all_promotions, all_ratings, connect, parse_kind, promotions_table,
    ratings_table, status_line,
};

/// `league demo` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct DemoArgs {
    /// Folder for the demo's SQLite file and worker logs (a fresh file each run).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Worker processes.
    #[arg(long, default_value_t = 2)]
    pub workers: u32,
    /// Matches each worker plays at once (0 = the cores shared among the workers).
    #[arg(long, default_value_t = 0)]
    pub slots: u32,
    /// Stop after this many matches are done (0 = run until Ctrl-C).
    #[arg(long, default_value_t = 0)]
    pub matches: u64,
    /// Stop after this many seconds of wall time (0 = run until Ctrl-C).
    #[arg(long, default_value_t = 0)]
    pub duration_s: u64,
    /// Seconds between leaderboards.
    #[arg(long, default_value_t = 10)]
    pub every_s: u64,
    /// Arena config (TOML; default: the arena's, one game to 11).
    #[arg(long)]
    pub arena_config: Option<PathBuf>,
    /// How the humanoids' pelvis is held, over the arena config's own `[robot] base_mode`:
    /// carriage (a planar carriage, the fast mode) or floating (on their own legs, every
    /// player under the whole-body controller; docs/results/floating.md has what it can do).
    #[arg(long, value_parser = parse_base)]
    pub base: Option<arena::config::BaseMode>,
    /// Serve the web dashboard here while the demo runs (empty: none). When the port is
    /// taken, another free port is used; the URL is printed either way.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub http: String,
    /// Print the final leaderboard as one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
    /// Also train a learning player through the league: a policy ("learner") joins the pool
    /// and a learner in this process PPO-updates it from its training matches, publishing
    /// versions that the league tests for promotion (GSPRT against the version it follows)
    /// and rates against the scripted anchors; at the end `elo-versions.png` plots its Elo
    /// per version and the promotion tests are listed.
    #[arg(long)]
    pub learn: bool,
    /// The learning player's family: hierarchical (per-step residuals on the striker's
    /// targets) or strike-residual (one correction of the striker's strike per ball, rewarded
    /// by the referee's valid return of that ball).
    #[arg(long, default_value = "hierarchical", value_parser = learn_family)]
    pub learn_family: PolicyFamily,
    /// The learning player's starting checkpoint (default: a fresh policy of the family,
    /// which plays as the planner, with its normaliser fitted to the planner's play).
    #[arg(long)]
    pub learn_checkpoint: Option<PathBuf>,
    /// PPO updates before the learner stops (0: until the demo stops).
    #[arg(long, default_value_t = 0)]
    pub learn_updates: usize,
    /// Samples per PPO update (default: 4,096 control steps for the hierarchical family,
    /// 256 balls for strike-residual, as `learner train` uses 32 arenas x 8 serves).
    #[arg(long)]
    pub samples_per_update: Option<usize>,
    /// Publish a version every this many updates.
    #[arg(long, default_value_t = 2)]
    pub publish_every: usize,
}

/// `--learn-family`: the families a league learner trains (per-step hierarchical PPO, or the
/// strike-residual bandit); the flat families train locally only (`learner train`).
fn learn_family(s: &str) -> Result<PolicyFamily, String> {
    let f: PolicyFamily = s.parse().map_err(|e| format!("{e}"))?;
    if family::of(f).league_trainable() {
        return Ok(f);
    }
    let league: Vec<&str> = PolicyFamily::ALL
        .iter()
        .filter(|&&g| family::of(g).league_trainable())
        .map(|g| g.as_str())
        .collect();
    Err(format!(
        "{f} trains locally (learner train); the demo learns {}",
        league.join(" or ")
    ))
}

/// Samples per update of a league learner of `family` when `--samples-per-update` is not
/// given: 4,096 control steps (hierarchical) or 256 balls (strike-residual: `learner train`'s
/// 32 arenas x 8 serves).
pub fn default_samples_per_update(family: PolicyFamily) -> usize {
    match family::of(family).decision() {
        Decision::PerBall => 256,
        Decision::PerStep => 4_096,
    }
}

/// The learning player's name in `league demo --learn`.
pub const LEARNER_NAME: &str = "learner";
/// Its network's hidden layers (TTRL's [512, 512, 128]).
pub const LEARNER_HIDDEN: [usize; 3] = [512, 512, 128];
/// A fresh learning player's normaliser is fitted to this many arenas of planner play, for
/// [`NORM_FIT_STEPS`] control steps each (4,000 observations, both sides).
pub const NORM_FIT_ARENAS: usize = 8;
/// Control steps of the normaliser fit (5 s of play at 50 Hz).
pub const NORM_FIT_STEPS: usize = 250;
/// A fresh strike-residual player's normaliser is fitted to this many arenas x serves
/// (`learner train --family strike-residual`'s first rollout: 32 x 8).
pub const STRIKE_NORM_FIT: (usize, u32) = (32, 8);

/// The demo's players: name, kind, role.
pub const DEMO_PLAYERS: [(&str, &str, &str); 4] = [
    ("idle", "idle", "main"),
    ("tracker", "tracker", "main"),
    ("planner", "planner", "anchor"),
    ("planner-noisy", "planner:1", "main"),
];

/// The dashboard's listener on `addr`, or on a free port of its host when that one is taken;
/// none for an empty address.
async fn dashboard_listener(addr: &str) -> Result<Option<tokio::net::TcpListener>> {
    if addr.is_empty() {
        return Ok(None);
    }
    match tokio::net::TcpListener::bind(addr).await {
        Ok(l) => Ok(Some(l)),
        Err(e) => {
            let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
            tracing::warn!(addr, error = %e, "dashboard port taken; using a free one");
            let l = tokio::net::TcpListener::bind((host, 0))
                .await
                .with_context(|| format!("binding the dashboard on {host}"))?;
            Ok(Some(l))
        }
    }
}

/// Runs the demo.
pub async fn run(a: &DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let stamp = league::clock::now_ms();
    let db = a.out.join(format!("league-{stamp}.sqlite"));
    let (w, l, ad) = (
        crate::random_token(),
        crate::random_token(),
        crate::random_token(),
    );
    let mut cfg = LeagueConfig::with_tokens(&db, &w, &l, &ad);
    cfg.validate().map_err(anyhow::Error::msg)?;
    let arena = crate::spec_of(&demo_arena_config(a)?);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let url = format!("http://{}", listener.local_addr()?);
    let http = dashboard_listener(&a.http).await?;
    if let Some(h) = &http {
        cfg.http.listen = h.local_addr()?.to_string();
    }
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server_cfg = cfg.clone();
    let server = tokio::spawn(async move {
        crate::serve::serve_on(
            listener,
            http,
            server_cfg,
            arena,
            Default::default(),
            async {
                let _ = stop_rx.await;
            },
        )
        .await
    });
    println!("coordinator on {url}, league file {}", db.display());
    if cfg.http.enabled() {
        println!("dashboard on http://{}/", cfg.http.listen);
    }
    let mut c = connect(&url).await?;
    add_players(&mut c, &cfg).await?;
    println!(
        "players: idle, tracker, planner (the anchor, Elo 1000), planner-noisy (skill noise 1)"
    );
    let (learn_stop_tx, learn_stop_rx) = tokio::sync::watch::channel(false);
    let mut learner_task = None;
    if a.learn {
        learner_task = Some(start_learner(a, &url, &cfg, &mut c, learn_stop_rx).await?);
    }
    let mut workers = spawn_workers(a, &url, &cfg, stamp)?;
    let mut last = watch(a, &mut c).await;
    let _ = learn_stop_tx.send(true);
    if let Some(t) = learner_task {
        match t.await {
            Ok(Ok(s)) => println!(
                "learner: {} updates, versions published {:?}, samples per version {:?}",
                s.updates, s.published, s.samples_by_version
            ),
            Ok(Err(e)) => println!("learner stopped: {e:#}"),
            Err(e) => println!("learner task: {e}"),
        }
    }
    stop_workers(&mut workers).await;
    if let Ok((rs, _, _)) = all_ratings(&mut c).await {
        last = rs;
    }
    let recent = recent_matches(&mut c).await;
    let promotions = if a.learn {
        all_promotions(&mut c, String::new())
            .await
            .unwrap_or_default()
    } else {
        vec![]
    };
    let _ = stop_tx.send(());
    server.await.context("coordinator task")??;
    final_report(a, &db, &last, &recent, &promotions);
    Ok(())
}

/// Up to three of the most recent finished matches' ids.
async fn recent_matches(c: &mut Client) -> Vec<String> {
    c.list_matches(v1::ListMatchesRequest {
        page_size: 50,
        ..Default::default()
    })
    .await
    .map(|r| r.into_inner().matches)
    .unwrap_or_default()
    .into_iter()
    .filter(|m| m.status == "done")
    .take(3)
    .map(|m| m.match_id)
    .collect()
}

/// Prints the final leaderboard, how to replay a recent match, the learning player's Elo plot
/// (with `--learn`) and, with `--json`, the ratings as one JSON line.
fn final_report(
    a: &DemoArgs,
    db: &std::path::Path,
    last: &[v1::Rating],
    recent: &[String],
    promotions: &[v1::Promotion],
) {
    println!("\nfinal leaderboard:\n{}", ratings_table(last));
    if let Some(id) = recent.first() {
        println!(
            "replay a match: league replay --db {} {id}   (recent: {})",
            db.display(),
            recent.join(", ")
        );
    }
    if a.learn {
        let png = a.out.join("elo-versions.png");
        match plot_elo_versions(last, LEARNER_NAME, &png) {
            Ok(n) => println!("{LEARNER_NAME}'s Elo over {n} versions: {}", png.display()),
            Err(e) => println!("no Elo plot: {e:#}"),
        }
        println!("promotion tests:\n{}", promotions_table(promotions));
    }
    if a.json {
        let v: Vec<_> = last
            .iter()
            .map(|r| serde_json::json!({"name": r.name, "elo": r.elo, "bt": r.bt, "bt_ci95": [r.bt_lo95, r.bt_hi95], "games": r.games, "wins": r.wins}))
            .collect();
        println!("{}", serde_json::json!({"db": db, "ratings": v}));
    }
}

/// Adds the demo's players (`DEMO_PLAYERS`).
async fn add_players(c: &mut Client, cfg: &LeagueConfig) -> Result<()> {
    for (name, kind, role) in DEMO_PLAYERS {
        c.add_player(admin(
            v1::AddPlayerRequest {
                name: name.into(),
                role: role.into(),
                kind: Some(parse_kind(kind)?),
                checkpoint: vec![],
            },
            &cfg.tokens.admin,
        )?)
        .await
        .map_err(|s| anyhow::anyhow!("adding {name}: {}", s.message()))?;
    }
    Ok(())
}

/// Starts `a.workers` worker processes of this binary (`a.slots` slots each, or the cores
/// shared among them), each logging to its own file under `a.out`.
fn spawn_workers(
    a: &DemoArgs,
    url: &str,
    cfg: &LeagueConfig,
    stamp: i64,
) -> Result<Vec<tokio::process::Child>> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get() as u32);
    let slots = if a.slots == 0 {
        (cores / a.workers.max(1)).max(1)
    } else {
        a.slots
    };
    let exe = std::env::current_exe().context("locating the league binary")?;
    let mut workers = Vec::new();
    for i in 0..a.workers {
        let log = a.out.join(format!("worker-{stamp}-{i}.log"));
        let f = std::fs::File::create(&log)?;
        let child = tokio::process::Command::new(&exe)
            .args(["worker", "--coordinator", url, "--slots"])
            .arg(slots.to_string())
            .args(["--name", &format!("demo-worker-{i}")])
            // Each run's outbox beside its logs: a new demo league never sees an old one's.
            .arg("--outbox")
            .arg(a.out.join(format!("outbox-{stamp}-{i}")))
            .env("LEAGUE_WORKER_TOKEN", &cfg.tokens.worker)
            .stdout(Stdio::null())
            .stderr(f)
            .kill_on_drop(true)
            .spawn()
            .context("starting a worker process")?;
        workers.push(child);
    }
    println!(
        "{} worker processes x {slots} slots (logs in {}); Ctrl-C stops",
        a.workers,
        a.out.display()
    );
    Ok(workers)
}

/// Prints the status and leaderboard every `a.every_s` until Ctrl-C or `a.matches` matches are
/// done; the last leaderboard read.
async fn watch(a: &DemoArgs, c: &mut Client) -> Vec<v1::Rating> {
    let started = Instant::now();
    let mut last = Vec::new();
    let ctrl_c = crate::serve::shutdown_signal();
    tokio::pin!(ctrl_c);
    loop {
        let stop = tokio::select! {
            _ = &mut ctrl_c => true,
            _ = tokio::time::sleep(Duration::from_secs(a.every_s.max(1))) => false,
        };
        if let Ok(s) = c.get_status(v1::GetStatusRequest {}).await {
            let s = s.into_inner();
            println!(
                "\n[{:>5.0} s] {}",
                started.elapsed().as_secs_f64(),
                status_line(&s)
            );
            if let Ok((rs, _, _)) = all_ratings(c).await {
                print!("{}", ratings_table(&rs));
                last = rs;
            }
            if a.matches > 0 && s.matches_done >= a.matches {
                break;
            }
            if a.duration_s > 0 && started.elapsed() >= Duration::from_secs(a.duration_s) {
                break;
            }
        }
        if stop {
            break;
        }
    }
    last
}

/// Stops the workers with SIGTERM (each finishes its matches in hand), killing one that has
/// not exited within 120 s.
async fn stop_workers(workers: &mut [tokio::process::Child]) {
    println!("stopping the workers (each finishes its matches in hand)");
    for w in workers.iter() {
        if let Some(pid) = w.id() {
            terminate(pid);
        }
    }
    for w in workers.iter_mut() {
        if tokio::time::timeout(Duration::from_secs(120), w.wait())
            .await
            .is_err()
        {
            let _ = w.kill().await;
        }
    }
}

/// Sends SIGTERM to a child process (it stops leasing and finishes the matches in hand).
#[allow(unsafe_code)]
pub fn terminate(pid: u32) {
    #[cfg(unix)]
    // SAFETY: kill(2) takes plain integers and touches no memory of this process.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGTERM);
    }
    #[cfg(not(unix))]
    let _ = pid;
}

/// A fresh learning player of `family` for `arena`, its observation normaliser fitted to
/// the planner's play: [`NORM_FIT_ARENAS`] arenas of [`NORM_FIT_STEPS`] steps (per-step
/// families), or every ball of [`STRIKE_NORM_FIT`] arenas x serves (strike-residual, seeds
/// from `learner::strike::TRAIN_SEED_BASE`, so none is a held-out evaluation seed).
fn fresh_learner(
    family: PolicyFamily,
    arena: &arena::ArenaConfig,
) -> Result<player::learned::Checkpoint> {
    if family::of(family).decision() == Decision::PerBall {
        // League training samples every ball a player decides, rallies included.
        return learner::strike::fresh_strike_checkpoint(
            arena,
            (LEARNER_HIDDEN.to_vec(), player::learned::INIT_LOG_STD),
            STRIKE_NORM_FIT,
            learner::strike::NormFit::EveryBall,
            learner::strike::TRAIN_SEED_BASE,
            &Default::default(),
        );
    }
    learner::train::fresh_checkpoint(
        family,
        LEARNER_HIDDEN.to_vec(),
        arena,
        NORM_FIT_ARENAS,
        NORM_FIT_STEPS,
        1,
    )
}

/// `--base`'s values.
fn parse_base(s: &str) -> Result<arena::config::BaseMode, String> {
    match s {
        "carriage" => Ok(arena::config::BaseMode::Carriage),
        "floating" => Ok(arena::config::BaseMode::Floating),
        _ => Err(format!("unknown base mode {s:?} (carriage, floating)")),
    }
}

/// The arena config the demo's league plays: --arena-config with --base over it.
fn demo_arena_config(a: &DemoArgs) -> Result<arena::ArenaConfig> {
    let mut cfg = crate::arena_config(a.arena_config.as_deref())?;
    if let Some(b) = a.base {
        cfg.robot.base_mode = b;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Adds the learning player and starts its learner in this process.
async fn start_learner(
    a: &DemoArgs,
    url: &str,
    cfg: &LeagueConfig,
    c: &mut Client,
    stop: tokio::sync::watch::Receiver<bool>,
) -> Result<tokio::task::JoinHandle<Result<learner::league::LeagueRunSummary>>> {
    let arena_cfg = demo_arena_config(a)?;
    let bytes = match &a.learn_checkpoint {
        Some(p) => std::fs::read(p).with_context(|| format!("reading {}", p.display()))?,
        None => {
            println!(
                "fitting a fresh {} policy's observation normaliser to the planner's play",
                a.learn_family
            );
            let ckpt = tokio::task::block_in_place(|| fresh_learner(a.learn_family, &arena_cfg))?;
            ckpt.to_bytes()?
        }
    };
    let family = player::learned::Checkpoint::from_bytes(&bytes, None, &Default::default())
        .map_err(|e| anyhow::anyhow!("the learning player's checkpoint: {e}"))?
        .spec
        .family;
    let sha = player::learned::sha256_hex(&bytes);
    let p = c
        .add_player(admin(
            v1::AddPlayerRequest {
                name: LEARNER_NAME.into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(v1::player_kind::Kind::Policy(v1::PolicyParams {
                        checkpoint_sha256: sha,
                    })),
                }),
                checkpoint: bytes.clone(),
            },
            &cfg.tokens.admin,
        )?)
        .await
        .map_err(|s| anyhow::anyhow!("adding {LEARNER_NAME}: {}", s.message()))?
        .into_inner();
    let lc = learner::league::LeagueLearnConfig {
        coordinator: url.to_string(),
        tls: proto::ClientTls::default(),
        token: cfg.tokens.learner.clone(),
        player_id: p.player_id,
        checkpoint: bytes,
        samples_per_update: a
            .samples_per_update
            .unwrap_or_else(|| default_samples_per_update(family)),
        publish_every: a.publish_every,
        version_lag_max: 1,
        updates: a.learn_updates,
        control_dt_s: arena_cfg.physics.control_dt_s() as f32,
        rewards: learner::reward::RewardConfig::default(),
        ppo: learner::ppo::PpoConfig::default(),
        out: a.out.join("learner"),
    };
    println!(
        "{LEARNER_NAME}: a {family} policy trained through the league ({} samples per update, a version every {} updates; log in {})",
        lc.samples_per_update,
        lc.publish_every,
        lc.out.join("league.jsonl").display()
    );
    Ok(tokio::spawn(async move {
        learner::league::run(&lc, stop, |l| {
            println!("{}", learner::league::progress_line(l));
        })
        .await
    }))
}

/// Draws `name`'s Elo per version (blue points joined by a line; version numbers under the
/// axis) with every other player's current Elo as a horizontal line: the anchor (planner, 1000)
/// red, the rest grey; Elo ticks every 100 on the left. Returns the versions drawn.
pub fn plot_elo_versions(
    ratings: &[v1::Rating],
    name: &str,
    path: &std::path::Path,
) -> Result<usize> {
    use image::{Rgb, RgbImage};
    let mut mine: Vec<(u32, f64)> = ratings
        .iter()
        .filter(|r| r.name == name && r.games > 0)
        .map(|r| (r.version, r.elo))
        .collect();
    mine.sort_by_key(|(v, _)| *v);
    anyhow::ensure!(!mine.is_empty(), "{name} has no rated version yet");
    let others: Vec<(&str, f64)> = ratings
        .iter()
        .filter(|r| r.name != name && r.games > 0)
        .map(|r| (r.name.as_str(), r.elo))
        .collect();
    let all = mine.iter().map(|m| m.1).chain(others.iter().map(|o| o.1));
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
        (a.min(e), b.max(e))
    });
    let (lo, hi) = (
        (lo / 100.0).floor() * 100.0,
        (hi / 100.0).ceil() * 100.0 + 1.0,
    );
    let (w, h, left, pad) = (800u32, 400u32, 70u32, 30u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let y_of = |e: f64| {
        (f64::from(h - pad) - (e - lo) / (hi - lo) * f64::from(h - 2 * pad)).max(0.0) as u32
    };
    let tick = Rgb([120, 120, 120]);
    let mut e = lo;
    while e <= hi {
        let y = y_of(e).min(h - 1);
        for x in left - 6..left {
            img.put_pixel(x, y, tick);
        }
        player::bench::text(&mut img, &format!("{e:.0}"), 2, y.saturating_sub(7), tick);
        e += 100.0;
    }
    let n = mine.len().max(2);
    let x_of = |i: usize| left + (i as u32) * (w - left - pad) / (n as u32 - 1);
    for (label, e) in &others {
        let colour = if *label == "planner" {
            Rgb([200, 40, 40])
        } else {
            Rgb([180, 180, 180])
        };
        let y = y_of(*e).min(h - 1);
        for x in left..w - pad {
            img.put_pixel(x, y, colour);
        }
    }
    let blue = Rgb([40, 90, 200]);
    let every = mine.len().div_ceil(12).max(1);
    let at = |i: usize, e: f64| (x_of(i) as f32, y_of(e) as f32);
    for (i, (v, e)) in mine.iter().enumerate() {
        arena::tools::render::dot(&mut img, at(i, *e), 2, blue);
        if i % every == 0 {
            let x = x_of(i).saturating_sub(4);
            player::bench::text(&mut img, &v.to_string(), x, h - pad + 8, blue);
        }
        if i > 0 {
            arena::tools::render::line(&mut img, at(i - 1, mine[i - 1].1), at(i, *e), blue);
        }
    }
    img.save(path)?;
    Ok(mine.len())
}
