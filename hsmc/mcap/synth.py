"""Write a simulator run straight into an MCAP file (samples + truth, no zenoh).

Why: the bundled fixtures and the tests need recordings that are small, reproducible to the
byte (sim time as log time, no time-based flushes) and identical in layout to what
``hsmc record`` captures from ``hsmc sim``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["write_sim_recording"]


def write_sim_recording(
    path: str,
    scenario: str = "translate5",
    *,
    steps: int = 20_000,
    seed: int = 0,
    batch: int = 100,
    agent: str = "sim",
    encoding: str = "protobuf",
    **overrides: Any,
) -> int:
    """Simulate ``steps`` steps of ``scenario`` and record them; returns messages written.
    ``encoding`` is ``protobuf`` or ``json``; ``overrides`` go to the world preset."""
    from hsmc import __version__
    from hsmc.mcap.channels import RUN_METADATA
    from hsmc.mcap.writer import McapWriter
    from hsmc.sim.wall import WallWorld, preset
    from hsmc.types import SampleBatch, TruthBatch
    from hsmc.wire import (
        JSON_ENCODING,
        SAMPLES_PROTOBUF,
        TRUTH_PROTOBUF,
        encode_samples,
        encode_truth,
        keys,
    )

    if encoding == "protobuf":
        s_enc, t_enc = SAMPLES_PROTOBUF, TRUTH_PROTOBUF
    elif encoding == "json":
        s_enc = t_enc = JSON_ENCODING
    else:
        raise ValueError("encoding must be 'protobuf' or 'json'")
    cfg = preset(scenario, **overrides)
    world = WallWorld(cfg, seed=seed)
    w = McapWriter(path, flush_every=None)
    try:
        w.add_metadata(
            RUN_METADATA,
            {
                "hsmc_version": __version__,
                "scenario": scenario,
                "seed": seed,
                "steps": steps,
                "batch": batch,
                "agent": agent,
                "world": {k: v for k, v in vars(cfg).items()},
                "source": "hsmc.mcap.synth",
            },
        )
        done = 0
        while done < steps:
            c = world.step(min(batch, steps - done))
            done += len(c)
            log_ns = int(round(float(c.t[-1]) * 1e9))
            sb = SampleBatch(seq=c.seq, t=c.t, motor=c.motor, sensor=c.sensor)
            tb = TruthBatch(seq=c.seq, config=c.config, d=c.d, phi=c.phi)
            w.write(keys.key(agent, keys.SAMPLES), encode_samples(sb, s_enc), s_enc, log_ns)
            w.write(keys.key(agent, keys.TRUTH), encode_truth(tb, t_enc), t_enc, log_ns)
    finally:
        w.finish()
    return w.count
