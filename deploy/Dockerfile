# The league's three binaries in one image: `league` (coordinator and client commands), `worker`
# and `learner`. Build from the repository root:
#   docker build -f deploy/Dockerfile -t tt-league .
# Multi-stage: the Rust toolchain stays in the build stage; the runtime image holds the binaries,
# the CA roots and a non-root user.

FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p league-cli -p worker -p learner \
    && install -D -m 0755 target/release/league target/release/worker target/release/learner /out/

FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /var/lib/tt-league --create-home league
COPY --from=build /out/ /usr/local/bin/
COPY deploy/league.toml /etc/tt-league/league.toml
COPY deploy/with-secrets.sh /usr/local/bin/with-secrets
USER league
WORKDIR /var/lib/tt-league
EXPOSE 50051
# The coordinator by default; workers and learners name their own command.
ENTRYPOINT ["/usr/local/bin/with-secrets"]
CMD ["league", "serve", "--config", "/etc/tt-league/league.toml", "--listen", "0.0.0.0:50051", "--db", "/var/lib/tt-league/league.sqlite"]
