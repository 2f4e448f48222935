#!/usr/bin/env python3
"""A fault-injecting HTTP proxy in front of a real OpenAI-compatible server.

The LLM tests talk to the real llama.cpp server through this proxy; the first
path segment picks what the proxy does to the traffic:

  /pass/v1/...            forward unchanged
  /slow/v1/...            wait --delay seconds, then forward
  /http500/v1/...         answer 500 without forwarding
  /malformed/v1/...       forward, then cut the JSON reply in half
  /unknown_labels/v1/...  forward, then replace the reply's content with a
                          reading that names an unknown label and executor
  /fixed/v1/...           forward, then replace the content with a valid
                          reading of "Walk to the sofa." (to test caching)

GET /stats returns how many chat requests each mode has seen. Listens on
127.0.0.1 only; prints "PORT <n>" once ready. Exits when stdin closes.
"""
import argparse
import json
import sys
import threading
import time
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

# A reading that names an unknown label and an unknown executor.
BAD = json.dumps({"stages": [{"text": "Walk past the bed and stop at the door", "action": "stop",
                              "target": "unicorn", "executor": "teleporter",
                              "terminal": True}]})

# A reading of "Walk to the sofa." that checks.
FIXED = json.dumps({"stages": [{"text": "Walk to the sofa", "action": "go_to",
                                "target": "sofa", "terminal": True}]})

STATS = {}
LOCK = threading.Lock()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--upstream", required=True)
    ap.add_argument("--delay", type=float, default=4.0)
    args = ap.parse_args()
    upstream = args.upstream.rstrip("/")

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def reply(self, code, body):
            data = body if isinstance(body, bytes) else body.encode()
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_GET(self):
            if self.path == "/stats":
                with LOCK:
                    return self.reply(200, json.dumps(STATS))
            mode, _, rest = self.path.lstrip("/").partition("/")
            try:
                with urllib.request.urlopen(upstream + "/" + rest, timeout=30) as r:
                    return self.reply(r.status, r.read())
            except Exception as e:  # upstream down: say so, as a gateway would
                return self.reply(502, json.dumps({"error": str(e)}))

        def do_POST(self):
            mode, _, rest = self.path.lstrip("/").partition("/")
            with LOCK:
                STATS[mode] = STATS.get(mode, 0) + 1
            body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
            if mode == "http500":
                return self.reply(500, json.dumps({"error": "injected server error"}))
            if mode == "slow":
                time.sleep(args.delay)
            req = json.loads(body or b"{}")
            if mode in ("malformed", "unknown_labels", "fixed"):
                # The real server still answers; only its content is replaced.
                req["max_tokens"] = 1
            out = urllib.request.Request(upstream + "/" + rest, data=json.dumps(req).encode(),
                                         headers={"Content-Type": "application/json"})
            try:
                with urllib.request.urlopen(out, timeout=120) as r:
                    status, data = r.status, r.read()
            except Exception as e:
                return self.reply(502, json.dumps({"error": str(e)}))
            if mode == "malformed":
                return self.reply(status, data[: len(data) // 2])
            if mode in ("unknown_labels", "fixed"):
                v = json.loads(data)
                v["choices"][0]["message"]["content"] = BAD if mode == "unknown_labels" else FIXED
                return self.reply(status, json.dumps(v))
            return self.reply(status, data)

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    print(f"PORT {srv.server_address[1]}", flush=True)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    sys.stdin.read()  # the test harness closes stdin (or dies): stop
    srv.shutdown()


if __name__ == "__main__":
    main()
