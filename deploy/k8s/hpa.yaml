# Scales the workers on CPU: a worker with tiles renders on every thread, so CPU tracks the
# queue while it is deep enough to feed them. examples/hpa-queue.yaml scales on the queue
# itself (a metric from Prometheus), which also sees a queue waiting for workers that are not
# there yet; use one of the two, not both.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: tilecast-worker
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: tilecast-worker}
  minReplicas: 2
  maxReplicas: 32
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 80}
  behavior:
    # Scale down slowly: a removed worker drains for up to its grace period, and a job's last
    # tiles come in bursts.
    scaleDown:
      stabilizationWindowSeconds: 300
      policies: [{type: Pods, value: 2, periodSeconds: 60}]
