# Voluntary disruptions (node drains, upgrades) take workers one at a time, each draining first.
# No budget for the coordinator: with one replica any budget would block node drains forever; it
# drains on SIGTERM and resumes its jobs from the store when it starts again.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: tilecast-worker
  labels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: tilecast, app.kubernetes.io/component: worker}
