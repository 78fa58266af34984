#!/usr/bin/env bash
# The large-mesh row of issue 8, side by side: `tilecast render` of a 5.2 M-triangle binary PLY
# (a displaced icosphere written by tilecast_bench_mesh_import) at 512x512, primary rays only,
# against Embree's own `viewer` (Debian embree-tools) loading the same file, building its BVH
# and rendering one frame of the same view. Wall time and peak RSS of each whole process,
# alternating, REPS times; prints the runs and a Markdown table of medians.
# Usage: bench/core/run_large_mesh_bench.sh [BUILD_DIR] [REPS] [THREADS]
set -euo pipefail
build=${1:-build}
reps=${2:-3}
threads=${3:-2}
command -v viewer >/dev/null || { echo "viewer not found: TILECAST_WITH_TOOLS=1 bash deploy/install-deps.sh" >&2; exit 1; }
tmp=$(mktemp -d /tmp/tilecast-large-mesh-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
"$build/bench/core/tilecast_bench_mesh_import" --levels 9 --write "$tmp/icosphere.ply"
cat >"$tmp/scene.json" <<'JSON'
{"camera": {"eye": [0, 0, 2.6], "look_at": [0, 0, 0], "vfov_deg": 45},
 "image": {"width": 512, "height": 512}, "render": {"spp": 1, "max_depth": 0},
 "materials": {"grey": {"diffuse": 0.7}},
 "objects": [{"type": "mesh", "file": "icosphere.ply", "material": "grey", "normals": "flat"}]}
JSON
median() { sort -n | awk '{v[NR]=$1} END {print (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
: >"$tmp/ours.txt"; : >"$tmp/theirs.txt"
echo "run,program,wall_s,maxrss_kb,job_s,worker_scene_build_s"
for ((r = 0; r < reps; r++)); do
  /usr/bin/time -f "%e %M" -o "$tmp/t" "$build/client/tilecast" render "$tmp/scene.json" \
    -o "$tmp/out.exr" --threads "$threads" -v >"$tmp/log" 2>&1
  read -r wall rss <"$tmp/t"
  render=$(sed -n 's/.*(render \([0-9.]*\) s).*/\1/p' "$tmp/log")
  built=$(sed -n 's/.*event=scene_built .*seconds=\([0-9.]*\).*/\1/p' "$tmp/log" | head -1)
  echo "$r,tilecast,$wall,$rss,$render,$built" | tee -a "$tmp/ours.txt"
  /usr/bin/time -f "%e %M" -o "$tmp/t" viewer -i "$tmp/icosphere.ply" -vp 0 0 2.6 -vi 0 0 0 \
    -vu 0 1 0 -fov 45 --size 512 512 --threads "$threads" --shader eyelight --benchmark 0 1 \
    >"$tmp/vlog" 2>&1
  read -r wall rss <"$tmp/t"
  echo "$r,viewer,$wall,$rss," | tee -a "$tmp/theirs.txt"
done
ours_wall=$(cut -d, -f3 "$tmp/ours.txt" | median)
ours_rss=$(cut -d, -f4 "$tmp/ours.txt" | median)
ours_render=$(cut -d, -f5 "$tmp/ours.txt" | median)
ours_built=$(cut -d, -f6 "$tmp/ours.txt" | median)
their_wall=$(cut -d, -f3 "$tmp/theirs.txt" | median)
their_rss=$(cut -d, -f4 "$tmp/theirs.txt" | median)
echo
echo "| program | wall s | job s (submit to image) | worker's import + BVH build s | peak RSS MiB | B per triangle |"
echo "|---|---|---|---|---|---|"
awk -v w="$ours_wall" -v j="$ours_render" -v b="$ours_built" -v m="$ours_rss" \
  'BEGIN {printf "| tilecast render | %.2f | %.2f | %.2f | %.0f | %.0f |\n", w, j, b, m / 1024, m * 1024 / 5242880}'
awk -v w="$their_wall" -v m="$their_rss" \
  'BEGIN {printf "| Embree viewer | %.2f | | | %.0f | %.0f |\n", w, m / 1024, m * 1024 / 5242880}'
awk -v a="$ours_wall" -v b="$their_wall" -v c="$ours_rss" -v d="$their_rss" \
  'BEGIN {printf "\nratios tilecast / viewer: wall %.2fx, peak memory %.2fx\n", a / b, c / d}'
awk -v j="$ours_render" -v b="$ours_built" \
  'BEGIN {printf "submit to image / the worker'"'"'s import + build: %.2fx\n", j / b}'
