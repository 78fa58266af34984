#!/usr/bin/env bash
# Makes a throw-away certificate authority and the certificates a test farm needs, with openssl:
#   OUTDIR/ca.pem, ca.key          the CA (give ca.pem to workers and the CLI: --tls-ca)
#   OUTDIR/server.pem, server.key  the coordinator (--tls-cert/--tls-key), valid for
#                                  127.0.0.1, ::1 and localhost (plus $TILECAST_CERT_HOSTS,
#                                  space-separated DNS names)
#   OUTDIR/worker.pem, worker.key  a worker's client certificate (--tls-cert/--tls-key on the
#                                  worker; the coordinator's --tls-worker-ca is ca.pem)
# For tests and first experiments only: production certificates come from your own CA.
# Usage: deploy/make-test-ca.sh OUTDIR [DAYS]
set -euo pipefail
if [[ $# -lt 1 ]]; then
  echo "usage: $0 OUTDIR [DAYS]" >&2
  exit 2
fi
out=$1
days=${2:-30}
mkdir -p "$out"
cd "$out"
umask 077  # Keys readable by their owner only.

san="IP:127.0.0.1,IP:::1,DNS:localhost"
for host in ${TILECAST_CERT_HOSTS:-}; do san="$san,DNS:$host"; done

openssl req -x509 -newkey rsa:2048 -nodes -sha256 -days "$days" -keyout ca.key -out ca.pem \
  -subj "/CN=tilecast test CA" -addext "basicConstraints=critical,CA:TRUE" \
  -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null

issue() {  # NAME CN EXTENSIONS
  openssl req -newkey rsa:2048 -nodes -sha256 -keyout "$1.key" -out "$1.csr" -subj "/CN=$2" \
    2>/dev/null
  printf '%s\n' "$3" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days "$days" \
    -sha256 -extfile "$1.ext" -out "$1.pem" 2>/dev/null
  rm -f "$1.csr" "$1.ext"
}
issue server "tilecast coordinator" \
  "subjectAltName=$san
extendedKeyUsage=serverAuth
keyUsage=critical,digitalSignature,keyEncipherment"
issue worker "tilecast worker" \
  "extendedKeyUsage=clientAuth
keyUsage=critical,digitalSignature,keyEncipherment"
rm -f ca.srl
chmod 644 ca.pem server.pem worker.pem
echo "made $out/{ca,server,worker}.{pem,key} (server valid for $san, $days days)"
