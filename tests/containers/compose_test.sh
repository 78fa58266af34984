#!/usr/bin/env bash
# deploy/compose.yaml as a user runs it: podman-compose brings up the coordinator and its three
# worker replicas with the secrets of deploy/make-farm-secrets.sh; a job from the host CLI
# renders the same pixels as a local render; `down` removes it all.
TEST_NAME=compose
source "$(dirname "$0")/lib.sh"

make_secrets
port=$(free_port)
metrics_port=$(free_port)
export TILECAST_SECRETS=$WORK/pki TILECAST_PUBLISH=127.0.0.1:$port
export TILECAST_METRICS_PUBLISH=127.0.0.1:$metrics_port
compose=(podman-compose --project-name "$TEST_ID" -f "$TILECAST_SOURCE_DIR/deploy/compose.yaml")
# podman-compose 1.0.3's `down -v` leaves the project's network and the containers' anonymous
# volumes (the image's VOLUME): those are removed by name after it.
compose_down() {
  local containers volumes
  containers=$(podman ps -aq --filter "label=io.podman.compose.project=$TEST_ID")
  volumes=$(xargs -r podman inspect --format '{{range .Mounts}}{{.Name}} {{end}}' <<<"$containers")
  "${compose[@]}" down -v -t 5
  xargs -r podman rm -f -v <<<"$containers"
  xargs -r podman volume rm -f <<<"$volumes"
  podman network rm -f "${TEST_ID}_default"
}
on_exit compose_down
log "compose up (coordinator on 127.0.0.1:$port)"
# No build: the image is the containers.image fixture's; podman-compose's own chatter to a file.
"${compose[@]}" up -d --no-build >"$WORK/compose.log" 2>&1 || {
  cat "$WORK/compose.log" >&2
  fail "podman-compose up failed"
}
workers_listed() { [[ $(cli "$port" workers | grep -c ' name=') -ge $1 ]]; }
wait_until 60 "three worker replicas attached" workers_listed 3

scene=$TILECAST_SOURCE_DIR/scenes/business_card.json
job_args=(--size 320x240 --tile 16)
cli "$port" submit "$scene" "${job_args[@]}" -o "$WORK/compose.exr" >/dev/null
"$TILECAST_CLI" render "$scene" "${job_args[@]}" -o "$WORK/local.exr" >/dev/null
same_pixels "$WORK/local.exr" "$WORK/compose.exr" ||
  fail "the compose farm's image differs from the local render: $(cat "$WORK/idiff.log")"
log "PASS: compose farm of 3 workers, same pixels as the local render"
