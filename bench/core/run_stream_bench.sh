#!/usr/bin/env bash
# Issue 8's first rows, side by side: primary-ray throughput of the core benchmark against
# Embree's `viewer_stream` tutorial (Debian embree-tools) on the Cornell box and the Stanford
# bunny, 1024x1024, 1 and 2 threads, the programs alternating REPS times. Prints the runs and a
# Markdown table of medians (recorded in bench/results/speed.md). The core benchmark's scene is
# lit by ambient light only, so its hits need no normal; "lit" adds a directional light without
# shadows, which makes every hit rebuild its normal and shade with it, about the per-hit work of
# viewer_stream's eyelight shading.
#   bench/core/run_stream_bench.sh [BUILD_DIR] [REPS]
# Models come from ../shared/scenes (Stanford bunny: test data only, never shipped).
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$repo/build}
reps=${2:-5}
bench=$build/bench/core/tilecast_bench_core
command -v viewer_stream >/dev/null || { echo "viewer_stream not found: TILECAST_WITH_TOOLS=1 bash deploy/install-deps.sh" >&2; exit 1; }
# shellcheck source=bench/core/models.sh
source "$repo/bench/core/models.sh"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
echo "model,threads,run,program,mrays_per_s"
rows=()
for model_name in cornell bunny; do
  model=${!model_name}
  view_var=${model_name}_view
  view=${!view_var}
  for threads in 1 2; do
    : >"$tmp/ours"; : >"$tmp/lit"; : >"$tmp/theirs"
    for ((r = 0; r < reps; ++r)); do
      for variant in ours lit; do
        flag=""
        [ "$variant" = lit ] && flag="--lit"
        # shellcheck disable=SC2086
        o=$("$bench" --mesh "$model" $view --width $size --height $size --threads "$threads" \
          --runs $frames --warmup 1 $flag | awk '/^summary/' | tr ' ' '\n' |
          awk -F= '$1 == "median_primary_mrays_per_s" {print $2}')
        echo "$o" >>"$tmp/$variant"; echo "$model_name,$threads,$r,tilecast_$variant,$o"
      done
      # shellcheck disable=SC2086
      t=$(viewer_stream -i "$model" $view --size $size $size --threads "$threads" \
        --benchmark 1 $frames 2>&1 | awk '/BENCHMARK_RENDER_MRAYPS_AVG / {print $2}')
      echo "$t" >>"$tmp/theirs"; echo "$model_name,$threads,$r,viewer_stream,$t"
    done
    o=$(median <"$tmp/ours"); l=$(median <"$tmp/lit"); t=$(median <"$tmp/theirs")
    rows+=("$(awk -v m="$model_name" -v n="$threads" -v o="$o" -v l="$l" -v t="$t" \
      'BEGIN {printf "| %s | %d | %.2f | %.2f | %.2f | %.2f | **%.2f** | %.2f |", m, n, o, o / n, l, t, o / t, l / t}')")
  done
done
echo
echo "| model | threads | tilecast primary Mrays/s | per thread | tilecast lit | viewer_stream Mrays/s | ratio | ratio, lit |"
echo "|---|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
