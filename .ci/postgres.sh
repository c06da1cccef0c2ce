# Sourced by .ci/run: a throwaway PostgreSQL server on 127.0.0.1:55432 with a database for the
# shared-study test, from the system's packages; exports CONTOUR_GYM_TEST_POSTGRES and stops the
# server when the run ends.
pg_bin() { ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1; }
if [ -z "$(pg_bin)" ]; then
    as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }
    as_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq postgresql >/dev/null
fi
PG_BIN="$(pg_bin)"
PG_PORT=55432
PG_DATA="$(mktemp -d /tmp/contour-gym-pg.XXXXXX)"
# initdb refuses to run as root: the server runs as the postgres user the package created
if [ "$(id -u)" = 0 ]; then
    chown postgres "$PG_DATA"
    as_pg() { runuser -u postgres -- "$@"; }
else
    as_pg() { "$@"; }
fi
as_pg "$PG_BIN/initdb" -D "$PG_DATA" --auth=trust -U postgres >/dev/null
as_pg "$PG_BIN/pg_ctl" -D "$PG_DATA" -l "$PG_DATA/server.log" -w \
    -o "-p $PG_PORT -k $PG_DATA -c listen_addresses=127.0.0.1" start >/dev/null
trap 'as_pg "$PG_BIN/pg_ctl" -D "$PG_DATA" -m fast stop >/dev/null; rm -rf "$PG_DATA"' EXIT
"$PG_BIN/createdb" -h 127.0.0.1 -p "$PG_PORT" -U postgres contour_gym_test
export CONTOUR_GYM_TEST_POSTGRES="postgresql://postgres@127.0.0.1:$PG_PORT/contour_gym_test"
# in CI the shared-study test must run, not skip
export CONTOUR_GYM_REQUIRE_POSTGRES=1
