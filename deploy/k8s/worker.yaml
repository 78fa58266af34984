# Workers: a Deployment to scale (by hand, or by hpa.yaml), each pod rendering with as many
# threads as its CPU limit, draining on SIGTERM. A worker needs only the coordinator's Service
# name and its two secrets (the CA and a join token).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tilecast-worker
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
  template:
    metadata:
      labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      # SIGTERM (scale-down, eviction, rollout) drains: tiles not started go back to the
      # coordinator at once, tiles in progress get --drain-timeout (120 s), then the pod exits 0.
      # The grace period covers that drain. No preStop hook: no Service routes to workers, so
      # there is no endpoint removal to wait for.
      terminationGracePeriodSeconds: 150
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: worker
          image: localhost/tilecast:latest
          imagePullPolicy: IfNotPresent
          args:
            - tilecast-worker
            - --coordinator=tilecast-coordinator:7070
            - --tls-ca=/run/secrets/tilecast/ca.pem
            - --join-token-file=/run/secrets/tilecast/join.token
            - --health-listen=0.0.0.0:7072
            - --metrics-listen=0.0.0.0:9464
            - --cache-dir=/var/lib/tilecast/cache
            - --drain-timeout=120
          env:
            # --threads follows the CPU limit below: one render thread per core granted.
            - name: TILECAST_THREADS
              valueFrom:
                resourceFieldRef: {resource: limits.cpu, divisor: "1"}
            # The pod's name in `tilecast workers` and the coordinator's log.
            - name: TILECAST_WORKER_NAME
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
            - {name: TILECAST_HEALTH_ADDR, value: "127.0.0.1:7072"}
            - {name: TILECAST_HEALTH_INSECURE_PLAINTEXT, value: "1"}
          # The worker's plaintext --health-listen port: SERVING while attached and not
          # draining. (Kubernetes >= 1.24 can probe it natively with `grpc: {port: 7072}`;
          # exec keeps the manifests runnable by `podman kube play` too.)
          readinessProbe:
            exec: {command: [tilecast, health]}
            periodSeconds: 5
            timeoutSeconds: 4
          livenessProbe:
            exec: {command: [tilecast, health]}
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            # Requests equal limits (Guaranteed QoS): render threads never wait for CPU.
            # Memory: the scene cache (--cache-mb, 4096) plus tiles in flight. Ephemeral
            # storage: the scene files fetched from the coordinator (--disk-cache-mb, 10 GiB
            # by default), kept in the container's own /var/lib/tilecast, one per worker as
            # --cache-dir requires. Not an emptyDir: podman 4.3's kube play makes one volume
            # of it for every replica, and two workers in one cache folder corrupt each
            # other's files (tests/containers/kube_test.sh saw it as an empty scene file).
            requests: {cpu: "2", memory: 5Gi, ephemeral-storage: 12Gi}
            limits: {cpu: "2", memory: 5Gi, ephemeral-storage: 12Gi}
          volumeMounts:
            - {name: secrets, mountPath: /run/secrets/tilecast, readOnly: true}
      volumes:
        - name: secrets
          # optional: false spelled out: podman 4.3's kube play crashes without it (podman#16636).
          secret: {secretName: tilecast-worker, defaultMode: 0444, optional: false}
