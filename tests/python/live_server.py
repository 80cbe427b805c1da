"""A real servobench-server on loopback for the Python client's live tests.

``LiveServer(path)`` starts ``path --listen 127.0.0.1:0 --data-dir TMP``,
reads the port from its banner ("servobench-server listening on
127.0.0.1:PORT (...)") and stops it with SIGTERM on exit (it exits 0).
"""

import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading


class LiveServer:
    def __init__(self, path, extra_args=(), workers=1):
        self.path = path
        self.extra_args = list(extra_args)
        self.workers = workers
        self.port = None
        self.proc = None
        self.data_dir = None
        self.output = []

    def __enter__(self):
        self.data_dir = tempfile.mkdtemp(prefix="servobench-live-")
        self.proc = subprocess.Popen(
            [self.path, "--listen", "127.0.0.1:0", "--data-dir", self.data_dir, "--workers", str(self.workers),
             *self.extra_args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        banner = self.proc.stdout.readline()
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", banner)
        if not m:
            rest = self.proc.stdout.read() if self.proc.poll() is not None else ""
            self.__exit__(None, None, None)
            raise RuntimeError(f"servobench-server did not start: {banner!r} {rest!r}")
        self.port = int(m.group(1))
        # Keep draining its output so it never blocks on a full pipe.
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()
        return self

    def _drain(self):
        for line in self.proc.stdout:
            self.output.append(line)

    def __exit__(self, *exc):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.data_dir:
            shutil.rmtree(self.data_dir, ignore_errors=True)
        return False


def server_path():
    """The server under test: $SERVOBENCH_SERVER (ctest sets it)."""
    path = os.environ.get("SERVOBENCH_SERVER")
    return path if path and os.access(path, os.X_OK) else None


def lockstep_required():
    """True when the build's server must speak the lockstep (ctest sets
    SERVOBENCH_REQUIRE_LOCKSTEP=1 when the tree has it): a server without
    it is then a failure, not a skip."""
    return os.environ.get("SERVOBENCH_REQUIRE_LOCKSTEP") == "1"
