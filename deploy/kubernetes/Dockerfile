# syntax=docker/dockerfile:1
# The image every pod of the cluster runs: Ray (the rayproject image), the three binaries and
# the soccer-cluster package, with the repository's configs and scripts at /opt/soccer.
# Build from the repository's root (BuildKit; docs/cluster.md, "The image"):
#   docker build -f deploy/kubernetes/Dockerfile -t soccer-rl:0.1.0 .
# Pin the bases by digest for a build that can be repeated (no registry is reachable from the
# project's machines, so the repository names no digest it has not seen):
#   docker build --build-arg RAY_IMAGE=rayproject/ray:2.61.0-py311@sha256:<digest> \
#                --build-arg RUST_IMAGE=rust:1.95-bookworm@sha256:<digest> ...
# The CUDA variant (UNTESTED: no GPU here): --build-arg CARGO_FEATURES=cuda
#   --build-arg RUST_IMAGE=<a CUDA devel image with Rust> --build-arg RAY_IMAGE=rayproject/ray:2.61.0-py311-cu121
#   -t soccer-rl:0.1.0-cuda
ARG RUST_IMAGE=rust:1.95-bookworm
ARG RAY_IMAGE=rayproject/ray:2.61.0-py311

FROM ${RUST_IMAGE} AS build
ARG CARGO_FEATURES=
WORKDIR /src
COPY . .
# protox generates the protocol code: no system protoc. The registry and the target folder are
# BuildKit caches, so a change of one crate rebuilds that crate alone; release binaries without
# debug info (profile.release keeps line tables for the project's own profiling: ~130 MB each)
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/usr/local/cargo/git \
    --mount=type=cache,target=/src/target \
    CARGO_PROFILE_RELEASE_DEBUG=0 CARGO_PROFILE_RELEASE_STRIP=symbols \
    cargo build --release --locked -p trainer -p env_server -p eval \
        --bin trainer --bin env_server --bin eval ${CARGO_FEATURES:+--features trainer/$CARGO_FEATURES} \
 && mkdir -p /out && cp target/release/trainer target/release/env_server target/release/eval /out/

FROM ${RAY_IMAGE}
# the package first and its dependencies held to what the image's Ray was built with (the
# image's own pip freeze is Ray's lock: pip must not replace its protobuf or grpcio); a change
# of configs or scripts then rebuilds no layer below them
COPY cluster /opt/soccer/cluster
RUN pip list --format=freeze > /tmp/ray-constraints.txt \
 && pip install --no-cache-dir -c /tmp/ray-constraints.txt /opt/soccer/cluster \
 && rm /tmp/ray-constraints.txt
COPY --from=build /out/trainer /out/env_server /out/eval /opt/soccer/bin/
COPY configs /opt/soccer/configs
COPY scripts /opt/soccer/scripts
ENV SOCCER_BIN_DIR=/opt/soccer/bin \
    SOCCER_REPO=/opt/soccer \
    RAY_USAGE_STATS_ENABLED=0
EXPOSE 50051 50052 50053 50054
