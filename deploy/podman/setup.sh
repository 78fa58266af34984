#!/usr/bin/env bash
# Makes this machine able to build and run tilecast's containers with podman, with no container
# registry reachable: installs podman and its helpers from Debian, then, unless they exist,
# builds the base images deploy/Dockerfile starts from (debian:bookworm and
# debian:bookworm-slim) from Debian's packages with debootstrap, so the Dockerfile stays what a
# user builds anywhere else. Idempotent. Source it or run it; podman then needs
#   export CONTAINERS_CONF=$PWD/deploy/podman/containers.conf
set -euo pipefail
cd "$(dirname "$0")/../.."
export CONTAINERS_CONF=$PWD/deploy/podman/containers.conf

# iptables: netavark's bridge networks need it. python3-yaml: the manifest checks of the kube
# test. kubernetes-client: kubectl (its built-in kustomize renders deploy/k8s), unless a kubectl
# is already installed.
packages=(podman runc netavark aardvark-dns catatonit debootstrap podman-compose iptables
  python3-yaml)
if ! command -v kubectl >/dev/null; then packages+=(kubernetes-client); fi
missing=()
for pkg in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done
if ((${#missing[@]} > 0)); then
  echo "podman-setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

base=docker.io/library/debian
if podman image exists "$base:bookworm-slim" && podman image exists "$base:bookworm"; then
  echo "podman-setup: base images present"
  exit 0
fi

# The mirror this machine's apt already uses (never a host name written here): the first
# bookworm source in its deb822 or one-line configuration.
mirror=$(awk '/^URIs:/ { uri = $2 } /^Suites:/ && / bookworm( |$)/ && uri != "" { print uri; exit }' \
  /etc/apt/sources.list.d/*.sources 2>/dev/null || true)
if [[ -z "$mirror" ]]; then
  mirror=$(awk '$1 == "deb" && $3 == "bookworm" { print $2; exit }' /etc/apt/sources.list \
    /etc/apt/sources.list.d/*.list 2>/dev/null || true)
fi
if [[ -z "$mirror" ]]; then
  echo "podman-setup: no bookworm source in /etc/apt; cannot bootstrap the base image" >&2
  exit 1
fi

rootfs=$(mktemp -d /tmp/tilecast-rootfs.XXXXXX)
log=$(mktemp /tmp/tilecast-debootstrap.XXXXXX.log)
trap 'rm -rf "$rootfs" "$log"' EXIT
echo "podman-setup: bootstrapping bookworm from $mirror"
debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$log" 2>&1 || {
  tail -20 "$log" >&2
  exit 1
}
# The same package sources (and proxy, if any) as this machine, so apt inside the image sees
# the versions, updates and security fixes the host sees.
rm -f "$rootfs/etc/apt/sources.list"
cp /etc/apt/sources.list.d/*.sources "$rootfs/etc/apt/sources.list.d/" 2>/dev/null || true
if [[ -f /etc/apt/sources.list ]]; then cp /etc/apt/sources.list "$rootfs/etc/apt/"; fi
for conf in /etc/apt/apt.conf.d/*; do
  if grep -qi proxy "$conf" 2>/dev/null; then cp "$conf" "$rootfs/etc/apt/apt.conf.d/"; fi
done
# Like the official slim image: no package lists, caches, docs or man pages.
rm -rf "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/cache/apt/*.bin "$rootfs"/var/cache/apt/archives/*.deb \
  "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/*
tar -C "$rootfs" -c . | podman import --quiet - "$base:bookworm-slim" >/dev/null
podman tag "$base:bookworm-slim" "$base:bookworm"
echo "podman-setup: imported $base:bookworm-slim and :bookworm ($(podman image inspect --format '{{.Size}}' "$base:bookworm-slim") bytes)"
