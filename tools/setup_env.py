#!/usr/bin/env python3
"""Set up (or bring up to date) the project's virtual environment ``.venv``.

Idempotent and fast when nothing changed: each stage records a hash of its
inputs in ``.venv/.dexgrip/`` and is skipped when the hash matches.

Stages:
 1. create ``.venv`` (Python >= 3.11);
 2. pip-install ``requirements.txt`` under ``constraints.txt``;
 3. patch the ROS wheels' exported CMake files, which name the include paths
    of the machine the wheels were built on (``/opt/python/cp311-cp311/...``),
    so they point at this venv's Python and numpy headers;
 4. build ``interfaces/dexgrip_interfaces`` with CMake (rosidl) and install
    it into the venv, which is also the ROS prefix (``$VIRTUAL_ENV/share``);
 5. pip-install this package (editable) and place its node executables in
    ``.venv/lib/dexgrip_ros/`` where ``ros2 run`` looks for them (pip ignores
    ``setup.cfg``'s ``install_scripts``);
 6. a ``.pth`` hook that defaults ``AMENT_PREFIX_PATH`` to the venv, so the
    ament index finds both packages without sourcing anything.
"""

from __future__ import annotations

import hashlib
import os
import runpy
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
STAMPS = VENV / ".dexgrip"
PY = VENV / "bin" / "python"
INTERFACES = ROOT / "interfaces" / "dexgrip_interfaces"
BUILD = ROOT / "build" / "dexgrip_interfaces"
WHEEL_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
WHEEL_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def log(msg: str) -> None:
    print(f"[setup] {msg}", flush=True)


def run(cmd: list[str], **kw) -> None:
    try:
        subprocess.run(cmd, check=True, **kw)
    except subprocess.CalledProcessError as exc:
        sys.exit(f"[setup] failed ({exc.returncode}): {' '.join(map(str, cmd))}")


def digest(paths: list[Path], extra: str = "") -> str:
    h = hashlib.sha256(extra.encode())
    for path in sorted(paths):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def files_under(*dirs: Path) -> list[Path]:
    return [p for d in dirs if d.exists() for p in d.rglob("*") if p.is_file()]


def stage(name: str, key: str, action) -> bool:
    """Run ``action`` unless the stamp ``name`` already holds ``key``."""
    stamp = STAMPS / name
    if stamp.exists() and stamp.read_text() == key:
        return False
    action()
    STAMPS.mkdir(parents=True, exist_ok=True)
    stamp.write_text(key)
    return True


def venv_python_paths() -> tuple[str, str]:
    code = ("import sysconfig, numpy; "
            "print(sysconfig.get_paths()['include']); print(numpy.get_include())")
    out = subprocess.run([str(PY), "-c", code], check=True, capture_output=True, text=True)
    py_inc, np_inc = out.stdout.split("\n")[:2]
    return py_inc, np_inc


def patch_cmake_paths() -> None:
    py_inc, np_inc = venv_python_paths()
    if not Path(py_inc, "Python.h").exists():
        sys.exit(f"[setup] Python headers not found at {py_inc}: install the python3-dev package")
    patched = 0
    for path in (VENV / "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        if "/opt/python/cp311-cp311" not in text:
            continue
        new = text.replace(WHEEL_NUMPY_INCLUDE, np_inc).replace(WHEEL_PY_INCLUDE, py_inc)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            patched += 1
    log(f"pointed {patched} CMake files at {py_inc} and {np_inc}")


def build_interfaces() -> None:
    if shutil.which("cmake") is None:
        sys.exit("[setup] cmake not found: install cmake (>= 3.8) and a C/C++ compiler")
    log("building dexgrip_interfaces (rosidl)")
    if BUILD.exists():
        shutil.rmtree(BUILD)
    BUILD.mkdir(parents=True)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV), VIRTUAL_ENV=str(VENV),
               PATH=f"{VENV / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}")
    quiet = {"stdout": subprocess.DEVNULL} if os.environ.get("DEXGRIP_SETUP_VERBOSE") != "1" else {}
    run(["cmake", "-S", str(INTERFACES), "-B", str(BUILD),
         f"-DCMAKE_PREFIX_PATH={VENV}", f"-DCMAKE_INSTALL_PREFIX={VENV}",
         f"-DPython3_EXECUTABLE={PY}", "-DBUILD_TESTING=OFF",
         "-DCMAKE_BUILD_TYPE=Release"], env=env, **quiet)
    run(["cmake", "--build", str(BUILD), "-j", str(os.cpu_count() or 2)], env=env, **quiet)
    run(["cmake", "--install", str(BUILD)], env=env, **quiet)


def setup_py_globals() -> dict:
    """NODES and DATA_FILES as declared in setup.py (evaluated from the repo root)."""
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        return runpy.run_path(str(ROOT / "setup.py"), run_name="dexgrip_setup_env")
    finally:
        os.chdir(cwd)


def install_package() -> None:
    log("installing dexgrip_ros (editable)")
    run([str(PY), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
         "-e", str(ROOT)])
    declared = setup_py_globals()
    # pip's editable install skips data_files; install them as colcon would.
    for dest, sources in declared["DATA_FILES"]:
        target = VENV / dest
        target.mkdir(parents=True, exist_ok=True)
        for src in sources:
            shutil.copy2(ROOT / src, target / Path(src).name)
    # pip ignores setup.cfg's install_scripts: copy the node launchers it made in
    # bin/ to lib/dexgrip_ros/, where ``ros2 run dexgrip_ros <node>`` looks.
    libdir = VENV / "lib" / "dexgrip_ros"
    if libdir.exists():
        shutil.rmtree(libdir)
    libdir.mkdir(parents=True)
    for name in declared["NODES"]:
        shutil.copy2(VENV / "bin" / name, libdir / name)
    log(f"node executables in {libdir}: {', '.join(declared['NODES'])}")


def write_ament_hook() -> None:
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = subprocess.run([str(PY), "-c", code], check=True, capture_output=True,
                          text=True).stdout.strip()
    Path(site, "dexgrip_ament_prefix.pth").write_text(
        "import os, sys; os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)\n")


def main() -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 - this runs on the system python3
        sys.exit("[setup] Python >= 3.11 is required")
    if not PY.exists():
        log(f"creating {VENV}")
        venv.EnvBuilder(with_pip=True).create(VENV)
    req = [ROOT / "requirements.txt", ROOT / "constraints.txt"]
    req_key = digest(req, sys.version)
    changed = stage("requirements", req_key, lambda: run(
        [str(PY), "-m", "pip", "install", "-q", "--disable-pip-version-check",
         "-r", str(req[0]), "-c", str(req[1])]))
    if changed:
        log("requirements installed")
    stage("cmake-paths", req_key, patch_cmake_paths)
    iface_key = digest(files_under(INTERFACES), req_key)
    stage("interfaces", iface_key, build_interfaces)
    pkg_inputs = [ROOT / "setup.py", ROOT / "setup.cfg", ROOT / "package.xml",
                  *files_under(ROOT / "resource", ROOT / "config", ROOT / "launch")]
    stage("package", digest(pkg_inputs, iface_key), install_package)
    write_ament_hook()
    log("ready")


if __name__ == "__main__":
    main()
