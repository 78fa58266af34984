#!/usr/bin/env bash
# deploy/k8s as shipped, run by `podman kube play`: the kustomization rendered (kubectl
# kustomize, with the secrets of deploy/make-farm-secrets.sh and this test's image and name
# prefix), checked for structure (check_manifests.py: there is no cluster here for a server-side
# dry run), then the coordinator's PVC and Deployment and the workers' Deployment played on a
# network of the test's own (their secret volumes mounted from the same files: podman 4.3
# writes Secret data into volumes still base64-encoded, podman#16625). podman does not emulate Services, so the coordinator's pod
# gets the Service's name as a network alias; a job submitted through that name from a container
# on the network renders the same pixels as a local render.
TEST_NAME=kube
source "$(dirname "$0")/lib.sh"

command -v kubectl >/dev/null || fail "kubectl is missing (deploy/podman/setup.sh installs it)"
base=$WORK/k8s
cp -r "$TILECAST_SOURCE_DIR/deploy/k8s" "$base"
bash "$TILECAST_SOURCE_DIR/deploy/make-farm-secrets.sh" "$base/pki"
mkdir -p "$WORK/overlay"
cat >"$WORK/overlay/kustomization.yaml" <<YAML
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namePrefix: $TEST_ID-
resources: [../k8s]
images:
  - name: localhost/tilecast
    newName: ${TILECAST_IMAGE%:*}
    newTag: ${TILECAST_IMAGE##*:}
YAML
kubectl kustomize "$WORK/overlay" >"$WORK/all.yaml" || fail "kubectl kustomize failed"
python3 "$(dirname "$0")/check_manifests.py" "$WORK/all.yaml" "$TILECAST_SOURCE_DIR/deploy/k8s" ||
  fail "the manifests are not what a cluster needs (above)"
python3 "$(dirname "$0")/check_manifests.py" --split "$WORK/all.yaml" "$WORK/coordinator.yaml" \
  "$WORK/workers.yaml" "$base/pki"

network=$(make_network)
# kube play's containers carry no label of the test: their logs, for a failed run.
pod_logs() {
  for c in $(podman ps -a --format '{{.Names}}' | grep "^$TEST_ID-tilecast-.*-pod-" | grep -v infra); do
    echo "--- $c"
    podman logs --tail 20 "$c" 2>&1 | sed 's/^/    /'
  done >&2
}
on_exit "podman volume ls -q | grep ^$TEST_ID- | xargs -r podman volume rm -f"
on_exit "podman kube down $WORK/coordinator.yaml"
on_exit "podman kube down $WORK/workers.yaml"
log "kube play: coordinator (as Service tilecast-coordinator), then 2 workers"
podman kube play --network "$network:alias=tilecast-coordinator" "$WORK/coordinator.yaml" \
  >"$WORK/play.log" 2>&1 || { cat "$WORK/play.log" >&2; fail "kube play of the coordinator failed"; }
podman kube play --network "$network" "$WORK/workers.yaml" >>"$WORK/play.log" 2>&1 ||
  { cat "$WORK/play.log" >&2; fail "kube play of the workers failed"; }

# The CLI in a container on the same network, dialling the Service name as workers do.
mkdir -p "$WORK/out" && chown 10001:10001 "$WORK/out"
install -o 10001 -m 0400 "$base/pki/admin.token" "$WORK/cli.token"
in_network() {
  podman_quiet run --rm --network "$network" --label "tilecast-test=$TEST_ID" \
    -v "$base/pki/ca.pem:/pki/ca.pem:ro" -v "$WORK/cli.token:/pki/admin.token:ro" \
    -v "$TILECAST_SOURCE_DIR/scenes:/scenes:ro" -v "$WORK/out:/out" \
    -e TILECAST_COORDINATOR=tilecast-coordinator:7070 -e TILECAST_TLS_CA=/pki/ca.pem \
    -e TILECAST_TOKEN_FILE=/pki/admin.token "$TILECAST_IMAGE" tilecast "$@"
}
workers_listed() { [[ $(in_network workers | grep -c ' name=') -ge $1 ]]; }
if ! (wait_until 90 "the two worker pods attached" workers_listed 2); then
  pod_logs
  fail "the worker pods did not attach"
fi
job_args=(--size 320x240 --tile 16)
# Its output only when it fails: podman_quiet merges the CLI's stderr into what is printed.
submit_log=$(in_network submit /scenes/business_card.json "${job_args[@]}" -o /out/kube.exr) ||
  fail "submit through the Service failed: $submit_log"
[[ -f $WORK/out/kube.exr ]] || fail "no image from the kube farm: $(in_network jobs)"
"$TILECAST_CLI" render "$TILECAST_SOURCE_DIR/scenes/business_card.json" "${job_args[@]}" \
  -o "$WORK/local.exr" >/dev/null
same_pixels "$WORK/local.exr" "$WORK/out/kube.exr" ||
  fail "the kube farm's image differs from the local render: $(cat "$WORK/idiff.log")"
# The workers are named after their pods (fieldRef metadata.name).
in_network workers | grep -q "name=$TEST_ID-tilecast-worker-pod-" ||
  fail "workers not named after their pods: $(in_network workers)"
log "PASS: kube play of deploy/k8s rendered the same pixels as a local render"
