#!/usr/bin/env bash
# A farm of containers on a network of the test's own, with TLS and tokens: a coordinator and
# two workers; a job from the host CLI; two more workers started mid-job receive tiles; one
# worker killed with SIGKILL and one stopped with SIGTERM (drain) mid-job; the job still
# completes, with exactly the pixels of a local render; the image's health checks answer; the
# Prometheus metrics of the coordinator and of a worker, scraped before, during and after the
# job, pass `promtool check metrics` and show the tiles, queue and latency series moving.
TEST_NAME=farm
source "$(dirname "$0")/lib.sh"

make_secrets
pki=$WORK/pki
network=$(make_network)
port=$(free_port)
metrics_port=$(free_port)
worker_metrics_port=$(free_port)
secret() { echo "-v $pki/$1:/run/secrets/$1:ro"; }

common=(--label "tilecast-test=$TEST_ID" --network "$network")
log "coordinator on 127.0.0.1:$port"
# shellcheck disable=SC2046
run_container --name "$TEST_ID-coordinator" --network-alias coordinator "${common[@]}" \
  -p "127.0.0.1:$port:7070" -p "127.0.0.1:$metrics_port:9464" \
  $(secret server.pem) $(secret server.key) $(secret users.json) $(secret worker-tokens) \
  $(secret ca.pem) -e TILECAST_HEALTH_TLS_CA=/run/secrets/ca.pem \
  "$TILECAST_IMAGE" tilecast-coordinator --listen 0.0.0.0:7070 \
  --tls-cert /run/secrets/server.pem --tls-key /run/secrets/server.key \
  --users-file /run/secrets/users.json --worker-token-file /run/secrets/worker-tokens \
  --data-dir /var/lib/tilecast/data --metrics-listen 0.0.0.0:9464

start_worker() {  # NAME [PODMAN ARGS...]
  local name=$1
  shift
  # shellcheck disable=SC2046
  run_container --name "$TEST_ID-$name" "${common[@]}" "$@" $(secret ca.pem) $(secret join.token) \
    -e TILECAST_HEALTH_ADDR=127.0.0.1:7072 -e TILECAST_HEALTH_INSECURE_PLAINTEXT=1 \
    "$TILECAST_IMAGE" tilecast-worker --coordinator coordinator:7070 \
    --tls-ca /run/secrets/ca.pem --join-token-file /run/secrets/join.token --threads 1 \
    --name "$name" --health-listen 0.0.0.0:7072 --cache-dir /var/lib/tilecast/cache \
    --drain-timeout 60 --metrics-listen 0.0.0.0:9464
}
workers_listed() { [[ $(cli "$port" workers | grep -c ' name=') -ge $1 ]]; }
# Tiles the coordinator credited to the worker named $1 (`tilecast workers`).
credited() { cli "$port" workers | awk -v n="name=$1" '$0 ~ n" " { for (i = 1; i <= NF; i++) if ($i ~ /^credited=/) { sub("credited=", "", $i); print $i } }'; }
has_tiles() { [[ $(credited "$1") -gt 0 ]]; }

# scrape NAME PORT: /metrics into $WORK/NAME.prom, which promtool must accept.
scrape() {
  http_get "$2" /metrics >"$WORK/$1.prom"
  [[ -s $WORK/$1.prom ]] || fail "empty scrape $1"
  promtool check metrics <"$WORK/$1.prom" >"$WORK/promtool.log" 2>&1 ||
    fail "promtool check metrics rejects scrape $1: $(cat "$WORK/promtool.log")"
}
# metric NAME SERIES: the sum of every sample of SERIES (a name, any labels) in scrape NAME.
metric() {
  awk -v s="$2" '$1 == s || index($1, s "{") == 1 { sum += $2 } END { printf "%d\n", sum }' "$WORK/$1.prom"
}

wait_until 30 "the coordinator serves" cli "$port" jobs
start_worker w1
start_worker w2
wait_until 30 "two workers attached" workers_listed 2

# Health checks as the image runs them (HEALTHCHECK: tilecast health with TILECAST_HEALTH_*).
podman healthcheck run "$TEST_ID-coordinator" || fail "the coordinator's health check failed"
podman healthcheck run "$TEST_ID-w1" || fail "worker w1's health check failed"
scrape before "$metrics_port"

# About 30 s of one core: long enough to scale, kill and drain while it runs.
scene=$TILECAST_SOURCE_DIR/scenes/cornell_box.json
job_args=(--size 640x480 --spp 96 --tile 32)
job=$(cli "$port" submit "$scene" "${job_args[@]}" -o "$WORK/farm.exr" --detach)
log "submitted $job"
tiles_done() { cli "$port" status "$job" | awk 'NR == 1 { split($4, t, "/"); print t[1] }'; }
started() { [[ $(tiles_done) -gt 0 ]]; }
wait_until 60 "the first tile" started
scrape during "$metrics_port"

log "two more workers mid-job"
start_worker w3 -p "127.0.0.1:$worker_metrics_port:9464"
start_worker w4
wait_until 60 "w3 receives tiles" has_tiles w3
wait_until 60 "w4 receives tiles" has_tiles w4
scrape w3_during "$worker_metrics_port"
[[ $(job_state "$port" "$job") == RUNNING ]] || fail "the job ended before the kill and drain"

log "SIGKILL w1, SIGTERM w2"
podman kill -s KILL "$TEST_ID-w1" >/dev/null
podman stop -t 90 "$TEST_ID-w2" >/dev/null # SIGTERM, then waits for the drain to end.
[[ $(podman inspect --format '{{.State.ExitCode}}' "$TEST_ID-w2") == 0 ]] ||
  fail "w2 did not drain cleanly: exit $(podman inspect --format '{{.State.ExitCode}}' "$TEST_ID-w2")"
grep -q "event=drained" <<<"$(podman logs "$TEST_ID-w2" 2>&1)" || fail "w2 logged no drain"
[[ $(job_state "$port" "$job") == RUNNING ]] || fail "the job ended before w1 and w2 left"

finished() { [[ $(job_state "$port" "$job") != RUNNING ]]; }
wait_until 240 "the job ends" finished
state=$(job_state "$port" "$job")
[[ $state == COMPLETED ]] || fail "job ended $state: $(cli "$port" status "$job")"
cli "$port" fetch "$job" -o "$WORK/farm.exr" >/dev/null
scrape after "$metrics_port"
scrape w3_after "$worker_metrics_port"
stats=$(cli "$port" workers)
grep -q "workers_lost=[1-9]" <<<"$stats" || fail "the coordinator did not count w1 lost: $stats"

# 640x480 in 32-pixel tiles: 300 tiles. Completed and the latency histogram count them all.
tiles=300
[[ $(metric before tilecast_tiles_completed_total) == 0 ]] || fail "tiles completed before the job"
during=$(metric during tilecast_tiles_completed_total)
((during > 0 && during < tiles)) || fail "completed tiles mid-job: $during"
[[ $(metric after tilecast_tiles_completed_total) == "$tiles" ]] ||
  fail "completed tiles after the job: $(metric after tilecast_tiles_completed_total), not $tiles"
((tiles <= $(metric after tilecast_tile_latency_seconds_count))) ||
  fail "latency histogram count $(metric after tilecast_tile_latency_seconds_count) < $tiles"
(($(metric during tilecast_queue_tiles) > 0)) || fail "no tiles queued mid-job"
[[ $(metric after tilecast_queue_tiles) == 0 ]] || fail "tiles still queued after the job"
w3_during=$(metric w3_during tilecast_worker_tiles_rendered_total)
w3_after=$(metric w3_after tilecast_worker_tiles_rendered_total)
((w3_after > w3_during)) || fail "w3's rendered tiles did not grow ($w3_during, then $w3_after)"
((w3_during > 0 || $(metric w3_during tilecast_worker_render_threads_busy) > 0)) ||
  fail "w3 shows no work mid-job"

log "local reference render"
"$TILECAST_CLI" render "$scene" "${job_args[@]}" -o "$WORK/local.exr" >/dev/null
same_pixels "$WORK/local.exr" "$WORK/farm.exr" ||
  fail "the farm's image differs from the local render: $(cat "$WORK/idiff.log")"
log "PASS: same pixels as the local render after scale-up, SIGKILL and drain"
