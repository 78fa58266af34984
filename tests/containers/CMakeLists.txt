# Container tests (ctest label `containers`): deploy/Dockerfile built with podman, then run as a
# farm of containers, with deploy/compose.yaml and with `podman kube play` of deploy/k8s. Each
# test is a bash script (lib.sh: its own labelled containers, network and volumes, removed on
# exit whatever happens; every wait bounded). They need root; containers.image runs
# deploy/podman/setup.sh, which installs podman and makes the base images, and builds the image
# the others use (a ctest fixture).
set(tilecast_test_image localhost/tilecast:test)
foreach(test image farm compose kube)
  add_test(NAME containers.${test} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${test}_test.sh)
  set_tests_properties(containers.${test} PROPERTIES
    LABELS containers
    TIMEOUT 900
    ENVIRONMENT "TILECAST_SOURCE_DIR=${PROJECT_SOURCE_DIR};TILECAST_CLI=$<TARGET_FILE:tilecast>;TILECAST_IMAGE=${tilecast_test_image}")
endforeach()
# COST: start the image build (about 200 s in CI) first, beside the short tests.
set_tests_properties(containers.image PROPERTIES FIXTURES_SETUP tilecast_image COST 1000)
set_tests_properties(containers.farm containers.compose containers.kube PROPERTIES
  FIXTURES_REQUIRED tilecast_image)
