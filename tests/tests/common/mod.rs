//! Processes and clients for the cross-crate tests.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use arena::ArenaConfig;
use arena::config::MatchFormat;
use proto::v1::{self, league_service_client::LeagueServiceClient, player_kind::Kind};
use tonic::transport::Channel;

pub const WORKER: &str = "5e0c3a7f9b1d2e4f6a8c0b2d4e6f8a1c";
pub const LEARNER: &str = "c1a8f6e4d2b0c8a6f4e2d1b9f7a3c0e5";
pub const ADMIN: &str = "8b3e1d9c7a5f2e0b4d6c8a1f3e5b7d92";
/// The dashboard's read-only token.
pub const DASHBOARD: &str = "2f7d4b9e1c6a3f8d0b5e2c7a9f4d1b6e";

/// The `league` binary of this build (built first if `cargo test` has not).
/// How long a cross-process test waits for a league event (a lease, a result) before it fails:
/// generous, since the 2-core machine may be running other tests.
pub const MINUTES: Duration = Duration::from_secs(240);

/// This package's folder: where `cargo test` runs the test from (its `CARGO_MANIFEST_DIR` at run
/// time), else where it was compiled (a test binary can outlive a moved checkout).
pub fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
}

pub fn league_bin() -> PathBuf {
    workspace_bin("league", "league-cli")
}

/// The `learner` binary of this build (built first if `cargo test` has not).
pub fn learner_bin() -> PathBuf {
    workspace_bin("learner", "learner")
}

/// The `worker` binary of this build (built first if `cargo test` has not).
pub fn worker_bin() -> PathBuf {
    workspace_bin("worker", "worker")
}

/// Binary `name` of package `package`, next to this test's build directory, or in the folder
/// `LEAGUE_TEST_BINARIES` names (to run these tests against another build's binaries).
fn workspace_bin(name: &str, package: &str) -> PathBuf {
    if let Some(dir) = std::env::var_os("LEAGUE_TEST_BINARIES") {
        return PathBuf::from(dir).join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    }
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if !bin.exists() {
        let status = Command::new(env!("CARGO"))
            .args(["build", "--release", "-p", package, "--bin", name])
            .status()
            .unwrap();
        assert!(status.success(), "building the {name} binary");
    }
    bin
}

/// Short matches for tests: first to `points`.
pub fn arena_config(points: u32) -> ArenaConfig {
    let mut cfg = ArenaConfig::default();
    cfg.rules.format = MatchFormat::FirstTo { points };
    cfg
}

/// A coordinator process.
pub struct Coordinator {
    pub child: Child,
    pub url: String,
    pub db: PathBuf,
    /// The dashboard's address (host:port), when started with one.
    pub http: Option<String>,
}

impl Coordinator {
    /// Starts `league serve` on `db` with `extra` appended to the league TOML (leases,
    /// scheduler) and matches of `arena`.
    pub fn start(dir: &Path, db: &Path, arena: &ArenaConfig, extra: &str) -> Self {
        Self::start_serving(dir, db, arena, extra, "127.0.0.1:0", false, None)
    }

    /// [`Coordinator::start`] listening on `listen` (a restart at the same address).
    pub fn start_at(dir: &Path, db: &Path, arena: &ArenaConfig, extra: &str, listen: &str) -> Self {
        Self::start_serving(dir, db, arena, extra, listen, false, None)
    }

    /// [`Coordinator::start`] with the web dashboard on a free loopback port.
    pub fn start_with_dashboard(dir: &Path, db: &Path, arena: &ArenaConfig, extra: &str) -> Self {
        Self::start_serving(dir, db, arena, extra, "127.0.0.1:0", true, None)
    }

    /// [`Coordinator::start_with_dashboard`] under an open-file limit of `nofile` (soft and
    /// hard, as `ulimit -n` sets it).
    pub fn start_with_file_limit(
        dir: &Path,
        db: &Path,
        arena: &ArenaConfig,
        extra: &str,
        nofile: u64,
    ) -> Self {
        Self::start_serving(dir, db, arena, extra, "127.0.0.1:0", true, Some(nofile))
    }

    fn start_serving(
        dir: &Path,
        db: &Path,
        arena: &ArenaConfig,
        extra: &str,
        listen: &str,
        http: bool,
        nofile: Option<u64>,
    ) -> Self {
        let arena_path = dir.join("arena.toml");
        std::fs::write(&arena_path, arena.to_toml()).unwrap();
        let cfg_path = dir.join("league.toml");
        std::fs::write(
            &cfg_path,
            format!(
                "[tokens]\nworker = \"{WORKER}\"\nlearner = \"{LEARNER}\"\nadmin = \"{ADMIN}\"\n{extra}"
            ),
        )
        .unwrap();
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("coordinator.log"))
            .unwrap();
        let mut cmd = Command::new(league_bin());
        if let Some(n) = nofile {
            set_file_limit(&mut cmd, n);
        }
        let mut child = cmd
            .arg("serve")
            .arg("--config")
            .arg(&cfg_path)
            .arg("--arena-config")
            .arg(&arena_path)
            .arg("--db")
            .arg(db)
            .args(["--listen", listen])
            .args(if http {
                &["--http", "127.0.0.1:0"][..]
            } else {
                &[][..]
            })
            .env_remove("LEAGUE_HTTP")
            .env_remove("LEAGUE_WORKER_TOKEN")
            .env_remove("LEAGUE_ADMIN_TOKEN")
            .env_remove("LEAGUE_LEARNER_TOKEN")
            // From the environment, as deployments pass tokens.
            .env("LEAGUE_DASHBOARD_TOKEN", DASHBOARD)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .strip_prefix("league listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}; see coordinator.log"))
            .to_string();
        let http = http.then(|| {
            let mut line = String::new();
            out.read_line(&mut line).unwrap();
            line.trim()
                .strip_prefix("dashboard on http://")
                .and_then(|a| a.strip_suffix('/'))
                .unwrap_or_else(|| panic!("unexpected second line {line:?}"))
                .to_string()
        });
        Self {
            child,
            url: format!("http://{addr}"),
            db: db.to_path_buf(),
            http,
        }
    }

    /// SIGKILL.
    pub fn kill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// SIGTERM, and wait for a clean exit.
    pub fn stop(&mut self) {
        terminate(self.child.id());
        let status = self.child.wait().unwrap();
        assert!(status.success(), "coordinator exit {status:?}");
    }
}

impl Drop for Coordinator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `cmd` under an open-file limit of `n` (soft and hard).
#[allow(unsafe_code)]
pub fn set_file_limit(cmd: &mut Command, n: u64) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the child between fork and exec and calls only setrlimit,
    // which is async-signal-safe.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: n as libc::rlim_t,
                rlim_max: n as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// A process's resident memory (kB, VmRSS), threads, and CPU time so far (s), from /proc.
pub fn proc_usage(pid: u32) -> (u64, u64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command's closing parenthesis: utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // SAFETY: sysconf reads a constant.
    #[allow(unsafe_code)]
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (
        field("VmRSS:"),
        field("Threads:"),
        (ticks(11) + ticks(12)) / hz.max(1.0),
    )
}

/// A worker process.
pub struct Worker {
    pub child: Child,
}

impl Worker {
    /// Starts `league worker` (its outbox `outbox-NAME` beside `log`, unless `extra` names one,
    /// so a worker started again under its name finds its outbox and no test sees another's).
    pub fn start(url: &str, name: &str, slots: u32, extra: &[&str], log: &Path) -> Self {
        let outbox = log.parent().unwrap().join(format!("outbox-{name}"));
        // Another build's binaries (LEAGUE_TEST_BINARIES) may predate --outbox.
        let other_build = std::env::var_os("LEAGUE_TEST_BINARIES").is_some();
        let outbox_args: Vec<&std::ffi::OsStr> = if extra.contains(&"--outbox") || other_build {
            vec![]
        } else {
            vec!["--outbox".as_ref(), outbox.as_os_str()]
        };
        let log = std::fs::File::create(log).unwrap();
        let child = Command::new(league_bin())
            .args([
                "worker",
                "--coordinator",
                url,
                "--token",
                WORKER,
                "--name",
                name,
            ])
            .args(["--slots", &slots.to_string()])
            .args(&outbox_args)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap();
        Self { child }
    }

    pub fn kill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    pub fn stop(&mut self) -> std::process::ExitStatus {
        terminate(self.child.id());
        self.child.wait().unwrap()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn terminate(pid: u32) {
    signal(pid, libc::SIGTERM);
}

/// Sends `sig` to process `pid` (SIGTERM, SIGSTOP, SIGCONT, ...).
#[allow(unsafe_code)]
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) takes plain integers and touches no memory of this process.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

pub async fn client(url: &str) -> LeagueServiceClient<Channel> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match LeagueServiceClient::connect(url.to_string()).await {
            Ok(c) => return c,
            Err(e) if Instant::now() > deadline => panic!("connecting to {url}: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
}

pub fn authed<T>(msg: T, token: &str) -> tonic::Request<T> {
    let mut r = tonic::Request::new(msg);
    r.metadata_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    r
}

pub fn planner(noise: f64) -> v1::PlayerKind {
    v1::PlayerKind {
        kind: Some(Kind::Planner(v1::PlannerParams {
            skill_noise: noise,
            ..Default::default()
        })),
    }
}

pub fn idle() -> v1::PlayerKind {
    v1::PlayerKind {
        kind: Some(Kind::Idle(v1::Empty {})),
    }
}

pub fn tracker() -> v1::PlayerKind {
    v1::PlayerKind {
        kind: Some(Kind::Tracker(v1::Empty {})),
    }
}

pub async fn add(
    c: &mut LeagueServiceClient<Channel>,
    name: &str,
    role: &str,
    kind: v1::PlayerKind,
) -> v1::Player {
    c.add_player(authed(
        v1::AddPlayerRequest {
            name: name.into(),
            role: role.into(),
            kind: Some(kind),
            checkpoint: vec![],
        },
        ADMIN,
    ))
    .await
    .unwrap()
    .into_inner()
}

/// Polls `f` every 100 ms until it returns Some, or panics after `limit`.
pub async fn wait_for<T, F, Fut>(limit: Duration, what: &str, mut f: F) -> T
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Option<T>>,
{
    let deadline = Instant::now() + limit;
    loop {
        if let Some(v) = f().await {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// A match queued straight into the store (tests whose scheduler is off).
pub fn queued(id: &str, a: &str, b: &str, seed: u64, arena: &ArenaConfig) -> storage::NewMatch {
    storage::NewMatch {
        match_id: id.into(),
        a: storage::PlayerVersion::new(a, 1),
        b: storage::PlayerVersion::new(b, 1),
        seed,
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: arena.hash(),
        config_toml: arena.to_toml(),
        code_revision: "test".into(),
        trajectories: vec![],
        ..Default::default()
    }
}

/// Waits until match `id` has `status`, and returns it.
pub async fn match_when(
    c: &LeagueServiceClient<Channel>,
    id: &str,
    status: &str,
    limit: Duration,
) -> v1::Match {
    wait_for(limit, &format!("match {id} {status}"), || {
        let mut c = c.clone();
        let id = id.to_string();
        async move {
            let m = c
                .get_match(v1::GetMatchRequest { match_id: id })
                .await
                .ok()?
                .into_inner();
            (m.status == status).then_some(m)
        }
    })
    .await
}

/// One HTTP/1.1 request to `addr` (host:port) with these extra header lines (each ending in
/// CRLF; `Host: addr` unless they hold a Host) and body: the status and the raw response (head
/// and body). A server that answers before the body is sent whole is fine.
pub fn http_request(
    addr: &str,
    method: &str,
    path: &str,
    headers: &str,
    body: &str,
) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let host = if headers.to_ascii_lowercase().contains("host:") {
        String::new()
    } else {
        format!("Host: {addr}\r\n")
    };
    let _ = write!(
        s,
        "{method} {path} HTTP/1.1\r\n{host}{headers}Content-Length: {}\r\n\
         Connection: close\r\n\r\n{body}",
        body.len()
    );
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let text = String::from_utf8_lossy(&raw).to_string();
    let code = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (code, text)
}

/// A plain HTTP/1.1 GET of `path` from `addr` (host:port), with a bearer `token` if given:
/// the status code and the body.
pub fn http_get(addr: &str, path: &str, token: Option<&str>) -> (u16, String) {
    let (code, body, _) = league_cli::bench::http_get(addr, path, token).unwrap();
    (code, body)
}

/// A free loopback address (host:port): bound by the OS, then released for a process to take.
pub fn free_addr() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().to_string()
}

/// A coordinator served by this test process on a free loopback port (`league::server::run`).
pub struct InProcess {
    /// Its address.
    pub addr: std::net::SocketAddr,
    stop: tokio::sync::oneshot::Sender<()>,
    server: tokio::task::JoinHandle<Result<(), Box<dyn std::error::Error + Send + Sync>>>,
}

impl InProcess {
    /// Serves `store` with `cfg` and matches of `arena`.
    pub async fn start(
        store: storage::Store,
        cfg: league::config::LeagueConfig,
        arena: league::core::ArenaSpec,
    ) -> Self {
        let league = league::core::League::new(store, cfg, arena);
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(league::server::run(listener, league, async {
            let _ = stopped.await;
        }));
        Self { addr, stop, server }
    }

    /// Whether the server still runs.
    pub fn is_running(&self) -> bool {
        !self.server.is_finished()
    }

    /// Its plaintext URL.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Shuts it down and waits for the server to finish; panics if it failed.
    pub async fn stop(self) {
        let _ = self.stop.send(());
        self.server.await.unwrap().unwrap();
    }
}

/// The arena of a coordinator whose matches no worker of this build plays.
pub fn no_arena() -> league::core::ArenaSpec {
    league::core::ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    }
}

/// Each player has played exactly `games` games at version 1, with one rating-history row for
/// each: no result lost, none counted twice.
pub async fn played_exactly(store: &storage::Store, players: &[&v1::Player], games: u32) {
    for p in players {
        let (_, record) = store
            .rating(&p.player_id.as_str().into(), 1)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(record[0], games, "{}: games", p.name);
        let history = store
            .rating_history(&p.player_id.as_str().into(), 1)
            .await
            .unwrap();
        assert_eq!(history.len(), games as usize, "{}: history rows", p.name);
    }
}
