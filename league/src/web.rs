//! The read-only web dashboard: HTML pages with no build step and no network at run time
//! (`league/web/`, compiled into the binary), the JSON API they read, live league events as
//! server-sent events, match replays re-simulated on demand, `/metrics` for Prometheus and
//! `/healthz`, on their own HTTP port ([`crate::config::HttpConfig`]).
//!
//! Every read that gRPC also serves goes through the same LeagueService code ([`LeagueApi`]),
//! so a page shows exactly what GetRatings, ListMatches and the rest return; the rest (rating
//! history, workers, LLR traces) reads the store's read pool. Replays need the arena
//! and the players, which this crate never imports: the command that composes the crates hands
//! in a [`Replayer`].

use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::{Path, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use proto::v1::league_service_server::LeagueService;
use proto::v1::{self, league_event::Event as LeagueEventKind};
use serde::Deserialize;
use serde_json::{Value, json};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio_stream::StreamExt;
use tonic::Code;

use crate::auth::ct_eq;
use crate::core::League;
use crate::service::LeagueApi;

/// Re-simulates a stored match into a viewer's track (JSON), on a blocking thread.
pub trait Replayer: Send + Sync + 'static {
    /// The track of the match `spec` describes, as JSON bytes, or why it cannot be made;
    /// `checkpoints` holds the bytes of every policy the match plays, from the store.
    fn replay(&self, spec: v1::MatchSpec, checkpoints: Vec<Vec<u8>>) -> Result<Vec<u8>, String>;
}

/// Most rating-history points per version a player page gets (evenly thinned beyond it).
pub const HISTORY_POINTS_PER_VERSION_MAX: usize = 2_000;

/// Most players and ratings one dashboard read collects (pages of GetRatings and ListPlayers
/// are read until then).
pub const LIST_ROWS_MAX: usize = 10_000;

/// How often an idle event stream sends a comment to keep proxies from closing it (s).
pub const SSE_KEEPALIVE_S: u64 = 15;

const INDEX_HTML: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!("../web/app.js");
const STYLE_CSS: &str = include_str!("../web/style.css");

/// A request's failure as the API reports it: an HTTP status and `{"error": message}`.
#[derive(Debug)]
pub struct ApiError(StatusCode, String);

impl From<tonic::Status> for ApiError {
    fn from(s: tonic::Status) -> Self {
        let code = match s.code() {
            Code::NotFound => StatusCode::NOT_FOUND,
            Code::InvalidArgument | Code::OutOfRange => StatusCode::BAD_REQUEST,
            Code::Unauthenticated => StatusCode::UNAUTHORIZED,
            Code::PermissionDenied => StatusCode::FORBIDDEN,
            Code::ResourceExhausted => StatusCode::TOO_MANY_REQUESTS,
            Code::FailedPrecondition | Code::AlreadyExists | Code::Aborted => StatusCode::CONFLICT,
            Code::Unavailable => StatusCode::SERVICE_UNAVAILABLE,
            Code::DeadlineExceeded => StatusCode::GATEWAY_TIMEOUT,
            Code::Unimplemented => StatusCode::NOT_IMPLEMENTED,
            _ => StatusCode::INTERNAL_SERVER_ERROR,
        };
        ApiError(code, s.message().to_string())
    }
}

impl From<storage::StoreError> for ApiError {
    fn from(e: storage::StoreError) -> Self {
        crate::convert::status_of(e).into()
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(json!({ "error": self.1 }))).into_response()
    }
}

type ApiResult = Result<Json<Value>, ApiError>;

fn to_json<T: serde::Serialize>(x: &T) -> Result<Value, ApiError> {
    serde_json::to_value(x).map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))
}

/// The replays kept in memory, most recently used first.
#[derive(Debug, Default)]
struct ReplayCache {
    tracks: VecDeque<(String, Arc<Vec<u8>>)>,
}

impl ReplayCache {
    fn get(&mut self, match_id: &str) -> Option<Arc<Vec<u8>>> {
        let i = self.tracks.iter().position(|(m, _)| m == match_id)?;
        let hit = self.tracks.remove(i)?;
        let track = Arc::clone(&hit.1);
        self.tracks.push_front(hit);
        Some(track)
    }

    fn put(&mut self, match_id: String, track: Arc<Vec<u8>>, cap: usize) {
        self.tracks.retain(|(m, _)| *m != match_id);
        self.tracks.push_front((match_id, track));
        self.tracks.truncate(cap);
    }
}

#[derive(Clone)]
struct Web {
    league: Arc<League>,
    api: LeagueApi,
    replayer: Option<Arc<dyn Replayer>>,
    replays: Arc<Semaphore>,
    cache: Arc<Mutex<ReplayCache>>,
}

/// The dashboard's router over `league` (replays through `replayer`, if any).
pub fn router(league: Arc<League>, replayer: Option<Arc<dyn Replayer>>) -> Router {
    let http = &league.cfg.http;
    let web = Web {
        api: LeagueApi::new(Arc::clone(&league)),
        replays: Arc::new(Semaphore::new(http.replays_concurrent_max.max(1))),
        cache: Arc::new(Mutex::new(ReplayCache::default())),
        replayer,
        league,
    };
    let api = Router::new()
        .route("/api/status", get(status))
        .route("/api/ratings", get(ratings))
        .route("/api/players", get(players))
        .route("/api/players/{id}", get(player))
        .route("/api/matches", get(matches))
        .route("/api/matches/{id}", get(one_match))
        .route("/api/matches/{id}/replay", get(replay))
        .route("/api/evaluations", get(evaluations))
        .route("/api/promotions", get(promotions))
        .route("/api/promotions/{id}/trace", get(promotion_trace))
        .route("/api/workers", get(workers))
        .route("/api/events", get(events))
        .route("/metrics", get(metrics))
        .route_layer(axum::middleware::from_fn_with_state(
            web.clone(),
            reads_gate,
        ));
    Router::new()
        .route(
            "/",
            get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/healthz", get(healthz))
        .route(
            "/api/session",
            axum::routing::post(sign_in)
                .layer(axum::extract::DefaultBodyLimit::max(SIGN_IN_BODY_BYTES_MAX)),
        )
        .merge(api)
        .layer(axum::middleware::from_fn_with_state(
            web.clone(),
            connection_gate,
        ))
        .with_state(web)
}

/// Largest sign-in body (bytes): a JSON object holding one token.
pub const SIGN_IN_BODY_BYTES_MAX: usize = 1_024;

/// The cookie the sign-in form sets: the SHA-256 of the dashboard token (hex), so the browser
/// never holds the token itself.
pub const SESSION_COOKIE: &str = "league_dashboard";

/// How long a dashboard sign-in lasts (s): 30 days.
pub const SESSION_MAX_AGE_S: u64 = 30 * 24 * 3_600;

/// Whether the dashboard answers to `host` (a `Host` header): IP literals and `localhost`
/// always, other names only when listed in `http.allowed_hosts`.
pub fn host_allowed(host: &str, allowed: &[String]) -> bool {
    // Strip the port: "[::1]:8080", "127.0.0.1:8080", "name:8080".
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, p)| {
            if p.bytes().all(|b| b.is_ascii_digit()) {
                h
            } else {
                host
            }
        })
    };
    let name = name.trim_end_matches('.').to_ascii_lowercase();
    name.parse::<std::net::IpAddr>().is_ok()
        || name == "localhost"
        || name.ends_with(".localhost")
        || allowed.iter().any(|a| a.eq_ignore_ascii_case(&name))
}

/// In front of every route: refuses a `Host` the dashboard does not answer to (DNS
/// rebinding), and tells the connection limits ([`crate::conns`]) that a call is in flight
/// until its response body ends (an event stream's, for as long as it streams).
async fn connection_gate(State(web): State<Web>, req: Request, next: Next) -> Response {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .or_else(|| req.uri().authority().map(|a| a.as_str()))
        .unwrap_or("");
    if !host_allowed(host, &web.league.cfg.http.allowed_hosts) {
        return ApiError(
            StatusCode::MISDIRECTED_REQUEST,
            format!(
                "this dashboard does not answer to the host {host:?}; add it to http.allowed_hosts"
            ),
        )
        .into_response();
    }
    let conn = req
        .extensions()
        .get::<axum::extract::ConnectInfo<crate::conns::ConnInfo>>()
        .map(|c| Arc::clone(&c.0.0));
    let Some(conn) = conn else {
        return next.run(req).await;
    };
    let call = conn.begin_call();
    let resp = next.run(req).await;
    resp.map(|b| {
        use http_body_util::BodyExt;
        axum::body::Body::new(b.map_frame(move |f| {
            let _in_flight = &call;
            f
        }))
    })
}

#[derive(Debug, Deserialize)]
struct SignIn {
    token: String,
}

/// `POST /api/session {"token": T}`: with the dashboard token, sets the session cookie
/// ([`SESSION_COOKIE`]: HttpOnly, SameSite=Strict) that the pages and the event stream then
/// send; any other token is 401.
async fn sign_in(State(web): State<Web>, Json(body): Json<SignIn>) -> Response {
    let want = &web.league.tokens.dashboard;
    if want.is_empty() || !ct_eq(&body.token, want) {
        return ApiError(StatusCode::UNAUTHORIZED, "not the dashboard token".into())
            .into_response();
    }
    let cookie = format!(
        "{SESSION_COOKIE}={}; Path=/; HttpOnly; SameSite=Strict; Max-Age={SESSION_MAX_AGE_S}",
        session_value(want)
    );
    (StatusCode::NO_CONTENT, [(header::SET_COOKIE, cookie)]).into_response()
}

fn session_value(token: &str) -> String {
    storage::Sha256::of(format!("tt-league dashboard session/{token}").as_bytes())
        .as_str()
        .to_string()
}

fn session_cookie(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == SESSION_COOKIE)
        .map(|(_, v)| v.to_string())
}

fn page(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// Serves the dashboard on `listener` until `shutdown` resolves.
pub async fn serve(
    listener: TcpListener,
    league: Arc<League>,
    replayer: Option<Arc<dyn Replayer>>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    tracing::info!(addr = %listener.local_addr()?, "dashboard serving");
    let incoming = league.conns.incoming(listener, crate::conns::Port::Http);
    let app =
        router(league, replayer).into_make_service_with_connect_info::<crate::conns::ConnInfo>();
    axum::serve(incoming, app)
        .with_graceful_shutdown(shutdown)
        .await
}

/// With `http.reads_need_token`, every API read needs the dashboard token (header or the
/// sign-in cookie) or the admin token (header). A token in the URL is not read: URLs end up
/// in logs and histories. The pages themselves hold no data and are always served.
async fn reads_gate(
    State(web): State<Web>,
    headers: HeaderMap,
    req: Request,
    next: Next,
) -> Response {
    if !web.league.cfg.http.reads_need_token {
        return next.run(req).await;
    }
    let tokens = &web.league.tokens;
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let by_header = bearer.map(|t| {
        ct_eq(t, &tokens.admin) || (!tokens.dashboard.is_empty() && ct_eq(t, &tokens.dashboard))
    });
    let by_cookie = session_cookie(&headers)
        .map(|c| !tokens.dashboard.is_empty() && ct_eq(&c, &session_value(&tokens.dashboard)));
    match (by_header, by_cookie) {
        (Some(true), _) | (_, Some(true)) => {
            if let Some(c) = req
                .extensions()
                .get::<axum::extract::ConnectInfo<crate::conns::ConnInfo>>()
            {
                c.0.0.authenticate();
            }
            next.run(req).await
        }
        (None, None) => ApiError(
            StatusCode::UNAUTHORIZED,
            "this dashboard needs a token: sign in with the dashboard token, or send \
             authorization: Bearer"
                .into(),
        )
        .into_response(),
        _ => ApiError(StatusCode::UNAUTHORIZED, "unknown token".into()).into_response(),
    }
}

/// What the server's write probe last found ([`League::store_writable`]); no request writes.
async fn healthz(State(web): State<Web>) -> Response {
    if web
        .league
        .store_writable
        .load(std::sync::atomic::Ordering::Relaxed)
    {
        (StatusCode::OK, "serving\n").into_response()
    } else {
        (
            StatusCode::SERVICE_UNAVAILABLE,
            "not serving: the store cannot write\n",
        )
            .into_response()
    }
}

async fn metrics(State(web): State<Web>) -> Result<Response, ApiError> {
    let league = &web.league;
    let st = league.store.status(0).await?;
    let testing = league
        .store
        .list_promotions(None, Some(storage::PromotionStatus::Testing))
        .await?
        .len();
    let m = &league.metrics;
    m.set_gauges(&st, &league.learners.snapshot(), testing);
    m.set_connections(&league.conns);
    Ok((
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        m.encode(),
    )
        .into_response())
}

async fn status(State(web): State<Web>) -> ApiResult {
    let st = web
        .api
        .get_status(tonic::Request::new(v1::GetStatusRequest {}))
        .await?
        .into_inner();
    let (bt_computed_ms, bt_matches) = web
        .league
        .bt
        .read()
        .map(|b| (b.computed_ms, b.matches))
        .unwrap_or_default();
    Ok(Json(json!({
        "status": to_json(&st)?,
        "bt_computed_ms": bt_computed_ms,
        "bt_matches": bt_matches,
        "time_ms": crate::clock::now_ms(),
    })))
}

/// Every rating, best first, as GetRatings pages them (read to the end, at most
/// [`LIST_ROWS_MAX`]).
async fn all_ratings(api: &LeagueApi) -> Result<v1::GetRatingsResponse, ApiError> {
    let mut all = v1::GetRatingsResponse::default();
    loop {
        let page = api
            .get_ratings(tonic::Request::new(v1::GetRatingsRequest {
                page_size: crate::service::RATINGS_PAGE_MAX,
                page_token: std::mem::take(&mut all.next_page_token),
            }))
            .await?
            .into_inner();
        all.ratings.extend(page.ratings);
        all.bt_computed_ms = page.bt_computed_ms;
        all.bt_matches = page.bt_matches;
        if page.next_page_token.is_empty() || all.ratings.len() >= LIST_ROWS_MAX {
            return Ok(all);
        }
        all.next_page_token = page.next_page_token;
    }
}

async fn ratings(State(web): State<Web>) -> ApiResult {
    Ok(Json(to_json(&all_ratings(&web.api).await?)?))
}

/// Every player (retired ones too) with their versions, read page by page.
async fn all_players(api: &LeagueApi) -> Result<v1::ListPlayersResponse, ApiError> {
    let mut all = v1::ListPlayersResponse::default();
    loop {
        let page = api
            .list_players(tonic::Request::new(v1::ListPlayersRequest {
                include_retired: true,
                page_size: 1_000,
                page_token: std::mem::take(&mut all.next_page_token),
            }))
            .await?
            .into_inner();
        all.players.extend(page.players);
        all.versions.extend(page.versions);
        if page.next_page_token.is_empty() || all.players.len() >= LIST_ROWS_MAX {
            return Ok(all);
        }
        all.next_page_token = page.next_page_token;
    }
}

async fn players(State(web): State<Web>) -> ApiResult {
    Ok(Json(to_json(&all_players(&web.api).await?)?))
}

async fn player(State(web): State<Web>, Path(id): Path<String>) -> ApiResult {
    let all = all_players(&web.api).await?;
    let Some(p) = all.players.iter().find(|p| p.player_id == id) else {
        return Err(ApiError(StatusCode::NOT_FOUND, format!("no player {id}")));
    };
    let versions: Vec<&v1::PlayerVersion> =
        all.versions.iter().filter(|v| v.player_id == id).collect();
    let ratings = all_ratings(&web.api).await?;
    let rated: Vec<&v1::Rating> = ratings
        .ratings
        .iter()
        .filter(|r| r.player_id == id)
        .collect();
    let history = web
        .league
        .store
        .player_rating_history(&id.as_str().into(), HISTORY_POINTS_PER_VERSION_MAX)
        .await?;
    let history: Vec<Value> = history
        .iter()
        .map(|h| json!({"version": h.version, "match_id": h.match_id, "elo": h.elo, "time_ms": h.time_ms}))
        .collect();
    Ok(Json(json!({
        "player": to_json(p)?,
        "versions": to_json(&versions)?,
        "ratings": to_json(&rated)?,
        "history": history,
    })))
}

#[derive(Debug, Deserialize)]
struct PageQuery {
    player: Option<String>,
    page_size: Option<u32>,
    page_token: Option<String>,
}

async fn matches(State(web): State<Web>, Query(q): Query<PageQuery>) -> ApiResult {
    let r = web
        .api
        .list_matches(tonic::Request::new(v1::ListMatchesRequest {
            player_id: q.player.unwrap_or_default(),
            page_size: q.page_size.unwrap_or(0),
            page_token: q.page_token.unwrap_or_default(),
        }))
        .await?
        .into_inner();
    let matches = r
        .matches
        .iter()
        .map(match_json)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Json(
        json!({ "matches": matches, "next_page_token": r.next_page_token }),
    ))
}

/// A match's JSON with its seed also as text (`seed_text`): JavaScript's numbers hold
/// integers exactly only up to 2^53, and a seed is what a reader needs to reproduce a match.
fn match_json(m: &v1::Match) -> Result<Value, ApiError> {
    let mut v = to_json(m)?;
    v["seed_text"] = Value::String(m.seed.to_string());
    Ok(v)
}

async fn one_match(State(web): State<Web>, Path(id): Path<String>) -> ApiResult {
    let m = web
        .api
        .get_match(tonic::Request::new(v1::GetMatchRequest { match_id: id }))
        .await?
        .into_inner();
    Ok(Json(match_json(&m)?))
}

async fn replay(State(web): State<Web>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let Some(replayer) = web.replayer.clone() else {
        return Err(ApiError(
            StatusCode::NOT_IMPLEMENTED,
            "this coordinator was started without a replayer".into(),
        ));
    };
    let json_reply = |track: Arc<Vec<u8>>| {
        (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            )],
            track.as_ref().clone(),
        )
            .into_response()
    };
    let cached = web.cache.lock().ok().and_then(|mut c| c.get(&id));
    if let Some(track) = cached {
        return Ok(json_reply(track));
    }
    // The permit is held by the simulation, not by this request: a client that hangs up
    // neither frees it early nor loses the track, which the cache keeps for the next one.
    let permit = Arc::clone(&web.replays).try_acquire_owned().map_err(|_| {
        ApiError(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "{} replay(s) already simulating; retry in a few seconds",
                web.league.cfg.http.replays_concurrent_max
            ),
        )
    })?;
    let store = &web.league.store;
    let m = store.get_match(&id.as_str().into()).await?;
    if m.status != storage::MatchStatus::Done {
        return Err(ApiError(
            StatusCode::CONFLICT,
            format!("match {id} is {}: only finished matches replay", m.status),
        ));
    }
    if m.spec.arena_version != web.league.arena.version {
        return Err(ApiError(
            StatusCode::CONFLICT,
            format!(
                "match {id} was played on arena {}; this coordinator's is {}",
                m.spec.arena_version, web.league.arena.version
            ),
        ));
    }
    let roster = crate::convert::Roster::all(store).await?;
    let spec = crate::convert::match_spec_msg(&m, &roster);
    let mut checkpoints = Vec::new();
    for side in &spec.sides {
        if let Some(v1::player_kind::Kind::Policy(p)) =
            side.kind.as_ref().and_then(|k| k.kind.as_ref())
        {
            let sha = crate::convert::sha256_arg("checkpoint_sha256", &p.checkpoint_sha256)?;
            checkpoints.push(store.get_checkpoint(&sha).await?);
        }
    }
    let cache = Arc::clone(&web.cache);
    let cap = web.league.cfg.http.replay_cache_matches;
    // A task of its own, so the track is cached even when this request is gone.
    let job = tokio::spawn(async move {
        let started = std::time::Instant::now();
        let track = tokio::task::spawn_blocking(move || {
            let track = replayer.replay(spec, checkpoints);
            drop(permit);
            track
        })
        .await
        .map_err(|e| e.to_string())??;
        tracing::info!(match_id = %id, bytes = track.len(), ms = started.elapsed().as_millis() as u64, "match replayed for the dashboard");
        let track = Arc::new(track);
        if let Ok(mut c) = cache.lock() {
            c.put(id, Arc::clone(&track), cap);
        }
        Ok::<_, String>(track)
    });
    let track = job
        .await
        .map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
        .map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, format!("replay: {e}")))?;
    Ok(json_reply(track))
}

async fn evaluations(State(web): State<Web>, Query(q): Query<PageQuery>) -> ApiResult {
    let r = web
        .api
        .list_evaluations(tonic::Request::new(v1::ListEvaluationsRequest {
            player_id: q.player.unwrap_or_default(),
            version: 0,
            page_size: q.page_size.unwrap_or(0),
            page_token: q.page_token.unwrap_or_default(),
        }))
        .await?
        .into_inner();
    Ok(Json(to_json(&r)?))
}

async fn promotions(State(web): State<Web>, Query(q): Query<PageQuery>) -> ApiResult {
    let r = web
        .api
        .list_promotions(tonic::Request::new(v1::ListPromotionsRequest {
            player_id: q.player.unwrap_or_default(),
            page_size: q.page_size.unwrap_or(0),
            page_token: q.page_token.unwrap_or_default(),
        }))
        .await?
        .into_inner();
    Ok(Json(to_json(&r)?))
}

/// A promotion test's LLR after each complete pair, as the league computed it.
async fn promotion_trace(State(web): State<Web>, Path(id): Path<String>) -> ApiResult {
    let store = &web.league.store;
    let tests = store.list_promotions(None, None).await?;
    let Some(t) = tests.iter().find(|t| t.test.promotion_id == *id.as_str()) else {
        return Err(ApiError(
            StatusCode::NOT_FOUND,
            format!("no promotion {id}"),
        ));
    };
    let (games, in_flight) = store.promotion_games(t).await?;
    let llr = crate::promotion::llr_trace(&games, t.test.pairs_max, t.test.elo0, t.test.elo1);
    let [lo, hi] = crate::stats::sprt_bounds(t.test.alpha, t.test.beta);
    Ok(Json(json!({
        "promotion_id": id,
        "llr": llr,
        "llr_lower": lo,
        "llr_upper": hi,
        "games_in_flight": in_flight,
    })))
}

async fn workers(State(web): State<Web>) -> ApiResult {
    let rows = web.league.store.list_workers().await?;
    let silent_ms = i64::from(web.league.cfg.leases.worker_silent_ms);
    let workers: Vec<Value> = rows
        .iter()
        .map(|w| {
            json!({
                "worker_id": w.worker_id, "hostname": w.hostname, "cores": w.cores,
                "arena_version": w.arena_version, "last_seen_ms": w.last_seen_ms, "gone": w.gone,
            })
        })
        .collect();
    Ok(Json(json!({
        "workers": workers,
        "worker_silent_ms": silent_ms,
        "learners": to_json(&web.league.learners.snapshot())?,
        "time_ms": crate::clock::now_ms(),
    })))
}

fn event_name(e: &LeagueEventKind) -> &'static str {
    match e {
        LeagueEventKind::MatchFinished(_) => "match_finished",
        LeagueEventKind::RatingChanged(_) => "rating_changed",
        LeagueEventKind::VersionPublished(_) => "version_published",
        LeagueEventKind::EvaluationFinished(_) => "evaluation_finished",
        LeagueEventKind::PromotionDecided(_) => "promotion_decided",
    }
}

/// The league's events as server-sent events, each named by its kind (`match_finished`,
/// `rating_changed`, ...) with the event's JSON as data; a client that falls behind the
/// league's buffer gets a `lagged` event with how many it missed.
async fn events(
    State(web): State<Web>,
) -> Sse<impl tokio_stream::Stream<Item = Result<SseEvent, std::convert::Infallible>>> {
    let rx = web.league.events.subscribe();
    // Ends when the server shuts down (its closing flag turns true), so a graceful shutdown
    // does not wait on open dashboards.
    let closing = tokio_stream::wrappers::WatchStream::new(web.league.closing.subscribe())
        .filter(|c| *c)
        .map(|_| None);
    let stream = tokio_stream::wrappers::BroadcastStream::new(rx)
        .map(|e| {
            Some(Ok(match e {
                Ok(ev) => {
                    let name = ev.event.as_ref().map_or("event", event_name);
                    let data = serde_json::to_string(&ev).unwrap_or_else(|_| "{}".into());
                    SseEvent::default().event(name).data(data)
                }
                Err(tokio_stream::wrappers::errors::BroadcastStreamRecvError::Lagged(n)) => {
                    SseEvent::default()
                        .event("lagged")
                        .data(json!({ "missed": n }).to_string())
                }
            }))
        })
        .merge(closing)
        .take_while(Option::is_some)
        .filter_map(|e| e);
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(SSE_KEEPALIVE_S)))
}

#[cfg(test)]
mod tests {
    use super::{ReplayCache, host_allowed};
    use std::sync::Arc;

    #[test]
    fn only_ip_literals_localhost_and_listed_names_are_answered() {
        let listed = vec!["league.example.org".to_string()];
        for (host, ok) in [
            ("127.0.0.1:8080", true),
            ("10.1.2.3", true),
            ("[::1]:8080", true),
            ("localhost:8080", true),
            ("LOCALHOST", true),
            ("app.localhost", true),
            ("league.example.org:443", true),
            ("League.Example.Org.", true),
            ("evil.example", false),
            ("127.0.0.1.evil.example", false),
            ("", false),
            ("league.example.org.evil.example", false),
        ] {
            assert_eq!(host_allowed(host, &listed), ok, "{host}");
        }
    }

    #[test]
    fn the_replay_cache_keeps_the_most_recently_used() {
        let mut c = ReplayCache::default();
        for m in ["a", "b", "c"] {
            c.put(m.into(), Arc::new(m.as_bytes().to_vec()), 2);
        }
        assert!(c.get("a").is_none(), "evicted");
        assert_eq!(c.get("b").unwrap().as_slice(), b"b");
        c.put("d".into(), Arc::new(b"d".to_vec()), 2);
        assert!(c.get("c").is_none(), "b was used after c");
        assert!(c.get("b").is_some() && c.get("d").is_some());
    }
}
