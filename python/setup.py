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
        if build == ROOT:
            raise RuntimeError(f"VALVERL_BUILD_DIR={build} is the source tree: name a build tree")
        if not (build / "CMakeCache.txt").exists():
            generator = ["-G", "Ninja"] if shutil.which("ninja") else []
            if shutil.which("ccache"):
                generator += ["-DCMAKE_C_COMPILER_LAUNCHER=ccache", "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"]
            subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build), *generator,
                            "-DCMAKE_BUILD_TYPE=RelWithDebInfo", f"-DPython_EXECUTABLE={sys.executable}",
                            "-DVALVERL_BUILD_TESTS=OFF", "-DVALVERL_BUILD_BENCHMARKS=OFF",
                            "-DVALVERL_BUILD_FIRMWARE=OFF", "-DVALVERL_BUILD_SIMAVR=OFF",
                            "-DCMAKE_DISABLE_PRECOMPILE_HEADERS=ON"], check=True)
        subprocess.run(["cmake", "--build", str(build), "--target", "valverl_python",
                        "-j", str(os.cpu_count() or 2)], check=True)
        built = sorted((build / "python" / "valverl").glob("_core*.so"))
        if not built:
            raise RuntimeError(f"{build}/python/valverl: no _core*.so after the build")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[-1], out)


# setuptools' own scratch (build/, *.egg-info) under build/pip, not beside the sources.
SCRATCH = ROOT / "build" / "pip"
SCRATCH.mkdir(parents=True, exist_ok=True)
setup(
    ext_modules=[Extension("valverl._core", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    options={"build": {"build_base": str(SCRATCH)}, "egg_info": {"egg_base": str(SCRATCH)}},
)
