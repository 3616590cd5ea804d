"""A local HTTP stand-in for the JHTDB service (127.0.0.1 only), for the contract test.

Serves the client's metadata JSON and answers ``POST /turbulence-svc/values`` the way the
service does (a JSON array of rows), with values computed by a FakeGiverny, and can be
told to answer with an HTTP error. It records every request (path with query, body).
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import numpy as np

META = Path(__file__).parent / "data" / "jhtdb_metadata_isotropic1024coarse.json"


class Stub:
    def __init__(self, fake):
        self.fake = fake
        self.requests: list[dict] = []
        self.fail_with: list[int] = []
        stub = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):  # keep test output clean
                pass

            def _send(self, code, body, ctype="application/json"):
                data = body.encode()
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):
                if self.path.startswith("/meta.json"):
                    self._send(200, META.read_text())
                elif self.path.startswith("/turbulence-svc/cutout/api/local"):
                    q = {k: v[0] for k, v in parse_qs(urlparse(self.path).query).items()}
                    stub.requests.append({"path": self.path, "query": q, "body": ""})
                    if stub.fail_with:
                        code = stub.fail_with.pop(0)
                        self._send(code, json.dumps({"description": [f"stub error {code}"]}))
                        return
                    cube = stub.fake.turb_dataset(stub.fake.dataset, "stub-out", q["token"])
                    i = lambda k: int(q[k])  # noqa: E731
                    ranges = np.array(
                        [
                            [i("xs"), i("xe")],
                            [i("ys"), i("ye")],
                            [i("zs"), i("ze")],
                            [i("ts"), i("te")],
                        ]
                    )
                    strides = np.array([i("stridex"), i("stridey"), i("stridez"), i("stridet")])
                    ds = stub.fake.getCutout(cube, q["function"], ranges, strides)
                    # the service's JSON is xarray's dict form: data_vars/coords with dims, data
                    self._send(200, json.dumps(ds.to_dict(data="list")))
                else:
                    self._send(404, json.dumps({"description": "not found"}))

            def do_POST(self):
                n = int(self.headers.get("Content-Length", 0))
                body = self.rfile.read(n).decode()
                url = urlparse(self.path)
                q = {k: v[0] for k, v in parse_qs(url.query).items()}
                stub.requests.append({"path": self.path, "query": q, "body": body})
                if stub.fail_with:
                    code = stub.fail_with.pop(0)
                    self._send(code, json.dumps({"description": [f"stub error {code}"]}))
                    return
                pts = np.array([[float(c) for c in line.split("\t")] for line in body.split("\n")])
                cube = stub.fake.turb_dataset(stub.fake.dataset, "stub-out", q["authToken"])
                sop = q["sop"]
                df = stub.fake.getData(
                    cube, q["var"], float(q["t"]), q["tint"], q["sint"], sop, pts, verbose=False
                )[0]
                # float32 -> Python float is exact, and so is the way back in the client
                self._send(200, json.dumps(df.to_numpy().astype(float).tolist()))

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.server.server_address[1]
        self.base = f"http://127.0.0.1:{self.port}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()
