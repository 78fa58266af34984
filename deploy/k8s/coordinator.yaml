# The coordinator: one replica (it owns its job store), a PersistentVolumeClaim for --data-dir
# (jobs.db, uploads, images: a restarted pod resumes its jobs), and the Service workers and
# clients dial. Recreate, not RollingUpdate: two coordinators must never share the store.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tilecast-coordinator-data
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tilecast-coordinator
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
  template:
    metadata:
      labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      # SIGTERM drains: running jobs get --drain-timeout (300 s) to finish; then the kubelet's
      # SIGKILL. Jobs still unfinished then resume from the store when the pod starts again.
      terminationGracePeriodSeconds: 330
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: coordinator
          image: localhost/tilecast:latest
          imagePullPolicy: IfNotPresent
          args:
            - tilecast-coordinator
            - --listen=0.0.0.0:7070
            - --metrics-listen=0.0.0.0:9464
            - --tls-cert=/run/secrets/tilecast/server.pem
            - --tls-key=/run/secrets/tilecast/server.key
            - --users-file=/run/secrets/tilecast/users.json
            - --worker-token-file=/run/secrets/tilecast/worker-tokens
            - --data-dir=/var/lib/tilecast/data
            - --drain-timeout=300
          env:
            - name: TILECAST_HEALTH_TLS_CA
              value: /run/secrets/tilecast/ca.pem
          # Exec probes with `tilecast health`: the API port is TLS, which the kubelet's own
          # gRPC probe cannot speak. Readiness goes false as soon as it drains (NOT_SERVING).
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
            requests: {cpu: "1", memory: 1Gi}
            # --memory-budget-mb (2048) bounds the images held; the rest is the store's cache.
            limits: {memory: 3Gi}
          volumeMounts:
            - {name: data, mountPath: /var/lib/tilecast}
            - {name: secrets, mountPath: /run/secrets/tilecast, readOnly: true}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: tilecast-coordinator-data}
        - name: secrets
          # optional: false spelled out: podman 4.3's kube play crashes without it (podman#16636).
          secret: {secretName: tilecast-coordinator, defaultMode: 0444, optional: false}
---
# Workers and clients need only this name: tilecast-coordinator:7070.
apiVersion: v1
kind: Service
metadata:
  name: tilecast-coordinator
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
spec:
  selector: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: coordinator}
  ports:
    - {name: grpc, port: 7070, targetPort: 7070, appProtocol: grpc}
    - {name: metrics, port: 9464, targetPort: 9464}
