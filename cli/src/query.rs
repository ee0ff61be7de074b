//! gRPC clients for people: `league players`, `ratings`, `matches`, `status`, `add-player` and
//! `retire`. Each prints a table, or with `--json` one JSON object as its last line.

use anyhow::{Context, Result};
use proto::v1::{self, league_service_client::LeagueServiceClient};
use serde_json::json;
use tonic::transport::Channel;

/// A LeagueService client of a coordinator.
pub type Client = LeagueServiceClient<Channel>;

/// Where the coordinator is.
#[derive(clap::Args, Debug, Clone)]
pub struct Target {
    /// Coordinator URL.
    #[arg(
        long,
        env = "LEAGUE_COORDINATOR",
        default_value = "http://127.0.0.1:50051"
    )]
    pub coordinator: String,
    /// TLS files for an `https://` coordinator.
    #[command(flatten)]
    pub tls: proto::ClientTls,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl Target {
    /// A LeagueService client of this coordinator.
    pub async fn connect(&self) -> Result<Client> {
        connect_with(&self.coordinator, &self.tls).await
    }

    /// Prints a command's one-line result: `json` under `--json`, `text` otherwise.
    pub fn say(&self, json: serde_json::Value, text: impl std::fmt::Display) {
        if self.json {
            println!("{json}");
        } else {
            println!("{text}");
        }
    }
}

/// A LeagueService client, with the TLS files the environment names.
pub async fn connect(url: &str) -> Result<Client> {
    connect_with(url, &proto::ClientTls::from_env()).await
}

/// A LeagueService client, with these TLS files.
pub async fn connect_with(url: &str, tls: &proto::ClientTls) -> Result<Client> {
    let ch = proto::endpoint_with_tls(url, tls)
        .with_context(|| format!("coordinator URL {url}"))?
        .connect()
        .await
        .with_context(|| format!("connecting to {url}"))?;
    Ok(LeagueServiceClient::new(ch).max_decoding_message_size(64 * 1024 * 1024))
}

/// A gRPC status as an error.
pub fn status_err(s: tonic::Status) -> anyhow::Error {
    anyhow::anyhow!("{}: {}", s.code(), s.message())
}

/// `planner:0.5`-style text of a player kind.
pub fn kind_text(k: Option<&v1::PlayerKind>) -> String {
    k.and_then(|k| vocab::PlayerKind::try_from(k).ok())
        .map_or_else(|| "?".into(), |k| k.short())
}

/// The player kind of `idle`, `tracker`, `planner[:NOISE][+placed]` or `policy:SHA256`.
pub fn parse_kind(s: &str) -> Result<v1::PlayerKind> {
    let k: vocab::PlayerKind = s.parse()?;
    Ok((&k).into())
}

/// Calls the RPC `$rpc` on `$c` page by page with the request `$req` (built from the page
/// token named `$token`), collecting each page's `$items`; evaluates to every item and the last
/// page's response.
macro_rules! all_pages {
    ($c:expr, $rpc:ident, $items:ident, |$token:ident| $req:expr) => {{
        let (mut out, mut $token) = (Vec::new(), String::new());
        loop {
            let mut r = $c.$rpc($req).await.map_err(status_err)?.into_inner();
            out.append(&mut r.$items);
            if r.next_page_token.is_empty() {
                break (out, r);
            }
            $token = std::mem::take(&mut r.next_page_token);
        }
    }};
}

/// Every rating, across pages.
pub async fn all_ratings(c: &mut Client) -> Result<(Vec<v1::Rating>, i64, u64)> {
    let (out, last) = all_pages!(c, get_ratings, ratings, |token| v1::GetRatingsRequest {
        page_size: 1000,
        page_token: token,
    });
    Ok((out, last.bt_computed_ms, last.bt_matches))
}

/// Every player (and every version of each), across pages.
pub async fn all_players(c: &mut Client, include_retired: bool) -> Result<v1::ListPlayersResponse> {
    proto::all_players(c, include_retired)
        .await
        .map_err(status_err)
}

/// Every stored evaluation of a player (empty: all) and version (0: all), across pages.
pub async fn all_evaluations(
    c: &mut Client,
    player_id: String,
    version: u32,
) -> Result<Vec<v1::Evaluation>> {
    let (out, _) = all_pages!(c, list_evaluations, evaluations, |token| {
        v1::ListEvaluationsRequest {
            player_id: player_id.clone(),
            version,
            page_size: 1000,
            page_token: token,
        }
    });
    Ok(out)
}

/// Every promotion test of a player (empty: all), across pages.
pub async fn all_promotions(c: &mut Client, player_id: String) -> Result<Vec<v1::Promotion>> {
    let (out, _) = all_pages!(c, list_promotions, promotions, |token| {
        v1::ListPromotionsRequest {
            player_id: player_id.clone(),
            page_size: 1000,
            page_token: token,
        }
    });
    Ok(out)
}

/// The leaderboard as a table.
pub fn ratings_table(rs: &[v1::Rating]) -> String {
    let mut s = format!(
        "{:>4}  {:<16} {:>3}  {:>7}  {:>7}  {:>17}  {:>5}  {:>9}  {:>11}\n",
        "rank", "player", "ver", "elo", "bt", "bt 95% interval", "games", "won-lost", "points"
    );
    for (i, r) in rs.iter().enumerate() {
        s += &format!(
            "{:>4}  {:<16} {:>3}  {:>7.1}  {:>7.1}  {:>18}  {:>5}  {:>4}-{:<4}  {:>5}-{:<5}\n",
            i + 1,
            r.name,
            r.version,
            r.elo,
            r.bt,
            bt_interval(r),
            r.games,
            r.wins,
            r.losses,
            r.points_won,
            r.points_lost
        );
    }
    s
}

/// A rating's Bradley-Terry 95 % interval for a table: `[lo, hi]`, or open on the side the
/// games do not bound (`> lo`: it never lost; `< hi`: it never won), `open` on both, `-`
/// before a fit covers it.
pub fn bt_interval(r: &v1::Rating) -> String {
    match (r.bt_fitted, r.bt_lo95, r.bt_hi95) {
        (false, _, _) => "-".into(),
        (true, Some(lo), Some(hi)) => format!("[{lo:>7.1}, {hi:>7.1}]"),
        (true, Some(lo), None) => format!("> {lo:.1}"),
        (true, None, Some(hi)) => format!("< {hi:.1}"),
        (true, None, None) => "open".into(),
    }
}

fn rating_json(r: &v1::Rating) -> serde_json::Value {
    // An open end of the interval is null.
    json!({
        "player_id": r.player_id, "name": r.name, "version": r.version, "elo": r.elo,
        "bt": r.bt, "bt_ci95": [r.bt_lo95, r.bt_hi95], "bt_fitted": r.bt_fitted,
        "games": r.games, "wins": r.wins,
        "losses": r.losses, "points_won": r.points_won, "points_lost": r.points_lost,
    })
}

/// `league ratings`.
pub async fn ratings(t: &Target) -> Result<()> {
    let mut c = t.connect().await?;
    let (rs, at, n) = all_ratings(&mut c).await?;
    if t.json {
        let v: Vec<_> = rs.iter().map(rating_json).collect();
        println!(
            "{}",
            json!({"ratings": v, "bt_computed_ms": at, "bt_matches": n})
        );
    } else {
        print!("{}", ratings_table(&rs));
        println!("(Bradley-Terry over {n} matches)");
    }
    Ok(())
}

/// `league players`.
pub async fn players(t: &Target, include_retired: bool) -> Result<()> {
    let mut c = t.connect().await?;
    let r = all_players(&mut c, include_retired).await?;
    if t.json {
        let ps: Vec<_> = r
            .players
            .iter()
            .map(|p| {
                json!({"player_id": p.player_id, "name": p.name, "role": p.role,
                       "kind": kind_text(p.kind.as_ref()), "current_version": p.current_version,
                       "retired": p.retired})
            })
            .collect();
        let vs: Vec<_> = r
            .versions
            .iter()
            .map(|v| json!({"player_id": v.player_id, "version": v.version, "checkpoint_sha256": v.checkpoint_sha256}))
            .collect();
        println!("{}", json!({"players": ps, "versions": vs}));
    } else {
        println!(
            "{:<16} {:<16} {:<10} {:<14} {:>7}  retired",
            "player_id", "name", "role", "kind", "version"
        );
        for p in &r.players {
            println!(
                "{:<16} {:<16} {:<10} {:<14} {:>7}  {}",
                p.player_id,
                p.name,
                p.role,
                kind_text(p.kind.as_ref()),
                p.current_version,
                if p.retired { "yes" } else { "no" }
            );
        }
    }
    Ok(())
}

/// `league matches`.
pub async fn matches(t: &Target, player: Option<String>, limit: u32) -> Result<()> {
    let mut c = t.connect().await?;
    let (mut out, mut token) = (Vec::new(), String::new());
    while (out.len() as u32) < limit {
        let r = c
            .list_matches(v1::ListMatchesRequest {
                player_id: player.clone().unwrap_or_default(),
                page_size: (limit - out.len() as u32).min(500),
                page_token: token,
            })
            .await
            .map_err(status_err)?
            .into_inner();
        out.extend(r.matches);
        if r.next_page_token.is_empty() {
            break;
        }
        token = r.next_page_token;
    }
    if t.json {
        let ms: Vec<_> = out
            .iter()
            .map(|m| {
                json!({"match_id": m.match_id, "status": m.status,
                       "sides": m.sides.iter().map(|s| json!({"player_id": s.player_id, "version": s.version})).collect::<Vec<_>>(),
                       "score": m.score, "seed": m.seed, "worker_id": m.worker_id,
                       "attempts": m.attempts, "failure": m.failure,
                       "events_sha256": m.events.as_ref().map(|e| e.events_sha256.clone()),
                       "sim_duration_s": m.sim_duration_s})
            })
            .collect();
        println!("{}", json!({"matches": ms}));
    } else {
        println!(
            "{:<20} {:<8} {:<28} {:>7}  {:>6}  worker",
            "match_id", "status", "players (A vs B)", "score", "sim s"
        );
        for m in &out {
            let names: Vec<String> = m
                .sides
                .iter()
                .map(|s| format!("{}/{}", kind_text(s.kind.as_ref()), s.version))
                .collect();
            let score = match m.score.as_slice() {
                [a, b] => format!("{a}-{b}"),
                _ => "-".into(),
            };
            println!(
                "{:<20} {:<8} {:<28} {:>7}  {:>6.1}  {}",
                m.match_id,
                m.status,
                names.join(" vs "),
                score,
                m.sim_duration_s,
                m.worker_id
            );
        }
    }
    Ok(())
}

/// `league status`.
pub async fn status(t: &Target) -> Result<()> {
    let mut c = t.connect().await?;
    let s = c
        .get_status(v1::GetStatusRequest {})
        .await
        .map_err(status_err)?
        .into_inner();
    if t.json {
        println!(
            "{}",
            json!({"workers_alive": s.workers_alive, "workers_gone": s.workers_gone,
                   "cores_alive": s.cores_alive, "queue_depth": s.queue_depth,
                   "leases_active": s.leases_active, "leases_expired": s.leases_expired,
                   "matches_per_minute": s.matches_per_minute, "matches_done": s.matches_done,
                   "matches_failed": s.matches_failed, "arena_version": s.arena_version,
                   "config_hash": s.config_hash})
        );
    } else {
        println!("{}", status_line(&s));
    }
    Ok(())
}

/// One line of league status.
pub fn status_line(s: &v1::LeagueStatus) -> String {
    format!(
        "workers {} alive ({} cores), {} gone | queue {} | leases {} active, {} expired | matches {} done, {} failed, {:.0}/min | {} {}",
        s.workers_alive,
        s.cores_alive,
        s.workers_gone,
        s.queue_depth,
        s.leases_active,
        s.leases_expired,
        s.matches_done,
        s.matches_failed,
        s.matches_per_minute,
        s.arena_version,
        s.config_hash
    )
}

/// An admin request.
pub fn admin<T>(msg: T, token: &str) -> Result<tonic::Request<T>> {
    let mut r = tonic::Request::new(msg);
    r.metadata_mut().insert(
        "authorization",
        format!("Bearer {token}")
            .parse()
            .context("token is not a valid header value")?,
    );
    Ok(r)
}

/// `league add-player`.
pub async fn add_player(
    t: &Target,
    token: &str,
    name: &str,
    kind: &str,
    role: storage::PlayerRole,
) -> Result<()> {
    // `policy:FILE`: a checkpoint file, checked here (it must load as a policy) and uploaded
    // with the player; `policy:SHA256` names one the league already stores.
    let (kind, checkpoint) = match kind.strip_prefix("policy:") {
        Some(path) if std::path::Path::new(path).is_file() => {
            let (bytes, sha) = crate::policy_file(path)?;
            (parse_kind(&format!("policy:{sha}"))?, bytes)
        }
        _ => (parse_kind(kind)?, vec![]),
    };
    let request = v1::AddPlayerRequest {
        name: name.into(),
        role: role.to_string(),
        kind: Some(kind),
        checkpoint,
    };
    let mut c = t.connect().await?;
    let p = c.add_player(admin(request, token)?).await;
    let p = p.map_err(status_err)?.into_inner();
    t.say(
        json!({"player_id": p.player_id, "name": p.name, "role": p.role}),
        format_args!("added {} ({}) as {}", p.name, p.player_id, p.role),
    );
    Ok(())
}

/// `league retire`.
pub async fn retire(t: &Target, token: &str, player_id: &str) -> Result<()> {
    let request = v1::RetirePlayerRequest {
        player_id: player_id.into(),
    };
    let mut c = t.connect().await?;
    let p = c.retire_player(admin(request, token)?).await;
    let p = p.map_err(status_err)?.into_inner();
    t.say(
        json!({"player_id": p.player_id, "retired": p.retired}),
        format_args!("retired {} ({})", p.name, p.player_id),
    );
    Ok(())
}

fn rate_of<'a>(e: &'a v1::Evaluation, metric: &str) -> Option<&'a v1::EvalRate> {
    e.rates.iter().find(|r| r.metric == metric)
}

/// `league evaluations`: the evaluations stored per player version, newest first.
pub async fn evaluations(t: &Target, player: Option<String>, version: u32) -> Result<()> {
    let mut c = t.connect().await?;
    let es = all_evaluations(&mut c, player.unwrap_or_default(), version).await?;
    if t.json {
        let rows: Vec<_> = es
            .iter()
            .map(|e| {
                let rates: serde_json::Map<String, serde_json::Value> = e
                    .rates
                    .iter()
                    .map(|r| {
                        (
                            r.metric.clone(),
                            json!({"rate": r.rate, "ci95": [r.lo95, r.hi95]}),
                        )
                    })
                    .collect();
                json!({"evaluation_id": e.evaluation_id, "player_id": e.player_id,
                       "version": e.version, "condition": e.condition, "serves": e.serves,
                       "seed": e.seed, "status": e.status, "jobs_done": e.jobs_done,
                       "jobs_total": e.jobs_total, "arena_version": e.arena_version,
                       "config_hash": e.config_hash, "rates": rates,
                       "landing_error_m": e.landing_error_m,
                       "lets": e.counts.as_ref().map_or(0, |c| c.lets)})
            })
            .collect();
        println!("{}", json!({ "evaluations": rows }));
        return Ok(());
    }
    println!(
        "{:<22} {:<18} {:>3}  {:<9} {:>6}  {:<8} {:>5}  {:>8}  valid return (95 % CI)",
        "evaluation_id", "player", "ver", "condition", "serves", "status", "jobs", "contact"
    );
    for e in &es {
        let pct = |m: &str| rate_of(e, m).map_or(0.0, |r| 100.0 * r.rate);
        let v = rate_of(e, "valid_return");
        println!(
            "{:<22} {:<18} {:>3}  {:<9} {:>6}  {:<8} {:>2}/{:<2}  {:>6.1} %  {:.1} % [{:.1}, {:.1}]",
            e.evaluation_id,
            e.player_id,
            e.version,
            e.condition,
            e.serves,
            e.status,
            e.jobs_done,
            e.jobs_total,
            pct("contact"),
            pct("valid_return"),
            v.map_or(0.0, |r| 100.0 * r.lo95),
            v.map_or(100.0, |r| 100.0 * r.hi95),
        );
    }
    Ok(())
}

/// `league promotions`: promotion tests of published versions, newest first.
pub async fn promotions(t: &Target, player: Option<String>) -> Result<()> {
    let mut c = t.connect().await?;
    let ps = all_promotions(&mut c, player.unwrap_or_default()).await?;
    if t.json {
        let rows: Vec<_> = ps
            .iter()
            .map(|p| {
                json!({"promotion_id": p.promotion_id, "player_id": p.player_id,
                       "candidate": p.candidate_version, "incumbent": p.incumbent_version,
                       "status": p.status, "llr": p.llr, "bounds": [p.llr_lower, p.llr_upper],
                       "elo0": p.elo0, "elo1": p.elo1, "pairs": p.pairs,
                       "pairs_max": p.pairs_max, "pentanomial": p.pentanomial})
            })
            .collect();
        println!("{}", json!({ "promotions": rows }));
        return Ok(());
    }
    print!("{}", promotions_table(&ps));
    Ok(())
}

/// Promotion tests as a table, one line each.
pub fn promotions_table(ps: &[v1::Promotion]) -> String {
    use std::fmt::Write;
    let mut out = format!(
        "{:<22} {:<18} {:>9}  {:<10} {:>7}  {:>15}  {:>9}  pentanomial\n",
        "promotion_id", "player", "cand/inc", "status", "llr", "bounds", "pairs"
    );
    for p in ps {
        let _ = writeln!(
            out,
            "{:<22} {:<18} {:>4}/{:<4}  {:<10} {:>7.2}  [{:>5.2}, {:>5.2}]  {:>4}/{:<4}  {:?}",
            p.promotion_id,
            p.player_id,
            p.candidate_version,
            p.incumbent_version,
            p.status,
            p.llr,
            p.llr_lower,
            p.llr_upper,
            p.pairs,
            p.pairs_max,
            p.pentanomial
        );
    }
    out
}
