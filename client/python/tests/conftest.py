"""Fixtures: a real dtfcn-server on a loopback port the OS picks.

The test command (tests/integration/python_client_test.sh) sets
DTFCN_SERVER (the binary), DTFCN_MODELS (a model repository holding
`walker`, a CMU-skeleton model, and `anybody`, a canonical-body model),
DTFCN_C3D (a C3D walk) and DTFCN_CMU (tests/data/mocap/cmu: CMU takes as
ASF/AMC); 01_01.bvh comes from Debian's assimp-testmodels.
"""
import os
import re
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

BVH = Path("/usr/share/assimp/models/BVH/01_01.bvh")
MAX_FRAMES = 5000  # the server's --max_frames: a longer take is refused


def env_path(name: str) -> Path:
    value = os.environ.get(name)
    if not value:
        pytest.exit(f"{name} is not set; run tests/integration/python_client_test.sh", returncode=2)
    return Path(value)


class Server:
    """dtfcn-server in the background; `address` once it listens."""

    def __init__(self, *flags: str, port: int = 0):
        self.log = tempfile.NamedTemporaryFile(prefix="dtfcn-server-", suffix=".log", delete=False)
        self.process = subprocess.Popen(
            [str(env_path("DTFCN_SERVER")), "--model_repository", str(env_path("DTFCN_MODELS")),
             "--port", str(port), "--metrics_port", "0", "--max_frames", str(MAX_FRAMES),
             "--repository_poll_seconds", "0", "--drain_seconds", "2", *flags],
            stdout=self.log, stderr=subprocess.STDOUT)
        self.address = None

    def wait_listening(self, seconds: float = 60) -> "Server":
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            found = re.search(r"listening on ([0-9.]+:[0-9]+)", Path(self.log.name).read_text())
            if found:
                self.address = found.group(1)
                return self
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        raise RuntimeError(f"dtfcn-server did not start: {Path(self.log.name).read_text()}")

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        code = self.process.wait(timeout=30)
        os.unlink(self.log.name)
        return code


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def server():
    s = Server().wait_listening()
    yield s
    assert s.stop() == 0


@pytest.fixture
def client(server):
    import dtfcn
    with dtfcn.Client(server.address, timeout=60) as c:
        yield c


@pytest.fixture(scope="session")
def c3d() -> Path:
    return env_path("DTFCN_C3D")


@pytest.fixture(scope="session")
def walker_joints(server):
    import dtfcn
    with dtfcn.Client(server.address) as c:
        return c.model("walker").joint_names
