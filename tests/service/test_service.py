"""The service over a local zenoh network: hsmc sim / learn / router as separate processes,
peers or clients on tcp/127.0.0.1 with per-test ports and multicast scouting off."""

from __future__ import annotations

import json

import numpy as np
import zenoh

from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import WallWorld, preset

ZFLAGS = ["--no-multicast-scouting"]

# the library's short-run target (tests/evaluation/test_accuracy.py): top level, second
# half scored; this seed measures 1.000 at 12 000 steps
SHORT_RUN_ARI = 0.93


def test_sim_and_learn_processes(endpoint, zsession, procs, start_sim, start_learn, collect,
                                 wait_alive, estimates_by_seq, offline_by_seq) -> None:
    """Every published seq gets exactly one estimate, equal to in-process learning of the
    same batches, and the contexts match the truth."""
    steps, batch, seed = 12000, 100, 1
    learner = start_learn(endpoint, "--max-samples", str(steps))
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/robot1/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        sim = start_sim(endpoint, "robot1", steps, batch=batch, seed=seed)
        msgs = collect(sub, lambda m: len(m) >= steps // batch, timeout=60)
    rep = procs.report(learner, 60)
    procs.report(sim, 30)
    est = estimates_by_seq(msgs)
    assert sorted(est) == list(range(steps))
    assert all(enc.startswith("application/protobuf;hsmc.EstimateBatch") for _, _, enc in msgs)
    assert rep["agents"]["robot1"]["stream"]["samples"] == steps
    assert rep["agents"]["robot1"]["stream"]["dropped"] == 0
    assert est == offline_by_seq("translate5", seed, steps, batch)
    truth = WallWorld(preset("translate5"), seed=seed).step(steps).config
    live_ctx = np.array([est[i]["contexts"] for i in range(steps)])
    h = steps // 2
    aris = [adjusted_rand(truth[h:], live_ctx[h:, lv]) for lv in range(live_ctx.shape[1])]
    assert aris[-1] >= SHORT_RUN_ARI, aris


def test_plain_json_publisher_gets_json_back(endpoint, zsession, procs, start_learn, collect,
                                             wait_alive) -> None:
    """A publisher using only zenoh and json (no hsmc code) gets JSON estimates, one per
    sample, with the contract's field names -- typed and untyped (zenoh/bytes) payloads."""
    n = 1200
    rng = np.random.default_rng(0)
    theta = np.clip(np.cumsum(rng.normal(0, 0.3, n)), -1, 1)
    learner = start_learn(endpoint, "--max-samples", str(n))
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/j1/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        block = zenoh.CongestionControl.BLOCK
        for i in range(n):
            msg = {"seq": i, "t": i * 0.01, "motor": [theta[i]],
                   "sensor": [2.0 / np.cos(theta[i])]}
            enc = "application/json" if i % 2 else None  # untyped: sniffed as JSON
            s.put("hsmc/j1/samples", json.dumps(msg), encoding=enc, congestion_control=block)
        msgs = collect(sub, lambda m: len(m) >= n, timeout=60)
    rep = procs.report(learner, 60)
    assert len(msgs) == n
    assert {enc for _, _, enc in msgs} == {"application/json"}
    objs = [json.loads(p) for _, p, _ in msgs]
    assert [o["seq"] for o in objs] == list(range(n))
    assert set(objs[-1]) == {"seq", "t", "state", "contexts", "posterior", "surprise"}
    assert objs[-1]["state"] >= 0 and len(objs[-1]["contexts"]) >= 1  # past the warm-up
    stream = rep["agents"]["j1"]["stream"]
    assert stream == {**stream, "malformed": 0, "samples": n, "gaps": 0, "reordered": 0}


def test_two_agents_one_learner_model_query_and_liveliness(
        endpoint, zsession, procs, start_sim, start_learn, collect, wait_alive,
        estimates_by_seq) -> None:
    """One learner process, two agents: each gets its own learner, estimates, model reply
    and liveliness token."""
    steps = 1500
    # --idle-exit (not --max-samples): the learner must still be up for the model query
    learner = start_learn(endpoint, "--idle-exit", "3")
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/*/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        for agent, seed in (("a1", 1), ("a2", 2)):
            start_sim(endpoint, agent, steps, "--rate", "1000", batch=50, seed=seed)
        alive = wait_alive(s, "hsmc/*/alive/**", count=4)  # 2 sims + learner per agent
        assert {"hsmc/a1/alive/sim", "hsmc/a2/alive/learner"} <= set(alive)
        replies = [r.ok for r in s.get("hsmc/*/model", timeout=5.0) if r.ok is not None]
        models = {json.loads(r.payload.to_bytes())["agent"] for r in replies}
        assert models == {"a1", "a2"}
        msgs = collect(sub, lambda m: len(m) >= 2 * steps // 50, timeout=60)
    rep = procs.report(learner, 60)
    per_agent = {a: estimates_by_seq([m for m in msgs if m[0] == f"hsmc/{a}/estimates"])
                 for a in ("a1", "a2")}
    assert {a: len(e) for a, e in per_agent.items()} == {"a1": steps, "a2": steps}
    assert rep["agents"]["a1"]["model"]["n_samples"] == steps
    assert rep["agents"]["a2"]["model"]["n_samples"] == steps


def test_two_learners_behind_a_router(endpoint, zsession, procs, start_sim, start_learn,
                                      collect, wait_alive, wait_port,
                                      estimates_by_seq) -> None:
    """Clients of one ``hsmc router``: each learner serves only its own agent."""
    steps = 1200
    client = ["-m", "client", "-e", endpoint]
    router = procs.start("router", "-l", endpoint, *ZFLAGS, "--max-duration", "60")
    wait_port(int(endpoint.rsplit(":", 1)[1]))
    learners = {agent: start_learn(None, *client, "--agent", agent, "--max-samples",
                                   str(steps), "--name", f"L-{agent}")
                for agent in ("north", "south")}
    with zsession(endpoint, mode="client") as s, s.declare_subscriber("hsmc/*/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*", count=2)
        for seed, agent in enumerate(("north", "south")):
            start_sim(endpoint, agent, steps, "-m", "client", seed=seed)
        msgs = collect(sub, lambda m: len(m) >= 2 * steps // 100, timeout=60)
    reps = {a: procs.report(p, 60) for a, p in learners.items()}
    router.terminate()
    assert router.wait(timeout=10) == 0
    for agent in ("north", "south"):
        assert list(reps[agent]["agents"]) == [agent]
        assert reps[agent]["agents"][agent]["stream"]["samples"] == steps
        got = estimates_by_seq([m for m in msgs if m[0] == f"hsmc/{agent}/estimates"])
        missing = sorted(set(range(steps)) - set(got))
        assert not missing, f"{agent}: {len(missing)} missing, first {missing[:3]}"
        assert sorted(got) == list(range(steps))
