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

use crate::query::{admin, all_ratings, connect, parse_kind, ratings_table, status_line};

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
    /// Seconds between leaderboards.
    #[arg(long, default_value_t = 10)]
    pub every_s: u64,
    /// Arena config (TOML; default: the arena's, one game to 11).
    #[arg(long)]
    pub arena_config: Option<PathBuf>,
    /// Print the final leaderboard as one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// The demo's players: name, kind, role.
pub const DEMO_PLAYERS: [(&str, &str, &str); 4] = [
    ("idle", "idle", "main"),
    ("tracker", "tracker", "main"),
    ("planner", "planner", "anchor"),
    ("planner-noisy", "planner:1", "main"),
];

/// Runs the demo.
pub async fn run(a: &DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let stamp = league::service::now_ms();
    let db = a.out.join(format!("league-{stamp}.sqlite"));
    let (w, l, ad) = (
        crate::random_token(),
        crate::random_token(),
        crate::random_token(),
    );
    let cfg = LeagueConfig::with_tokens(&db, &w, &l, &ad);
    cfg.validate().map_err(anyhow::Error::msg)?;
    let arena = crate::arena_spec(a.arena_config.as_deref())?;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let url = format!("http://{}", listener.local_addr()?);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server_cfg = cfg.clone();
    let server = tokio::spawn(async move {
        crate::serve::serve_on(listener, server_cfg, arena, async {
            let _ = stop_rx.await;
        })
        .await
    });
    println!("coordinator on {url}, league file {}", db.display());
    let mut c = connect(&url).await?;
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
    println!(
        "players: idle, tracker, planner (the anchor, Elo 1000), planner-noisy (skill noise 1)"
    );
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
            .args(["worker", "--coordinator", &url, "--slots"])
            .arg(slots.to_string())
            .args(["--name", &format!("demo-worker-{i}")])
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
            if let Ok((rs, _, _)) = all_ratings(&mut c).await {
                print!("{}", ratings_table(&rs));
                last = rs;
            }
            if a.matches > 0 && s.matches_done >= a.matches {
                break;
            }
        }
        if stop {
            break;
        }
    }
    println!("stopping the workers (each finishes its matches in hand)");
    for w in &workers {
        if let Some(pid) = w.id() {
            terminate(pid);
        }
    }
    for w in &mut workers {
        if tokio::time::timeout(Duration::from_secs(120), w.wait())
            .await
            .is_err()
        {
            let _ = w.kill().await;
        }
    }
    if let Ok((rs, _, _)) = all_ratings(&mut c).await {
        last = rs;
    }
    let recent: Vec<String> = c
        .list_matches(v1::ListMatchesRequest {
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
        .collect();
    let _ = stop_tx.send(());
    server.await.context("coordinator task")??;
    println!("\nfinal leaderboard:\n{}", ratings_table(&last));
    if let Some(id) = recent.first() {
        println!(
            "replay a match: league replay --db {} {id}   (recent: {})",
            db.display(),
            recent.join(", ")
        );
    }
    if a.json {
        let v: Vec<_> = last
            .iter()
            .map(|r| serde_json::json!({"name": r.name, "elo": r.elo, "bt": r.bt, "bt_ci95": [r.bt_lo95, r.bt_hi95], "games": r.games, "wins": r.wins}))
            .collect();
        println!("{}", serde_json::json!({"db": db, "ratings": v}));
    }
    Ok(())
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
