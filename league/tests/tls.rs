//! The coordinator over TLS: a client that trusts the league's CA talks to it, one that does
//! not (or speaks plaintext) is refused; a half-configured TLS section is refused at start.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1::league_service_client::LeagueServiceClient;

#[tokio::test(flavor = "multi_thread")]
async fn clients_that_trust_the_leagues_ca_talk_to_it_over_tls_and_others_do_not() {
    let dir = tempfile::tempdir().unwrap();
    // A CA and a server certificate for localhost signed by it.
    let (ca_pem, cert, key) = ca_and_leaf("localhost");
    let (cert_pem, key_pem) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
    std::fs::write(&cert_pem, cert).unwrap();
    std::fs::write(&key_pem, key).unwrap();

    let db = dir.path().join("league.sqlite");
    let (w, l, a) = (
        "worker-0123456789",
        "learner-0123456789",
        "admin-0123456789",
    );
    let mut cfg = LeagueConfig::with_tokens(&db, w, l, a);
    cfg.scheduler.enabled = false;
    cfg.tls.cert_pem = cert_pem.clone();
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("tls.cert_pem and tls.key_pem"), "{e}");
    cfg.tls.key_pem = key_pem;
    cfg.validate().unwrap();
    let store = storage::Store::open(&db).await.unwrap();
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = rx.await;
    }));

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
    let _ = stop.send(());
    let _ = server.await;
}

/// A CA, and a certificate for `name` signed by it: (CA PEM, certificate PEM, key PEM).
fn ca_and_leaf(name: &str) -> (String, String, String) {
    let ca_key = rcgen::KeyPair::generate().unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    let ca = ca_params.self_signed(&ca_key).unwrap();
    let issuer = rcgen::Issuer::new(ca_params, ca_key);
    let key = rcgen::KeyPair::generate().unwrap();
    let cert = rcgen::CertificateParams::new(vec![name.to_string()])
        .unwrap()
        .signed_by(&key, &issuer)
        .unwrap();
    (ca.pem(), cert.pem(), key.serialize_pem())
}

#[tokio::test(flavor = "multi_thread")]
async fn with_a_client_ca_only_clients_with_its_certificates_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let (server_ca, server_cert, server_key) = ca_and_leaf("localhost");
    let (client_ca, client_cert, client_key) = ca_and_leaf("worker-1");
    let (_, stranger_cert, stranger_key) = ca_and_leaf("stranger");
    let file = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let db = dir.path().join("league.sqlite");
    let mut cfg = LeagueConfig::with_tokens(
        &db,
        "worker-0123456789",
        "learner-0123456789",
        "admin-0123456789",
    );
    cfg.scheduler.enabled = false;
    cfg.tls.client_ca_pem = file("client-ca.pem", &client_ca);
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("client_ca_pem needs"), "{e}");
    cfg.tls.cert_pem = file("cert.pem", &server_cert);
    cfg.tls.key_pem = file("key.pem", &server_key);
    cfg.validate().unwrap();
    let store = storage::Store::open(&db).await.unwrap();
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!(
        "https://localhost:{}",
        listener.local_addr().unwrap().port()
    );
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = rx.await;
    }));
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
    let _ = stop.send(());
    let _ = server.await;
}
