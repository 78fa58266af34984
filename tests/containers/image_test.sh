#!/usr/bin/env bash
# Builds deploy/Dockerfile from the source tree as TILECAST_IMAGE (the fixture the other
# containers tests run), then checks what a user of the image relies on: the three programs run
# with every library they load, as the non-root tilecast user, the HEALTHCHECK is there, and the
# image stays small (bench/results/container_image.md has the measured size).
TEST_NAME=image
source "$(dirname "$0")/lib.sh"

bash "$TILECAST_SOURCE_DIR/deploy/podman/setup.sh"
build_args=(--format docker --network host -t "$TILECAST_IMAGE" -f deploy/Dockerfile)
# The suite's own build filled the host's ccache from the same sources: lend it to the build
# stage (deploy/Dockerfile, /ccache), so the image does not compile everything a second time.
if command -v ccache >/dev/null && [[ -d $(ccache -k cache_dir) ]]; then
  build_args+=(-v "$(ccache -k cache_dir):/ccache")
fi
log "podman build ${build_args[*]}"
start=$SECONDS
(cd "$TILECAST_SOURCE_DIR" && podman build "${build_args[@]}" .) >"$WORK/build.log" 2>&1 || {
  tail -40 "$WORK/build.log" >&2
  fail "podman build failed"
}
log "built in $((SECONDS - start)) s; $(grep 'runtime-libraries:' "$WORK/build.log" | tail -1)"

size=$(podman image inspect --format '{{.Size}}' "$TILECAST_IMAGE")
log "image size $((size / 1000000)) MB"
# 550 MB measured (most of it OpenImageIO's dependencies); the bound catches a regression such
# as -dev packages or the build tree leaking into the run stage.
((size < 700000000)) || fail "image is $((size / 1000000)) MB, over the 700 MB bound"
[[ $(podman image inspect --format '{{.Config.User}}' "$TILECAST_IMAGE") == tilecast ]] ||
  fail "the image does not run as the tilecast user"
podman image inspect --format '{{.Config.Healthcheck.Test}}' "$TILECAST_IMAGE" | grep -q "tilecast health" ||
  fail "no HEALTHCHECK running tilecast health"

in_image() { podman_quiet run --rm --label "tilecast-test=$TEST_ID" "$TILECAST_IMAGE" "$@"; }
[[ $(in_image id -u) == 10001 ]] || fail "the container's user is not uid 10001"
for program in tilecast tilecast-coordinator tilecast-worker; do
  in_image "$program" --help | grep -q "Usage" || fail "$program does not start in the image: $(in_image "$program" --help)"
done
# No compiler and no headers: the run stage has the libraries only.
in_image sh -c 'command -v c++ || ls /usr/include/OpenImageIO' >/dev/null && fail "build tools in the run image"
# The embedded default renders inside the image too (OpenImageIO writes the PNG).
scene='{"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]}}'
in_image sh -c "echo '$scene' >/tmp/s.json && tilecast render /tmp/s.json -o /tmp/x.png --size 64x48 && test -s /tmp/x.png" >/dev/null ||
  fail "tilecast render does not work in the image"
log "PASS: image $TILECAST_IMAGE, $((size / 1000000)) MB"
