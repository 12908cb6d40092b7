"""Builds bevstruct._core through CMake (the pattern of pybind11's cmake_example).

Debian 12 has no scikit-build-core and this machine has no PyPI, so setuptools
drives CMake. Works offline with:
    pip install --no-build-isolation --no-index .
"""
import os
import re
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def read_version() -> str:
    text = (ROOT / "include" / "bevstruct" / "version.hpp").read_text()
    parts = [re.search(rf"#define BEVSTRUCT_VERSION_{k} (\d+)", text).group(1) for k in ("MAJOR", "MINOR", "PATCH")]
    return ".".join(parts)


class CMakeExtension(Extension):
    def __init__(self, name: str) -> None:
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext: Extension) -> None:
        out_dir = Path(self.get_ext_fullpath(ext.name)).parent.resolve()
        build_temp = Path(self.build_temp) / ext.name
        build_temp.mkdir(parents=True, exist_ok=True)
        cfg = os.environ.get("BEVSTRUCT_BUILD_TYPE", "Release")
        args = [
            f"-DCMAKE_BUILD_TYPE={cfg}",
            f"-DPYTHON_EXECUTABLE={sys.executable}",
            f"-DBEVSTRUCT_PYTHON_OUTPUT_DIR={out_dir}",
            "-DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF",  # LTO doubles build time for no measured gain
            "-DBEVSTRUCT_BUILD_PYTHON=ON",
            "-DBEVSTRUCT_BUILD_TESTS=OFF",
            "-DBEVSTRUCT_BUILD_EXAMPLES=OFF",
            "-DBEVSTRUCT_BUILD_BENCHMARKS=OFF",
            "-DBEVSTRUCT_INSTALL=OFF",
        ]
        if os.environ.get("BEVSTRUCT_SANITIZE"):
            args.append("-DBEVSTRUCT_SANITIZE=ON")
        subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build_temp), "-G", "Ninja", *args], check=True)
        subprocess.run(["cmake", "--build", str(build_temp), "--target", "_core", "-j", os.environ.get("BEVSTRUCT_JOBS", "2")], check=True)


setup(
    version=read_version(),
    ext_modules=[CMakeExtension("bevstruct._core")],
    cmdclass={"build_ext": CMakeBuild},
)
