#!/usr/bin/env python3
"""Prints the DOM of a page after it has been open in headless Chromium for
SECONDS, with its scripts running (event streams included): what
`chromium --dump-dom` cannot show, since it dumps at the load event.

    browser_dom.py CHROMIUM URL SECONDS [SCREENSHOT.png]

With SCREENSHOT.png it also writes what the page shows then (1280 x 1700).

Talks the DevTools protocol over --remote-debugging-pipe (file descriptors
3 and 4, NUL-terminated JSON messages), so it needs only the standard library.
"""
import base64
import json
import os
import subprocess
import sys
import time


class Pipe:
    def __init__(self, to_browser, from_browser):
        self.out, self.inp, self.buffer, self.next_id = to_browser, from_browser, b"", 0

    def call(self, method, params=None, session=None, timeout_s=20.0):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.out, json.dumps(message).encode() + b"\0")
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            while b"\0" in self.buffer:
                raw, self.buffer = self.buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self.next_id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            chunk = os.read(self.inp, 1 << 16)
            if not chunk:
                raise RuntimeError("the browser closed the pipe")
            self.buffer += chunk
        raise RuntimeError(f"{method}: no reply in {timeout_s} s")


def main():
    browser, url, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    screenshot = sys.argv[4] if len(sys.argv) > 4 else None
    to_browser_r, to_browser_w = os.pipe()
    from_browser_r, from_browser_w = os.pipe()

    def wire_fds():  # in the child: the browser reads fd 3 and writes fd 4 (via high fds, which cannot clash)
        os.dup2(to_browser_r, 100)
        os.dup2(from_browser_w, 101)
        os.dup2(100, 3)
        os.dup2(101, 4)

    proc = subprocess.Popen(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe", "about:blank"],
        preexec_fn=wire_fds, close_fds=False,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(to_browser_r)
    os.close(from_browser_w)
    try:
        pipe = Pipe(to_browser_w, from_browser_r)
        target = pipe.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = pipe.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        pipe.call("Emulation.setDeviceMetricsOverride",
                  {"width": 1280, "height": 1700, "deviceScaleFactor": 1, "mobile": False}, session)
        pipe.call("Page.navigate", {"url": url}, session)
        time.sleep(seconds)
        if screenshot:
            shot = pipe.call("Page.captureScreenshot", {"format": "png"}, session)
            with open(screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        dom = pipe.call("Runtime.evaluate", {"expression": "document.documentElement.outerHTML",
                                             "returnByValue": True}, session)
        print(dom["result"]["value"])
    finally:
        proc.kill()
        proc.wait()


if __name__ == "__main__":
    main()
