#!/usr/bin/env bash
# Issue 8's Whitted rows, side by side: `tilecast render` of whitted_spheres.json (5 spheres with a
# mirror and a glass one, a floor, 2 point lights, depth 8, 1024x1024, 1 ray per pixel) against
# POV-Ray 3.7 (Debian's `povray`) tracing whitted_spheres.pov, the same scene in its conventions,
# with anti-aliasing off (-A) and hard shadows, at 1 and 2 threads, alternating REPS times.
# Compares tilecast's job render time, with and without the coordinator's writing of the image
# file (logged as image_written), with POV-Ray's "Trace Time", which counts neither its parsing,
# its process start nor its file output, and writes both images side by side to OUT_PNG when given. Both stop a ray
# whose weight in its pixel is below 1/255: POV-Ray's default adc_bailout, tilecast's
# --min-ray-weight (MIN_RAY_WEIGHT=0 traces every ray to the depth limit).
#   bench/whitted/run_whitted_bench.sh [BUILD_DIR] [REPS] [OUT_PNG]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../../build}
reps=${2:-3}
picture=${3:-}
min_ray_weight=${MIN_RAY_WEIGHT:-0.00392156863}
command -v povray >/dev/null || { echo "povray not found: TILECAST_WITH_TOOLS=1 bash deploy/install-deps.sh" >&2; exit 1; }
tmp=$(mktemp -d /tmp/tilecast-whitted-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
echo "threads,run,program,seconds,rays,tilecast_seconds_without_image_write"
rows=()
for threads in 1 2; do
  : >"$tmp/ours"; : >"$tmp/ours_trace"; : >"$tmp/theirs"; : >"$tmp/paired"
  for ((r = 0; r < reps; ++r)); do
    "$build/client/tilecast" render "$here/whitted_spheres.json" -o "$tmp/tilecast.png" \
      --threads "$threads" --min-ray-weight "$min_ray_weight" -v >"$tmp/tilecast.log" 2>&1
    line=$(grep " Mrays/s -> " "$tmp/tilecast.log")
    s=$(echo "$line" | sed -n 's/.*(render \([0-9.]*\) s).*/\1/p')
    rays=$(echo "$line" | sed -n 's/.* \([0-9.]*\) Mrays,.*/\1/p')
    # The job's render time ends when its image file is written; POV-Ray's Trace Time does not
    # count writing its file. The coordinator logs the image's assembly and encoding time.
    write=$(sed -n 's/.*event=image_written .* seconds=\([0-9.]*\).*/\1/p' "$tmp/tilecast.log")
    trace=$(awk -v s="$s" -v w="$write" 'BEGIN {printf "%.3f", s - w}')
    echo "$s" >>"$tmp/ours"; echo "$trace" >>"$tmp/ours_trace"
    echo "$threads,$r,tilecast,$s,${rays}e6,$trace"
    povray +I"$here/whitted_spheres.pov" +O"$tmp/povray.png" +W1024 +H1024 -A +Q9 +WT"$threads" \
      -D +FN >"$tmp/pov.log" 2>&1
    s=$(sed -n 's/.*Trace Time:.*(\([0-9.]*\) seconds).*/\1/p' "$tmp/pov.log")
    rays=$(awk '/^Rays:/ {r = $2} /^Shadow Ray Tests:/ {s = $4} END {print r + s}' "$tmp/pov.log")
    echo "$s" >>"$tmp/theirs"; echo "$threads,$r,povray,$s,$rays,"
    # This run's pair: this VM's speed drifts between runs, which a pair mostly shares.
    awk -v t="$s" -v o="$trace" 'BEGIN {printf "%.4f\n", t / o}' >>"$tmp/paired"
  done
  o=$(median <"$tmp/ours"); ot=$(median <"$tmp/ours_trace"); t=$(median <"$tmp/theirs")
  p=$(median <"$tmp/paired")
  rows+=("$(awk -v n="$threads" -v o="$o" -v ot="$ot" -v t="$t" -v p="$p" \
    'BEGIN {printf "| %d | %.3f | %.3f | %.3f | %.2f | **%.2f** | %.2f |", n, o, ot, t, t / o, t / ot, p}')")
done
echo
echo "| threads | tilecast render s (job, image file included) | tilecast without the image write s | POV-Ray trace s | speed-up, job | speed-up, like for like (goal >= 3) | median of the runs' paired speed-ups, like for like |"
echo "|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
grep -E "^(Rays|Shadow Ray Tests|Reflected Rays|Refracted Rays):" "$tmp/pov.log" | sed 's/^/povray: /'
if [[ -n $picture ]]; then
  "${PYTHON:-/usr/bin/python3}" - "$tmp/povray.png" "$tmp/tilecast.png" "$picture" <<'PY'
import sys
import matplotlib.image as image
import numpy as np
a, b = (image.imread(p)[:, :, :3] for p in sys.argv[1:3])
side = np.concatenate([a, b], axis=1)[::2, ::2]  # Half size: 1024x512.
image.imsave(sys.argv[3], side)
PY
fi
