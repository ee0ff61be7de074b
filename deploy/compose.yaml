# A league on one host: the coordinator with its database on a volume, two workers, and an
# optional learner (`docker compose --profile learn up`), and optional Prometheus and Grafana
# (`--profile observe`: Grafana on :3000, import deploy/grafana-league.json). The dashboard is
# on http://localhost:8080/. Tokens come from secret files:
#   mkdir -p secrets && for r in worker learner admin; do openssl rand -hex 16 > secrets/$r; done
#   docker compose -f deploy/compose.yaml up --build
# Every command line below is checked against the binaries' argument parsers by
# `cargo test --release -p integration-tests --test deploy`.

services:
  coordinator:
    build: { context: .., dockerfile: deploy/Dockerfile }
    image: tt-league
    command: ["league", "serve", "--config", "/etc/tt-league/league.toml", "--listen", "0.0.0.0:50051", "--db", "/var/lib/tt-league/league.sqlite", "--http", "0.0.0.0:8080"]
    ports: ["50051:50051", "8080:8080"]
    volumes: ["league-data:/var/lib/tt-league"]
    secrets: [league_worker_token, league_learner_token, league_admin_token]
    # SIGTERM closes the streams and lets the current batch commit.
    stop_grace_period: 30s
    restart: unless-stopped

  worker:
    image: tt-league
    command: ["worker", "--coordinator", "http://coordinator:50051", "--slots", "0", "--metrics", "0.0.0.0:9101"]
    secrets: [league_worker_token]
    depends_on: [coordinator]
    deploy: { replicas: 2 }
    # SIGTERM: stop leasing, report the matches in hand, exit.
    stop_grace_period: 120s
    restart: unless-stopped

  learner:
    image: tt-league
    profiles: [learn]
    command: ["learner", "--coordinator", "http://coordinator:50051", "--player", "student", "--checkpoint", "/var/lib/tt-league/models/student.safetensors", "--out", "/var/lib/tt-league/learner"]
    volumes: ["league-data:/var/lib/tt-league"]
    secrets: [league_learner_token]
    depends_on: [coordinator]
    restart: unless-stopped

  prometheus:
    image: prom/prometheus:v3.1.0
    profiles: [observe]
    volumes: ["./prometheus.yml:/etc/prometheus/prometheus.yml:ro"]
    ports: ["9090:9090"]
    depends_on: [coordinator]

  grafana:
    image: grafana/grafana:11.4.0
    profiles: [observe]
    ports: ["3000:3000"]
    depends_on: [prometheus]

volumes:
  league-data: {}

secrets:
  league_worker_token: { file: ./secrets/worker }
  league_learner_token: { file: ./secrets/learner }
  league_admin_token: { file: ./secrets/admin }
