"""Builds valverl._core with the project's CMake (pyproject.toml holds the metadata; the
build backend python/valverl_build.py runs this file)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent.parent


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        out = Path(self.get_ext_fullpath(ext.name)).resolve()
        build = Path(os.environ.get("VALVERL_BUILD_DIR") or Path(self.build_temp) / "cmake").resolve()
        if not (build / "CMakeCache.txt").exists():
            generator = ["-G", "Ninja"] if shutil.which("ninja") else []
            subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build), *generator,
                            "-DCMAKE_BUILD_TYPE=RelWithDebInfo", f"-DPython_EXECUTABLE={sys.executable}",
                            "-DVALVERL_BUILD_TESTS=OFF", "-DVALVERL_BUILD_BENCHMARKS=OFF",
                            "-DVALVERL_BUILD_FIRMWARE=OFF", "-DVALVERL_BUILD_SIMAVR=OFF"], check=True)
        subprocess.run(["cmake", "--build", str(build), "--target", "valverl_python",
                        "-j", str(os.cpu_count() or 2)], check=True)
        built = sorted((build / "python" / "valverl").glob("_core*.so"))
        if not built:
            raise RuntimeError(f"{build}/python/valverl: no _core*.so after the build")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[-1], out)


setup(ext_modules=[Extension("valverl._core", sources=[])], cmdclass={"build_ext": CMakeBuild})
