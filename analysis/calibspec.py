"""The ``calibration.toml`` that tells ``rotrack calibrate stiffness|friction`` where the logs are.

Format (docs/stiffness.md, docs/friction.md); paths relative to the file::

    [ft]                      # F/T log: path, time, normal ("fy"), [ft.channels]
    path = "ft.tsv"
    time = "Time [s]"
    sep = "\\t"
    skip_rows = 2
    [tcp]                     # robot TCP pose log (UR RTDE export by default)
    path = "rtde.csv"
    unit = "m"                # positions in m (RTDE) or mm
    time_offset_s = -5234.5   # added to its times to put them on the F/T clock
    [pressure]                # valve log (path, time, value) -- or a constant:  bar = 0.5
    path = "valves.csv"
    time = "Zeit [s]"
    value = "Druck [bar]"
    sep = ";"
    decimal = ","
    comment = "#"
    [runs]                    # optional run table (stiffness: start_s, end_s, offset_mm; friction: run, ...)
    path = "runs.csv"
    [stiffness]               # optional: any StiffnessParams field, e.g. offset_axis = "z"
    [friction]                # optional: any FrictionParams field

Every log table also takes the layout keys of the experiment manifest
(``sep``, ``decimal``, ``skip_rows``, ``comment``, ``time_format``,
``time_scale``) and ``time_offset_s``.  Unknown keys are an error naming
the closest valid one.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rotrack.analysis.manifest import LIMITS, LOG_FORMAT_KEYS, TomlTable, log_format
from rotrack.errors import InputError
from rotrack.validate import one_line
from rotrack.calibration.friction import FrictionParams
from rotrack.calibration.stiffness import FtLogSpec, PressureLogSpec, StiffnessParams, TcpLogSpec

__all__ = ["CalibrationSpec", "load_calibration_spec", "write_calibration_spec"]


@dataclass(frozen=True)
class CalibrationSpec:
    """The logs and options of one stiffness or friction session."""

    path: Path
    ft: FtLogSpec
    tcp: TcpLogSpec
    pressure: PressureLogSpec | float | None
    runs: Path | None
    stiffness: StiffnessParams
    friction: FrictionParams


def _params(t: TomlTable | None, cls):
    if t is None:
        return cls()
    names = [f.name for f in dataclasses.fields(cls)]
    t.check_keys(names)
    try:
        return cls(**t.data)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{t.mf}: [{t.name}] {exc}") from None


def load_calibration_spec(path: str | Path) -> CalibrationSpec:
    """Read and check a ``calibration.toml`` (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{one_line(str(p))}: calibration spec not found")
    try:
        data = tomllib.loads(p.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise InputError(f"{one_line(str(p))}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise InputError(f"{one_line(str(p))}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: TOML syntax error: {' '.join(str(exc).split())}") from None
    mf, root = str(p), p.resolve().parent
    top = TomlTable(mf, None, data, root)
    top.check_keys(("ft", "tcp", "pressure", "runs", "stiffness", "friction"))
    for k in ("ft", "tcp"):
        top.require(k)

    ft_t = top.sub("ft")
    ft_t.check_keys(("path", "time", "normal", "channels", "time_offset_s") + LOG_FORMAT_KEYS)
    channels = None
    if "channels" in ft_t.data:
        ch = ft_t.sub("channels")
        channels = {k: ch.string(k) for k in ch.data}
    ft = FtLogSpec(ft_t.path("path", required=True), time=ft_t.string("time", required=True),
                   channels=channels, normal=ft_t.string("normal", "fy"), fmt=log_format(ft_t),
                   time_offset_s=ft_t.number("time_offset_s", 0.0, maximum=LIMITS["time_offset_s"], unit="s"))

    tcp_t = top.sub("tcp")
    tcp_t.check_keys(("path", "time", "x", "y", "z", "unit", "time_offset_s") + LOG_FORMAT_KEYS)
    d = TcpLogSpec("")
    tcp = TcpLogSpec(tcp_t.path("path", required=True), time=tcp_t.string("time", d.time), x=tcp_t.string("x", d.x),
                     y=tcp_t.string("y", d.y), z=tcp_t.string("z", d.z), unit=tcp_t.choice("unit", ("m", "mm"), d.unit),
                     fmt=log_format(tcp_t) if any(k in tcp_t.data for k in LOG_FORMAT_KEYS) else d.fmt,
                     time_offset_s=tcp_t.number("time_offset_s", 0.0, maximum=LIMITS["time_offset_s"], unit="s"))

    pressure: PressureLogSpec | float | None = None
    if "pressure" in data:
        pt = top.sub("pressure")
        pt.check_keys(("path", "time", "value", "bar", "time_offset_s") + LOG_FORMAT_KEYS)
        if "bar" in pt.data:
            if "path" in pt.data:
                raise InputError(f"{mf}: [pressure] give either path (a valve log) or bar (a constant), not both")
            pressure = pt.number("bar", minimum=0, maximum=1000.0, unit="bar")
        else:
            pressure = PressureLogSpec(pt.path("path", required=True), time=pt.string("time", required=True),
                                       value=pt.string("value", required=True), fmt=log_format(pt),
                                       time_offset_s=pt.number("time_offset_s", 0.0, maximum=LIMITS["time_offset_s"], unit="s"))
    runs = None
    if "runs" in data:
        rt = top.sub("runs")
        rt.check_keys(("path",))
        runs = rt.path("path", required=True)
    stiff = _params(top.sub("stiffness") if "stiffness" in data else None, StiffnessParams)
    fric = _params(top.sub("friction") if "friction" in data else None, FrictionParams)
    return CalibrationSpec(p, ft, tcp, pressure, runs, stiff, fric)


def _fmt_lines(fmt) -> list[str]:
    out = []
    if fmt.sep is not None:
        out.append(f"sep = {_q(fmt.sep)}")
    if fmt.decimal != ".":
        out.append(f"decimal = {_q(fmt.decimal)}")
    if fmt.skip_rows:
        out.append(f"skip_rows = {fmt.skip_rows}")
    if fmt.comment:
        out.append(f"comment = {_q(fmt.comment)}")
    if fmt.time_format != "seconds":
        out.append(f"time_format = {_q(fmt.time_format)}")
    if fmt.time_scale != 1.0:
        out.append(f"time_scale = {fmt.time_scale!r}")
    return out


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t") + '"'


def write_calibration_spec(path: str | Path, *, ft: FtLogSpec, tcp: TcpLogSpec,
                           pressure: PressureLogSpec | float | None = None, runs: Path | None = None,
                           stiffness: dict[str, Any] | None = None, friction: dict[str, Any] | None = None) -> Path:
    """Write a ``calibration.toml`` for the given log specs (paths made relative to its folder)."""
    from rotrack.fileio import atomic_open

    path = Path(path)
    root = path.resolve().parent

    def rel(p) -> str:
        p = Path(p).resolve()
        try:
            return str(p.relative_to(root))
        except ValueError:
            return str(p)

    lines = ["# rotrack calibration session: where the logs are and how they are laid out", "", "[ft]",
             f"path = {_q(rel(ft.path))}", f"time = {_q(ft.time)}", f"normal = {_q(ft.normal)}"]
    lines += _fmt_lines(ft.fmt)
    if ft.time_offset_s:
        lines.append(f"time_offset_s = {ft.time_offset_s!r}")
    if ft.channels:
        lines += ["", "[ft.channels]"] + [f"{k} = {_q(v)}" for k, v in ft.channels.items()]
    lines += ["", "[tcp]", f"path = {_q(rel(tcp.path))}", f"time = {_q(tcp.time)}", f"x = {_q(tcp.x)}",
              f"y = {_q(tcp.y)}", f"z = {_q(tcp.z)}", f"unit = {_q(tcp.unit)}"] + _fmt_lines(tcp.fmt)
    if tcp.time_offset_s:
        lines.append(f"time_offset_s = {tcp.time_offset_s!r}")
    if isinstance(pressure, PressureLogSpec):
        lines += ["", "[pressure]", f"path = {_q(rel(pressure.path))}", f"time = {_q(pressure.time)}",
                  f"value = {_q(pressure.value)}"] + _fmt_lines(pressure.fmt)
        if pressure.time_offset_s:
            lines.append(f"time_offset_s = {pressure.time_offset_s!r}")
    elif pressure is not None:
        lines += ["", "[pressure]", f"bar = {float(pressure)!r}"]
    if runs is not None:
        lines += ["", "[runs]", f"path = {_q(rel(runs))}"]
    for name, d in (("stiffness", stiffness), ("friction", friction)):
        if d:
            lines += ["", f"[{name}]"] + [f"{k} = {_q(v) if isinstance(v, str) else repr(v)}" for k, v in d.items()]
    with atomic_open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path
