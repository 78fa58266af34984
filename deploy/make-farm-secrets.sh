#!/usr/bin/env bash
# Makes what a containerised farm needs to start securely, for tests and first experiments:
#   OUTDIR/ca.pem, server.pem, server.key   deploy/make-test-ca.sh's CA and coordinator
#                                           certificate, also valid for the names containers
#                                           and pods dial: coordinator, tilecast-coordinator
#                                           (plus $TILECAST_CERT_HOSTS)
#   OUTDIR/admin.token, users.json          a token of the admin user and --users-file
#   OUTDIR/join.token, worker-tokens        a worker join token and --worker-token-file
# Run as root, it gives the files the containers read to uid 10001, the image's tilecast user
# (compose and podman bind-mount secrets with the host's owner and mode); root reads them still.
# Production secrets come from your own CA and token store (docs/security.md).
# Usage: deploy/make-farm-secrets.sh OUTDIR
set -euo pipefail
if [[ $# -ne 1 ]]; then
  echo "usage: $0 OUTDIR" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
out=$1
TILECAST_CERT_HOSTS="coordinator tilecast-coordinator ${TILECAST_CERT_HOSTS:-}" \
  bash "$here/make-test-ca.sh" "$out" >/dev/null
cd "$out"
umask 077
head -c 32 /dev/urandom | base64 >admin.token
head -c 32 /dev/urandom | base64 >join.token
sha() { printf %s "$(cat "$1")" | sha256sum | cut -d' ' -f1; }
printf '{"users": [{"name": "admin", "role": "admin", "token_sha256": "%s"}]}\n' \
  "$(sha admin.token)" >users.json
sha join.token >worker-tokens
if [[ $(id -u) -eq 0 ]]; then
  chown 10001:10001 ca.pem server.pem server.key users.json join.token worker-tokens
fi
