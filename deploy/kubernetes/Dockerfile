# The image every pod of the cluster runs: Ray (the rayproject image), the three binaries and
# the soccer-cluster package, with the repository's configs and scripts at /opt/soccer.
# Build from the repository's root:
#   docker build -f deploy/kubernetes/Dockerfile -t soccer-rl:0.1.0 .
# (No registry or cluster is reachable from the project's machines; docs/cluster.md.)
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
# protox generates the protocol code: no system protoc
RUN cargo build --release --locked -p trainer -p env_server -p eval \
        --bin trainer --bin env_server --bin eval

FROM rayproject/ray:2.61.0-py311
COPY --from=build /src/target/release/trainer /src/target/release/env_server /src/target/release/eval /opt/soccer/bin/
COPY configs /opt/soccer/configs
COPY scripts /opt/soccer/scripts
COPY cluster /opt/soccer/cluster
RUN pip install --no-cache-dir /opt/soccer/cluster
ENV SOCCER_BIN_DIR=/opt/soccer/bin \
    SOCCER_REPO=/opt/soccer \
    RAY_USAGE_STATS_ENABLED=0
EXPOSE 50051
