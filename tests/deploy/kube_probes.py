"""Checks that every gRPC probe of kube-played manifests answers as the
manifest expects: the standard health check of the probe's service (""
when it names none) on the probe's port, through the hostPort that
kube_play_manifest.py published, is SERVING within a minute.

    kube_probes.py PLAY.yaml...

Prints one line per container: its name and the address of its first port.
"""
import json
import sys
import time

import grpc
import yaml

SERVING = 1


def health(address: str, service: str) -> int:
    """The status of grpc.health.v1.Health/Check, by hand: the request's
    only field is the service name (1), the response's the status (1)."""
    request = (b"\x0a" + bytes([len(service)]) + service.encode()) if service else b""
    with grpc.insecure_channel(address) as channel:
        check = channel.unary_unary("/grpc.health.v1.Health/Check")
        response = check(request, timeout=5)
    return response[1] if len(response) >= 2 and response[0] == 0x08 else 0


def main() -> int:
    for path in sys.argv[1:]:
        with open(path) as f:
            d = yaml.safe_load(f)
        template = d["spec"]["template"]
        host_ports = json.loads(template["metadata"]["annotations"]["dtfcn-test/host-ports"])
        for container in template["spec"]["containers"]:
            first = container["ports"][0]["containerPort"]
            print(container["name"], f"127.0.0.1:{host_ports[str(first)]}", flush=True)
            for kind in ("startupProbe", "readinessProbe", "livenessProbe"):
                probe = container.get(kind, {}).get("grpc")
                if probe is None:
                    continue
                address = f"127.0.0.1:{host_ports[str(probe['port'])]}"
                service = probe.get("service", "")
                deadline, status, error = time.monotonic() + 60, 0, ""
                while time.monotonic() < deadline:
                    try:
                        status = health(address, service)
                        if status == SERVING:
                            break
                    except grpc.RpcError as e:
                        error = f"{e.code().name}: {e.details()}"
                    time.sleep(0.5)
                if status != SERVING:
                    print(f"{container['name']} {kind}: {service or '(process)'} at {address} is not SERVING "
                          f"(status {status}) {error}", file=sys.stderr)
                    return 1
                print(f"   {container['name']} {kind}: {service or '(process)'} SERVING", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
