"""Builds the dtfcn Python client offline from a checkout of the project.

The gRPC stubs are generated from the repository's proto/ at build time
(protoc with Debian's grpc_python_plugin, or grpcio-tools where that is
installed), so they are never committed next to the .proto files they come
from. DTFCN_PROTO_DIR points elsewhere when the package is built outside the
checkout.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PROTOS = ["dtfcn/v1/motion.proto", "dtfcn/v1/model.proto", "dtfcn/v1/segmenter.proto", "dtfcn/v1/trainer.proto"]


def proto_dir() -> Path:
    folder = Path(os.environ.get("DTFCN_PROTO_DIR", HERE.parent.parent / "proto"))
    missing = [p for p in PROTOS if not (folder / p).is_file()]
    if missing:
        sys.exit(f"dtfcn: {folder} lacks {', '.join(missing)}; build from a checkout or set DTFCN_PROTO_DIR")
    return folder


def protoc_command(out: Path, protos: Path) -> list:
    args = [f"--proto_path={protos}", f"--python_out={out}", f"--grpc_python_out={out}"]
    try:
        import grpc_tools  # noqa: F401  (grpcio-tools: protoc and its plugin in one module)
        return [sys.executable, "-m", "grpc_tools.protoc", *args, *PROTOS]
    except ImportError:
        pass
    protoc = shutil.which("protoc")
    plugin = shutil.which("grpc_python_plugin")
    if not protoc or not plugin:
        sys.exit("dtfcn: generating the stubs needs protoc and grpc_python_plugin "
                 "(Debian: protobuf-compiler, protobuf-compiler-grpc) or grpcio-tools")
    return [protoc, f"--plugin=protoc-gen-grpc_python={plugin}", *args, *PROTOS]


class BuildWithStubs(build_py):
    """build_py, then the stubs of proto/ beside the package (dtfcn/v1/*_pb2*.py)."""

    def run(self):
        super().run()
        out = Path(self.build_lib)
        subprocess.run(protoc_command(out, proto_dir()), check=True)
        (out / "dtfcn" / "v1" / "__init__.py").touch()


setup(
    name="dtfcn",
    version="0.1.0",
    description="Python client of dtfcn-server: segment motion-capture takes and live captures into actions",
    long_description=(HERE / "README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    packages=["dtfcn"],
    package_data={"dtfcn": ["py.typed"]},
    python_requires=">=3.9",
    install_requires=["grpcio>=1.51", "protobuf>=3.21", "numpy>=1.21"],
    cmdclass={"build_py": BuildWithStubs},
)
