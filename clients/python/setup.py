"""Builds the package with its protobuf and gRPC modules generated from the repository's
proto/soccer/v1/soccer.proto by grpcio-tools (never copied by hand).

The modules are generated in the build step (`build_py`), into the build directory: nothing is
written into the source tree, and a setuptools call that builds nothing (metadata, egg-info)
runs no protoc. The proto is looked for in $SOCCER_PROTO_DIR, then ../../proto (this folder
inside the repository). It is compiled as soccer_client/v1/soccer.proto so that the generated
modules import each other inside this package; the protobuf package stays soccer.v1.
"""

import os
import shutil
import tempfile
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def proto_file() -> Path:
    roots = [os.environ.get("SOCCER_PROTO_DIR"), HERE.parent.parent / "proto"]
    for root in roots:
        if root and (Path(root) / "soccer" / "v1" / "soccer.proto").is_file():
            return Path(root) / "soccer" / "v1" / "soccer.proto"
    raise SystemExit(
        "soccer.proto not found: build from the repository (clients/python) or set SOCCER_PROTO_DIR"
    )


def generate(out_dir: Path) -> None:
    import grpc_tools
    from grpc_tools import protoc  # a build requirement

    src = proto_file()
    with tempfile.TemporaryDirectory() as tmp:
        staged = Path(tmp) / "soccer_client" / "v1"
        staged.mkdir(parents=True)
        shutil.copyfile(src, staged / "soccer.proto")
        include = Path(grpc_tools.__file__).parent / "_proto"
        args = [
            "grpc_tools.protoc",
            f"-I{tmp}",
            f"-I{include}",
            f"--python_out={out_dir}",
            f"--pyi_out={out_dir}",
            f"--grpc_python_out={out_dir}",
            str(staged / "soccer.proto"),
        ]
        if protoc.main(args) != 0:
            raise SystemExit(f"grpc_tools.protoc failed on {src}")
    init = out_dir / "soccer_client" / "v1" / "__init__.py"
    init.write_text('"""Generated from proto/soccer/v1/soccer.proto at build time."""\n')


class BuildPyWithStubs(build_py):
    """build_py, then the generated modules beside the package's own in the build directory."""

    def run(self):
        super().run()
        if not self.dry_run:
            generate(Path(self.build_lib))


setup(cmdclass={"build_py": BuildPyWithStubs})
