# Scales the workers on the coordinator's queue instead of CPU: tiles waiting for a worker, per
# worker thread. Needs Prometheus scraping the coordinator (its pod annotations) and an adapter
# serving the external metrics API, e.g. prometheus-adapter with this rule:
#   externalRules:
#     - seriesQuery: 'tilecast_queue_tiles'
#       metricsQuery: 'sum(tilecast_queue_tiles) / clamp_min(sum(tilecast_worker_threads), 1)'
#       name: {as: tilecast_queue_tiles_per_thread}
# Use instead of ../hpa.yaml (two autoscalers on one Deployment fight).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: tilecast-worker
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: tilecast-worker}
  minReplicas: 1
  maxReplicas: 64
  metrics:
    - type: External
      external:
        metric: {name: tilecast_queue_tiles_per_thread}
        # About 8 tiles waiting per render thread keeps every thread fed through a round trip.
        target: {type: Value, value: "8"}
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies: [{type: Pods, value: 2, periodSeconds: 60}]
