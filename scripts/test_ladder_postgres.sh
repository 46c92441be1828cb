#!/usr/bin/env bash
# The ladder's tests on a real PostgreSQL server (docs/ladder.md): installs Debian's postgresql
# when missing, starts a server of its own (a fresh cluster in a temporary folder, on a loopback
# port, trust auth), runs every test of the ladder crate against it (LADDER_TEST_POSTGRES: the
# storage tests run on SQLite and on PostgreSQL, the binary's tests on PostgreSQL alone), then
# stops and removes the server. Outside `.ci/run`: it installs a database server.
#   bash scripts/test_ladder_postgres.sh [nextest filter...]
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
    echo "installing Debian's postgresql"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq postgresql >/dev/null
fi
BIN="$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)"
PORT="${LADDER_PG_PORT:-55432}"
DIR="$(mktemp -d /tmp/ladder-pg.XXXXXX)"
# the server must not run as root: Debian's package made the postgres user
as_pg() {
    if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}
[ "$(id -u)" = 0 ] && chown postgres "$DIR"
stop() {
    as_pg "$BIN/pg_ctl" -D "$DIR/data" -m fast stop >/dev/null 2>&1 || true
    rm -rf "$DIR"
}
trap stop EXIT
as_pg "$BIN/initdb" -D "$DIR/data" -A trust -U ladder >/dev/null
as_pg "$BIN/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w \
    -o "-c listen_addresses=127.0.0.1 -p $PORT -k $DIR" start >/dev/null
"$BIN/createdb" -h 127.0.0.1 -p "$PORT" -U ladder ladder
"$BIN/psql" -h 127.0.0.1 -p "$PORT" -U ladder -d ladder -tAc "SELECT version()"
export LADDER_TEST_POSTGRES="postgres://ladder@127.0.0.1:$PORT/ladder"
# one database: the tests run one at a time, each on an emptied schema
cargo nextest run -p ladder --test-threads 1 "$@"
echo "the ladder's tests passed on PostgreSQL ($LADDER_TEST_POSTGRES)"
