#!/usr/bin/env bash
# Issue 8's 2-thread scaling row for whole jobs: `tilecast render` (embedded coordinator and
# worker, in-process channels) of each sample scene and of the Whitted scene at 1 and 2 render
# threads, beside the renderer core alone on the same scene, settings and tiles
# (tilecast_bench_core --scene: no service, one frame), all four alternating REPS times (the
# thread counts' order swapped every other repetition, so that this VM's drift hits both alike).
# For each scene: the medians of the core's frame time, of the job's render time (submit to
# image file written), of its tile phase (the render less the coordinator's image write, logged
# as image_written) and of its tiles (the tile phase less the worker's scene preparation), their
# 1-thread / 2-thread ratios, and the median of each repetition's paired ratio (a pair mostly
# shares the VM's speed of the moment). Each run's figures go to stderr as CSV.
#   bench/service/run_scaling_bench.sh [BUILD_DIR] [REPS]
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$repo/build}
reps=${2:-5}
tilecast=$build/client/tilecast
core=$build/bench/core/tilecast_bench_core
for program in "$tilecast" "$core"; do
  [[ -x $program ]] || { echo "$program not built" >&2; exit 1; }
done
tmp=$(mktemp -d /tmp/tilecast-scaling-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }

# name|scene|extra render arguments. The Whitted scene as its POV-Ray comparison renders it
# (1 ray per pixel, adaptive depth at POV-Ray's 1/255) and with 4 rays per pixel.
cases=(
  "business_card|scenes/business_card.json|"
  "cornell_box|scenes/cornell_box.json|"
  "lights_demo|scenes/lights_demo.json|"
  "mesh_scene|scenes/mesh_scene.json|"
  "textured_crate|scenes/textured_crate.json|"
  "whitted_spp1|bench/whitted/whitted_spheres.json|--min-ray-weight 0.00392156863"
  "whitted_spp4|bench/whitted/whitted_spheres.json|--min-ray-weight 0.00392156863 --spp 4"
)

# Appends "job tile_phase tiles core" seconds of one render and one core frame to
# $tmp/NAME.THREADS.
render() {
  local name=$1 scene=$2 extra=$3 threads=$4
  # shellcheck disable=SC2086
  "$tilecast" render "$repo/$scene" -o "$tmp/out.png" --threads "$threads" $extra -v \
    >"$tmp/log" 2>&1 || { cat "$tmp/log" >&2; exit 1; }
  local job write
  job=$(sed -n 's/.* in [0-9.]* s (render \([0-9.]*\) s).*/\1/p' "$tmp/log")
  write=$(sed -n 's/.*event=image_written .* seconds=\([0-9.]*\).*/\1/p' "$tmp/log")
  # The worker's scene preparation (fetching the scene's files, importing meshes, converting
  # textures, building the BVH: serial work that the core bench does before its clock starts),
  # from the job's start to the worker's scene_built event, to the millisecond of the log (a job
  # that starts before midnight and builds its scene after it is a day's seconds apart).
  local prep tile frame
  prep=$(awk '/event=job_started / || /event=scene_built / {
      split(substr($1, index($1, "T") + 1), t, ":"); s[n++] = t[1] * 3600 + t[2] * 60 + t[3]
    } END {if (n == 2) printf "%.3f", s[1] - s[0] + (s[1] < s[0] ? 86400 : 0)}' "$tmp/log")
  # The core renders the job's tiles: the coordinator's tile size for this image.
  tile=$(sed -n 's/.*event=job_submitted .* tile=\([0-9]*\) .*/\1/p' "$tmp/log")
  [[ -n $job && -n $write && -n $prep && -n $tile ]] ||
    { echo "no timing in the log of $name" >&2; cat "$tmp/log" >&2; exit 1; }
  # shellcheck disable=SC2086
  frame=$("$core" --scene "$repo/$scene" --threads "$threads" --tile "$tile" --runs 1 --warmup 0 \
    $extra | sed -n 's/.* median_seconds=\([0-9.]*\) .*/\1/p')
  [[ -n $frame ]] || { echo "no timing from the core bench on $name" >&2; exit 1; }
  awk -v j="$job" -v w="$write" -v p="$prep" -v f="$frame" \
    'BEGIN {printf "%.4f %.4f %.4f %.4f\n", j, j - w, j - w - p, f}' >>"$tmp/$name.$threads"
  echo "$name,$threads,$job,$write,$prep,$frame,$tile" >&2
}

echo "scene,threads,job_seconds,image_write_seconds,scene_prep_seconds,core_frame_seconds,tile" >&2
for ((r = 0; r < reps; ++r)); do
  for c in "${cases[@]}"; do
    IFS='|' read -r name scene extra <<<"$c"
    if ((r % 2 == 0)); then order=(1 2); else order=(2 1); fi
    for threads in "${order[@]}"; do render "$name" "$scene" "$extra" "$threads"; done
  done
done

# Columns of $tmp/NAME.THREADS: 1 job, 2 tile phase, 3 tiles (the tile phase less the scene's
# preparation), 4 core frame.
column() { cut -d' ' -f"$2" "$1" | median; }
paired() { paste -d' ' "$1" "$2" | awk -v f="$3" '{printf "%.4f\n", $f / $(f + 4)}' | median; }
echo "| scene | 1 thread: core / tiles / tile phase / job s | 2 threads: core / tiles / tile phase / job s | scaling: core / tiles / tile phase / job | median of paired ratios: core / tiles / tile phase / job |"
echo "|---|---|---|---|---|"
for c in "${cases[@]}"; do
  IFS='|' read -r name _ <<<"$c"
  one=$tmp/$name.1 two=$tmp/$name.2
  medians=()
  for file in "$one" "$two"; do
    for field in 4 3 2 1; do medians+=("$(column "$file" "$field")"); done
  done
  pairs=()
  for field in 4 3 2 1; do pairs+=("$(paired "$one" "$two" "$field")"); done
  awk -v n="$name" -v m="${medians[*]}" -v p="${pairs[*]}" 'BEGIN {
    split(m, a, " "); split(p, b, " ")
    printf "| %s | %.3f / %.3f / %.3f / %.3f | %.3f / %.3f / %.3f / %.3f |", n, a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]
    printf " %.2fx / %.2fx / %.2fx / %.2fx |", a[1] / a[5], a[2] / a[6], a[3] / a[7], a[4] / a[8]
    printf " %.2fx / %.2fx / %.2fx / %.2fx |\n", b[1], b[2], b[3], b[4]
  }'
done
