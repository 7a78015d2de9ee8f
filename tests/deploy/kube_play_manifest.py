"""A deploy/k8s manifest as `podman kube play` on one machine runs it.

    kube_play_manifest.py MANIFEST IMAGE PREFIX [TOKEN_FILE] > play.yaml

Keeps the Deployment (Services, autoscalers and budgets have no meaning on
one machine) with one replica, and changes only what a cluster provides
and a machine does not: the image is IMAGE; each persistentVolumeClaim is
the podman named volume PREFIX-<claim's last word> (dtfcn-models becomes
PREFIX-models); the token Secret is the folder of TOKEN_FILE, holding its
one key; every container port is published on a free loopback hostPort
(recorded in the annotation dtfcn-test/host-ports). Probes, args, users and
mounts stay as the manifest has them.
"""
import json
import os
import socket
import sys

import yaml


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    manifest, image, prefix = sys.argv[1:4]
    token_file = sys.argv[4] if len(sys.argv) > 4 else None
    with open(manifest) as f:
        deployments = [d for d in yaml.safe_load_all(f) if d and d.get("kind") == "Deployment"]
    if len(deployments) != 1:
        sys.exit(f"{manifest}: {len(deployments)} Deployments, one expected")
    d = deployments[0]
    d["metadata"]["name"] = f"{prefix}-{d['metadata']['name']}"
    d["spec"]["replicas"] = 1
    pod = d["spec"]["template"]["spec"]
    ports = {}
    for container in pod["containers"]:
        container["image"] = image
        for port in container.get("ports", []):
            port["hostPort"] = free_port()
            port["hostIP"] = "127.0.0.1"
            ports[str(port["containerPort"])] = port["hostPort"]
    for volume in pod.get("volumes", []):
        if "persistentVolumeClaim" in volume:
            claim = volume["persistentVolumeClaim"]["claimName"]
            volume["persistentVolumeClaim"]["claimName"] = f"{prefix}-{claim.rsplit('-', 1)[-1]}"
        elif "secret" in volume:
            if not token_file:
                sys.exit(f"{manifest}: volume {volume['name']} is a Secret; give TOKEN_FILE")
            del volume["secret"]
            volume["hostPath"] = {"path": os.path.dirname(os.path.abspath(token_file)), "type": "Directory"}
    d["spec"]["template"]["metadata"].setdefault("annotations", {})["dtfcn-test/host-ports"] = json.dumps(ports)
    yaml.safe_dump(d, sys.stdout, sort_keys=False)


if __name__ == "__main__":
    main()
