"""Issue 11, defect 21: the shipped TLS + access-control config pair (config/router.json5,
config/client.json5) with a throwaway CA made in the test: allowed flows work, a robot
certificate cannot publish estimates for itself or answer model queries (spoofing)."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from hsmc.service.loopback import free_port

zenoh = pytest.importorskip("zenoh")
ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _certs(d: Path) -> None:
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca-key.pem", "-out",
             "ca.pem", "-days", "2", "-subj", "/CN=hsmc-test-ca", cwd=d)
    for cn in ("router", "learner", "robot1"):
        ext = d / f"{cn}.ext"
        ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n"
                       "basicConstraints=CA:FALSE\n"
                       "keyUsage=digitalSignature,keyEncipherment\n"
                       "extendedKeyUsage=serverAuth,clientAuth\n")
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{cn}-key.pem", "-out",
                 f"{cn}.csr", "-subj", f"/CN={cn}", cwd=d)
        _openssl("x509", "-req", "-in", f"{cn}.csr", "-CA", "ca.pem", "-CAkey", "ca-key.pem",
                 "-CAcreateserial", "-out", f"{cn}.pem", "-days", "2", "-extfile", ext.name,
                 cwd=d)


def _config(name: str, d: Path, endpoint: str, cn: str | None = None) -> object:
    conf = zenoh.Config.from_file(str(ROOT / "config" / name))
    tls = "transport/link/tls/"
    conf.insert_json5(tls + "root_ca_certificate", json.dumps(str(d / "ca.pem")))
    if cn is None:  # the router
        conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
        conf.insert_json5(tls + "listen_private_key", json.dumps(str(d / "router-key.pem")))
        conf.insert_json5(tls + "listen_certificate", json.dumps(str(d / "router.pem")))
    else:
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5(tls + "connect_private_key", json.dumps(str(d / f"{cn}-key.pem")))
        conf.insert_json5(tls + "connect_certificate", json.dumps(str(d / f"{cn}.pem")))
    return conf


def _recv_until(sub, pred, timeout: float = 20.0) -> list:
    got, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = sub.try_recv()
        if s is None:
            time.sleep(0.01)
            continue
        got.append((str(s.key_expr), s.payload.to_bytes()))
        if pred(got):
            break
    return got


def test_tls_acl_allowed_flows_work_and_spoofing_is_refused(tmp_path) -> None:
    _certs(tmp_path)
    ep = f"tls/localhost:{free_port()}"
    router = zenoh.open(_config("router.json5", tmp_path, ep))
    try:
        learner = zenoh.open(_config("client.json5", tmp_path, ep, "learner"))
        robot = zenoh.open(_config("client.json5", tmp_path, ep, "robot1"))
        observer = zenoh.open(_config("client.json5", tmp_path, ep, "learner"))
        try:
            samples = learner.declare_subscriber("hsmc/*/samples", zenoh.handlers.FifoChannel(64))
            est_seen = learner.declare_subscriber("hsmc/robot1/estimates",
                                                  zenoh.handlers.FifoChannel(64))
            robot_est = robot.declare_subscriber("hsmc/robot1/estimates",
                                                 zenoh.handlers.FifoChannel(64))
            # the learner's model answers; a robot's spoofed queryable must not
            learner_q = learner.declare_queryable("hsmc/robot1/model")
            robot_q = robot.declare_queryable("hsmc/robot1/model")
            time.sleep(1.0)  # declarations propagate (not an assert)
            for i in range(50):
                robot.put("hsmc/robot1/estimates", b"SPOOF")  # denied: robots never put estimates
                robot.put("hsmc/robot2/samples", b"OTHER")  # denied: not its own agent id
                robot.put("hsmc/robot1/samples", f"sample {i}".encode())  # allowed
                got = _recv_until(samples, lambda g: any(p.startswith(b"sample") for _, p in g),
                                  timeout=0.5)
                if got:
                    break
            got += _recv_until(samples, lambda g: False, timeout=1.0)
            assert any(p.startswith(b"sample") for _, p in got), "allowed flow robot -> learner"
            assert not any(p == b"OTHER" for _, p in got), "robot1 published for robot2"
            learner.put("hsmc/robot1/estimates", b"REAL")  # allowed: learner -> robot
            seen = _recv_until(robot_est, lambda g: any(p == b"REAL" for _, p in g))
            assert any(p == b"REAL" for _, p in seen), "allowed flow learner -> robot"
            # (the robot's own subscriber sees its own put locally: no one else does)
            spoof = _recv_until(est_seen, lambda g: any(p == b"REAL" for _, p in g))
            assert not any(p == b"SPOOF" for _, p in spoof), "a robot published estimates"
            # a model query from another party: only the learner's queryable is reached
            replies = observer.get("hsmc/robot1/model", timeout=5.0)
            while (q := learner_q.try_recv()) is None:
                time.sleep(0.01)
            with q:
                q.reply("hsmc/robot1/model", b"MODEL")
            assert robot_q.try_recv() is None, "the robot's spoofed queryable was reached"
            answers = [r.ok.payload.to_bytes() for r in replies if r.ok is not None]
            assert answers == [b"MODEL"]
        finally:
            observer.close()
            robot.close()
            learner.close()
    finally:
        router.close()
