//! The coordinator over TLS: a client that trusts the league's CA talks to it, one that does
//! not (or speaks plaintext) is refused; a half-configured TLS section is refused at start;
//! with a client CA only clients with its certificates are served; and every client command
//! reaches a mutual-TLS coordinator through its own flags (`--ca`, `--client-cert`,
//! `--client-key`): `league status`, a worker that plays a match, and the learner (up to
//! finding its player), each refused without the client certificate. Certificates are made
//! by the test.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use league::config::LeagueConfig;
use league_cli::bench::ca_and_leaf;
use proto::v1::league_service_client::LeagueServiceClient;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A client command with no TLS settings from the environment.
fn command(bin: PathBuf) -> Command {
    let mut c = Command::new(bin);
    for k in [
        "LEAGUE_TLS_CA",
        "LEAGUE_TLS_CLIENT_CERT",
        "LEAGUE_TLS_CLIENT_KEY",
        "LEAGUE_COORDINATOR",
    ] {
        c.env_remove(k);
    }
    c
}

#[tokio::test(flavor = "multi_thread")]
async fn status_worker_and_learner_reach_a_mutual_tls_coordinator_through_their_flags() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (server_ca, server_cert, server_key) = ca_and_leaf("localhost").unwrap();
    let (client_ca, client_cert, client_key) = ca_and_leaf("worker-1").unwrap();
    let server_ca = write(d, "server-ca.pem", &server_ca);
    let client_ca = write(d, "client-ca.pem", &client_ca);
    let client_cert = write(d, "client.pem", &client_cert);
    let client_key = write(d, "client-key.pem", &client_key);
    let tls = format!(
        "[tls]\ncert_pem = {:?}\nkey_pem = {:?}\nclient_ca_pem = {:?}\n\
         [scheduler]\nenabled = false\n",
        write(d, "server.pem", &server_cert),
        write(d, "server-key.pem", &server_key),
        client_ca
    );
    let db = d.join("league.sqlite");
    let arena = arena_config(3);
    let coord = Coordinator::start(d, &db, &arena, &tls);
    let url = coord.url.replace("http://127.0.0.1", "https://localhost");
    let ca = server_ca.to_str().unwrap();
    let id = [
        "--client-cert",
        client_cert.to_str().unwrap(),
        "--client-key",
        client_key.to_str().unwrap(),
    ];

    // league status: served with the client certificate, refused without it.
    let status = |with_id: bool| {
        command(league_bin())
            .args(["status", "--json", "--coordinator", &url, "--ca", ca])
            .args(if with_id { &id[..] } else { &[][..] })
            .output()
            .unwrap()
    };
    let out = status(true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"workers_alive\""));
    assert!(!status(false).status.success(), "no client certificate");

    // A worker with the flags plays a queued match to its end.
    let files = proto::ClientTls {
        ca: Some(server_ca.clone()),
        cert: Some(client_cert.clone()),
        key: Some(client_key.clone()),
    };
    let channel = proto::endpoint_with_tls(&url, &files)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut c = LeagueServiceClient::new(channel);
    let a = add(&mut c, "planner-a", "main", planner(0.0)).await;
    let b = add(&mut c, "planner-b", "main", planner(0.5)).await;
    let store = storage::Store::open(&db).await.unwrap();
    store
        .insert_match(&queued("m1", &a.player_id, &b.player_id, 5, &arena), 1)
        .await
        .unwrap();
    let log = d.join("worker.log");
    let mut flags = vec!["--ca", ca];
    flags.extend(id);
    let mut worker = Worker::start(&url, "tls-worker", 1, &flags, &log);
    match_when(&c, "m1", "done", MINUTES).await;
    assert!(worker.stop().success());

    // The learner connects, lists the players and finds none of that name; without the
    // client certificate it does not get that far.
    let checkpoint = write(d, "policy.safetensors", "not read this far");
    let learner = |with_id: bool| {
        let out = command(learner_bin())
            .args(["--coordinator", &url, "--ca", ca, "--player", "nobody"])
            .args(["--token", LEARNER, "--checkpoint"])
            .arg(&checkpoint)
            .args(if with_id { &id[..] } else { &[][..] })
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = learner(true);
    assert!(err.contains("the league has no player 'nobody'"), "{err}");
    let err = learner(false);
    // (TLS 1.3 finishes the client's handshake before the server checks its certificate, so
    // the refusal may come with the first call rather than the connection.)
    assert!(
        !err.contains("no player") && (err.contains("connecting to") || err.contains("listing")),
        "{err}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn clients_that_trust_the_leagues_ca_talk_to_it_over_tls_and_others_do_not() {
    let dir = tempfile::tempdir().unwrap();
    // A CA and a server certificate for localhost signed by it.
    let (ca_pem, cert, key) = ca_and_leaf("localhost").unwrap();
    let (cert_pem, key_pem) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
    std::fs::write(&cert_pem, cert).unwrap();
    std::fs::write(&key_pem, key).unwrap();

    let db = dir.path().join("league.sqlite");
    let (w, l, a) = (
        "d4c3b2a1f0e9d8c7b6a5f4e3d2c1b0a9",
        "0a9b8c7d6e5f4a3b2c1d0e9f8a7b6c5d",
        "f1e2d3c4b5a6f7e8d9c0b1a2f3e4d5c6",
    );
    let mut cfg = LeagueConfig::with_tokens(&db, w, l, a);
    cfg.scheduler.enabled = false;
    cfg.tls.cert_pem = cert_pem.clone();
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("tls.cert_pem and tls.key_pem"), "{e}");
    cfg.tls.key_pem = key_pem;
    cfg.validate().unwrap();
    let store = storage::Store::open(&db).await.unwrap();
    let served = InProcess::start(store, cfg, no_arena()).await;
    let port = served.addr.port();

    let url = format!("https://localhost:{port}");
    let trusted = proto::endpoint_with_ca(&url, Some(ca_pem.as_bytes()))
        .unwrap()
        .connect()
        .await
        .unwrap();
    LeagueServiceClient::new(trusted)
        .get_ratings(proto::v1::GetRatingsRequest::default())
        .await
        .unwrap();
    // Without the CA the certificate is not trusted; plaintext gets no gRPC answer.
    let untrusted = proto::endpoint_with_ca(&url, None).unwrap().connect().await;
    assert!(untrusted.is_err(), "a client that does not trust the CA");
    let plain = proto::endpoint_with_ca(&format!("http://localhost:{port}"), None)
        .unwrap()
        .connect()
        .await;
    if let Ok(ch) = plain {
        let e = LeagueServiceClient::new(ch)
            .get_ratings(proto::v1::GetRatingsRequest::default())
            .await;
        assert!(e.is_err(), "plaintext on a TLS port");
    }
    served.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn with_a_client_ca_only_clients_with_its_certificates_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let (server_ca, server_cert, server_key) = ca_and_leaf("localhost").unwrap();
    let (client_ca, client_cert, client_key) = ca_and_leaf("worker-1").unwrap();
    let (_, stranger_cert, stranger_key) = ca_and_leaf("stranger").unwrap();
    let file = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let db = dir.path().join("league.sqlite");
    let mut cfg = LeagueConfig::with_tokens(
        &db,
        "d4c3b2a1f0e9d8c7b6a5f4e3d2c1b0a9",
        "0a9b8c7d6e5f4a3b2c1d0e9f8a7b6c5d",
        "f1e2d3c4b5a6f7e8d9c0b1a2f3e4d5c6",
    );
    cfg.scheduler.enabled = false;
    cfg.tls.client_ca_pem = file("client-ca.pem", &client_ca);
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("client_ca_pem needs"), "{e}");
    cfg.tls.cert_pem = file("cert.pem", &server_cert);
    cfg.tls.key_pem = file("key.pem", &server_key);
    cfg.validate().unwrap();
    let store = storage::Store::open(&db).await.unwrap();
    let served = InProcess::start(store, cfg, no_arena()).await;
    let url = format!("https://localhost:{}", served.addr.port());
    let call = |identity: Option<(String, String)>| {
        let (url, ca) = (url.clone(), server_ca.clone());
        async move {
            let id = identity.map(|(c, k)| tonic::transport::Identity::from_pem(c, k));
            let ch = proto::endpoint_with(&url, Some(ca.as_bytes()), id)
                .unwrap()
                .connect()
                .await
                .map_err(|e| e.to_string())?;
            LeagueServiceClient::new(ch)
                .get_status(proto::v1::GetStatusRequest {})
                .await
                .map(|_| ())
                .map_err(|e| e.to_string())
        }
    };
    call(Some((client_cert.clone(), client_key.clone())))
        .await
        .expect("a client with a certificate of the client CA is served");
    assert!(call(None).await.is_err(), "a client without a certificate");
    assert!(
        call(Some((stranger_cert, stranger_key))).await.is_err(),
        "a client whose certificate another CA signed"
    );
    // The same through the files a worker names (--ca, --client-cert, --client-key).
    let tls = proto::ClientTls {
        ca: Some(file("server-ca.pem", &server_ca)),
        cert: Some(file("client.pem", &client_cert)),
        key: Some(file("client-key.pem", &client_key)),
    };
    let ch = proto::endpoint_with_tls(&url, &tls)
        .unwrap()
        .connect()
        .await
        .unwrap();
    LeagueServiceClient::new(ch)
        .get_status(proto::v1::GetStatusRequest {})
        .await
        .unwrap();
    let half = proto::ClientTls { key: None, ..tls };
    assert!(
        proto::endpoint_with_tls(&url, &half).is_err(),
        "a certificate without its key"
    );
    served.stop().await;
}
