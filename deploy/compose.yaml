# tilecast on one host: a coordinator with a volume for its data dir and N workers, with TLS and
# tokens from files given as secrets (deploy/README.md).
#   bash deploy/make-farm-secrets.sh deploy/pki       # once (or your own certificates/tokens)
#   podman-compose -f deploy/compose.yaml up -d        # or: docker compose -f ... up -d
#   tilecast submit scenes/cornell_box.json --coordinator 127.0.0.1:7070 \
#     --tls-ca deploy/pki/ca.pem --token-file deploy/pki/admin.token -o out/cornell.png
# Environment: TILECAST_IMAGE (default localhost/tilecast:latest), TILECAST_SECRETS (the
# folder of deploy/make-farm-secrets.sh's files, default deploy/pki), TILECAST_PUBLISH and
# TILECAST_METRICS_PUBLISH (host address:port of the client API and the coordinator's metrics).
services:
  coordinator:
    image: ${TILECAST_IMAGE:-localhost/tilecast:latest}
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    command:
      - tilecast-coordinator
      - --listen=0.0.0.0:7070
      - --metrics-listen=0.0.0.0:9464
      - --tls-cert=/run/secrets/server.pem
      - --tls-key=/run/secrets/server.key
      - --users-file=/run/secrets/users.json
      - --worker-token-file=/run/secrets/worker-tokens
      - --data-dir=/var/lib/tilecast/data
    environment:
      TILECAST_HEALTH_TLS_CA: /run/secrets/ca.pem
    ports:
      - ${TILECAST_PUBLISH:-127.0.0.1:7070}:7070
      - ${TILECAST_METRICS_PUBLISH:-127.0.0.1:9464}:9464
    volumes:
      - coordinator-data:/var/lib/tilecast
    secrets: [ca.pem, server.pem, server.key, users.json, worker-tokens]
    # SIGTERM drains: running jobs get --drain-timeout (300 s) to finish.
    stop_grace_period: 330s
  worker:
    image: ${TILECAST_IMAGE:-localhost/tilecast:latest}
    command:
      - tilecast-worker
      - --coordinator=coordinator:7070
      - --tls-ca=/run/secrets/ca.pem
      - --join-token-file=/run/secrets/join.token
      - --health-listen=0.0.0.0:7072
      - --metrics-listen=0.0.0.0:9464
      - --cache-dir=/var/lib/tilecast/cache
      - --drain-timeout=120
    environment:
      # Render threads: one per core the container may use (0: every core of the host).
      TILECAST_THREADS: "0"
      TILECAST_HEALTH_ADDR: 127.0.0.1:7072
      TILECAST_HEALTH_INSECURE_PLAINTEXT: "1"
    secrets: [ca.pem, join.token]
    depends_on: [coordinator]
    deploy:
      replicas: 3
    # SIGTERM drains: tiles in progress get --drain-timeout (120 s), the rest go back at once.
    stop_grace_period: 150s
secrets:
  ca.pem:
    file: ${TILECAST_SECRETS:-./pki}/ca.pem
  server.pem:
    file: ${TILECAST_SECRETS:-./pki}/server.pem
  server.key:
    file: ${TILECAST_SECRETS:-./pki}/server.key
  users.json:
    file: ${TILECAST_SECRETS:-./pki}/users.json
  worker-tokens:
    file: ${TILECAST_SECRETS:-./pki}/worker-tokens
  join.token:
    file: ${TILECAST_SECRETS:-./pki}/join.token
volumes:
  coordinator-data:
