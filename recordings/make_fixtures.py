"""Regenerate the bundled recordings: ``python recordings/make_fixtures.py``.

Each fixture is 20 000 steps of one preset (seed 0), batches of 100, protobuf samples and
truth on agent ``sim``. The output is byte-reproducible.
"""

from __future__ import annotations

import os
import sys

from hsmc.sim.wall import PRESETS
from hsmc.mcap.synth import write_sim_recording

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> int:
    out = os.path.join(HERE, "fixtures")
    os.makedirs(out, exist_ok=True)
    for name in PRESETS:
        path = os.path.join(out, f"{name}.mcap")
        n = write_sim_recording(path, name, steps=20_000, seed=0, batch=100)
        print(f"{path}: {n} messages, {os.path.getsize(path) / 1e3:.0f} kB", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
