#!/usr/bin/env python3
"""with_server.py SERVER [--skip-without-lockstep] -- COMMAND ARGS...

Runs COMMAND with every "{port}" in its arguments replaced by the port of a
fresh servobench-server on loopback (started from the executable SERVER,
stopped afterwards); exits with COMMAND's exit code.

--skip-without-lockstep: first asks the server whether it drives remote
controllers (a submit with options.controller); a server that refuses the
field as unknown has none, and the script exits 77 (ctest: skipped) saying
so; with SERVOBENCH_REQUIRE_LOCKSTEP=1 it fails (exit 1) instead.
"""

import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "..", "client", "python"))
from live_server import LiveServer, lockstep_required  # noqa: E402

SKIP = 77


def has_lockstep(port):
    import servobench
    probe = ("name: probe\ntargets:\n  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
             "mission:\n  - {duration_s: 0.02, goal: {distance_m: 1.3}}\n"
             "vehicles:\n  - {name: v0, controller: {type: remote, command: wrench}}\n")
    with servobench.Client("127.0.0.1", port) as c:
        try:
            job = c.submit(probe, controller="submitter")
        except servobench.ServobenchError as e:
            if e.code == "unknown_field" and "controller" in e.message:
                if lockstep_required():
                    print(f"error: this servobench-server has no lockstep remote controllers ({e.message}), "
                          "but SERVOBENCH_REQUIRE_LOCKSTEP=1", file=sys.stderr)
                    sys.exit(1)
                print(f"skipped: this servobench-server has no lockstep remote controllers ({e.message})")
                return False
            raise
        c.cancel(job.job_id)
    return True


def main(argv):
    args = argv[1:]
    skip_without_lockstep = "--skip-without-lockstep" in args
    args = [a for a in args if a != "--skip-without-lockstep"]
    if len(args) < 3 or args[1] != "--":
        print(__doc__, file=sys.stderr)
        return 2
    with LiveServer(args[0]) as server:
        if skip_without_lockstep and not has_lockstep(server.port):
            return SKIP
        command = [a.replace("{port}", str(server.port)) for a in args[2:]]
        return subprocess.run(command).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv))
