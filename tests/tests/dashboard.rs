//! The web dashboard, black-box: a coordinator process with `--http`, a worker playing real
//! matches, the JSON API and `/metrics` read over HTTP, and every page loaded in headless
//! Chromium through WebDriver (chromedriver), its DOM checked against the gRPC API and
//! screenshots saved under `out/dashboard/`.
//!
//! The browser half needs Debian's `chromium` and `chromium-driver` (`.ci/run` installs them
//! and sets `LEAGUE_BROWSER_TESTS=required`); elsewhere, without chromedriver on the PATH, it
//! says so and checks the HTTP half only.

mod common;

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use fantoccini::{Client, ClientBuilder, Locator};
use proto::v1;
use serde_json::Value;

fn out_dir() -> PathBuf {
    let d = manifest_dir().join("../out/dashboard");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json_get(addr: &str, path: &str) -> Value {
    let (code, body) = http_get(addr, path, None);
    assert_eq!(code, 200, "GET {path}: {body}");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("GET {path}: {e}: {body}"))
}

/// The value of an un-labelled metric in Prometheus text.
fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {name} in /metrics:\n{text}"))
}

async fn matches_done(
    c: &mut v1::league_service_client::LeagueServiceClient<tonic::transport::Channel>,
) -> u64 {
    c.get_status(v1::GetStatusRequest {})
        .await
        .unwrap()
        .into_inner()
        .matches_done
}

/// chromedriver on a free port, or None when it is not installed (and not required).
fn chromedriver() -> Option<(Child, String)> {
    let required = std::env::var("LEAGUE_BROWSER_TESTS").is_ok_and(|v| v == "required");
    let addr = free_addr();
    match Command::new("chromedriver")
        .arg(format!("--port={}", addr.rsplit_once(':').unwrap().1))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(child) => Some((child, format!("http://{addr}"))),
        Err(e) => {
            assert!(
                !required,
                "chromedriver is required (LEAGUE_BROWSER_TESTS=required): {e}; \
                 apt-get install chromium chromium-driver"
            );
            eprintln!(
                "chromedriver not found ({e}): the browser half of this test is skipped; \
                 `apt-get install chromium chromium-driver` (what .ci/run does) runs it"
            );
            None
        }
    }
}

async fn browser(webdriver: &str) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        serde_json::json!({"args": [
            "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
            "--window-size=1300,1700", "--hide-scrollbars"
        ]}),
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let connector = hyper_util::client::legacy::connect::HttpConnector::new();
        match ClientBuilder::new(connector)
            .capabilities(caps.clone())
            .connect(webdriver)
            .await
        {
            Ok(c) => return c,
            Err(e) if Instant::now() > deadline => panic!("starting Chromium: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
        }
    }
}

/// Evaluates `js` (a function body returning a value) until it returns something truthy.
async fn wait_js(c: &Client, what: &str, js: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let v = c.execute(js, vec![]).await.unwrap_or(Value::Null);
        let truthy = match &v {
            Value::Null => false,
            Value::Bool(b) => *b,
            Value::Number(n) => n.as_f64().is_some_and(|x| x != 0.0),
            Value::String(s) => !s.is_empty(),
            _ => true,
        };
        if truthy {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

async fn screenshot(c: &Client, name: &str) {
    let png = c.screenshot().await.unwrap();
    std::fs::write(out_dir().join(format!("{name}.png")), png).unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn the_dashboard_shows_the_league_as_the_api_does_and_updates_live() {
    let dir = tempfile::tempdir().unwrap();
    let arena = arena_config(3);
    let coord =
        Coordinator::start_with_dashboard(dir.path(), &dir.path().join("l.sqlite"), &arena, "");
    let web = coord.http.clone().unwrap();
    let mut c = client(&coord.url).await;
    let anchor = add(&mut c, "planner", "anchor", planner(0.0)).await;
    // An evaluation for its page: one job of 50 serves on the worker.
    c.evaluate(authed(
        v1::EvaluateRequest {
            player_id: anchor.player_id.clone(),
            serves: 50,
            ..Default::default()
        },
        ADMIN,
    ))
    .await
    .unwrap();
    let noisy = add(&mut c, "planner-noisy", "main", planner(0.5)).await;
    add(&mut c, "idle", "main", idle()).await;
    add(&mut c, "tracker", "main", tracker()).await;
    let w0_metrics = free_addr();
    let mut worker = Worker::start(
        &coord.url,
        "w0",
        2,
        &["--metrics", &w0_metrics],
        &dir.path().join("w0.log"),
    );
    // Six matches and the evaluation's job done (a job is a match row the status counts, but
    // no rating: it never enters the Bradley-Terry log).
    wait_for(MINUTES, "6 matches and the evaluation", || {
        let mut c = c.clone();
        async move {
            let evals = c
                .list_evaluations(v1::ListEvaluationsRequest::default())
                .await
                .ok()?
                .into_inner()
                .evaluations;
            let evaluated = evals.iter().all(|e| e.status == "done");
            (evaluated && matches_done(&mut c).await >= 7).then_some(())
        }
    })
    .await;
    let (code, worker_text) = http_get(&w0_metrics, "/metrics", None);
    assert_eq!(code, 200);
    // A quiet league to compare against: the worker finishes its matches in hand and leaves,
    // and the background fit catches up with every result.
    worker.stop();
    let stored_done = matches_done(&mut c).await;
    let done = stored_done - 1;
    let ratings = wait_for(MINUTES, "a fit over every result", || {
        let mut c = c.clone();
        async move {
            let r = c
                .get_ratings(v1::GetRatingsRequest::default())
                .await
                .ok()?
                .into_inner();
            (r.bt_matches == done).then_some(r)
        }
    })
    .await;

    // The JSON API is the gRPC API's view.
    let (code, body) = http_get(&web, "/healthz", None);
    assert_eq!((code, body.trim()), (200, "serving"));
    let api = json_get(&web, "/api/ratings");
    let api_rows: Vec<(String, u64)> = api["ratings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["player_id"].as_str().unwrap().to_string(),
                r["version"].as_u64().unwrap(),
            )
        })
        .collect();
    let grpc_rows: Vec<(String, u64)> = ratings
        .ratings
        .iter()
        .map(|r| (r.player_id.clone(), u64::from(r.version)))
        .collect();
    assert_eq!(api_rows, grpc_rows);
    let status = json_get(&web, "/api/status");
    assert_eq!(status["status"]["matches_done"].as_u64(), Some(stored_done));
    let (code, metrics_before) = http_get(&web, "/metrics", None);
    assert_eq!(code, 200);
    assert_eq!(
        metric(&metrics_before, "league_matches_done_total"),
        done as f64
    );
    assert_eq!(
        metric(&metrics_before, "league_matches_stored_done"),
        stored_done as f64
    );
    assert_eq!(metric(&metrics_before, "league_eval_jobs_done_total"), 1.0);
    assert_eq!(
        metric(&metrics_before, "league_result_commit_seconds_count"),
        done as f64
    );
    assert!(metric(&metrics_before, "league_commit_batch_reports_count") >= 1.0);
    assert!(metric(&metrics_before, "league_bt_fit_seconds_count") >= 1.0);
    assert_eq!(metric(&metrics_before, "league_workers_alive"), 1.0);
    // Every metric the shipped Grafana dashboard charts is one the league or a worker exports.
    let grafana: Value =
        serde_json::from_str(include_str!("../../deploy/grafana-league.json")).unwrap();
    let mut charted = std::collections::BTreeSet::new();
    for panel in grafana["panels"].as_array().unwrap() {
        for t in panel["targets"].as_array().unwrap() {
            let expr = t["expr"].as_str().unwrap();
            for word in expr.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
                if word.starts_with("league_") || word.starts_with("worker_") {
                    charted.insert(word.to_string());
                }
            }
        }
    }
    assert!(charted.len() >= 15, "{charted:?}");
    for name in &charted {
        let exported = |text: &str| {
            text.lines()
                .any(|l| l.starts_with(&format!("{name} ")) || l.starts_with(&format!("{name}{{")))
        };
        assert!(
            exported(&metrics_before) || exported(&worker_text),
            "deploy/grafana-league.json charts {name}, which nothing exports"
        );
    }
    let m = c
        .list_matches(v1::ListMatchesRequest::default())
        .await
        .unwrap()
        .into_inner()
        .matches
        .into_iter()
        .find(|m| m.status == "done")
        .unwrap();

    let Some((mut driver, webdriver)) = chromedriver() else {
        return;
    };
    let b = browser(&webdriver).await;
    let base = format!("http://{web}/");

    // The leaderboard: GetRatings' rows in GetRatings' order.
    b.goto(&format!("{base}#/")).await.unwrap();
    let n = grpc_rows.len();
    wait_js(
        &b,
        "the leaderboard",
        &format!("return document.querySelectorAll('#leaderboard tbody tr').length === {n}"),
    )
    .await;
    let mut shown = Vec::new();
    for row in b
        .find_all(Locator::Css("#leaderboard tbody tr"))
        .await
        .unwrap()
    {
        let p = row.attr("data-player").await.unwrap().unwrap();
        let v: u64 = row
            .attr("data-version")
            .await
            .unwrap()
            .unwrap()
            .parse()
            .unwrap();
        shown.push((p, v));
    }
    assert_eq!(shown, grpc_rows, "leaderboard rows and order");
    let first = b
        .find(Locator::Css("#leaderboard tbody tr td:nth-child(2)"))
        .await
        .unwrap();
    assert_eq!(first.text().await.unwrap(), ratings.ratings[0].name);
    // Each interval is open exactly where GetRatings leaves an end out.
    let cells = b
        .find_all(Locator::Css("#leaderboard tbody tr td:nth-child(5) .muted"))
        .await
        .unwrap();
    assert_eq!(cells.len(), n);
    for (cell, r) in cells.iter().zip(&ratings.ratings) {
        let text = cell.text().await.unwrap();
        let want = match (r.bt_fitted, r.bt_lo95, r.bt_hi95) {
            (false, _, _) => "–",
            (true, Some(_), Some(_)) => "[",
            (true, Some(_), None) => ">",
            (true, None, Some(_)) => "<",
            (true, None, None) => "open",
        };
        assert!(text.starts_with(want), "{}: {text:?} for {r:?}", r.name);
    }
    wait_js(
        &b,
        "the status cards",
        "return document.querySelector('#card-done')?.textContent.includes('matches done')",
    )
    .await;
    screenshot(&b, "leaderboard").await;

    // A match: its score, and the replay re-simulated, drawn and advancing.
    b.goto(&format!("{base}#/matches/{}", m.match_id))
        .await
        .unwrap();
    let score = format!("{} – {}", m.score[0], m.score[1]);
    wait_js(
        &b,
        "the match score",
        &format!("return document.querySelector('#score')?.textContent === '{score}'"),
    )
    .await;
    wait_js(
        &b,
        "the replay",
        "return document.querySelector('#replay') !== null",
    )
    .await;
    let frame = |v: Value| v.as_str().and_then(|s| s.parse::<u64>().ok()).unwrap_or(0);
    // The viewer's drawing rate (printed, not judged: this machine is shared).
    let draws = "return document.querySelector('#replay').dataset.draws";
    let (d0, t0) = (
        frame(b.execute(draws, vec![]).await.unwrap()),
        Instant::now(),
    );
    tokio::time::sleep(Duration::from_millis(2_000)).await;
    let d1 = frame(b.execute(draws, vec![]).await.unwrap());
    eprintln!(
        "replay viewer: {:.1} frames drawn per second in headless Chromium",
        (d1 - d0) as f64 / t0.elapsed().as_secs_f64()
    );
    let f0 = frame(
        b.execute(
            "return document.querySelector('#replay').dataset.frame",
            vec![],
        )
        .await
        .unwrap(),
    );
    tokio::time::sleep(Duration::from_millis(1_500)).await;
    let f1 = frame(
        b.execute(
            "return document.querySelector('#replay').dataset.frame",
            vec![],
        )
        .await
        .unwrap(),
    );
    assert!(f1 > f0, "the replay advances: frame {f0} then {f1}");
    let seed = b
        .execute("return [...document.querySelectorAll('dt')].find(d => d.textContent === 'seed').nextSibling.textContent", vec![])
        .await
        .unwrap();
    assert_eq!(
        seed.as_str(),
        Some(m.seed.to_string().as_str()),
        "the seed, exactly"
    );
    let check = b
        .find(Locator::Css("#replay-check"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(check.contains("equals the stored one"), "{check}");
    // Something was drawn: the canvas is not blank.
    let inked = b
        .execute(
            "const c = document.querySelector('#replay'); const d = c.getContext('2d')\
             .getImageData(0, 0, c.width, c.height).data; let n = 0; \
             for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n;",
            vec![],
        )
        .await
        .unwrap()
        .as_u64()
        .unwrap();
    assert!(inked > 10_000, "{inked} pixels drawn");
    // The scrubber jumps; the score shown follows the track.
    b.execute(
        "const s = document.querySelector('#scrub'); document.querySelector('#play').click(); \
               s.value = s.max; s.dispatchEvent(new Event('input'));",
        vec![],
    )
    .await
    .unwrap();
    wait_js(
        &b,
        "the final score in the viewer",
        &format!("return document.querySelector('#replay-score').textContent === '{score}'"),
    )
    .await;
    screenshot(&b, "match").await;

    // A player's page: the rating history chart has its points; their match list.
    b.goto(&format!("{base}#/players/{}", noisy.player_id))
        .await
        .unwrap();
    wait_js(
        &b,
        "the history chart",
        "return Number(document.querySelector('#history')?.dataset.points || 0) > 0",
    )
    .await;
    wait_js(
        &b,
        "the player's matches",
        "return document.querySelectorAll('#matches tbody tr').length > 0",
    )
    .await;
    screenshot(&b, "player").await;

    // The match list, filtered by player and status.
    b.goto(&format!(
        "{base}#/matches?player={}&status=done",
        noisy.player_id
    ))
    .await
    .unwrap();
    let rows = wait_js(
        &b,
        "the filtered matches",
        "return document.querySelectorAll('#matches tbody tr').length",
    )
    .await;
    let all_done = b
        .execute("return [...document.querySelectorAll('#matches tbody tr')].every(r => r.dataset.status === 'done' && r.textContent.includes('planner-noisy'))", vec![])
        .await
        .unwrap();
    assert_eq!(all_done, Value::Bool(true), "{rows} rows");
    screenshot(&b, "matches").await;

    for (route, what) in [
        (
            "workers",
            "return document.querySelectorAll('#workers tbody tr').length === 1",
        ),
        (
            "evaluations",
            "return document.querySelector('#evaluations tbody tr .badge')?.textContent === 'done'",
        ),
        (
            "promotions",
            "return document.querySelector('main h2')?.textContent === 'Promotions'",
        ),
    ] {
        b.goto(&format!("{base}#/{route}")).await.unwrap();
        wait_js(&b, route, what).await;
        screenshot(&b, route).await;
    }

    // Live: a new result arrives on the open leaderboard without a reload.
    b.goto(&format!("{base}#/")).await.unwrap();
    wait_js(
        &b,
        "the live stream",
        "return document.querySelector('#live').classList.contains('on')",
    )
    .await;
    let worker_metrics = free_addr();
    let _worker = Worker::start(
        &coord.url,
        "w1",
        1,
        &["--metrics", &worker_metrics],
        &dir.path().join("w1.log"),
    );
    wait_js(&b, "a live match result", "return [...document.querySelectorAll('#feed li')].some(li => li.textContent.includes('match'))").await;
    screenshot(&b, "live").await;
    let (_, metrics_after) = http_get(&web, "/metrics", None);
    assert!(metric(&metrics_after, "league_matches_done_total") > done as f64);
    // The worker counts what it played and how long each match took.
    let (code, w) = http_get(&worker_metrics, "/metrics", None);
    assert_eq!(code, 200);
    assert!(metric(&w, "worker_matches_played_total") >= 1.0, "{w}");
    assert!(metric(&w, "worker_match_wall_seconds_count") >= 1.0, "{w}");
    assert!(metric(&w, "worker_sim_seconds_total") > 0.0, "{w}");
    b.close().await.unwrap();
    let _ = driver.kill();
    let _ = driver.wait();
}

#[tokio::test(flavor = "multi_thread")]
async fn reads_need_a_token_when_configured_never_in_a_url_and_bad_requests_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let coord = Coordinator::start_with_dashboard(
        dir.path(),
        &dir.path().join("l.sqlite"),
        &arena_config(3),
        "[scheduler]\nenabled = false\n[http]\nreads_need_token = true\n",
    );
    let web = coord.http.clone().unwrap();
    let _ = client(&coord.url).await;
    // The page itself holds no data and needs no token; the data does.
    let (code, html) = http_get(&web, "/", None);
    assert_eq!(code, 200);
    assert!(html.contains("<title>Table-tennis league</title>"));
    assert_eq!(http_get(&web, "/healthz", None).0, 200);
    for path in ["/api/ratings", "/api/status", "/metrics", "/api/events"] {
        assert_eq!(http_get(&web, path, None).0, 401, "{path} without a token");
        assert_eq!(
            http_get(&web, path, Some(WORKER)).0,
            401,
            "{path} with a worker token"
        );
    }
    assert_eq!(http_get(&web, "/api/ratings", Some(ADMIN)).0, 200);
    assert_eq!(http_get(&web, "/api/ratings", Some(DASHBOARD)).0, 200);
    // A token in the URL is not read (URLs end up in logs and histories).
    for t in [ADMIN, DASHBOARD] {
        assert_eq!(
            http_get(&web, &format!("/api/ratings?token={t}"), None).0,
            401
        );
    }
    // Signing in: the dashboard token (only) sets a cookie that is not the token, and reads
    // with the cookie pass.
    let json = "Content-Type: application/json\r\n";
    for wrong in [ADMIN, WORKER, "nonsense"] {
        let body = format!("{{\"token\":\"{wrong}\"}}");
        let (code, _) = http_request(&web, "POST", "/api/session", json, &body);
        assert_eq!(code, 401, "signing in with {wrong}");
    }
    let body = format!("{{\"token\":\"{DASHBOARD}\"}}");
    let (code, reply) = http_request(&web, "POST", "/api/session", json, &body);
    assert_eq!(code, 204, "{reply}");
    let cookie = reply
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .unwrap_or_else(|| panic!("no cookie: {reply}"));
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    assert!(
        !cookie.contains(DASHBOARD),
        "the cookie holds the token: {cookie}"
    );
    let pair = cookie.split(';').next().unwrap();
    let with_cookie = format!("Cookie: {pair}\r\n");
    assert_eq!(
        http_request(&web, "GET", "/api/ratings", &with_cookie, "").0,
        200
    );
    let forged = "Cookie: league_dashboard=0000\r\n";
    assert_eq!(http_request(&web, "GET", "/api/ratings", forged, "").0, 401);
    // Another site's name for this address (DNS rebinding) is refused; IP literals and
    // localhost are answered.
    for (host, code) in [
        ("evil.example:80", 421),
        ("localhost:1", 200),
        ("127.0.0.1", 200),
        ("[::1]:8080", 200),
    ] {
        let h = format!("Host: {host}\r\n");
        assert_eq!(
            http_request(&web, "GET", "/healthz", &h, "").0,
            code,
            "{host}"
        );
    }
    // A huge sign-in body is refused before it is read whole.
    let big = "x".repeat(1 << 20);
    assert_eq!(
        http_request(&web, "POST", "/api/session", json, &big).0,
        413
    );
    // Unknown ids and malformed pages: a status and a JSON error naming the problem.
    for (path, code, json) in [
        ("/api/matches/m-none", 404, true),
        ("/api/matches/m-none/replay", 404, true),
        ("/api/players/p-none", 404, true),
        ("/api/promotions/x/trace", 404, true),
        ("/api/matches?page_token=garbage", 400, true),
        ("/api/matches?page_size=-1", 400, false),
        ("/api/nothing-here", 404, false),
    ] {
        let (got, body) = http_get(&web, path, Some(ADMIN));
        assert_eq!(got, code, "{path}: {body}");
        if json {
            let v: Value =
                serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"));
            assert!(
                !v["error"].as_str().unwrap_or("").is_empty(),
                "{path}: {body}"
            );
        }
    }
}
