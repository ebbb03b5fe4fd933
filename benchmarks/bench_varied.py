"""Error distributions of `process_experiment` over many *varied* generated experiments.

Run:  python benchmarks/bench_varied.py [--n 100] [--start 0] [--workers 1] [--out benchmarks/out]

Each seed k draws a different experiment with ``ExperimentSpec.random(k)``
(physics, staircase, look, features, fps, codec, resolution, clock offset,
log formats: docs/simulate.md), renders it, runs ``process_experiment`` on
it and scores the result against ``truth.json``.  Every experiment runs in
its own process (a crash, a hang -- ``--timeout`` -- or an exception fails
that experiment only; it is counted and listed with a one-line reason).

Reported per error: how many experiments it applies to, the distribution
of its absolute value (median, 90th and 95th percentile, max), the share
exactly right / within a tolerance, and the worst case with its seed:

- onset frame, flip-out frame (detected - truth; plus missed / spurious);
- flip-out angle: θ on the detected flip-out frame - θ on the true last
  held frame; θ at the slip (when events.json carries ``theta_at_slip_deg``)
  - the model's angle at the slip instant, and whether the stated ± (2 ×
  ``theta_at_slip_uncertainty_deg``) covers that error;
- onset: for one more than a frame off, whether the truth lies in the
  reported range ``[earliest_frame, frame]`` (a crossing not seen);
- rest angle: per plateau seen in the video, detected - the settled θ;
- sync offset: found ``video_start`` - the true one, per sync mode (a fixed
  one is given to the pipeline, so only ``auto`` and ``metadata`` can err);
  for ``auto`` also whether the stated ± covers the error;
- θ per frame: RMSE and max |error| over the tracked held frames, frames
  tracked more than 2° off ("wrong"), coverage (tracked / held frames with
  every dot visible).

Writes ``varied.csv`` (one row per experiment) and ``varied.json`` (the
summary, the failures, every row, the command and the git revision) into
``--out``; each experiment's row is also appended to ``varied-rows.jsonl``
as soon as it is done, and ``--resume`` reuses the rows found there (a long
run can be stopped and continued).  Timings depend on the machine's load;
the errors do not.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime as dt
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: error -> (tolerance counted as "within", unit)
TOLERANCES = {
    "onset_frame_err": (1, "frames"),
    "flipout_frame_err": (1, "frames"),
    "flipout_theta_err_deg": (1.0, "deg"),
    "slip_theta_err_deg": (1.0, "deg"),
    "rest_err_deg": (0.5, "deg"),
    "rest_err_max_deg": (0.5, "deg"),
    "sync_err_auto_s": (0.010, "s"),
    "sync_err_metadata_s": (0.001, "s"),
    "theta_rmse_deg": (0.2, "deg"),
    "theta_max_err_deg": (1.0, "deg"),
    "wrong_tracked": (0, "frames"),
    "coverage_miss": (0.05, "share"),
}


#: A frame interval in which the object turned more than this (deg) counts as fast in the sd check.
FAST_STEP_DEG = 1.0


# --------------------------------------------------------------------------- one experiment (child process)


def describe(spec) -> dict:
    """What was drawn, in a few columns."""
    s = spec.scene
    look = ""
    if s.lookalikes:
        la = s.lookalikes[0]
        look = "while_hidden" if la.shown_s else ("beside" if la.attached else "rig")
    outcome = "fast" if spec.final_ramp_s is not None else "staircase"
    return {
        "width": s.width, "height": s.height, "fps": spec.fps, "vfr": spec.vfr_jitter > 0, "codec": spec.codec,
        "dots": s.n_markers, "colour": spec.markers_colour, "fingers": s.fingers or "none",
        "texture": s.texture.kind if s.texture else "none", "lookalike": look or "none",
        "occlusion": bool(spec.occlusions_s), "ft_log": spec.ft_log is not None, "sync": spec.sync,
        "iso_logs": spec.log_epoch is not None, "final_step": outcome, "levels": len(spec.pressures_bar),
        "direction": 1 if spec.bias_torque_N_mm >= 0 else -1,
    }


def score(truth, res, spec) -> dict:
    """Errors of one processed experiment against its truth."""
    import numpy as np
    import pandas as pd

    out: dict = {"n_frames": truth.n_frames, "truth_onset": truth.onset_frame, "truth_flipout": truth.flipout_frame}
    ev = json.loads(Path(res.events_json).read_text(encoding="utf-8"))   # the file format, whatever the Python types
    on, fl = ev.get("onset"), ev.get("flipout")
    out["det_onset"] = on["frame"] if on else None
    out["det_flipout"] = fl["frame"] if fl else None
    for key, t, d in (("onset", truth.onset_frame, out["det_onset"]), ("flipout", truth.flipout_frame, out["det_flipout"])):
        out[f"{key}_frame_err"] = (d - t) if (t is not None and d is not None) else None
        out[f"{key}_missed"] = t is not None and d is None
        out[f"{key}_spurious"] = t is None and d is not None
    out["flipout_theta_err_deg"] = (
        fl["theta_deg"] - truth.flipout_theta_deg if (fl and truth.flipout_theta_deg is not None) else None)
    at_slip = fl.get("theta_at_slip_deg") if fl else None
    out["slip_theta_err_deg"] = (at_slip - truth.slip_theta_deg
                                 if (at_slip is not None and truth.slip_theta_deg is not None) else None)
    # the stated uncertainties: does the 95 % interval (2 standard uncertainties) hold the truth?
    sd = fl.get("theta_at_slip_uncertainty_deg") if fl else None
    out["slip_theta_sd_deg"] = sd
    out["slip_theta_covered"] = (bool(abs(out["slip_theta_err_deg"]) <= 2.0 * sd)
                                 if (out["slip_theta_err_deg"] is not None and sd is not None) else None)
    # an onset whose crossing was not seen carries the range [earliest_frame, frame]
    out["onset_earliest"] = on.get("earliest_frame") if on else None
    out["onset_bracketed"] = (bool(out["onset_earliest"] <= truth.onset_frame <= on["frame"])
                              if (on and truth.onset_frame is not None and out["onset_earliest"] is not None) else None)
    # rest angles: match detected plateaus to true ones by overlap on the log clock
    origin = truth.log_clock_origin_posix_s or 0.0
    errs, matched = [], 0
    seen = [p for p in truth.plateaus if p["settled_in_video"]]
    for p in seen:
        a, b = origin + p["start_log_s"], origin + p["end_log_s"]
        best = None
        for r in ev.get("rest_angles", []):
            ov = min(b, r["end_s"]) - max(a, r["start_s"])
            if ov > 0.5 * (b - a) and (best is None or ov > best[0]):
                best = (ov, r)
        if best is not None:
            matched += 1
            errs.append(best[1]["theta_deg"] - p["theta_settled_deg"])
    out["rest_plateaus"] = len(seen)
    out["rest_matched"] = matched
    out["rest_errs_deg"] = errs
    out["rest_err_max_deg"] = max(errs, key=abs) if errs else None
    # sync
    err = None if res.video_start_s is None else res.video_start_s - truth.expected_video_start_s
    out["sync_err_s"] = err
    out["sync_err_auto_s"] = err if spec.sync == "auto" else None
    out["sync_err_metadata_s"] = err if spec.sync == "metadata" else None
    if res.sync is not None:
        stated = getattr(res.sync, "half_width_s", res.sync.uncertainty_s)  # the printed ± (95 %)
        out["sync_stated_s"] = stated
        out["sync_covered"] = bool(abs(err) <= stated)
    # θ per frame
    th = pd.read_csv(res.theta_csv).merge(truth.theta, on="frame", suffixes=("", "_true"))
    held = th["held"].to_numpy(bool)
    tracked = held & (th["status"] == "tracked").to_numpy()
    e = (th["theta_deg"] - th["theta_deg_true"]).to_numpy()[tracked]
    visible = held & (th["dots_visible"] == spec.scene.n_markers).to_numpy()
    out["theta_rmse_deg"] = float(np.sqrt(np.mean(e**2))) if e.size else None
    out["theta_max_err_deg"] = float(np.abs(e).max()) if e.size else None
    out["wrong_tracked"] = int((np.abs(e) > 2.0).sum())
    out["coverage"] = float(tracked.sum() / visible.sum()) if visible.sum() else None
    out["coverage_miss"] = None if out["coverage"] is None else max(0.0, 1.0 - out["coverage"])
    # the stated theta_sd_deg against the error (docs/theta-csv.md: every tracked frame within 4 sd), split by
    # how far the object turned in that frame interval (codecs and blur lag behind a fast turn)
    sd = th["theta_sd_deg"].to_numpy()[tracked]
    step = th["theta_deg_true"].diff().abs().to_numpy()[tracked]
    z = np.abs(e) / sd
    fast = step > FAST_STEP_DEG
    out["theta_beyond_4sd"] = int((z > 4.0).sum())
    out["theta_max_z"] = float(np.nanmax(z)) if z.size else None
    out["z_frames"] = [int((~fast).sum()), int(fast.sum())]
    out["z_beyond_4sd"] = [int((z[~fast] > 4.0).sum()), int((z[fast] > 4.0).sum())]
    out["z_beyond_2sd"] = [int((z[~fast] > 2.0).sum()), int((z[fast] > 2.0).sum())]
    if z.size:
        w = int(np.nanargmax(z))
        out["theta_worst_z"] = {"frame": int(th["frame"].to_numpy()[tracked][w]), "err_deg": float(e[w]),
                                "sd_deg": float(sd[w]), "step_deg": float(step[w])}
    return out


def run_one(seed: int, work: Path, budget: float, keep: bool) -> dict:
    from rotrack.analysis.pipeline import process_experiment
    from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
    from rotrack.validate import one_line

    rec: dict = {"seed": seed}
    folder = work / f"seed-{seed}"
    stage = "draw"
    try:
        t = time.perf_counter()
        spec = ExperimentSpec.random(seed, max_pixel_frames=budget)
        rec.update(describe(spec))
        stage = "generate"
        t1 = time.perf_counter()
        truth = simulate_experiment(folder, spec)
        stage = "process"
        t2 = time.perf_counter()
        res = process_experiment(folder, recording=False)
        t3 = time.perf_counter()
        stage = "score"
        rec.update(score(truth, res, spec))
        rec.update(draw_s=round(t1 - t, 2), generate_s=round(t2 - t1, 2), process_s=round(t3 - t2, 2))
    except Exception as exc:  # noqa: BLE001 - every failure is a data point
        rec["failed"] = stage
        rec["reason"] = one_line(f"{type(exc).__name__}: {exc}")[:300]
        if stage == "score":
            rec["traceback"] = one_line(traceback.format_exc()[-600:])
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
    return rec


# --------------------------------------------------------------------------- the campaign (parent)


def _child(seed: int, args) -> dict:
    cmd = [sys.executable, __file__, "--one", str(seed), "--work", str(args.work),
           "--max-pixel-frames", str(args.max_pixel_frames)] + (["--keep"] if args.keep else [])
    t = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"seed": seed, "failed": "timeout", "reason": f"no result within {args.timeout:g} s"}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        tail = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"seed": seed, "failed": "crash", "reason": f"exit {r.returncode}: {tail[:300]}"}
    rec = json.loads(lines[-1])
    rec["wall_s"] = round(time.perf_counter() - t, 2)
    return rec


def _quantiles(values: list[float]) -> dict:
    import numpy as np

    a = np.abs(np.asarray(values, float))
    return {"n": int(a.size), "median": float(np.median(a)), "p90": float(np.percentile(a, 90)),
            "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if "failed" not in r]
    out: dict = {"experiments": len(rows), "processed": len(ok), "failed": len(rows) - len(ok), "errors": {}}
    for key, (tol, unit) in TOLERANCES.items():
        if key == "rest_err_deg":
            pairs = [(r["seed"], e) for r in ok for e in r.get("rest_errs_deg") or []]
        else:
            pairs = [(r["seed"], r[key]) for r in ok if r.get(key) is not None]
        if not pairs:
            out["errors"][key] = {"n": 0, "unit": unit}
            continue
        q = _quantiles([v for _, v in pairs])
        worst = max(pairs, key=lambda p: abs(p[1]))
        q.update(unit=unit, tolerance=tol,
                 exact=sum(1 for _, v in pairs if v == 0) / len(pairs),
                 within=sum(1 for _, v in pairs if abs(v) <= tol + 1e-12) / len(pairs),
                 worst_seed=worst[0], worst_value=worst[1])
        out["errors"][key] = q
    for key in ("onset", "flipout"):
        out[f"{key}_missed"] = [r["seed"] for r in ok if r.get(f"{key}_missed")]
        out[f"{key}_spurious"] = [r["seed"] for r in ok if r.get(f"{key}_spurious")]
    cov = [r for r in ok if r.get("sync_covered") is not None]
    out["sync_auto_covered"] = (sum(r["sync_covered"] for r in cov) / len(cov)) if cov else None
    out["sync_auto_missed"] = [r["seed"] for r in cov if not r["sync_covered"]]
    cov = [r for r in ok if r.get("slip_theta_covered") is not None]
    out["slip_theta_covered"] = (sum(r["slip_theta_covered"] for r in cov) / len(cov)) if cov else None
    out["slip_theta_missed"] = [r["seed"] for r in cov if not r["slip_theta_covered"]]
    late = [r for r in ok if r.get("onset_frame_err") not in (None, 0, 1, -1)]
    out["onset_off_bracketed"] = [(r["seed"], r.get("onset_bracketed")) for r in late]
    zf = [r["z_frames"] for r in ok if r.get("z_frames")]
    z4 = [r["z_beyond_4sd"] for r in ok if r.get("z_frames")]
    z2 = [r["z_beyond_2sd"] for r in ok if r.get("z_frames")]
    out["theta_sd_check"] = {
        "fast_step_deg": FAST_STEP_DEG,
        "frames": [sum(f[0] for f in zf), sum(f[1] for f in zf)],
        "beyond_4sd": [sum(f[0] for f in z4), sum(f[1] for f in z4)],
        "beyond_2sd": [sum(f[0] for f in z2), sum(f[1] for f in z2)],
        "seeds_beyond_4sd": [r["seed"] for r in ok if r.get("theta_beyond_4sd")],
    }
    out["rest_plateaus"] = sum(r.get("rest_plateaus", 0) for r in ok)
    out["rest_matched"] = sum(r.get("rest_matched", 0) for r in ok)
    out["failures"] = [{"seed": r["seed"], "stage": r["failed"], "reason": r["reason"]} for r in rows if "failed" in r]
    return out


def _fmt(v, unit: str) -> str:
    if v is None:
        return "-"
    if unit == "s":
        return f"{v * 1000:.1f} ms"
    if unit == "share":
        return f"{v:.3f}"
    if unit == "frames":
        return f"{v:g}"
    return f"{v:.3f}"


def report(summary: dict) -> str:
    lines = [f"{summary['experiments']} varied experiments: {summary['processed']} processed, "
             f"{summary['failed']} failed", ""]
    head = f"{'error':24} {'n':>4} {'median':>10} {'p90':>10} {'p95':>10} {'max':>10} {'exact':>6} {'within':>14}  worst"
    lines += [head, "-" * len(head)]
    for key, q in summary["errors"].items():
        if not q.get("n"):
            lines.append(f"{key:24} {0:>4}")
            continue
        u = q["unit"]
        lines.append(f"{key:24} {q['n']:>4} {_fmt(q['median'], u):>10} {_fmt(q['p90'], u):>10} "
                     f"{_fmt(q['p95'], u):>10} {_fmt(q['max'], u):>10} {q['exact']:>6.0%} "
                     f"{q['within']:>6.0%} (±{_fmt(q['tolerance'], u)})  seed {q['worst_seed']}: "
                     f"{_fmt(q['worst_value'], u)}")
    lines.append("")
    for key in ("onset", "flipout"):
        lines.append(f"{key}: missed in seeds {summary[f'{key}_missed'] or '-'}; "
                     f"spurious in seeds {summary[f'{key}_spurious'] or '-'}")
    if summary["sync_auto_covered"] is not None:
        lines.append(f"auto sync: the stated ± covers the error in {summary['sync_auto_covered']:.0%} "
                     f"(not in seeds {summary['sync_auto_missed'] or '-'})")
    if summary.get("slip_theta_covered") is not None:
        lines.append(f"θ at slip: the stated ± (2 standard uncertainties) covers the error in "
                     f"{summary['slip_theta_covered']:.0%} (not in seeds {summary['slip_theta_missed'] or '-'})")
    if summary.get("onset_off_bracketed"):
        lines.append("onsets more than 1 frame off, (seed, truth within [earliest_frame, frame]): "
                     + ", ".join(f"({s}, {b})" for s, b in summary["onset_off_bracketed"]))
    sc = summary.get("theta_sd_check")
    if sc and sum(sc["frames"]):
        for k, name in ((0, f"turning <= {sc['fast_step_deg']:g} deg/frame"), (1, f"turning faster")):
            n = sc["frames"][k]
            if n:
                lines.append(f"tracked frames {name}: {n}, error beyond 2 theta_sd_deg {sc['beyond_2sd'][k] / n:.2%}, "
                             f"beyond 4 theta_sd_deg {sc['beyond_4sd'][k] / n:.3%}")
        lines.append(f"seeds with a tracked frame beyond 4 theta_sd_deg: {sc['seeds_beyond_4sd'] or '-'}")
    lines.append(f"rest angles: {summary['rest_matched']} of {summary['rest_plateaus']} plateaus in the videos found")
    if summary["failures"]:
        lines += ["", "failed experiments:"]
        lines += [f"  seed {f['seed']} ({f['stage']}): {f['reason']}" for f in summary["failures"]]
    return "\n".join(lines)


def _git_rev() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="number of experiments (seeds start .. start+n-1)")
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--workers", type=int, default=1, help="experiments at once (each is one process)")
    ap.add_argument("--max-pixel-frames", type=float, default=1.0e9, help="render budget per experiment")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds before an experiment counts as hung")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    ap.add_argument("--work", type=Path, default=None, help="where experiments are written (default: a temp dir)")
    ap.add_argument("--keep", action="store_true", help="keep the generated experiments")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the rows of earlier runs found in OUT/varied-rows.jsonl (same seeds are not rerun)")
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:   # child: one experiment, one JSON line
        print(json.dumps(run_one(args.one, args.work, args.max_pixel_frames, args.keep)))
        return
    args.work = args.work or Path(tempfile.mkdtemp(prefix="rotrack-bench-varied-"))
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.start, args.start + args.n))
    rows_file = args.out / "varied-rows.jsonl"
    done: dict[int, dict] = {}
    if args.resume and rows_file.exists():
        for line in rows_file.read_text(encoding="utf-8").splitlines():
            if line.strip():
                r = json.loads(line)
                done[r["seed"]] = r
    elif rows_file.exists():
        rows_file.unlink()
    rows: list[dict] = [done[s] for s in seeds if s in done]
    todo = [s for s in seeds if s not in done]
    if rows:
        print(f"reusing {len(rows)} rows from {rows_file}")
    t0 = time.perf_counter()
    with cf.ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        futures = {pool.submit(_child, s, args): s for s in todo}
        for i, fut in enumerate(cf.as_completed(futures), 1):
            r = fut.result()
            rows.append(r)
            with open(rows_file, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(r, default=str) + "\n")
            state = f"FAILED ({r['failed']}): {r['reason'][:120]}" if "failed" in r else (
                f"onset {r.get('det_onset')}/{r.get('truth_onset')} flip {r.get('det_flipout')}/{r.get('truth_flipout')} "
                f"rmse {_fmt(r.get('theta_rmse_deg'), 'deg')}")
            print(f"[{i}/{len(todo)}] seed {r['seed']}: {state}", flush=True)
    rows.sort(key=lambda r: r["seed"])
    summary = summarise(rows)
    text = report(summary)
    print()
    print(text)
    meta = {"command": " ".join([Path(sys.executable).name, *sys.argv]), "date": dt.datetime.now().isoformat(timespec="seconds"),
            "git": _git_rev(), "wall_s": round(time.perf_counter() - t0, 1), "cpu_count": os.cpu_count(),
            "max_pixel_frames": args.max_pixel_frames}
    with open(args.out / "varied.json", "w", encoding="utf-8") as fh:
        json.dump({"meta": meta, "summary": summary, "rows": rows}, fh, indent=1, default=str)
    import pandas as pd

    flat = [{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
    pd.DataFrame(flat).to_csv(args.out / "varied.csv", index=False)
    print(f"\nwrote {args.out / 'varied.csv'} and {args.out / 'varied.json'} ({meta['wall_s']:.0f} s)")
    if not args.keep:
        shutil.rmtree(args.work, ignore_errors=True)


if __name__ == "__main__":
    main()
