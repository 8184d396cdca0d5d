"""The service over a local zenoh network: hsmc sim / learn / router as separate processes,
peers or clients on tcp/127.0.0.1 with per-test ports and multicast scouting off."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hsmc.evaluation.metrics import adjusted_rand  # noqa: E402

from .support import (
    ZFLAGS,
    collect,
    endpoint,
    estimates_by_seq,
    free_port,
    hsmc,
    offline_estimates,
    processes,
    report,
    wait_alive,
    wait_port,
    zsession,
)

zenoh = pytest.importorskip("zenoh")

# the library's short-run target (tests/test_accuracy.py): top level, second half scored;
# this seed measures 1.000 at 12 000 steps
SHORT_RUN_ARI = 0.93


def test_sim_and_learn_processes() -> None:
    """Every published seq gets exactly one estimate, equal to in-process learning of the
    same batches, and the contexts match the truth."""
    steps, batch, seed = 12000, 100, 1
    ep = endpoint(free_port())
    with processes() as procs:
        procs.append(learner := hsmc("learn", "-l", ep, *ZFLAGS, "--max-samples", str(steps)))
        with zsession(ep) as s, s.declare_subscriber("hsmc/robot1/estimates") as sub:
            wait_alive(s, "hsmc/_alive/learner/*")
            procs.append(
                sim := hsmc(
                    "sim",
                    "-e",
                    ep,
                    *ZFLAGS,
                    "--agent",
                    "robot1",
                    "--steps",
                    str(steps),
                    "--batch",
                    str(batch),
                    "--max-rate",
                    "--seed",
                    str(seed),
                )
            )
            msgs = collect(sub, lambda m: len(m) >= steps // batch, timeout=60)
        rep = report(learner, 60)
        report(sim, 30)
    est = estimates_by_seq(msgs)
    assert sorted(est) == list(range(steps))
    assert all(enc.startswith("application/protobuf;hsmc.EstimateBatch") for _, _, enc in msgs)
    assert rep["agents"]["robot1"]["stream"]["samples"] == steps
    assert rep["agents"]["robot1"]["stream"]["dropped"] == 0
    c, ref_ctx, ref_states = offline_estimates("translate5", seed, steps, batch)
    live_ctx = np.array([est[i]["contexts"] for i in range(steps)])
    np.testing.assert_array_equal(live_ctx, ref_ctx)
    np.testing.assert_array_equal([est[i]["state"] for i in range(steps)], ref_states)
    h = steps // 2
    aris = [adjusted_rand(c.config[h:], live_ctx[h:, lv]) for lv in range(ref_ctx.shape[1])]
    assert aris[-1] >= SHORT_RUN_ARI, aris


def test_plain_json_publisher_gets_json_back() -> None:
    """A publisher using only zenoh and json (no hsmc code) gets JSON estimates, one per
    sample, with the contract's field names -- typed and untyped (zenoh/bytes) payloads."""
    ep = endpoint(free_port())
    n = 1200
    rng = np.random.default_rng(0)
    theta = np.clip(np.cumsum(rng.normal(0, 0.3, n)), -1, 1)
    with processes() as procs:
        procs.append(learner := hsmc("learn", "-l", ep, *ZFLAGS, "--max-samples", str(n)))
        with zsession(ep) as s, s.declare_subscriber("hsmc/j1/estimates") as sub:
            wait_alive(s, "hsmc/_alive/learner/*")
            block = zenoh.CongestionControl.BLOCK
            for i in range(n):
                msg = {
                    "seq": i,
                    "t": i * 0.01,
                    "motor": [theta[i]],
                    "sensor": [2.0 / np.cos(theta[i])],
                }
                enc = "application/json" if i % 2 else None  # untyped: sniffed as JSON
                s.put("hsmc/j1/samples", json.dumps(msg), encoding=enc, congestion_control=block)
            msgs = collect(sub, lambda m: len(m) >= n, timeout=60)
        rep = report(learner, 60)
    assert len(msgs) == n
    assert {enc for _, _, enc in msgs} == {"application/json"}
    objs = [json.loads(p) for _, p, _ in msgs]
    assert [o["seq"] for o in objs] == list(range(n))
    assert set(objs[-1]) == {"seq", "t", "state", "contexts", "posterior", "surprise"}
    assert objs[-1]["state"] >= 0 and len(objs[-1]["contexts"]) >= 1  # past the warm-up
    assert rep["agents"]["j1"]["stream"] == {
        **rep["agents"]["j1"]["stream"],
        "malformed": 0,
        "samples": n,
        "gaps": 0,
        "reordered": 0,
    }


def test_two_agents_one_learner_model_query_and_liveliness() -> None:
    """One learner process, two agents: each gets its own learner, estimates, model reply
    and liveliness token."""
    ep = endpoint(free_port())
    steps = 1500
    # --idle-exit (not --max-samples): the learner must still be up for the model query
    learn = ["learn", "-l", ep, *ZFLAGS, "--idle-exit", "3"]
    with processes() as procs:
        procs.append(learner := hsmc(*learn))
        with zsession(ep) as s, s.declare_subscriber("hsmc/*/estimates") as sub:
            wait_alive(s, "hsmc/_alive/learner/*")
            for agent, seed in (("a1", 1), ("a2", 2)):
                sim = ["sim", "-e", ep, *ZFLAGS, "--agent", agent, "--steps", str(steps)]
                procs.append(hsmc(*sim, "--batch", "50", "--rate", "1000", "--seed", str(seed)))
            alive = wait_alive(s, "hsmc/*/alive/**", count=4)  # 2 sims + learner per agent
            assert {"hsmc/a1/alive/sim", "hsmc/a2/alive/learner"} <= set(alive)
            replies = [r.ok for r in s.get("hsmc/*/model", timeout=5.0) if r.ok is not None]
            models = {json.loads(r.payload.to_bytes())["agent"] for r in replies}
            assert models == {"a1", "a2"}
            msgs = collect(sub, lambda m: len(m) >= 2 * steps // 50, timeout=60)
        rep = report(learner, 60)
    per_agent = {
        a: estimates_by_seq([m for m in msgs if m[0] == f"hsmc/{a}/estimates"])
        for a in ("a1", "a2")
    }
    assert {a: len(e) for a, e in per_agent.items()} == {"a1": steps, "a2": steps}
    assert rep["agents"]["a1"]["model"]["n_samples"] == steps
    assert rep["agents"]["a2"]["model"]["n_samples"] == steps


def test_two_learners_behind_a_router() -> None:
    """Clients of one ``hsmc router``: each learner serves only its own agent."""
    rport = free_port()
    rep_ = endpoint(rport)
    steps = 1200
    client = ["-m", "client", "-e", rep_, *ZFLAGS]
    with processes() as procs:
        procs.append(router := hsmc("router", "-l", rep_, *ZFLAGS, "--max-duration", "60"))
        wait_port(rport)
        learners = {
            agent: hsmc(
                "learn",
                *client,
                "--agent",
                agent,
                "--max-samples",
                str(steps),
                "--name",
                f"L-{agent}",
            )
            for agent in ("north", "south")
        }
        procs += learners.values()
        with zsession(rep_, mode="client") as s, s.declare_subscriber("hsmc/*/estimates") as sub:
            wait_alive(s, "hsmc/_alive/learner/*", count=2)
            for seed, agent in enumerate(("north", "south")):
                procs.append(
                    hsmc(
                        "sim",
                        *client,
                        "--agent",
                        agent,
                        "--steps",
                        str(steps),
                        "--batch",
                        "100",
                        "--max-rate",
                        "--seed",
                        str(seed),
                    )
                )
            msgs = collect(sub, lambda m: len(m) >= 2 * steps // 100, timeout=60)
        reps = {a: report(p, 60) for a, p in learners.items()}
        router.terminate()
        assert router.wait(timeout=10) == 0
    for agent in ("north", "south"):
        assert list(reps[agent]["agents"]) == [agent]
        assert reps[agent]["agents"][agent]["stream"]["samples"] == steps
        got = estimates_by_seq([m for m in msgs if m[0] == f"hsmc/{agent}/estimates"])
        missing = sorted(set(range(steps)) - set(got))
        assert not missing, f"{agent}: {len(missing)} missing, first {missing[:3]}"
        assert sorted(got) == list(range(steps))
