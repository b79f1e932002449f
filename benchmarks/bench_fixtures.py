"""Speed of the in-process simulated fixtures (``qrbp bench fixture PROTOCOL --connect sim:``).

For each protocol: simulated seconds, wall seconds, real-time factor (sim / wall), and where the
time goes per controller tick (controller ``update`` vs simulator ``step`` + ``estimate``). Runs
the flight simulator on the protocol's stand with the MRAC controller (pendulum gain set), exactly
as the CLI does.

Run: ``python benchmarks/bench_fixtures.py [--protocols pendulum-balance pendulum-sine chirp-roll]
[--json]``
"""

from __future__ import annotations

import argparse
import json
import time


class Timed:
    """Wraps an object's method and sums the wall time spent in it."""

    def __init__(self, inner, *names: str):
        self._inner = inner
        self.spent_s = 0.0
        for name in names:
            setattr(self, name, self._wrap(getattr(inner, name)))

    def _wrap(self, fn):
        def call(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.spent_s += time.perf_counter() - t0

        return call

    def __getattr__(self, name):
        return getattr(self._inner, name)


def run_case(protocol: str) -> dict[str, float | str]:
    from bench.fixtures import analysis
    from bench.fixtures.attitude import read_thesis_attitude
    from bench.fixtures.execute import run_in_process
    from bench.fixtures.protocols import Schedule, get_protocol
    from bench.fixtures.sim_setup import SimSetup

    proto = get_protocol(protocol)
    setup = SimSetup(stand=proto.stand)
    sim = Timed(setup.simulator(), "step", "estimate")
    ctrl = Timed(setup.make_controller(), "update", "reset")
    run = run_in_process(
        Schedule.of(proto.plan()), sim, ctrl, read_thesis_attitude, stand=proto.stand
    )
    met = analysis.analyze(run)
    n = max(run.n_ticks, 1)
    return {
        "protocol": protocol,
        "outcome": run.outcome.value,
        "sim_s": run.sim_s,
        "wall_s": run.wall_s,
        "realtime_factor": run.sim_s / run.wall_s,
        "controller_ms_per_tick": 1e3 * ctrl.spent_s / n,
        "simulator_ms_per_tick": 1e3 * sim.spent_s / n,
        "rms_roll_deg": met.rms_deg["roll"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--protocols", nargs="+", default=["pendulum-balance", "pendulum-sine", "chirp-roll"]
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    run_case("step-roll")  # warm-up: numba compilation, imports
    rows = [run_case(p) for p in args.protocols]
    if args.json:
        print(json.dumps(rows))
        return
    print(
        f"{'protocol':<18} {'outcome':<10} {'sim s':>7} {'wall s':>7} {'x real time':>11} {'ctrl ms/tick':>12} {'sim ms/tick':>11}"
    )
    for r in rows:
        print(
            f"{r['protocol']:<18} {r['outcome']:<10} {r['sim_s']:7.1f} {r['wall_s']:7.2f} "
            f"{r['realtime_factor']:11.1f} {r['controller_ms_per_tick']:12.3f} {r['simulator_ms_per_tick']:11.3f}"
        )


if __name__ == "__main__":
    main()
