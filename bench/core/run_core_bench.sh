#!/usr/bin/env bash
# Runs the core throughput benchmark side by side with Embree's own viewer (Debian embree-tools)
# on the same models, view and image size, alternating the two programs so that machine noise
# hits both alike, and writes bench/results/core_throughput.md.
#
#   bench/core/run_core_bench.sh [BUILD_DIR] [REPETITIONS]
#
# Models come from ../shared/scenes (Stanford bunny: test data only, never shipped).
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$repo/build}
reps=${2:-5}
bench=$build/bench/core/tilecast_bench_core
out=$repo/bench/results/core_throughput.md
command -v viewer >/dev/null || { echo "viewer not found: TILECAST_WITH_TOOLS=1 bash deploy/install-deps.sh" >&2; exit 1; }
[[ -x $bench ]] || { echo "$bench not built" >&2; exit 1; }
# shellcheck source=bench/core/models.sh
source "$repo/bench/core/models.sh"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

ours() {  # model view threads [flags] -> the summary line's key=value fields
  local model=$1 view=$2 threads=$3
  shift 3
  # shellcheck disable=SC2086
  "$bench" --mesh "$model" $view --width $size --height $size --threads "$threads" \
    --runs $frames --warmup 1 "$@" | awk '/^summary/ {$1 = ""; print}'
}
field() { tr ' ' '\n' | awk -F= -v k="$1" '$1 == k {print $2}'; }
theirs() {  # model view threads shader -> prints "pixels_per_s peak_rss"
  local model=$1 view=$2 threads=$3 shader=$4
  # shellcheck disable=SC2086
  /usr/bin/time -f "maxrss_kb=%M" viewer -i "$model" $view --size $size $size --threads "$threads" \
    --shader "$shader" --benchmark 1 $frames >"$tmp/viewer.txt" 2>&1
  awk '/BENCHMARK_RENDER_MRAYPS_AVG / {m = $2} /maxrss_kb=/ {split($0, kv, "="); r = kv[2] * 1024}
       END {print m, r}' "$tmp/viewer.txt"
}
median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }

rows=()
for model_name in cornell bunny; do
  model=${!model_name}
  view_var=${model_name}_view
  view=${!view_var}
  for threads in 1 2; do
    for f in o_primary o_occ o_shadow o_rss v_eye v_occ v_rss; do : >"$tmp/$f"; done
    for ((r = 0; r < reps; ++r)); do
      # Alternate ours and theirs so that load changes on the machine hit both.
      primary=$(ours "$model" "$view" "$threads")
      echo "$primary" | field median_primary_mrays_per_s >>"$tmp/o_primary"
      echo "$primary" | field peak_rss_bytes >>"$tmp/o_rss"
      read -r m vrss < <(theirs "$model" "$view" "$threads" eyelight)
      echo "$m" >>"$tmp/v_eye"; echo "$vrss" >>"$tmp/v_rss"
      ours "$model" "$view" "$threads" --occlusion | field median_primary_mrays_per_s >>"$tmp/o_occ"
      read -r m _ < <(theirs "$model" "$view" "$threads" occlusion)
      echo "$m" >>"$tmp/v_occ"
      # Shadow rays inside a real render: the extra time a shadow-casting light costs.
      shadow=$(ours "$model" "$view" "$threads" --shadows)
      t0=$(echo "$primary" | field median_seconds); t1=$(echo "$shadow" | field median_seconds)
      n=$(echo "$shadow" | field shadow_rays)
      awk -v n="$n" -v t0="$t0" -v t1="$t1" 'BEGIN {print (t1 > t0) ? n / (t1 - t0) / 1e6 : 0}' >>"$tmp/o_shadow"
    done
    op=$(median <"$tmp/o_primary"); ve=$(median <"$tmp/v_eye")
    oo=$(median <"$tmp/o_occ"); vo=$(median <"$tmp/v_occ"); os=$(median <"$tmp/o_shadow")
    orss=$(median <"$tmp/o_rss"); vrss=$(median <"$tmp/v_rss")
    rows+=("$(awk -v m="$model_name" -v t="$threads" -v op="$op" -v ve="$ve" -v oo="$oo" -v vo="$vo" \
      -v os="$os" -v orss="$orss" -v vrss="$vrss" 'BEGIN {
      printf "| %s | %d | %.2f | %.2f | %.2f | **%.2f** | %.2f | %.2f | **%.2f** | %.2f | %.0f / %.0f |",
        m, t, op, op / t, ve, op / ve, oo, vo, oo / vo, os, orss / 1048576, vrss / 1048576 }')")
  done
done

# Peak memory of rendering the bunny scene end to end with the CLI's embedded default
# (coordinator + worker in one process), against the same binary doing nothing but --help.
cli=$build/client/tilecast
cat >"$tmp/bunny.json" <<JSON
{"camera": {"eye": [-0.017, 0.11, 0.35], "look_at": [-0.017, 0.11, 0.0], "vfov_deg": 37},
 "image": {"width": $size, "height": $size}, "render": {"spp": 1, "max_depth": 0},
 "ambient": 0.2, "materials": {"grey": {"diffuse": 0.8}},
 "lights": [{"type": "directional", "direction": [-1, -1, -1], "intensity": 1}],
 "objects": [{"type": "mesh", "file": "$bunny", "material": "grey"}]}
JSON
rss_kb() { /usr/bin/time -f "%M" "$@" 2>&1 >/dev/null | tail -1; }
render_rss=$(rss_kb "$cli" render "$tmp/bunny.json" -o "$tmp/bunny.exr" --threads 2)
help_rss=$(rss_kb "$cli" --help)

{
  echo "# Core ray throughput vs Embree's viewer"
  echo
  echo "- Date: $(date -u +%Y-%m-%dT%H:%MZ)"
  echo "- Machine: $(lscpu | awk -F: '/Model name/ {gsub(/^ +/, "", $2); print $2}'), $(nproc) cores, load average at start $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "- Command: \`bench/core/run_core_bench.sh $build $reps\`"
  echo "- Image ${size}x${size}, 1 sample per pixel, $frames timed frames per run (1 warm-up), median of $reps alternating runs."
  echo "- Ours: \`tilecast_bench_core\` (RenderFrame, 16x16 tiles, the Whitted ray caster at spp 1, depth 0, no lights:"
  echo "  one closest-hit camera ray per pixel, traced in 8-wide packets, with the hit point rebuilt from the triangle)."
  echo "  *occlusion*: every camera ray as an occlusion query (\`--occlusion\`), what the viewer's occlusion shader does."
  echo "  *shadow in render*: a shadow-casting directional light along (-1,-1,-1) added; shadow rays divided by the extra"
  echo "  time they cost (offset origin + rtcOccluded1 + shading)."
  echo "- Theirs: Embree 3.13.5 \`viewer --benchmark 1 $frames --shader eyelight|occlusion\` from Debian's embree-tools;"
  echo "  its MRAYPS counts pixels (one ray each) per second, as our Mrays/s columns do."
  echo
  echo "| model | threads | ours primary Mrays/s | per thread | viewer eyelight | ratio | ours occlusion Mrays/s | viewer occlusion | ratio | ours shadow rays in render, Mrays/s | peak RSS MiB ours / viewer |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Peak memory (max RSS) of \`tilecast render\` on the bunny scene (69,451 triangles, ${size}x${size}, EXR, 2 threads,"
  echo "embedded coordinator + worker): $((render_rss / 1024)) MiB; the same binary running only \`--help\`: $((help_rss / 1024)) MiB."
  echo "The core benchmark alone (last column above) reports the BVH size on its summary line (bvh_bytes)."
} >"$out"
cat "$out"
