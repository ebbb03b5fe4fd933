"""The ``rotrack`` command line: parse arguments, build parameters, call a function.

Exit codes: 0 success; 1 ``batch``: some experiment failed (the table says
which); 2 bad input or usage (one line on stderr naming the file or option;
nothing written, an earlier complete output set stays as it was); 3 the
video was truncated or damaged: the frames that decoded were processed and
the outputs are complete for them, the warning says where decoding stopped.

Every command writes through :class:`analysis.outputs.OutputSet`: outputs
checked against the inputs and locked before any work, written as a set,
``run.json`` (or ``<name>.run.json`` beside a named output file) last.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import signal
import sys
import warnings
from pathlib import Path

from rotrack.errors import InputError
from rotrack.validate import fmt_value, one_line

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_TRUNCATED = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors on one line (exit 2), like every other rotrack error."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(EXIT_INPUT, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def _finite(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise ValueError(text)
    return x


def _roi(text: str) -> tuple[int, int, int, int]:
    try:
        vals = tuple(int(round(_finite(v))) for v in text.split(","))
    except (ValueError, OverflowError):
        vals = ()
    if len(vals) != 4 or vals[2] <= 0 or vals[3] <= 0 or min(vals[:2]) < 0 or max(vals) > 100_000:
        raise argparse.ArgumentTypeError(
            f"got {text!r}, expected X,Y,W,H in px with X, Y >= 0 and W, H > 0 (e.g. 400,100,500,500)"
        )
    return vals  # type: ignore[return-value]


def _progress_bar(enabled: bool, desc: str, unit: str = "frame"):
    """A tqdm progress callback and its close (``rotrack.progress``), or (None, no-op) when not enabled."""
    from rotrack.progress import progress_callback

    return progress_callback(bool(enabled), desc, unit=unit)


def _parameters(args: argparse.Namespace) -> dict:
    """The command's options as recorded in run.json (paths as given)."""
    return {k: v for k, v in vars(args).items() if k not in ("func", "quiet") and not callable(v)}


def _warn(lines) -> None:
    for w in lines:
        print(f"rotrack: warning: {one_line(w)}", file=sys.stderr)


def cmd_track(args: argparse.Namespace) -> int:
    from rotrack.analysis.track_run import track_to_folder
    from rotrack.calibration.plane import load_point_map
    from rotrack.tracker.markers import choose_tracking
    from rotrack.tracker.track import TRACK_OPTIONS

    tracking = choose_tracking(
        seed=args.seed,
        seed_frame=args.seed_frame,
        template_px=args.template_px,
        colour=args.colour,
        roi=args.roi,
        n_dots=args.dots,
        max_gap_frames=args.max_gap,
        point_map=load_point_map(args.camera, args.plane),
        names={**TRACK_OPTIONS, "seed": "--seed", "seed_frame": "--seed-frame", "template_px": "--template-px"},
    )
    video = Path(args.video)
    colour_file = [args.colour] if args.colour and Path(args.colour).is_file() else []
    progress, close = _progress_bar(sys.stderr.isatty() and not args.quiet, video.name)
    try:
        run = track_to_folder(video, args.out, tracking, table_format=args.format,
                              inputs=[args.camera, args.plane, *colour_file], parameters=_parameters(args),
                              progress=progress)
    finally:
        close()
    print(run.summary.text())
    print(f"wrote {run.theta_path}, {run.track_json}")
    _warn(run.warnings)
    if run.summary.truncated:
        _warn([run.summary.truncated])
        return EXIT_TRUNCATED
    return EXIT_OK


def cmd_process(args: argparse.Namespace) -> int:
    from rotrack.analysis.pipeline import process_experiment

    res = process_experiment(
        args.experiment,
        out_dir=args.out,
        progress=sys.stderr.isatty() and not args.quiet,  # a bar for the tracking (and the overlay) on a terminal
        recording=not args.no_recording,
        figure_formats=None if args.no_figure else tuple(args.figure_format.split(",")),
        say=lambda s: print(s, file=sys.stderr),
        table_format=args.format,
        overlay=getattr(args, "overlay", False),
    )
    print(res.text())
    if res.overlay is not None:
        print(res.overlay.text())
    _warn(res.warnings)
    return EXIT_TRUNCATED if res.track.truncated else EXIT_OK


def _sample_dir() -> Path:
    """The bundled sample experiment: videos/sample of the source tree, or of the working folder."""
    import rotrack

    checkout = Path(rotrack.__file__).resolve().parents[1]  # the source tree when run from a checkout
    candidates = [checkout / "videos" / "sample", Path.cwd() / "videos" / "sample"]
    for here in candidates:
        if (here / "experiment.toml").is_file():
            return here
    raise InputError(
        f"{candidates[-1]}: the bundled sample is not there (run rotrack demo from the rotrack checkout); "
        "or make an experiment with: rotrack simulate DIR"
    )


def cmd_demo(args: argparse.Namespace) -> int:
    args.experiment = str(_sample_dir())
    if args.out is None:
        args.out = "results/sample"
    return cmd_process(args)


def cmd_model(args: argparse.Namespace) -> int:
    from rotrack.model import FingerParams, format_report
    from rotrack.validate import named

    from rotrack.analysis.manifest import LIMITS
    from rotrack.calibration.logs import FORCE_LIMIT_N
    from rotrack.validate import check_number

    names = {"k_n_N_per_mm": "--k-n", "k_t_N_per_mm": "--k-t", "mu": "--mu", "radius_mm": "--radius-mm",
             "preload_N": "--preload"}
    # the manifest's plausible ranges: 1e308 mm is a typo, not a finger (and would overflow)
    for opt, v, hi in (("--k-n", args.k_n, LIMITS["k_n"]), ("--k-t", args.k_t, LIMITS["k_t"]),
                       ("--mu", args.mu, LIMITS["mu"]), ("--radius-mm", args.radius_mm, LIMITS["radius_mm"]),
                       ("--preload", args.preload, FORCE_LIMIT_N)):
        if v is not None and math.isfinite(v) and abs(v) > hi:
            check_number(opt, v, le=hi)
    with named(names):
        p = FingerParams(args.k_n, args.k_t, args.mu, args.radius_mm)
        report = format_report(p, args.preload)
    print(report)
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from rotrack.analysis.outputs import OutputSet
    from rotrack.analysis.simulate import SAMPLE_SPEC, ExperimentSpec, simulate_experiment
    from rotrack.validate import check_number

    check_number("--seed", args.seed, integer=True, ge=0)
    seed = args.seed  # an int from argparse (check_number's float would round seeds beyond 2**53)
    name = Path(os.path.abspath(args.out)).name
    if args.vary:
        spec = ExperimentSpec.random(seed, name=name)
        what = (f"varied experiment (seed {seed}: {spec.scene.width}x{spec.scene.height}, {spec.fps:g} fps, "
                f"{spec.codec}, {spec.scene.n_markers} {spec.markers_colour} dots, sync {spec.sync})")
    else:
        spec = replace(SAMPLE_SPEC, seed=seed, name=name)
        what = "generated experiment"
    names = ("video.mp4", "pressure.csv", "ft.csv", "experiment.toml", "truth.json")
    with OutputSet(args.out, names=names, command="simulate", parameters=_parameters(args), what="DIR") as outset:
        truth = simulate_experiment(outset.dir, spec)
    angle = "n/a" if truth.flipout_theta_deg is None else f"{truth.flipout_theta_deg:.2f}"
    print(
        f"wrote a {what} to {args.out}: {truth.n_frames} frames, "
        f"onset frame {truth.onset_frame}, flip-out frame {truth.flipout_frame} "
        f"(theta {angle} deg); truth in {Path(args.out) / 'truth.json'}"
    )
    return EXIT_OK


def _xy(text: str) -> tuple[float, float]:
    try:
        x, y = (_finite(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected X,Y in px (e.g. 640,360)") from None
    return x, y


def cmd_calibrate_colour(args: argparse.Namespace) -> int:
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.colour_learn import write_colour_file
    from rotrack.tracker.markers import learn_colour_at

    video = Path(args.video)
    out = Path(args.out)
    with OutputSet.for_files(out, inputs=[video], command="calibrate colour", parameters=_parameters(args)) as outset:
        staged = outset.file(out)  # refuses an output over the input before any work
        check = learn_colour_at(video, at_xy=args.at, frame=args.frame, name=args.name)
        write_colour_file(check.learned, staged,
                          extra={"video": str(video), "frame": args.frame, "pattern_dots": check.n_dots})
    print(check.text())
    print(f"wrote {out} (use: rotrack track VIDEO --colour {out})")
    return EXIT_OK


def _board(text: str) -> tuple[int, int]:
    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected COLSxROWS inner corners (e.g. 9x6)") from None
    return c, r


def _image_inputs(src: list[Path]) -> list[Path]:
    """The files a camera calibration reads: the video, the image files, or the files in an image folder."""
    files = []
    for p in src:
        files += sorted(q for q in p.iterdir() if q.is_file()) if p.is_dir() else [p]
    return files


def cmd_calibrate_camera(args: argparse.Namespace) -> int:
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.camera import calibrate_camera, frames_from_images, frames_from_video

    src = [Path(s) for s in args.source]
    for p in src:
        if not p.exists():
            raise InputError(f"{one_line(str(p))}: no such file or folder")
    with OutputSet.for_files(args.out, inputs=_image_inputs(src), command="calibrate camera",
                             parameters=_parameters(args)) as outset:
        staged = outset.file(args.out)
        if len(src) == 1 and src[0].is_file() and src[0].suffix.lower() not in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
            images, name = frames_from_video(src[0], max_frames=args.max_frames), str(src[0])
        else:
            images, name = frames_from_images(src[0] if len(src) == 1 and src[0].is_dir() else src), ", ".join(map(str, src))
        cam = calibrate_camera(images, board=args.board, square_mm=args.square_mm, source=name)
        cam.to_json(staged)
    print(
        f"camera from {cam.n_views_used} views ({cam.n_views_skipped} without the board skipped): "
        f"fx {cam.fx:.1f}, fy {cam.fy:.1f}, cx {cam.cx:.1f}, cy {cam.cy:.1f} px, "
        f"distortion {', '.join(f'{d:.4f}' for d in cam.dist_coeffs)}; reprojection RMS {cam.rms_px:.3f} px"
    )
    print(f"wrote {args.out}")
    return EXIT_OK


def cmd_calibrate_plane(args: argparse.Namespace) -> int:
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.camera import CameraModel
    from rotrack.calibration.plane import plane_from_ellipse, plane_from_points, read_plane_points
    from rotrack.tracker.video import read_frame

    if not args.points and not args.video:
        raise InputError("calibrate plane: give --points FILE, or --video VIDEO for the object's outline")
    inputs = [args.points or args.video, args.camera]
    with OutputSet.for_files(args.out, inputs=inputs, command="calibrate plane", parameters=_parameters(args)) as outset:
        staged = outset.file(args.out)
        cam = CameraModel.from_json(args.camera) if args.camera else None
        if args.points:
            img, mm = read_plane_points(args.points)
            pl = plane_from_points(img, mm, camera=cam, source=str(args.points))
        else:
            image = read_frame(Path(args.video), args.frame)
            pl = plane_from_ellipse(image, near_xy=args.near, radius_mm=args.radius_mm, centre_xy=args.centre,
                                    camera=cam, source=f"{args.video} frame {args.frame}")
        pl.to_json(staged)
    print(
        f"plane map ({pl.method}, {pl.n_points} points, units {pl.units}): tilt {fmt_value(pl.tilt_deg, '.1f', ' deg')}, "
        f"residual RMS {fmt_value(pl.residual_rms, '.3g', ' ' + pl.units)}"
    )
    print(f"wrote {args.out} (use: rotrack track VIDEO --plane {args.out})")
    return EXIT_OK


def _spec_inputs(spec) -> list[Path]:
    """The files a calibration.toml names (and the toml itself)."""
    files = [spec.path, spec.ft.path, spec.tcp.path, spec.runs]
    if hasattr(spec.pressure, "path"):
        files.append(spec.pressure.path)
    return [Path(f) for f in files if f is not None]


def _png(path, what: str = "--png") -> Path:
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise InputError(f"{what} {one_line(str(p))}: expected a file name ending in .png")
    return p


def cmd_calibrate_stiffness(args: argparse.Namespace) -> int:
    from rotrack.analysis.calibspec import load_calibration_spec
    from rotrack.analysis.figures import plot_stiffness
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.fingertable import write_finger_table
    from rotrack.calibration.stiffness import analyse_stiffness, read_stiffness_runs

    spec = load_calibration_spec(args.spec)
    out = Path(args.out)
    png = _png(args.png if args.png else out.with_suffix(".png"))
    with OutputSet.for_files(out, inputs=_spec_inputs(spec), command="calibrate stiffness",
                             parameters=_parameters(args)) as outset:
        staged = {"table": outset.file(out), "png": outset.file(png, what="--png")}
        if args.rrd:
            staged["rrd"] = outset.file(args.rrd, what="--rrd")
        runs = read_stiffness_runs(spec.runs) if spec.runs else None
        result = analyse_stiffness(spec.ft, spec.tcp, spec.pressure, params=spec.stiffness, runs=runs)
        for note in result.warnings:
            outset.warn(note)
        table = result.table
        plot_stiffness(table, staged["png"])
        if args.rrd:
            from rotrack.analysis.viewer import write_stiffness_recording

            write_stiffness_recording(staged["rrd"], table)
        write_finger_table(table, staged["table"])
    _warn(result.warnings)
    written = [str(out), str(png)] + ([str(args.rrd)] if args.rrd else [])
    offs = sorted(table["offset_mm"].unique())
    print(
        f"finger table: {len(table)} rows, offsets {', '.join(f'{o:g}' for o in offs)} mm, "
        f"pressures {table['pressure_bar'].min():g}-{table['pressure_bar'].max():g} bar; "
        f"k_x {table['k_x_N_per_mm'].min():.3g}-{table['k_x_N_per_mm'].max():.3g}, "
        f"k_y {table['k_y_N_per_mm'].min():.3g}-{table['k_y_N_per_mm'].max():.3g}, "
        f"k_z {table['k_z_N_per_mm'].min():.3g}-{table['k_z_N_per_mm'].max():.3g} N/mm; "
        f"preload {table['preload_N'].min():.3g}-{table['preload_N'].max():.3g} N"
    )
    print("wrote " + ", ".join(written))
    return EXIT_OK


def cmd_calibrate_friction(args: argparse.Namespace) -> int:
    from rotrack.analysis.calibspec import load_calibration_spec
    from rotrack.analysis.figures import plot_friction
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.friction import measure_friction, read_friction_runs, write_friction_table

    spec = load_calibration_spec(args.spec)
    out = Path(args.out)
    png = _png(args.png if args.png else out.with_suffix(".png"))
    runs_out = out.with_name(out.stem + "_runs.csv")
    with OutputSet.for_files(out, inputs=_spec_inputs(spec), command="calibrate friction",
                             parameters=_parameters(args)) as outset:
        staged = {"table": outset.file(out), "runs": outset.file(runs_out), "png": outset.file(png, what="--png")}
        runs = read_friction_runs(spec.runs) if spec.runs else None
        per_run, summary = measure_friction(spec.ft, spec.tcp, params=spec.friction, pressure_log=spec.pressure,
                                            runs=runs)
        plot_friction(summary, staged["png"], reference_mu=None)
        write_friction_table(per_run, staged["runs"])
        write_friction_table(summary, staged["table"])
    print(
        f"friction: {len(per_run)} slide(s) in {len(summary)} parameter set(s); "
        f"mu {summary['mu'].min():.3f}-{summary['mu'].max():.3f}, "
        f"stick stiffness k_y {summary['k_y_N_per_mm'].min():.3g}-{summary['k_y_N_per_mm'].max():.3g} N/mm"
    )
    print(f"wrote {out}, {runs_out}, {png}")
    return EXIT_OK


def cmd_batch(args: argparse.Namespace) -> int:
    from rotrack.analysis.campaign import campaign_dir, run_campaign
    from rotrack.analysis.outputs import read_run_record

    progress, close = _progress_bar(sys.stderr.isatty() and not args.quiet, "experiments", "experiment")
    try:
        report, summary = run_campaign(
            args.root,
            out=args.campaign_out,
            workers=args.workers,
            force=args.force,
            scheduler=args.scheduler,
            batch_out=args.out,
            progress=progress,
            formats=args.figure_format,
        )
    finally:
        close()
    print(report.table())
    campaign = campaign_dir(args.root, args.campaign_out)
    print(f"campaign summary: {len(summary)} experiment(s) in {campaign / 'summary.csv'}; figures and campaign.rrd beside it")
    rec = read_run_record(campaign)
    for name in [] if rec is None else [n for n in rec.names if n.startswith("recommendation")]:
        print((campaign / name).read_text(encoding="utf-8").rstrip("\n"))
    if report.exit_code:
        print(f"rotrack: error: {report.n_failed} experiment(s) failed (see the table above)", file=sys.stderr)
    return report.exit_code


def cmd_compare_trk(args: argparse.Namespace) -> int:
    from rotrack.analysis.trk_compare import format_stats, run_compare
    from rotrack.fileio import atomic_open

    from rotrack.analysis.outputs import OutputSet

    if args.theta and (args.roi or args.colour is not None):
        raise InputError("--theta: compares an existing theta table; --colour/--roi only apply when rotrack tracks the video")
    outset = None
    if args.out:  # checked and locked before the video is tracked
        outset = OutputSet(args.out, names=("compare.csv",), inputs=[args.trk, args.theta], command="compare-trk",
                           parameters=_parameters(args))
        outset.open()
    try:
        per_frame, stats = run_compare(args.trk, args.tracks, theta=args.theta, colour=args.colour or "red",
                                       roi=args.roi, far_px=args.far_px)
        if outset is not None:
            with atomic_open(outset.dir / "compare.csv", "w", newline="") as fh:
                per_frame.to_csv(fh, index=False, float_format="%.6f")
            outset.commit()
    finally:
        if outset is not None:
            outset.abort()  # nothing left to throw away after a commit
    print(format_stats(stats))
    if outset is not None:
        print(f"wrote {outset.final('compare.csv')}")
    if stats.get("n_common", 0) == 0:
        reason = stats.get("auto_error") or "rotrack and the .trk have no frame in common"
        raise InputError(f"{args.trk}: no comparison possible: {reason}")
    return EXIT_OK


def cmd_export_trk(args: argparse.Namespace) -> int:
    from rotrack.analysis.outputs import OutputSet, read_theta_table
    from rotrack.analysis.trk_export import write_tracker_txt, write_trk

    out = Path(args.out)
    trk, txt = out.with_suffix(".trk"), out.with_suffix(".txt")
    with OutputSet.for_files(trk, inputs=[args.theta, args.video], command="export-trk",
                             parameters=_parameters(args)) as outset:
        staged_trk, staged_txt = outset.file(trk), outset.file(txt)
        theta = read_theta_table(args.theta)
        if not Path(args.video).is_file():
            raise InputError(f"--video {one_line(str(args.video))}: file not found")
        write_trk(staged_trk, theta, video_path=args.video)
        write_tracker_txt(staged_txt, theta, video_path=args.video)
    print(f"wrote {trk}, {txt}")
    return EXIT_OK


def cmd_import_trk(args: argparse.Namespace) -> int:
    from rotrack.analysis.outputs import OutputSet, table_path
    from rotrack.analysis.trk_import import import_trk

    name = table_path(".", "theta", args.format).name
    with OutputSet(args.out, names=("theta.csv", "theta.parquet"), inputs=[args.trk, args.times],
                   command="import-trk", parameters=_parameters(args)) as outset:
        _, summary = import_trk(args.trk, args.tracks, outset.dir / name, times=args.times)
    print(summary.text())
    print(f"wrote {outset.final(name)}")
    return EXIT_OK


def cmd_overlay(args: argparse.Namespace) -> int:
    from rotrack.analysis.overlay import OverlayParams, load_result, parse_frame_range, render_overlay

    from rotrack.analysis.outputs import OutputSet, find_table

    out = Path(args.out)
    if out.suffix.lower() != ".mp4":
        raise InputError(f"--out: got {out}, expected an .mp4 file")
    res = Path(args.result)
    folder = res if res.is_dir() else res.parent
    inputs = [args.video] + ([res] if res.is_file() else [find_table(folder, "theta"), find_table(folder, "synced"),
                                                          folder / "events.json"])
    with OutputSet.for_files(out, inputs=[i for i in inputs if i is not None and Path(i).is_file()],
                             command="overlay", parameters=_parameters(args)) as outset:
        staged = outset.file(out)
        theta, synced, events = load_result(args.result)
        params = OverlayParams(scale=args.scale, frames=parse_frame_range(args.frames) if args.frames else None)
        progress, close = _progress_bar(sys.stderr.isatty() and not args.quiet, out.name)
        try:
            summary = render_overlay(args.video, theta, staged, synced=synced, events=events, params=params,
                                     progress=progress)
        finally:
            close()
    # rendered into the staging file; say where it is now
    print(dataclasses.replace(summary, path=out).text())
    return EXIT_OK


def cmd_preview(args: argparse.Namespace) -> int:
    from rotrack.analysis.preview import preview
    from rotrack.tracker.colour import parse_colour
    from rotrack.tracker.track import TrackParams

    from rotrack.analysis.outputs import OutputSet

    _png(args.out, "--out")
    params = TrackParams(colour=parse_colour(args.colour), roi=args.roi, n_dots=args.dots)
    with OutputSet.for_files(args.out, inputs=[args.video], command="preview",
                             parameters=_parameters(args)) as outset:
        res = preview(args.video, outset.file(args.out), frame=args.frame, params=params)
    print(res.text())
    print(f"wrote {args.out}")
    return EXIT_OK


_PULL_KEYS = ("runs", "log", "time", "fz", "sep", "skip", "sign")
_PULL_SEPS = {"tab": "\t", "\\t": "\t", ";": ";", ",": ",", "space": "whitespace", "whitespace": "whitespace"}


def _pull_source(text: str):
    """``--pull PULLSPEC`` -> a pull CSV path or a :class:`rotrack.calibration.pull.PullSession`.

    ``PULLSPEC`` is a pull summary CSV, or
    ``runs=RUNS.csv[,log=FT.csv][,time=COL][,fz=COL][,sep=S][,skip=N][,sign=-1]``
    (docs/optimize.md).  Paths must not contain commas.
    """
    from rotrack.calibration.logs import LogFormat
    from rotrack.calibration.pull import PullParams, PullSession
    from rotrack.calibration.sessions import FtLogSpec

    if not text.strip():
        raise InputError("--pull: empty; expected a pull table CSV or runs=RUNS.csv,log=FT.csv,time=COL")
    if "=" not in text:
        return Path(text)
    kv: dict[str, str] = {}
    for part in text.split(","):
        if "=" not in part:
            raise InputError(f"--pull: {part!r} is not key=value (keys: {', '.join(_PULL_KEYS)})")
        k, v = part.split("=", 1)
        if k.strip() not in _PULL_KEYS:
            raise InputError(f"--pull: unknown key {k.strip()!r} (keys: {', '.join(_PULL_KEYS)})")
        kv[k.strip()] = v.strip()
    if "runs" not in kv:
        raise InputError("--pull: runs=RUNS.csv is required")
    sep = kv.get("sep")
    if sep is not None and sep not in _PULL_SEPS:
        raise InputError(f"--pull: sep={sep!r}, expected tab, ';', space or whitespace")
    try:
        skip, sign = int(kv.get("skip", "0")), int(kv.get("sign", "1"))
    except ValueError:
        raise InputError("--pull: skip and sign must be integers") from None
    ft = FtLogSpec(path=kv.get("log", ""), time=kv.get("time", "time_s"),
                   channels={"fz": kv["fz"]} if "fz" in kv else None, normal="fz",
                   fmt=LogFormat(sep=_PULL_SEPS[sep] if sep else None, skip_rows=skip))
    return PullSession(runs=kv["runs"], ft_log=ft, params=PullParams(sign=sign))


def cmd_optimize(args: argparse.Namespace) -> int:
    from rotrack.analysis.figures import plot_pull
    from rotrack.analysis.optimize import compare_with_pull, format_recommendation, friction_mu, recommend_grip
    from rotrack.analysis.outputs import OutputSet
    from rotrack.calibration.pull import load_pull

    if args.png and not args.pull:
        raise InputError("--png: the pull-force figure needs measured pulls (--pull)")
    if (args.mu is None) == (args.friction_table is None):
        raise InputError("optimize: give --mu or --friction-table (mu per pressure from rotrack calibrate friction)")
    mu = args.mu
    if args.friction_table is not None:
        cond = {k: v for k, v in (("surface", args.surface), ("contact_area_cm2", args.contact_area_cm2)) if v is not None}
        mu = friction_mu(args.friction_table, **cond)
    rec = recommend_grip(args.table, radius_mm=args.radius_mm, mu=mu, axis=args.axis, margin=args.margin)
    cmp = None
    if args.pull:
        source = _pull_source(args.pull)
        pull = load_pull(source)
        cmp = compare_with_pull(rec, pull)
        if args.png:
            png = _png(args.png)
            pulled = [source] if isinstance(source, Path) else [getattr(source, "runs", None),
                                                                 getattr(getattr(source, "ft_log", None), "path", None)]
            inputs = [args.table, *(Path(p) for p in pulled if p)]
            with OutputSet.for_files(png, inputs=inputs, command="optimize", parameters=_parameters(args),
                                     what="--png") as outset:
                plot_pull(pull, outset.file(png, what="--png"), recommendation=rec)
    print(format_recommendation(rec, cmp))
    if args.png:
        print(f"wrote {args.png}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="rotrack",
        description="Track the rotation of a grasped object's marker pattern in lab video.",
        epilog="Exit status: 0 done; 1 a batch had failed experiments; 2 bad input (one line on stderr naming the "
        "file or option, nothing written); 3 the video was truncated (the frames that decoded were processed). "
        "Outputs never overwrite inputs; they are written as a set, run.json last (docs/process.md).",
    )
    from rotrack import __version__

    p.add_argument("--version", action="version", version=f"rotrack {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser(
        "track",
        help="track the marker pattern in a video and write theta.csv",
        description=(
            "Find the marker pattern (centre dot + stick dots) without clicks and write "
            "DIR/theta.csv: frame, time_s (presentation time from frame 0), theta_deg "
            "(CCW on screen positive, unwrapped, relative to the first tracked frame), "
            "status (tracked/interpolated/lost), then quality and marker positions. "
            "See docs/theta-csv.md."
        ),
    )
    t.add_argument("video", help="video file (MP4/MOV/MKV, any codec FFmpeg decodes)")
    t.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    t.add_argument(
        "--colour",
        "--color",
        default=None,
        metavar="PRESET",
        help="marker appearance: red (default), blue, green, dark, white, "
        "'hsv:H0-H1,S0-S1,V0-V1[;...]' (OpenCV HSV, H 0-179) or a colour JSON file",
    )
    t.add_argument("--roi", type=_roi, metavar="X,Y,W,H", help="search only this region of the frame (px)")
    t.add_argument("--dots", type=int, metavar="N", help="number of dots in the pattern (default: the largest collinear group)")
    t.add_argument(
        "--max-gap",
        type=int,
        default=6,
        metavar="FRAMES",
        help="longest run of lost frames filled by interpolation (default 6; 0: never interpolate)",
    )
    t.add_argument("--camera", metavar="FILE", help="camera.json (rotrack calibrate camera): undistort the marker points")
    t.add_argument(
        "--plane", metavar="FILE", help="plane.json (rotrack calibrate plane): measure theta in the object's plane"
    )
    t.add_argument(
        "--seed",
        action="append",
        metavar="X,Y[;X,Y...]",
        help="markers that are not coloured dots (a pinwheel, a print): points on them (px) on the seed frame start "
        "the template tracker (docs/template-tracking.md); not together with --colour/--roi/--dots. Give it again, "
        "each with its --seed-frame, to re-seed the same markers on a later frame",
    )
    t.add_argument(
        "--seed-frame",
        action="append",
        type=int,
        metavar="N",
        help="frame (0-based) the --seed points are on (default 0); once per --seed, increasing. Frames before "
        "the first are lost; theta is 0 there",
    )
    t.add_argument(
        "--template-px",
        type=int,
        metavar="PX",
        help="side of the square template cut around each seed, px (default 48; 12-512): the print should fill "
        "its inscribed disc",
    )
    t.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="theta table as DIR/theta.csv (default) or DIR/theta.parquet (docs/theta-csv.md)")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_track)

    for name, helptext in (
        ("process", "process one experiment folder: theta.csv, synced.csv, events.json, recording.rrd"),
        ("demo", "process the bundled sample experiment (videos/sample)"),
    ):
        q = sub.add_parser(
            name,
            help=helptext,
            description=(
                "Track the video of an experiment (experiment.toml, see docs/experiment-manifest.md), "
                "sync it with its pressure and F/T logs, find the rotation onset, the flip-out and the "
                "rest angle per pressure plateau, compare them with the stability model and write "
                "theta.csv, synced.csv, events.json, the figure experiment.pdf/.png and recording.rrd "
                "(docs/process.md)."
            ),
        )
        if name == "process":
            q.add_argument("experiment", help="experiment.toml or the folder holding it")
        q.add_argument(
            "--out",
            metavar="DIR",
            default=None,
            help="output folder (default: results/ beside the manifest; demo: results/sample)",
        )
        q.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
        q.add_argument("--overlay", action="store_true",
                       help="also write DIR/overlay.mp4: the track burnt into the video (docs/overlay.md)")
        q.add_argument("--format", choices=("csv", "parquet"), default="csv",
                       help="theta and synced tables as .csv (default) or .parquet")
        q.add_argument("--figure-format", default="pdf,png", metavar="FMTS",
                       help="formats of the experiment's figure experiment.<fmt>: pdf,png,svg (default pdf,png)")
        q.add_argument("--no-figure", action="store_true", help="do not write the experiment's figure")
        q.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
        q.set_defaults(func=cmd_process if name == "process" else cmd_demo)

    m = sub.add_parser(
        "model",
        help="print the stability model's predictions for given finger parameters",
        description="The paper's model: instability preload f_p^i = k_t r, rest angle, slip angle (docs/model.md).",
    )
    m.add_argument("--k-n", type=float, required=True, metavar="N_PER_MM", help="normal stiffness k_n, N/mm")
    m.add_argument("--k-t", type=float, required=True, metavar="N_PER_MM", help="transverse stiffness k_t, N/mm")
    m.add_argument("--mu", type=float, required=True, help="Coulomb friction coefficient")
    m.add_argument("--radius-mm", type=float, required=True, metavar="MM", help="contact radius r, mm")
    m.add_argument("--preload", type=float, metavar="N", help="preload f_p, N: also rest and slip angles")
    m.set_defaults(func=cmd_model)

    g = sub.add_parser(
        "simulate",
        help="write a generated experiment with known truth (video, logs, manifest)",
        description="A generated experiment like the bundled sample, or with --vary one drawn from the seed "
        "(docs/simulate.md).",
    )
    g.add_argument("out", metavar="DIR", help="folder to write (created)")
    g.add_argument("--seed", type=int, default=0,
                   help="random seed: the noise and frame jitter; with --vary also the whole experiment")
    g.add_argument("--vary", action="store_true",
                   help="draw the physics and the look from the seed (ExperimentSpec.random: stiffness, friction, "
                   "staircase, dots, colours, features, fps, codec, resolution, clock offset, log formats)")
    g.set_defaults(func=cmd_simulate)

    b = sub.add_parser(
        "batch",
        help="process every experiment under a folder in parallel and summarise the campaign",
        description="Find every experiment.toml under ROOT, process them on N processes (skipping those whose "
        "outputs are newer than their inputs, unless --force), never letting one broken experiment stop the others; "
        "print a table of what succeeded, was skipped or failed (exit status 1 if any failed); write the campaign "
        "summary.csv, the paper's summary figures and campaign.rrd (docs/batch.md).",
    )
    b.add_argument("root", metavar="ROOT", help="the campaign's folder")
    b.add_argument("--out", metavar="DIR", help="experiment outputs in DIR/<name>/ (default: results/ beside each manifest)")
    b.add_argument("--campaign-out", metavar="DIR", help="summary, figures and campaign.rrd (default: ROOT/campaign)")
    b.add_argument("--workers", type=int, metavar="N", help="parallel processes (default: the cores)")
    b.add_argument("--force", action="store_true", help="redo experiments that are up to date")
    b.add_argument("--scheduler", metavar="ADDRESS", help="run on a dask.distributed scheduler (pip install 'rotrack[dask]')")
    b.add_argument("--figure-format", default="pdf,png", metavar="FMTS",
                   help="formats of the campaign figures: pdf,png,svg (default pdf,png)")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_batch)

    ct = sub.add_parser(
        "compare-trk",
        help="hold rotrack's theta(t) against two hand-clicked Tracker tracks",
        description="Read a Tracker .trk (docs/tracker-interop.md), take theta from track A to track B, track the "
        ".trk's video with rotrack and report the per-frame difference, RMSE and the frames only one side has.",
    )
    ct.add_argument("trk", metavar="FILE.trk")
    ct.add_argument("--tracks", required=True, metavar="A,B", help="two different PointMass tracks (direction A to B)")
    ct.add_argument("--theta", metavar="THETA_TABLE",
                    help="compare this theta.csv/.parquet (any rotrack tracker, e.g. a --seed run) instead of tracking")
    ct.add_argument("--colour", "--color", default=None, metavar="PRESET",
                    help="rotrack's marker colour when it tracks the video (as for track; default red)")
    ct.add_argument("--roi", metavar="X,Y,W,H|clicks", help="rotrack's search region, or 'clicks' (around the clicks)")
    ct.add_argument("--far-px", type=float, metavar="PX",
                    help="warn when rotrack's pattern centre is farther than this from the clicks' centre "
                         "(default: the larger of 30 px and the clicked tracks' distance)")
    ct.add_argument("--out", metavar="DIR", help="also write DIR/compare.csv")
    ct.set_defaults(func=cmd_compare_trk)

    ex = sub.add_parser(
        "export-trk",
        help="write rotrack's marker tracks as a Tracker .trk and Tracker's delimited text",
        description="From a theta.csv: OUT.trk (one PointMass per dot, Tracker opens it) and OUT.txt (Tracker's "
        "TAB-delimited layout). docs/tracker-interop.md.",
    )
    ex.add_argument("theta", metavar="THETA_TABLE", help="theta.csv or theta.parquet")
    ex.add_argument("--video", required=True, help="the video the theta.csv was tracked from")
    ex.add_argument("--out", required=True, metavar="OUT", help="output name (.trk and .txt are added)")
    ex.set_defaults(func=cmd_export_trk)

    im = sub.add_parser(
        "import-trk",
        help="turn tracks clicked or fixed in Tracker into a theta.csv",
        description="Read the PointMass tracks A,B[,C...] of a Tracker .trk (e.g. m0,m1,m2 after export-trk and "
        "fixing frames in Tracker) and write DIR/theta.csv with rotrack's columns: frames where at least two of the "
        "tracks are clicked are 'tracked' (theta from the rigid fit to the first frame where all are clicked), the "
        "others 'lost'; marker m{i} = the i-th track. docs/tracker-interop.md.",
    )
    im.add_argument("trk", metavar="FILE.trk")
    im.add_argument("--tracks", required=True, metavar="A,B[,C...]", help="two or more different PointMass tracks")
    im.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    im.add_argument("--times", choices=("auto", "video", "tracker"), default="auto",
                    help="time_s from the video's timestamps (auto: when the video is readable) or Tracker's clip times")
    im.add_argument("--format", choices=("csv", "parquet"), default="csv", help="DIR/theta.csv (default) or .parquet")
    im.set_defaults(func=cmd_import_trk)

    ov = sub.add_parser(
        "overlay",
        help="burn the track into the video: markers, stick, theta, status, pressure, events",
        description="Draw a result's track onto its video and write an H.264 MP4 with the same frames and "
        "timestamps as the source (variable frame rates too); lost and interpolated frames get a coloured border "
        "and label. RESULT is a result folder (theta.csv, and synced.csv / events.json when present) or a theta "
        "table. docs/overlay.md.",
    )
    ov.add_argument("result", metavar="RESULT_DIR|THETA_TABLE")
    ov.add_argument("--video", required=True, help="the video the result was tracked from")
    ov.add_argument("--out", required=True, metavar="FILE.mp4", help="the overlay video to write")
    ov.add_argument("--scale", type=float, default=1.0, help="output size / source size (default 1)")
    ov.add_argument("--frames", metavar="A:B", help="only frames A <= frame < B ('A:' to the end)")
    ov.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    ov.set_defaults(func=cmd_overlay)

    pv = sub.add_parser(
        "preview",
        help="one frame with a pixel grid, the candidate blobs and the pattern the tracker picks (PNG)",
        description="Draw frame N with a pixel grid, every blob of the marker colour that passes the tracker's "
        "gate (numbered, with its radius), the pattern the dot tracker picks on that frame, and the exact "
        "--roi / --at / --seed text to copy (also printed). docs/preview.md.",
    )
    pv.add_argument("video", help="the video")
    pv.add_argument("--frame", type=int, default=0, metavar="N", help="frame to show (default 0)")
    pv.add_argument("--colour", "--color", default="red", metavar="PRESET", help="marker colour (as for track)")
    pv.add_argument("--roi", type=_roi, metavar="X,Y,W,H", help="search only this region (as for track)")
    pv.add_argument("--dots", type=int, metavar="N", help="number of dots in the pattern (as for track)")
    pv.add_argument("--out", required=True, metavar="FILE.png", help="the PNG to write")
    pv.set_defaults(func=cmd_preview)

    op = sub.add_parser(
        "optimize",
        aliases=["optimise"],
        help="recommend the grasp (pressure, offset) with the largest stable pull capacity",
        description="From the finger table: maximise the predicted capacity 2 mu f_n over (pressure, offset) while "
        "f_p < margin k_t r and theta_r < theta_f; optionally hold it against measured max-pull forces "
        "(docs/optimize.md).",
    )
    op.add_argument("--table", required=True, metavar="FINGERS_CSV", help="finger table (rotrack calibrate stiffness)")
    op.add_argument("--radius-mm", type=float, required=True, metavar="MM", help="contact radius r, mm")
    op.add_argument("--mu", type=float, help="friction coefficient (or --friction-table)")
    op.add_argument("--friction-table", metavar="FRICTION_CSV",
                    help="mu per pressure from this friction summary (rotrack calibrate friction), for --surface")
    op.add_argument("--surface", help="with --friction-table: the contact surface (the table's row)")
    op.add_argument("--contact-area-cm2", type=float, metavar="CM2", help="with --friction-table: the contact area")
    op.add_argument("--axis", choices=("x", "z"), required=True, help="rotation axis (x: k_t = k_z; z: k_t = k_x)")
    op.add_argument("--margin", type=float, default=0.8, help="stability margin: f_p < margin k_t r (default 0.8)")
    op.add_argument("--pull", metavar="PULLSPEC", help="measured pulls: a pull CSV, or runs=R.csv[,log=FT.csv,...]")
    op.add_argument("--png", metavar="FILE",
                    help="pull force over pressure with the recommendation (needs --pull; .png, .pdf or .svg)")
    op.set_defaults(func=cmd_optimize)

    cal = sub.add_parser("calibrate", help="turn lab measurements into calibration files")
    csub = cal.add_subparsers(dest="what", required=True, metavar="WHAT")
    cc = csub.add_parser(
        "colour",
        aliases=["color"],
        help="learn the marker colour from one clicked dot",
        description="Learn the marker's HSV range from the dot at X,Y (and the dots that look alike) and write "
        "a colour file for --colour / [markers] colour (docs/colour.md, docs/finger-table.md).",
    )
    cc.add_argument("video", help="the video")
    cc.add_argument("--at", type=_xy, required=True, metavar="X,Y", help="a pixel on one marker dot (px)")
    cc.add_argument("--frame", type=int, default=0, metavar="N", help="frame to learn from (default 0)")
    cc.add_argument("--out", default="colour.json", metavar="FILE", help="colour file to write (default colour.json)")
    cc.add_argument("--name", default=None, help="name stored in the file")
    cc.set_defaults(func=cmd_calibrate_colour)

    cm = csub.add_parser(
        "camera",
        help="camera intrinsics and lens distortion from checkerboard images or a video",
        description="cv2.findChessboardCorners + calibrateCamera; frames without the board are skipped and "
        "counted (docs/camera-plane.md).",
    )
    cm.add_argument("source", nargs="+", help="a checkerboard video, a folder of images, or image files")
    cm.add_argument("--board", type=_board, required=True, metavar="COLSxROWS", help="inner corners, e.g. 9x6")
    cm.add_argument("--square-mm", type=float, required=True, metavar="MM", help="square size, mm")
    cm.add_argument("--max-frames", type=int, default=40, metavar="N", help="video: frames sampled (default 40)")
    cm.add_argument("--out", default="camera.json", metavar="FILE", help="default camera.json")
    cm.set_defaults(func=cmd_calibrate_camera)

    cp = csub.add_parser(
        "plane",
        help="map image points to the object's rotation plane (>= 4 known points, or the object's outline)",
        description="A homography from >= 4 image points with known plane positions (--points CSV with columns "
        "image_x_px,image_y_px,plane_x_mm,plane_y_mm; plane y pointing down like the image), or the rectification "
        "of the object's circular outline seen as an ellipse (--video). docs/camera-plane.md.",
    )
    cp.add_argument("--points", metavar="CSV", help="known points: image_x_px,image_y_px,plane_x_mm,plane_y_mm")
    cp.add_argument("--video", metavar="VIDEO", help="find the object's elliptical outline in this video")
    cp.add_argument("--frame", type=int, default=0, metavar="N", help="frame of --video (default 0)")
    cp.add_argument("--near", type=_xy, metavar="X,Y", help="a pixel inside the object (picks the outline)")
    cp.add_argument("--centre", "--center", type=_xy, metavar="X,Y", help="image of the circle's centre (exact perspective)")
    cp.add_argument("--radius-mm", type=float, metavar="MM", help="object radius: plane units become mm")
    cp.add_argument("--camera", metavar="FILE", help="camera.json: undistort first")
    cp.add_argument("--out", default="plane.json", metavar="FILE", help="default plane.json")
    cp.set_defaults(func=cmd_calibrate_plane)

    cs = csub.add_parser(
        "stiffness",
        help="finger stiffness and preload per offset and pressure -> the finger table",
        description="From the F/T, robot TCP and valve logs named in a calibration.toml (analysis/calibspec.py, "
        "docs/stiffness.md): find the pauses, pair the moves, k = df/dx per axis; write the finger table CSV, "
        "a PNG (the paper's Fig. stiff_measure) and optionally a rerun recording.",
    )
    cs.add_argument("spec", metavar="CALIBRATION_TOML", help="where the logs are and how they are laid out")
    cs.add_argument("--out", default="fingers.csv", metavar="FILE", help="finger table (default fingers.csv)")
    cs.add_argument("--png", metavar="FILE", help="figure (default: the table's name with .png)")
    cs.add_argument("--rrd", metavar="FILE", help="also a rerun recording of the table over pressure")
    cs.set_defaults(func=cmd_calibrate_stiffness)

    cf = csub.add_parser(
        "friction",
        help="Coulomb friction mu and stick stiffness from sliding runs",
        description="From the F/T and TCP logs named in a calibration.toml (docs/friction.md): split each +y slide "
        "into stick, transition and sliding; k_y from the stick slope, mu from the sliding f_t/f_n; repeats give "
        "mean and min/max. Writes the summary CSV, the per-run CSV (NAME_runs.csv) and a PNG.",
    )
    cf.add_argument("spec", metavar="CALIBRATION_TOML", help="where the logs are and how they are laid out")
    cf.add_argument("--out", default="friction.csv", metavar="FILE", help="summary table (default friction.csv)")
    cf.add_argument("--png", metavar="FILE", help="figure (default: the table's name with .png)")
    cf.set_defaults(func=cmd_calibrate_friction)
    return p


def _terminate(signum, frame):  # SIGTERM: unwind like Ctrl-C, so that no staged output is left behind
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run one command; return its exit status (see the module docstring).

    Usage errors raise :class:`SystemExit` with status 2 after one line on
    stderr (argparse's convention; ``--help`` and ``--version`` exit 0).  Bad input (:class:`InputError`) and any :class:`OSError` (a full disk,
    a permission) print one line ``rotrack: error: ...`` and give 2; a
    numpy floating-point warning never reaches the user (values are range
    checked where they are read).
    """
    parser = build_parser()
    args = parser.parse_args(argv)  # --help, --version, a usage error (one line, exit 2): SystemExit as argparse does
    old_term = None
    try:
        old_term = signal.signal(signal.SIGTERM, _terminate)
    except (ValueError, OSError):  # not the main thread
        pass
    try:
        import numpy as np

        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            return args.func(args)
    except InputError as exc:
        print(f"rotrack: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:
        from rotrack.fileio import os_error_text

        print(f"rotrack: error: {os_error_text(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("rotrack: interrupted; no partial output was written", file=sys.stderr)
        return 130
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
