#!/usr/bin/env bash
# Loads the coordinator's submit and status APIs with ghz (https://ghz.sh), against a coordinator
# on 127.0.0.1 started here (no workers: the submitted jobs queue, which is what SubmitJob costs
# without rendering). Results go to stdout as ghz's summaries; bench/results/ghz.md records one.
#
#   bash bench/loadtest/ghz.sh [BUILD_DIR] [REQUESTS] [CONCURRENCY]
#
# ghz is not a Debian package: `go install github.com/bojand/ghz/cmd/ghz@v0.120.0` puts it in
# $(go env GOPATH)/bin (the load test and the test suite do not need it). GHZ overrides the path.
set -euo pipefail

build=${1:-build}
requests=${2:-5000}
concurrency=${3:-16}
source_dir=$(cd "$(dirname "$0")/../.." && pwd)
ghz=${GHZ:-$(command -v ghz || echo "$(go env GOPATH 2>/dev/null)/bin/ghz")}
if [[ ! -x $ghz ]]; then
  echo "ghz.sh: no ghz at '$ghz'; install it with: go install github.com/bojand/ghz/cmd/ghz@v0.120.0" >&2
  exit 2
fi

work=$(mktemp -d /tmp/tilecast-ghz-XXXXXX)
coordinator_pid=
cleanup() {
  [[ -n $coordinator_pid ]] && kill -9 "$coordinator_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

"$build/server/tilecast-coordinator" --listen 127.0.0.1:0 --port-file "$work/port" \
  --insecure-plaintext --no-auth --data-dir "$work/data" --max-queued-jobs 1000000 \
  --memory-budget-mb 65536 --log-level warn >"$work/coordinator.log" 2>&1 &
coordinator_pid=$!
for _ in $(seq 100); do [[ -s $work/port ]] && break; sleep 0.1; done
[[ -s $work/port ]] || { echo "ghz.sh: the coordinator did not start" >&2; exit 1; }
address=127.0.0.1:$(cat "$work/port")

# One submit through the CLI uploads the scene's files; ghz then submits the same bundle.
scene=$source_dir/scenes/business_card.json
job=$("$build/client/tilecast" submit "$scene" --coordinator "$address" --insecure-plaintext \
  --size 64x48 --detach 2>/dev/null | grep -o 'job-[0-9a-f]*' | head -1)
digest=$(sha256sum "$scene" | cut -d' ' -f1)
size=$(stat -c %s "$scene")
submit_request=$(printf '{"bundle":{"scene_path":"business_card.json","files":[{"path":"business_card.json","digest":"%s","size_bytes":%s}]},"settings":{"width":64,"height":48,"spp":1,"max_depth":4,"light_samples":1},"format":"IMAGE_FORMAT_PNG"}' "$digest" "$size")

proto=(--import-paths "$source_dir/proto" --proto tilecast/v1/render_service.proto)
echo "## SubmitJob: $requests requests, $concurrency concurrent, 64x48 business_card (jobs queue)"
"$ghz" --insecure "${proto[@]}" --call tilecast.v1.RenderService/SubmitJob -n "$requests" \
  -c "$concurrency" -d "$submit_request" "$address"
echo
echo "## GetJob: $requests requests, $concurrency concurrent"
"$ghz" --insecure "${proto[@]}" --call tilecast.v1.RenderService/GetJob -n "$requests" \
  -c "$concurrency" -d "{\"job_id\":\"$job\"}" "$address"
