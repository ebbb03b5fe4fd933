"""Cost of the calibration analyses against reading their logs, on generated sessions.

Run:  python benchmarks/bench_calibration.py [--repeats N] [--work DIR]

Generates the default stiffness session (3 offsets x 3 pressures, F/T and
RTDE at 125 Hz) and friction session (15 slides) with ``calibration.simlogs``,
then times, alternating, ``repeats`` runs each of

- reading the logs alone (the F/T, TCP and valve specs' ``read()``): the
  floor any analysis of these files pays;
- ``analyse_stiffness`` and ``measure_friction`` on the same specs (reading
  included);
- ``friction_for`` on the written summary (one lookup, table read included);

and prints the medians and the analyses' ratio to the read-only floor.  It
also checks the results against the generated truth (k and μ within 3 %).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.calibration.friction import measure_friction  # noqa: E402
from rotrack.calibration.frictiontable import friction_for, write_friction_table  # noqa: E402
from rotrack.calibration.simlogs import simulate_friction_logs, simulate_stiffness_logs  # noqa: E402
from rotrack.calibration.stiffness import analyse_stiffness  # noqa: E402


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--work", type=Path, default=None, help="folder for the generated sessions (default: a temp dir)")
    args = ap.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_calib_"))
    (work / "stiff").mkdir(parents=True, exist_ok=True)
    (work / "fric").mkdir(parents=True, exist_ok=True)
    st = simulate_stiffness_logs(work / "stiff")
    fr = simulate_friction_logs(work / "fric")

    def read_stiff():
        st.ft.read(), st.tcp.read(), st.pressure.read()

    def read_fric():
        fr.ft.read(), fr.tcp.read(), fr.pressure.read()

    def stiff():
        return analyse_stiffness(st.ft, st.tcp, st.pressure)

    def fric():
        return measure_friction(fr.ft, fr.tcp, pressure_log=fr.pressure, runs=fr.runs)

    res, (runs, summary) = stiff(), fric()
    truth = {(r["offset_mm"], r["pressure_bar"]): r for r in st.truth["rows"]}
    worst_k = max(abs(row[f"k_{a}_N_per_mm"] / truth[(row["offset_mm"], row["pressure_bar"])][f"k_{a}_N_per_mm"] - 1)
                  for _, row in res.table.iterrows() for a in "xyz")
    mu_truth = {r["run"]: r["mu"] for r in fr.truth["runs"]}
    worst_mu = max(abs(r["mu"] / mu_truth[r["run"]] - 1) for _, r in runs.iterrows())
    table = work / "fric" / "friction.csv"
    write_friction_table(summary, table)

    times: dict[str, list[float]] = {k: [] for k in ("read stiffness logs", "analyse_stiffness",
                                                     "read friction logs", "measure_friction", "friction_for")}
    for _ in range(args.repeats):
        times["read stiffness logs"].append(_time(read_stiff))
        times["analyse_stiffness"].append(_time(stiff))
        times["read friction logs"].append(_time(read_fric))
        times["measure_friction"].append(_time(fric))
        times["friction_for"].append(_time(lambda: friction_for(table, surface="high", pressure_bar=0.8)))
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"{k:22s} median {v * 1e3:8.1f} ms  ({args.repeats} runs)")
    print(f"analyse_stiffness / reading its logs: {med['analyse_stiffness'] / med['read stiffness logs']:.2f}")
    print(f"measure_friction / reading its logs:  {med['measure_friction'] / med['read friction logs']:.2f}")
    print(f"checks: {len(res.table)} stiffness rows, worst k error {worst_k * 100:.2f} %; "
          f"{len(runs)} slides, worst mu error {worst_mu * 100:.2f} %")
    return 0 if worst_k < 0.03 and worst_mu < 0.03 else 1


if __name__ == "__main__":
    sys.exit(main())
