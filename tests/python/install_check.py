#!/usr/bin/env python3
"""The Python client installs offline: pip install --no-build-isolation (no
index, no download) of a copy of client/python into a temporary --target,
then the installed package (not the source tree) imports and runs.

Needs pip, setuptools and wheel for this interpreter (Debian: python3-pip,
python3-setuptools, python3-wheel; tools/setup.sh installs them).
"""

import os
import shutil
import subprocess
import sys
import tempfile

SOURCE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "client", "python"))

CHECK = r"""
import os, sys
import servobench
from servobench import Client, RemoteController, ServobenchEnv, compare_metrics, with_remote_controller
target = sys.argv[1]
assert os.path.realpath(servobench.__file__).startswith(os.path.realpath(target)), servobench.__file__
assert servobench.__version__ == "0.1.0", servobench.__version__
assert "numpy" not in sys.modules
text = with_remote_controller("vehicles:\n  - name: a\n    controller: {type: ibvs_mpc}\n", "velocity")
assert "controller: {type: remote, command: velocity}" in text, text
print("installed servobench", servobench.__version__, "at", os.path.dirname(servobench.__file__))
"""


def main() -> int:
    for module in ("pip", "setuptools", "wheel"):
        probe = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True)
        if probe.returncode != 0:
            print(f"install_check: {sys.executable} has no {module} (Debian: python3-{module}; tools/setup.sh)",
                  file=sys.stderr)
            return 1
    with tempfile.TemporaryDirectory(prefix="servobench-install-") as tmp:
        src = os.path.join(tmp, "src")
        target = os.path.join(tmp, "target")
        # A copy: pip builds in the source tree (build/, *.egg-info).
        shutil.copytree(SOURCE, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PIP_INDEX_URL", "PIP_FIND_LINKS")}
        env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
        cmd = [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-index", "--no-deps",
               "--target", target, src]
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            print(f"install_check: {' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}", file=sys.stderr)
            return 1
        env["PYTHONPATH"] = target
        r = subprocess.run([sys.executable, "-c", CHECK, target], env=env, cwd=tmp, capture_output=True, text=True)
        sys.stdout.write(r.stdout)
        if r.returncode != 0:
            print(f"install_check: the installed package does not work:\n{r.stderr}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
