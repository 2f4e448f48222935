"""`contextflow serve` from a Python client: every message each way checks
against docs/serve.schema.json."""

import json
import subprocess
import time

import jsonschema
import pytest

from conftest import fixture_sequence


@pytest.fixture(scope="module")
def validator(repo):
    schema = json.loads((repo / "docs" / "serve.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


class Client:
    def __init__(self, cli, repo, validator, *args):
        self.p = subprocess.Popen(
            [cli, "serve", *args], cwd=repo, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
        )
        self.validator = validator
        self.events = []
        self.n = 0

    def send(self, msg):
        self.n += 1
        msg = {"id": self.n, **msg}
        self.validator.validate(msg)
        self.p.stdin.write(json.dumps(msg) + "\n")
        self.p.stdin.flush()
        while True:
            line = self.p.stdout.readline()
            assert line, "the server closed its output"
            reply = json.loads(line)
            self.validator.validate(reply)
            if "event" in reply:
                self.events.append(reply)
                continue
            assert reply["id"] == self.n
            return reply

    def close(self):
        self.p.stdin.close()
        assert self.p.wait(timeout=30) == 0, self.p.stderr.read()


def test_a_session_over_stdio_checks_against_the_schema(cli, repo, validator):
    c = Client(cli, repo, validator)
    wf, packets = fixture_sequence("normal_progress.json")
    # The server reads contract files inside its project root only.
    opened = c.send({"op": "open", "workflow": str(wf.relative_to(repo)), "explain": True})
    assert opened["ok"] and opened["port"][0]["call"] == "start"
    rows = [c.send({"op": "decide", "session": opened["session"], "step": s, "packet": p}) for s, p in packets]
    assert rows[-1]["stop"] is True
    obs = c.send({"op": "open", "mode": "observations", "latency": 0,
                  "instruction": "Walk out of the bedroom and stop at the sink."})
    r = c.send({"op": "step", "session": obs["session"], "step": 0,
                "observation": {"region": "hallway", "detections": [{"label": "door", "distance": 1.0, "confidence": 0.9}]},
                "report": {"status": "running", "progress": 0.5}})
    assert r["decided"] is True
    # Errors check against the schema too.
    bad = c.send({"op": "decide", "session": opened["session"], "step": 1, "packet": {"region": "kitchn"}})
    assert bad["ok"] is False and bad["error"]["help"] == "did you mean `kitchen`?"
    assert c.send({"op": "status"})["sessions"] == [opened["session"], obs["session"]]
    assert c.send({"op": "close", "session": obs["session"]})["ok"]
    c.close()


def test_a_reload_event_checks_against_the_schema(cli, repo, validator, project_copy):
    rules = project_copy / "rules" / "default.yaml"
    c = Client(cli, repo, validator, "--root", str(project_copy), "--watch", "--poll-ms", "20")
    c.send({"op": "status"})
    rules.write_text(rules.read_text().replace("  - id: handoff\n", "  - id: handoff_2\n"))
    deadline = time.monotonic() + 20
    while not c.events and time.monotonic() < deadline:
        time.sleep(0.02)
        c.send({"op": "status"})
    assert c.events and c.events[0]["outcome"] == "swapped"
    assert c.send({"op": "status"})["rules"] == c.events[0]["rules"]
    c.close()


def test_tcp_hello_refusals_and_closing_check_against_the_schema(cli, repo, validator, tmp_path):
    import socket

    token_file = tmp_path / "token"
    p = subprocess.Popen(
        [cli, "serve", "--listen", "127.0.0.1:0", "--token-file", str(token_file),
         "--idle-timeout-ms", "300", "--trace-dir", str(tmp_path / "traces")],
        cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        listening = json.loads(p.stdout.readline())
        validator.validate(listening)
        host, port = listening["address"].rsplit(":", 1)
        token = token_file.read_text().strip()
        with socket.create_connection((host, int(port)), timeout=30) as s:
            f = s.makefile("rw")

            def send(msg):
                validator.validate(msg)
                f.write(json.dumps(msg) + "\n")
                f.flush()
                reply = json.loads(f.readline())
                validator.validate(reply)
                return reply

            assert send({"id": 1, "op": "hello", "token": token})["ok"]
            refused = send({"id": 2, "op": "open", "workflow": "/etc/passwd"})
            assert refused["error"]["code"] == "refused"
            assert "root:" not in json.dumps(refused)
            opened = send({"id": 3, "op": "open", "workflow": "contracts/examples/sink_trace.cf",
                           "trace": "run.jsonl"})
            assert opened["ok"] and (tmp_path / "traces" / "run.jsonl").is_file()
            again = send({"id": 4, "op": "open", "session": "t2",
                          "workflow": "contracts/examples/sink_trace.cf", "trace": "run.jsonl"})
            assert again["error"]["code"] == "refused" and "never overwritten" in again["error"]["message"]
            closed = json.loads(f.readline())
            validator.validate(closed)
            assert closed == {"event": "closed", "reason": "idle", "message": "no message for 300 ms"}
        with socket.create_connection((host, int(port)), timeout=30) as s:
            f = s.makefile("rw")
            f.write(json.dumps({"id": 1, "op": "status"}) + "\n")
            f.flush()
            denied = json.loads(f.readline())
            validator.validate(denied)
            assert denied["error"]["code"] == "unauthenticated"
            assert f.readline() == ""
    finally:
        p.kill()
        p.wait()
