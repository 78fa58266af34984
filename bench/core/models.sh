# The models and views the core benchmarks share, sourced by run_core_bench.sh and
# run_stream_bench.sh (after they set `repo`). Models come from ../shared/scenes, or from
# TILECAST_SHARED_SCENES (Stanford bunny: test data only, never shipped).
shared=${TILECAST_SHARED_SCENES:-$repo/../shared/scenes}
cornell=$shared/cornell_box/embree3_tutorial_models/cornell_box.obj
bunny=$shared/meshes/stanford_bunny_bun_zipper_69k_tris.obj
# Camera of the Embree tutorial's cornell_box.ecs, and a close-up that fills the frame with the bunny.
# shellcheck disable=SC2034  # Used by the scripts that source this file.
cornell_view="--vp 278 273 -800 --vi 278 273 0 --vu 0 1 0 --fov 37"
# shellcheck disable=SC2034
bunny_view="--vp -0.017 0.11 0.35 --vi -0.017 0.11 0.0 --vu 0 1 0 --fov 37"
# 1024x1024, 10 frames per run: the size and length of issue 8's rows.
# shellcheck disable=SC2034
size=1024
# shellcheck disable=SC2034
frames=10
