#!/usr/bin/python3
"""Checks deploy/: Kubernetes manifests and docker-compose are valid YAML
with the expected kinds; every flag they pass exists in the binary's --help;
ports and probes match the flags; the grace period outlasts the drain; every
dtfcn_* series the dashboard and alerts use is one the services export; the
Dockerfile installs through deploy/install-deps.sh.

    deploy_test.py SOURCE_DIR DTFCN_SERVER DTFCN_TRAINER
"""
import glob
import json
import os
import re
import subprocess
import sys
import unittest

import yaml

SOURCE, SERVER, TRAINER = sys.argv[1:4]
BINARIES = {"dtfcn-server": SERVER, "dtfcn-trainer": TRAINER}


def flags_of(binary):
    out = subprocess.run([binary, "--help"], capture_output=True, text=True).stdout
    out += subprocess.run([binary, "--help"], capture_output=True, text=True).stderr
    return set(re.findall(r"--([a-z_]+)", out))


FLAGS = {name: flags_of(path) for name, path in BINARIES.items()}


def exported_series():
    names = set()
    for path in ["server/common/metrics.cc", "server/trainer/job_manager.cc"]:
        with open(os.path.join(SOURCE, path)) as f:
            names |= set(re.findall(r'Name\("(dtfcn_[a-z_]+)"\)', f.read()))
    return names


def args_dict(args):
    out = {}
    for a in args:
        m = re.fullmatch(r"--([a-z_]+)=(.*)", a)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def manifests():
    docs = []
    for path in sorted(glob.glob(os.path.join(SOURCE, "deploy/k8s/*.yaml"))):
        with open(path) as f:
            docs += [(os.path.basename(path), d) for d in yaml.safe_load_all(f) if d]
    return docs


def containers(doc):
    spec = doc.get("spec", {})
    template = spec.get("template", {}).get("spec", {})
    return template.get("containers", []), template


class ManifestTest(unittest.TestCase):
    def setUp(self):
        self.docs = manifests()

    def kinds(self):
        return [(d["kind"], d["metadata"]["name"]) for _, d in self.docs]

    def test_expected_objects(self):
        kinds = self.kinds()
        for expected in [("Deployment", "dtfcn-server"), ("Deployment", "dtfcn-trainer"), ("Service", "dtfcn-server"),
                         ("HorizontalPodAutoscaler", "dtfcn-server"), ("PodDisruptionBudget", "dtfcn-server"),
                         ("PersistentVolumeClaim", "dtfcn-models"), ("Service", "dtfcn-trainer")]:
            self.assertIn(expected, kinds)
        indexed = [d for _, d in self.docs if d["kind"] == "Job" and d["spec"].get("completionMode") == "Indexed"]
        self.assertEqual(len(indexed), 1)
        server_service = [d for _, d in self.docs if d["kind"] == "Service" and d["metadata"]["name"] == "dtfcn-server"]
        self.assertEqual(server_service[0]["spec"].get("clusterIP"), "None", "headless, for client-side balancing")

    def test_flags_ports_and_probes_match_the_binaries(self):
        checked = 0
        for file, doc in self.docs:
            pods, template = containers(doc)
            for c in pods:
                command = c.get("command", ["dtfcn-server"])
                binary = command[0]
                self.assertIn(binary, BINARIES, f"{file}: unknown binary {binary}")
                args = args_dict(c.get("args", []))
                for flag in args:
                    self.assertIn(flag, FLAGS[binary], f"{file}: {binary} has no --{flag}")
                ports = {p["name"]: p["containerPort"] for p in c.get("ports", [])}
                if "grpc" in ports:
                    self.assertEqual(str(ports["grpc"]), args["port"], f"{file}: grpc port vs --port")
                    self.assertEqual(str(ports["metrics"]), args["metrics_port"], f"{file}: metrics port vs --metrics_port")
                    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
                        if probe in c:
                            self.assertEqual(str(c[probe]["grpc"]["port"]), args["port"], f"{file}: {probe} port")
                    service = c["readinessProbe"]["grpc"].get("service")
                    self.assertEqual(service, {"dtfcn-server": "dtfcn.v1.Segmenter", "dtfcn-trainer": "dtfcn.v1.Trainer"}[binary])
                    # Liveness and startup ask "": alive even with no model, so a pod is not restarted for that.
                    for probe in ("startupProbe", "livenessProbe"):
                        if probe in c:
                            self.assertEqual(c[probe]["grpc"].get("service", ""), "", f"{file}: {probe} must ask \"\"")
                    annotations = doc["spec"]["template"]["metadata"].get("annotations", {})
                    self.assertEqual(annotations.get("prometheus.io/port"), args["metrics_port"])
                if "drain_seconds" in args:
                    self.assertGreater(template["terminationGracePeriodSeconds"], float(args["drain_seconds"]))
                checked += 1
        self.assertGreaterEqual(checked, 4)

    def test_compose_uses_real_flags_and_files(self):
        with open(os.path.join(SOURCE, "deploy/docker-compose.yml")) as f:
            compose = yaml.safe_load(f)
        for name in ("dtfcn-server", "dtfcn-trainer", "prometheus", "grafana"):
            self.assertIn(name, compose["services"])
        for name in ("dtfcn-server", "dtfcn-trainer"):
            service = compose["services"][name]
            binary = service.get("entrypoint", ["dtfcn-server"])[0]
            for flag in args_dict(service["command"]):
                self.assertIn(flag, FLAGS[binary], f"compose {name}: no --{flag}")
        for volume in compose["services"]["prometheus"]["volumes"] + compose["services"]["grafana"]["volumes"]:
            local = volume.split(":")[0]
            self.assertTrue(os.path.exists(os.path.join(SOURCE, "deploy", local)), volume)


class MonitoringTest(unittest.TestCase):
    def used(self, text):
        return set(re.sub(r"_(bucket|count|sum)$", "", n) for n in re.findall(r"dtfcn_[a-z_]+", text))

    def test_dashboard_and_alerts_use_exported_series(self):
        exported = exported_series()
        self.assertIn("dtfcn_active_streams", exported)
        with open(os.path.join(SOURCE, "deploy/grafana/dtfcn-dashboard.json")) as f:
            dashboard = json.load(f)
        exprs = " ".join(t["expr"] for p in dashboard["panels"] for t in p["targets"])
        with open(os.path.join(SOURCE, "deploy/prometheus/alerts.yml")) as f:
            alerts = f.read()
        for text, what in ((exprs, "dashboard"), (alerts, "alerts")):
            unknown = self.used(text) - exported
            self.assertFalse(unknown, f"{what} uses series nobody exports: {sorted(unknown)}")
        self.assertGreaterEqual(len(dashboard["panels"]), 8)


class DockerfileTest(unittest.TestCase):
    def test_the_build_installs_through_the_script_and_the_runtime_copies_what_the_binaries_load(self):
        with open(os.path.join(SOURCE, "Dockerfile")) as f:
            text = f.read()
        self.assertEqual(text.count("FROM debian:bookworm-slim"), 2)
        self.assertIn("RUN bash /src/deploy/install-deps.sh --build\n", text)
        self.assertIn("deploy/runtime-libs.py /base-packages.txt /opt/dtfcn/lib", text)
        runtime = text[text.rindex("FROM debian:bookworm-slim"):]
        self.assertNotIn("apt-get", runtime, "the runtime stage installs no packages")
        self.assertIn("USER dtfcn", runtime)

    def test_the_build_context_leaves_out_build_trees_and_history(self):
        with open(os.path.join(SOURCE, ".dockerignore")) as f:
            patterns = [line.strip() for line in f if line.strip() and not line.startswith("#")]
        for wanted in (".git", "build*/", "**/build/", "**/__pycache__/"):
            self.assertIn(wanted, patterns)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
