# Shared by the containers tests (ctest label `containers`): podman set up by
# deploy/podman/setup.sh, every container, network and volume a test makes labelled with its own
# id and removed on exit, whatever the outcome, and every wait bounded.
# The including script sets TEST_NAME. CMake passes TILECAST_SOURCE_DIR, TILECAST_CLI and
# TILECAST_IMAGE in the environment.
set -euo pipefail

: "${TILECAST_SOURCE_DIR:?}" "${TILECAST_CLI:?}" "${TILECAST_IMAGE:?}"
export CONTAINERS_CONF=$TILECAST_SOURCE_DIR/deploy/podman/containers.conf
# Short and unique: podman names, the network and the compose project derive from it.
TEST_ID=tc${TEST_NAME:-t}$$
WORK=$(mktemp -d "/tmp/tilecast-$TEST_ID.XXXXXX")
CLEANUPS=()

log() { echo "[$TEST_NAME $(date +%T)] $*"; }
fail() {
  echo "FAIL [$TEST_NAME]: $*" >&2
  exit 1
}

cleanup() {
  local status=$?
  set +e
  if ((status != 0)); then
    # What a reader of a failed run needs: every container's state and last log lines.
    for c in $(podman ps -aq --filter "label=tilecast-test=$TEST_ID"); do
      echo "--- container $(podman inspect --format '{{.Name}} {{.State.Status}} exit={{.State.ExitCode}}' "$c")" >&2
      podman logs --tail 30 "$c" 2>&1 | sed 's/^/    /' >&2
    done
  fi
  for ((i = ${#CLEANUPS[@]} - 1; i >= 0; i--)); do eval "${CLEANUPS[i]}" >/dev/null 2>&1; done
  podman ps -aq --filter "label=tilecast-test=$TEST_ID" | xargs -r podman rm -f -v -t 0 >/dev/null 2>&1
  podman network ls -q --filter "label=tilecast-test=$TEST_ID" | xargs -r podman network rm -f >/dev/null 2>&1
  podman volume ls -q --filter "label=tilecast-test=$TEST_ID" | xargs -r podman volume rm -f >/dev/null 2>&1
  rm -rf "$WORK"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# on_exit CMD: run CMD (a string) at cleanup, before the label sweep, latest first.
on_exit() { CLEANUPS+=("$1"); }

# wait_until SECONDS DESCRIPTION CMD...: polls CMD every 0.5 s; fails the test after SECONDS.
wait_until() {
  local seconds=$1 what=$2
  shift 2
  local deadline=$((SECONDS + seconds))
  until "$@" >/dev/null 2>&1; do
    if ((SECONDS >= deadline)); then fail "timed out after ${seconds}s waiting for: $what"; fi
    sleep 0.5
  done
}

# A free TCP port on 127.0.0.1 (the kernel picks it; podman publishes there right after), never
# one this test already handed out (each call runs in a subshell: the record is a file).
pick_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])' 2>/dev/null ||
    for port in $(shuf -i 20000-60000 -n 50); do
      if ! (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then echo "$port" && return; fi
    done
}
free_port() {
  local port
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    port=$(pick_port)
    if ! grep -qx "$port" "$WORK/ports" 2>/dev/null; then
      echo "$port" >>"$WORK/ports"
      echo "$port"
      return
    fi
  done
  fail "no free port"
}

# podman_quiet ARGS...: `podman ARGS` with its output, less one line: without systemd, podman
# logs an error for every container whose image has a HEALTHCHECK (it cannot add a timer for
# it); the checks still run on demand (`podman healthcheck run`). Keeps podman's exit code.
podman_quiet() {
  local out rc=0
  out=$(podman "$@" 2>&1) || rc=$?
  grep -v "unable to get systemd connection" <<<"$out" || true
  return "$rc"
}
# run_container ARGS...: `podman run -d ARGS`, quiet on success.
run_container() { podman_quiet run -d "$@" >/dev/null; }

# A network of this test's own (aardvark-dns: containers reach each other by name).
make_network() {
  podman network create --label "tilecast-test=$TEST_ID" "$TEST_ID" >/dev/null
  echo "$TEST_ID"
}

# Secrets for a TLS + token farm in $WORK/pki (deploy/make-farm-secrets.sh).
make_secrets() { bash "$TILECAST_SOURCE_DIR/deploy/make-farm-secrets.sh" "$WORK/pki"; }

# The host CLI against a coordinator published on 127.0.0.1:PORT, with the farm's secrets.
cli() {
  local port=$1
  shift
  "$TILECAST_CLI" "$@" --coordinator "127.0.0.1:$port" --tls-ca "$WORK/pki/ca.pem" \
    --token-file "$WORK/pki/admin.token" --retry-timeout 0
}

# http_get PORT PATH: the body of an HTTP/1.0 GET on 127.0.0.1 (bash's /dev/tcp; no curl needed).
http_get() {
  local port=$1 path=$2
  exec 3<>"/dev/tcp/127.0.0.1/$port"
  printf 'GET %s HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n' "$path" >&3
  timeout 10 cat <&3 | tr -d '\r' | sed '1,/^$/d'
  exec 3<&-
}

# same_pixels A B: both images have exactly the same pixels (OpenImageIO's idiff, no tolerance).
same_pixels() { idiff -fail 0 -failpercent 0 -warn 0 "$1" "$2" >"$WORK/idiff.log" 2>&1; }

# A job's state word from `tilecast status` (QUEUED, RUNNING, COMPLETED, ...).
job_state() { cli "$1" status "$2" | awk 'NR == 1 { print $2 }'; }
