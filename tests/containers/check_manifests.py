#!/usr/bin/env python3
"""Structural checks of deploy/k8s as `kubectl kustomize` renders it (no cluster here for a
server-side dry run), or, with --split, the rendered list cut into what `podman kube play` runs:
the coordinator's PVC and Deployment, and the workers' Deployment, their Secrets mounted from
SECRETS_DIR (see split()).

  check_manifests.py RENDERED.yaml SOURCE_DIR
  check_manifests.py --split RENDERED.yaml COORDINATOR_OUT.yaml WORKERS_OUT.yaml SECRETS_DIR
"""
import os
import sys

import yaml

errors = []


def check(condition, message):
    if not condition:
        errors.append(message)


def flag_value(args, flag):
    for arg in args:
        if arg.startswith(flag + "="):
            return arg.split("=", 1)[1]
    return None


def seconds(text):
    return float(text) if text is not None else None


def component(doc):
    return doc["metadata"].get("labels", {}).get("app.kubernetes.io/component")


def check_rendered(docs, source_dir):
    by_kind = {}
    for doc in docs:
        by_kind.setdefault(doc["kind"], []).append(doc)
    for kind in ["Deployment", "Service", "PersistentVolumeClaim", "HorizontalPodAutoscaler",
                 "PodDisruptionBudget", "Secret"]:
        check(kind in by_kind, f"no {kind} in the kustomization")
    deployments = {component(d): d for d in by_kind.get("Deployment", [])}
    check(set(deployments) == {"coordinator", "worker"},
          f"Deployments should be coordinator and worker, are {sorted(deployments)}")
    secrets = {s["metadata"]["name"] for s in by_kind.get("Secret", [])}
    claims = {c["metadata"]["name"] for c in by_kind.get("PersistentVolumeClaim", [])}

    for name, dep in deployments.items():
        spec = dep["spec"]
        template = spec["template"]
        labels = template["metadata"]["labels"]
        selector = spec["selector"]["matchLabels"]
        check(all(labels.get(k) == v for k, v in selector.items()),
              f"{name}: the selector {selector} does not match the pod labels {labels}")
        pod = template["spec"]
        check(pod.get("securityContext", {}).get("runAsNonRoot") is True,
              f"{name}: runAsNonRoot is not set")
        container = pod["containers"][0]
        args = container.get("args", [])
        for probe in ["readinessProbe", "livenessProbe"]:
            check(probe in container, f"{name}: no {probe}")
        drain = seconds(flag_value(args, "--drain-timeout"))
        check(drain is not None, f"{name}: --drain-timeout is not set")
        grace = pod.get("terminationGracePeriodSeconds")
        check(grace is not None and drain is not None and grace > drain,
              f"{name}: terminationGracePeriodSeconds {grace} does not cover --drain-timeout {drain}")
        resources = container.get("resources", {})
        check("requests" in resources and "memory" in resources.get("limits", {}),
              f"{name}: resource requests and a memory limit are required")
        for volume in pod.get("volumes", []):
            if "secret" in volume:
                check(volume["secret"]["secretName"] in secrets,
                      f"{name}: volume {volume['name']} names a Secret the kustomization lacks")
                check(volume["secret"].get("optional") is False,
                      f"{name}: secret volumes spell out optional: false (podman#16636)")
            if "persistentVolumeClaim" in volume:
                check(volume["persistentVolumeClaim"]["claimName"] in claims,
                      f"{name}: volume {volume['name']} names a claim the kustomization lacks")

    coordinator = deployments.get("coordinator")
    worker = deployments.get("worker")
    services = by_kind.get("Service", [])
    if coordinator:
        check(coordinator["spec"]["replicas"] == 1, "coordinator: exactly one replica owns the store")
        check(coordinator["spec"].get("strategy", {}).get("type") == "Recreate",
              "coordinator: strategy Recreate (never two on one store)")
        pod = coordinator["spec"]["template"]["spec"]
        check(any("persistentVolumeClaim" in v for v in pod.get("volumes", [])),
              "coordinator: --data-dir needs a PersistentVolumeClaim")
        args = pod["containers"][0]["args"]
        data_dir = flag_value(args, "--data-dir") or ""
        mounts = [m["mountPath"] for m in pod["containers"][0].get("volumeMounts", [])]
        check(any(data_dir.startswith(m) for m in mounts),
              f"coordinator: --data-dir {data_dir} is not on a mounted volume")
        labels = coordinator["spec"]["template"]["metadata"]["labels"]
        service = [s for s in services
                   if all(labels.get(k) == v for k, v in s["spec"]["selector"].items())]
        check(len(service) == 1, "one Service must select the coordinator's pods")
        listen = flag_value(args, "--listen") or ""
        if service:
            ports = {p["targetPort"] for p in service[0]["spec"]["ports"]}
            check(int(listen.rsplit(":", 1)[-1]) in ports,
                  f"coordinator: the Service does not route to --listen {listen}")
    if worker and services:
        container = worker["spec"]["template"]["spec"]["containers"][0]
        target = flag_value(container["args"], "--coordinator") or ""
        # Before any prefix: the worker dials the Service by the name the base gives it.
        check(target.split(":")[0].endswith("tilecast-coordinator"),
              f"worker: --coordinator {target} is not the coordinator's Service name")
        env = {e["name"]: e for e in container.get("env", [])}
        threads = env.get("TILECAST_THREADS", {}).get("valueFrom", {}).get("resourceFieldRef", {})
        check(threads.get("resource") == "limits.cpu",
              "worker: TILECAST_THREADS must come from the CPU limit (resourceFieldRef limits.cpu)")
        resources = container["resources"]
        check(resources["requests"].get("cpu") == resources["limits"].get("cpu"),
              "worker: CPU request and limit should be equal (threads never wait for CPU)")
        check(flag_value(container["args"], "--health-listen") is not None,
              "worker: probes need --health-listen")
    for hpa in by_kind.get("HorizontalPodAutoscaler", []):
        ref = hpa["spec"]["scaleTargetRef"]
        check(worker is not None and ref["kind"] == "Deployment"
              and ref["name"] == worker["metadata"]["name"],
              f"HPA {hpa['metadata']['name']} does not target the worker Deployment")
        check(hpa["spec"]["minReplicas"] <= hpa["spec"]["maxReplicas"], "HPA min > max")
    for pdb in by_kind.get("PodDisruptionBudget", []):
        selector = pdb["spec"]["selector"]["matchLabels"]
        check(worker is not None and all(
            worker["spec"]["template"]["metadata"]["labels"].get(k) == v
            for k, v in selector.items()), "the PodDisruptionBudget does not select the workers")

    # Every manifest in the folder is in the kustomization, and the HPA example is valid YAML
    # of the same shape.
    with open(os.path.join(source_dir, "kustomization.yaml")) as f:
        listed = set(yaml.safe_load(f)["resources"])
    present = {n for n in os.listdir(source_dir)
               if n.endswith(".yaml") and n != "kustomization.yaml"}
    check(listed == present, f"kustomization resources {sorted(listed)} != files {sorted(present)}")
    with open(os.path.join(source_dir, "examples", "hpa-queue.yaml")) as f:
        text = f.read()
    example = yaml.safe_load(text)
    check(example["kind"] == "HorizontalPodAutoscaler"
          and example["spec"]["metrics"][0]["type"] == "External",
          "examples/hpa-queue.yaml: an HPA on an External metric")
    check("tilecast_queue_tiles" in text, "examples/hpa-queue.yaml: scales on tilecast_queue_tiles")


def split(docs, coordinator_out, workers_out, secrets_dir):
    coordinator, workers = [], []
    for doc in docs:
        kind, name = doc["kind"], doc["metadata"]["name"]
        if kind in ("Service", "HorizontalPodAutoscaler", "PodDisruptionBudget"):
            continue  # podman kube play has no use for these.
        if kind == "Secret":
            # podman 4.3 writes a Secret's data into the volume still base64-encoded and ignores
            # stringData (podman#16625): the pods get the same files from secrets_dir instead.
            continue
        if kind == "Deployment":
            for volume in doc["spec"]["template"]["spec"].get("volumes", []):
                if "secret" in volume:
                    del volume["secret"]
                    volume["hostPath"] = {"path": secrets_dir, "type": "Directory"}
        part = component(doc) or "coordinator"
        (workers if part == "worker" else coordinator).append(doc)
    with open(coordinator_out, "w") as f:
        yaml.safe_dump_all(coordinator, f)
    with open(workers_out, "w") as f:
        yaml.safe_dump_all(workers, f)


def main():
    if sys.argv[1] == "--split":
        with open(sys.argv[2]) as f:
            split(list(yaml.safe_load_all(f)), sys.argv[3], sys.argv[4], sys.argv[5])
        return 0
    with open(sys.argv[1]) as f:
        check_rendered([d for d in yaml.safe_load_all(f) if d], sys.argv[2])
    for error in errors:
        print("manifest check: " + error, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
