//! The coordinator over TLS: a client that trusts the league's CA talks to it, one that does
//! not (or speaks plaintext) is refused; a half-configured TLS section is refused at start.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1::league_service_client::LeagueServiceClient;

#[tokio::test(flavor = "multi_thread")]
async fn clients_that_trust_the_leagues_ca_talk_to_it_over_tls_and_others_do_not() {
    let dir = tempfile::tempdir().unwrap();
    // A CA and a server certificate for localhost signed by it.
    let ca_key = rcgen::KeyPair::generate().unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    let ca = ca_params.self_signed(&ca_key).unwrap();
    let issuer = rcgen::Issuer::new(ca_params, ca_key);
    let key = rcgen::KeyPair::generate().unwrap();
    let cert = rcgen::CertificateParams::new(vec!["localhost".to_string()])
        .unwrap()
        .signed_by(&key, &issuer)
        .unwrap();
    let (cert_pem, key_pem) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
    std::fs::write(&cert_pem, cert.pem()).unwrap();
    std::fs::write(&key_pem, key.serialize_pem()).unwrap();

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
    let ca_pem = ca.pem();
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
