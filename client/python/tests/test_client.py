"""Client requests against the fake server: handshake, submit/progress/result,
errors, status/cancel/list/compare, and malformed server messages."""

import os
import socket
import tempfile
import unittest

import servobench
from servobench import Client, ConnectionClosed, JobFailed, ProtocolError, ServobenchError, Timeout

from .fake_server import FakeServer, metrics, segment_metrics, vehicle_metrics

SCENARIO = "name: fake\nvehicles:\n  - name: uav0\n"


def connect(server, **kw):
    return Client("127.0.0.1", server.port, **kw)


class HandshakeTest(unittest.TestCase):
    def test_hello_carries_version_client_and_token(self):
        def script(peer):
            h = peer.expect("hello", version=1, token="s3cret")
            assert h["client"].startswith("servobench-python"), h
            peer.reply(h, "hello", version=1, server="fake 9")
            peer.wait_closed()
        with FakeServer(script, hello=False) as server:
            with connect(server, token="s3cret") as c:
                self.assertEqual(c.server, "fake 9")
                self.assertEqual(c.server_version, 1)

    def test_no_token_sends_no_token_field(self):
        def script(peer):
            h = peer.expect("hello")
            assert "token" not in h, h
            peer.reply(h, "hello", version=1, server="x")
        with FakeServer(script, hello=False) as server:
            connect(server).close()

    def test_unauthorized_raises_with_code_and_message(self):
        def script(peer):
            h = peer.expect("hello")
            peer.error(h, "unauthorized", "wrong token")
            peer.close()
        with FakeServer(script, hello=False) as server:
            with self.assertRaises(ServobenchError) as cm:
                connect(server, token="bad")
        self.assertEqual(cm.exception.code, "unauthorized")
        self.assertEqual(cm.exception.message, "wrong token")

    def test_nothing_listening_is_connection_closed(self):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        with self.assertRaises(ConnectionClosed) as cm:
            Client("127.0.0.1", port)
        self.assertIsInstance(cm.exception, ConnectionError)
        self.assertEqual(cm.exception.code, "connection_closed")


class SubmitTest(unittest.TestCase):
    def test_submit_progress_result(self):
        m = metrics()

        def script(peer):
            s = peer.expect("submit", kind="run", scenario=SCENARIO)
            assert s["options"] == {"seed": 7}, s
            peer.reply(s, "accepted", job_id="j-1")
            for done in (1, 2, 3):
                peer.send({"type": "progress", "id": s["id"], "job_id": "j-1", "done": done, "total": 3,
                           "unit": "ticks", "new_field": True})
            peer.send({"type": "future_event", "id": s["id"], "job_id": "j-1"})  # unknown: ignored
            peer.reply(s, "result", job_id="j-1", state="finished", metrics=m)
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO, seed=7)
            self.assertEqual(job.job_id, "j-1")
            seen = [(p.done, p.total, p.unit) for p in job.progress()]
            self.assertEqual(seen, [(1, 3, "ticks"), (2, 3, "ticks"), (3, 3, "ticks")])
            self.assertEqual(job.result(), m)
            self.assertEqual(job.state, "finished")
            self.assertTrue(job.done)

    def test_progress_callback_and_montecarlo_options(self):
        def script(peer):
            s = peer.expect("submit", kind="montecarlo")
            assert s["options"] == {"trials": 5, "detach": True}, s
            peer.reply(s, "accepted", job_id="j-2")
            for done in range(6):
                peer.send({"type": "progress", "id": s["id"], "job_id": "j-2", "done": done, "total": 5,
                           "unit": "trials"})
            peer.reply(s, "result", job_id="j-2", state="finished", metrics={"per_variant": []})
            peer.wait_closed()
        seen = []
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO, kind="montecarlo", trials=5, detach=True, on_progress=seen.append)
            self.assertEqual(job.result(), {"per_variant": []})
        self.assertEqual([p.done for p in seen], list(range(6)))
        self.assertAlmostEqual(seen[-1].fraction, 1.0)

    def test_submit_reads_a_path(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "s.yaml")
            with open(path, "w") as f:
                f.write(SCENARIO)

            def script(peer):
                for _ in range(2):
                    s = peer.expect("submit", scenario=SCENARIO)
                    peer.reply(s, "accepted", job_id=f"j-{s['id']}")
                peer.wait_closed()
            with FakeServer(script) as server, connect(server) as c:
                c.submit(path)
                import pathlib
                c.submit(pathlib.Path(path))
        with self.assertRaises(FileNotFoundError):
            servobench.read_scenario("/nonexistent/scenario.yaml")

    def test_submit_error_reply(self):
        def script(peer):
            s = peer.expect("submit")
            peer.error(s, "scenario_invalid", "vehicles[0].body.mass_kg: must be > 0, got -1")
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            with self.assertRaises(ServobenchError) as cm:
                c.submit(SCENARIO)
        self.assertEqual(cm.exception.code, "scenario_invalid")
        self.assertIn("mass_kg", cm.exception.message)

    def test_bad_arguments_are_refused_before_sending(self):
        def script(peer):
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            with self.assertRaises(ValueError):
                c.submit(SCENARIO, kind="sweep")
            with self.assertRaises(ValueError):
                c.submit(SCENARIO, trials=3)  # trials need montecarlo
            with self.assertRaises(TypeError):
                c.submit(SCENARIO, seed=1.5)
            with self.assertRaises(ValueError):
                c.submit(SCENARIO, controller="me")
        self.assertEqual([m["type"] for m in server.received], ["hello"])

    def test_failed_and_cancelled_jobs_raise_jobfailed(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j-f")
            peer.reply(s, "result", job_id="j-f", state="failed", metrics=None, error="boom")
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            with self.assertRaises(JobFailed) as cm:
                job.result()
        self.assertEqual(cm.exception.code, "failed")
        self.assertEqual(cm.exception.state, "failed")
        self.assertEqual(cm.exception.error, "boom")
        self.assertIsInstance(cm.exception, ServobenchError)

    def test_events_interleaved_with_other_replies_are_queued_in_order(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j-3")
            st = peer.expect("status", job_id="j-3")
            peer.send({"type": "progress", "id": s["id"], "job_id": "j-3", "done": 1, "total": 2, "unit": "ticks"})
            peer.send({"type": "progress", "id": s["id"], "job_id": "j-3", "done": 2, "total": 2, "unit": "ticks"})
            peer.reply(st, "status", jobs=[{"job_id": "j-3", "state": "running", "done": 2, "total": 2}])
            peer.reply(s, "result", job_id="j-3", state="finished", metrics=metrics())
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            jobs = c.status("j-3")
            self.assertEqual(jobs[0]["state"], "running")
            self.assertEqual([p.done for p in job.progress()], [1, 2])
            self.assertEqual(job.result()["scenario"], "fake")

    def test_progress_times_out(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j-t")
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            with self.assertRaises(Timeout):
                job.result(timeout=0.2)


class RequestsTest(unittest.TestCase):
    def test_status_cancel_result_list(self):
        def script(peer):
            st = peer.expect("status")
            assert "job_id" not in st, st
            peer.reply(st, "status", jobs=[{"job_id": "a", "state": "queued"}, {"job_id": "b", "state": "running"}])
            c = peer.expect("cancel", job_id="b")
            peer.reply(c, "cancelled", job_id="b")
            c = peer.expect("cancel", job_id="zz")
            peer.error(c, "unknown_job", "cancel.job_id: no job 'zz'")
            r = peer.expect("result", job_id="b")
            peer.reply(r, "result", job_id="b", state="running", metrics=None)
            ls = peer.expect("list", limit=50)
            peer.reply(ls, "list", jobs=[{"job_id": "b", "state": "cancelled", "kind": "run", "scenario": "x"}])
            ls = peer.expect("list", limit=2)
            peer.reply(ls, "list", jobs=[])
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            self.assertEqual([j["job_id"] for j in c.status()], ["a", "b"])
            c.cancel("b")
            with self.assertRaises(ServobenchError) as cm:
                c.cancel("zz")
            self.assertEqual(cm.exception.code, "unknown_job")
            r = c.result("b")
            self.assertEqual((r.state, r.metrics, r.finished), ("running", None, False))
            self.assertEqual(c.results()[0]["scenario"], "x")
            self.assertEqual(c.results(limit=2), [])

    def test_job_cancel_then_cancelled_result(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j-c")
            c = peer.expect("cancel", job_id="j-c")
            peer.send({"type": "progress", "id": s["id"], "job_id": "j-c", "done": 1, "total": 9, "unit": "ticks"})
            peer.reply(c, "cancelled", job_id="j-c")
            peer.reply(s, "result", job_id="j-c", state="cancelled", metrics=None)
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            job.cancel()
            with self.assertRaises(JobFailed) as cm:
                job.result()
            self.assertEqual(cm.exception.code, "cancelled")
            self.assertEqual(job.last_progress.done, 1)

    def test_compare(self):
        a = metrics("paper_sim", [vehicle_metrics("uav0", segments=[segment_metrics("hold"),
                                                                    segment_metrics("away", settle=None)]),
                                  vehicle_metrics("only_a")])
        b = metrics("paper_sim", [vehicle_metrics("uav0", status="crashed", tilt=5.5, p50=None,
                                                  segments=[segment_metrics("hold", steady=0.8)]),
                                  vehicle_metrics("only_b")])

        def script(peer):
            for job_id, m in (("A", a), ("B", b)):
                r = peer.expect("result", job_id=job_id)
                peer.reply(r, "result", job_id=job_id, state="finished", metrics=m)
            r = peer.expect("result", job_id="Q")
            peer.reply(r, "result", job_id="Q", state="queued", metrics=None)
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            cmp = c.compare("A", "B")
            with self.assertRaises(JobFailed):
                c.compare("Q", b)
        self.assertEqual(cmp["a"], {"job_id": "A", "scenario": "paper_sim", "seed": 1})
        self.assertEqual(cmp["only_in_a"], ["only_a"])
        self.assertEqual(cmp["only_in_b"], ["only_b"])
        (v,) = cmp["vehicles"]
        self.assertEqual(v["status"], {"a": "converged", "b": "crashed", "same": False})
        self.assertEqual(v["metrics"]["max_tilt_deg"], {"a": 3.0, "b": 5.5, "delta": 2.5})
        self.assertEqual(v["metrics"]["commands_clipped"], {"a": None, "b": None, "delta": None})  # absent
        self.assertEqual(v["labels"]["controller"], {"a": "remote", "b": "remote", "same": True})
        self.assertEqual(v["solver"]["solve_us.p50"], {"a": 10.0, "b": None, "delta": None})
        self.assertEqual(len(v["segments"]), 1)
        self.assertEqual(v["unpaired_segments"], {"a": 1, "b": 0})
        seg = v["segments"][0]
        self.assertEqual(seg["name"], "hold")
        self.assertAlmostEqual(seg["metrics"]["steady_state_px"]["delta"], 0.5)
        self.assertEqual(seg["metrics"]["settle_time_s"]["delta"], 0.0)
        text = servobench.format_comparison(cmp)
        self.assertIn("compare A (A, paper_sim) with B (B, paper_sim)", text)
        self.assertRegex(text, r"uav0 +hold +converged +converged +1\.50 +1\.50 +0\.3 +0\.8 +2\.00 +2\.00")
        self.assertIn("uav0         solver p50 10.00 -> nan us", text)
        self.assertIn("only_a       only in A", text)
        self.assertIn("only_b       only in B", text)

    def test_compare_refuses_montecarlo_summaries(self):
        with self.assertRaisesRegex(ValueError, "Monte Carlo summary"):
            servobench.compare_metrics({"per_variant": []}, metrics())


class MalformedServerTest(unittest.TestCase):
    def run_bad_reply(self, raw: bytes, exc=ProtocolError, close=False, **client_kw):
        def script(peer):
            st = peer.expect("status")
            peer.send_raw(raw.replace(b"ID", str(st["id"]).encode()))
            if close:
                peer.close()
            else:
                peer.wait_closed()
        with FakeServer(script) as server, connect(server, **client_kw) as c:
            with self.assertRaises(exc) as cm:
                c.status()
        return cm.exception

    def test_not_json(self):
        e = self.run_bad_reply(b"{oops\n")
        self.assertEqual(e.code, "protocol_error")
        self.assertIn("not JSON", e.message)

    def test_not_an_object(self):
        self.assertIn("not an object", self.run_bad_reply(b"[1,2]\n").message)

    def test_no_type(self):
        self.assertIn('"type"', self.run_bad_reply(b'{"id":ID}\n').message)

    def test_nan_is_not_json(self):
        self.run_bad_reply(b'{"type":"status","id":ID,"jobs":[{"job_id":"a","x":NaN}]}\n')

    def test_invalid_utf8(self):
        self.assertIn("UTF-8", self.run_bad_reply(b'{"type":"status","id":ID,"x":"\xff"}\n').message)

    def test_wrong_reply_type(self):
        self.assertIn("expected a 'status' reply", self.run_bad_reply(b'{"type":"list","id":ID,"jobs":[]}\n').message)

    def test_jobs_not_an_array(self):
        self.run_bad_reply(b'{"type":"status","id":ID,"jobs":{}}\n')

    def test_closed_mid_line(self):
        e = self.run_bad_reply(b'{"type":"sta', exc=ConnectionClosed, close=True)
        self.assertIn("closed", e.message)

    def test_line_too_long(self):
        e = self.run_bad_reply(b'{"type":"status","id":ID,"jobs":[],"pad":"' + b"x" * 5000 + b'"}\n',
                               exc=ConnectionClosed, max_line_bytes=1024)
        self.assertIn("longer than 1024", e.message)

    def test_silent_server_times_out(self):
        e = self.run_bad_reply(b"", exc=Timeout, timeout=0.3)
        self.assertIsInstance(e, TimeoutError)

    def test_crlf_blank_lines_and_stray_ids_are_fine(self):
        def script(peer):
            st = peer.expect("status")
            peer.send_raw(b"\r\n\n")
            peer.send({"type": "status", "id": "someone-else", "jobs": []})
            peer.send_raw(b'{"type":"status","id":%d,"jobs":[{"job_id":"a","state":"x"}]}\r\n' % st["id"])
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            self.assertEqual(c.status()[0]["job_id"], "a")

    def test_closing_error_without_id(self):
        def script(peer):
            peer.expect("status")
            peer.error(None, "line_too_long", "line exceeds 4194304 bytes")
            peer.close()
        with FakeServer(script) as server, connect(server) as c:
            with self.assertRaises(ServobenchError) as cm:
                c.status()
            self.assertEqual(cm.exception.code, "line_too_long")
            self.assertIsNone(cm.exception.request_id)
            self.assertTrue(c.closed)

    def test_finished_result_without_metrics(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.reply(s, "result", job_id="j", state="finished", metrics=None)
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            with self.assertRaisesRegex(ProtocolError, "no metrics"):
                job.result()

    def test_accepted_without_job_id(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted")
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            with self.assertRaisesRegex(ProtocolError, "job_id"):
                c.submit(SCENARIO)

    def test_bad_progress(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send({"type": "progress", "id": s["id"], "job_id": "j", "done": "half", "total": 2})
            peer.wait_closed()
        with FakeServer(script) as server, connect(server) as c:
            job = c.submit(SCENARIO)
            with self.assertRaisesRegex(ProtocolError, "progress"):
                job.result()


class NoNumpyTest(unittest.TestCase):
    def test_importing_the_package_does_not_import_numpy(self):
        import subprocess
        import sys
        code = ("import sys, servobench, servobench.env, servobench.controller, servobench.compare; "
                "assert 'numpy' not in sys.modules, 'numpy imported'")
        env = dict(os.environ)
        env["PYTHONPATH"] = os.path.dirname(os.path.dirname(servobench.__file__))
        subprocess.run([sys.executable, "-c", code], check=True, env=env)


if __name__ == "__main__":
    unittest.main()
