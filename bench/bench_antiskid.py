"""CPU cost of one anti-skid ``update`` (µs per control cycle), per controller, on the fast harness's states.

Run: ``python bench/bench_antiskid.py``. Prints CPU µs per update (process time) and the harness's CPU µs
per simulated frame, then the CPU seconds of one bench cell on each plant (``--plant model`` harness and the
full stack in lockstep), which set the bench's wall time (cells run one per core), for a matrix cell and
two programme cells, for ``default`` and the causal reference. Never run as a test. The
matrix itself is ``rigctl bench antiskid``.
"""

from __future__ import annotations

import time

from rigctl.antiskid import get_controller
from rigctl.campaign.harness import BrakeCase, run_brake
from rigctl.model.similitude import axle_load_t_to_rig_kg, kmh_to_rig_mps


class _Timed:
    def __init__(self, name: str) -> None:
        self.inner = get_controller(name)
        self.name = name
        self.cpu_s = 0.0
        self.calls = 0

    def reset(self, ctx):  # type: ignore[no-untyped-def]
        self.inner.reset(ctx)

    def update(self, state, demand_bar):  # type: ignore[no-untyped-def]
        t0 = time.process_time()
        out = self.inner.update(state, demand_bar)
        self.cpu_s += time.process_time() - t0
        self.calls += 1
        return out


def main() -> None:
    case = BrakeCase(v0_mps=kmh_to_rig_mps(100.0), mass_kg=axle_load_t_to_rig_kg(16.0), mu0=0.14)
    for name in ("none", "wsp", "adhesion", "adhesion-wheelref"):
        c = _Timed(name)
        t0 = time.process_time()
        m, _ = run_brake(case, c)
        total = time.process_time() - t0
        print(
            f"{name:18s} update {1e6 * c.cpu_s / c.calls:6.1f} µs CPU   harness frame {1e6 * total / c.calls:6.1f} µs CPU"
            f"   ({c.calls} cycles, s_stop {m['s_stop_m']:.1f} m)"
        )
    from rigctl.campaign.bench import BenchCell, bench_programme, run_cell

    cells = [BenchCell("mu0.14 100km/h 16t", 100.0, 16.0, 0.14)]
    cells += [c for c in bench_programme() if c.name.startswith(("repeated 0.07", "random 0.05-0.3"))]
    for cell in cells:
        for plant in ("model", "stack"):
            for name in ("default", "reference"):
                t0 = time.process_time()
                r = run_cell(cell, name, plant)
                print(
                    f"one cell ({cell.name}, {name}) on {plant:5s}: {time.process_time() - t0:5.2f} s CPU"
                    f"  (ratio {r.ratio:.3f})"
                )


if __name__ == "__main__":
    main()
