"""Property-based attack on the CLI (hypothesis): manifests, log CSVs and options through ``main``.

For every generated input the contract of README's exit status holds:

- exit status 0, 2 or 3 (1 only for a batch, not fuzzed here);
- exit 2: at most one line on stderr; never a traceback or a numpy warning;
- no partial output: after exit 2 the output folder does not exist; after
  0 or 3 it holds a complete set (``run.json`` whose files match their
  sizes and sha256);
- the inputs are byte-identical afterwards (sha256 of every file).

The examples are derandomised (the same ones every run, so CI is stable)
and the budget is kept to about a minute on 2 cores (``max_examples``).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import io
import re
import shutil
import tempfile
import tomllib
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from rotrack.analysis.cli import main  # noqa: E402
from rotrack.analysis.outputs import verify_outputs  # noqa: E402
from rotrack.analysis.simulate import simulate_experiment  # noqa: E402
from tests.helpers import TINY_SPEC as TINY  # noqa: E402

FUZZ = settings(deadline=None, derandomize=True, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("fuzz") / "exp"
    simulate_experiment(d, TINY)
    return d


def _digest(folder: Path, skip: str | None = None) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if p.is_file() and not (skip and rel.parts[0] == skip):
            out[str(rel)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _run(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse: usage errors (2), never anything else here
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _check(code: int, err: str, out_dir: Path | None) -> None:
    hypothesis.event(f"exit {code}")
    if code == 2:
        hypothesis.event("refused: " + re.sub(r"[^A-Za-z_ ]", "", err.split(":")[-1])[:40])
    assert code in (0, 2, 3), (code, err)
    assert "Traceback" not in err and "Warning:" not in err, err
    if code == 2:
        assert len([ln for ln in err.splitlines() if ln.strip()]) <= 1, err
        if out_dir is not None:
            assert not out_dir.exists(), f"exit 2 left {sorted(p.name for p in out_dir.iterdir())}"
    elif out_dir is not None:
        assert verify_outputs(out_dir, hashes=True) is not None, "exit 0/3 without a complete output set"


@contextlib.contextmanager
def _copy(base: Path):
    tmp = Path(tempfile.mkdtemp(prefix="rotrack-fuzz-"))
    try:
        d = tmp / "exp"
        shutil.copytree(base, d)
        yield d
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------
# values and a small TOML writer (the test writes manifests hypothesis makes up)
# --------------------------------------------------------------------------

NASTY_TEXT = st.sampled_from(['"', "'", "\\", "\n", "\r\n", "\t", "", " ", "nan", "inf", "-inf", "1e308", "-5",
                              "0", "1,5", "1.5.5", "ä", "\u200b", "\ufeff", "red\nblue", "../../etc/passwd",
                              "a" * 300, "%s", "{}", "None", "null", "true", "0x10", "1_000", "２"])
SCALARS = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1e-9, 0.001, 1000.0, 2.0, 3.0, 1.0, -1.0]),
    st.booleans(),
    st.text(max_size=12),
    NASTY_TEXT,
    st.dates(min_value=dt.date(1900, 1, 1)),
    st.datetimes(min_value=dt.datetime(1900, 1, 1)),
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=5), st.lists(st.lists(SCALARS, max_size=3), max_size=3))


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_str(k)


def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 32 or ord(ch) == 127:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def _toml(d: dict) -> str:
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]

    def tables(prefix, sub):
        for k, v in sub.items():
            if isinstance(v, dict):
                name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
                lines.append(f"\n[{name}]")
                lines.extend(f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items() if not isinstance(vv, dict))
                tables(name, v)

    tables("", d)
    return "\n".join(lines) + "\n"


#: every key the manifest knows (docs/experiment-manifest.md), plus neighbours of them
KNOWN = {
    None: ["name", "video", "notes"],
    "markers": ["colour", "roi", "dots", "seed"],
    "object": ["radius_mm"],
    "calibration": ["camera", "plane"],
    "pressure": ["path", "time", "value", "sep", "decimal", "skip_rows", "comment", "time_format", "time_scale"],
    "force": ["path", "time", "normal", "sep", "decimal", "skip_rows", "comment", "time_format", "time_scale"],
    "sync": ["video_start", "search_s"],
    "model": ["k_n", "k_t", "mu", "finger_table", "offset_mm", "axis"],
    "onset": ["threshold_deg"],
}

#: changes of a value the manifest already has: near misses that get past the syntax
NEAR = st.sampled_from(["x2", "half", "neg", "zero", "plus1", "str", "list", "huge", "tiny", "int", "same"])


def _near(v, how: str):
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        return v
    if isinstance(v, str):
        return {"x2": v * 2, "half": v[: len(v) // 2], "neg": "-" + v, "zero": "", "plus1": v + " ", "str": v.upper(),
                "list": [v], "huge": v * 100, "tiny": v[:1], "int": len(v), "same": v}[how]
    return {"x2": v * 2, "half": v / 2, "neg": -v, "zero": 0, "plus1": v + 1, "str": str(v), "list": [v],
            "huge": v * 1e6, "tiny": v * 1e-6, "int": int(v), "same": v}[how]


@st.composite
def manifest_edits(draw):
    """1-3 edits: a near miss of a value, any value for a known key, a deletion, an unknown key; sometimes garbled text."""
    edits = []
    for _ in range(draw(st.integers(1, 3))):
        table = draw(st.sampled_from(list(KNOWN)))
        kind = draw(st.sampled_from(["near", "near", "near", "set", "set", "delete", "unknown", "table"]))
        key = draw(st.sampled_from(KNOWN[table])) if kind != "unknown" else draw(st.text(min_size=1, max_size=8))
        edits.append((kind, table, key, draw(NEAR) if kind == "near" else draw(VALUES)))
    garble = None
    if draw(st.integers(0, 5)) == 0:
        garble = (draw(st.integers(0, 400)), draw(st.sampled_from(['"', "[", "=", "\n", "\x00", "\xff", "]]", "'''"])))
    return edits, garble


@given(change=manifest_edits())
@settings(FUZZ, max_examples=150)
def test_fuzzed_manifest(base, change):
    edits, garble = change
    with _copy(base) as d:
        mf = d / "experiment.toml"
        data = tomllib.loads(mf.read_text(encoding="utf-8"))
        for kind, table, key, value in edits:
            t = data if table is None else data.setdefault(table, {})
            if kind == "near":
                if key in t:
                    t[key] = _near(t[key], value)
            elif kind == "delete":
                t.pop(key, None)
            elif kind == "table":
                t[key] = {"x": value} if not isinstance(value, list) else value
            else:
                t[key] = value
        text = _toml(data)
        if garble is not None:
            at, junk = garble
            at = min(at, len(text))
            text = text[:at] + junk + text[at:]
        mf.write_bytes(text.encode("utf-8", "surrogatepass"))
        before = _digest(d)
        code, _, err = _run(["process", d, "-q"])
        _check(code, err, d / "results")
        assert _digest(d, skip="results") == before


@st.composite
def log_edits(draw):
    """Edits of one log: a cell, a whole line, the bytes."""
    name = draw(st.sampled_from(["pressure.csv", "ft.csv"]))
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["cell", "cell", "cell", "num", "num", "num", "drop", "dup", "swap", "junk", "cut",
                                     "bom", "sep"]))
        ops.append((kind, draw(st.integers(0, 10_000)), draw(st.integers(0, 10)),
                    draw(st.one_of(NASTY_TEXT, st.text(max_size=8), st.floats().map(repr)))
                    if kind != "num" else draw(st.sampled_from(["x2", "neg", "zero", "huge", "tiny", "same"]))))
    return name, ops


@given(change=log_edits())
@settings(FUZZ, max_examples=120)
def test_fuzzed_log(base, change):
    name, ops = change
    with _copy(base) as d:
        f = d / name
        raw = f.read_bytes()
        sep = ";" if name == "pressure.csv" else ","
        for kind, a, b, text in ops:
            lines = raw.decode("utf-8", "surrogateescape").split("\n")
            i = a % max(1, len(lines))
            if kind == "cell":
                cells = lines[i].split(sep)
                cells[b % len(cells)] = text
                lines[i] = sep.join(cells)
            elif kind == "num":  # a plausible-looking number that is not: scaled, negated, zeroed
                cells = lines[i].split(sep)
                j = b % len(cells)
                try:
                    x = float(cells[j].replace(",", "."))
                except ValueError:
                    x = None
                if x is not None:
                    y = _near(x, text)
                    cells[j] = repr(y).replace(".", ",") if name == "pressure.csv" else repr(y)
                lines[i] = sep.join(cells)
            elif kind == "drop":
                del lines[i]
            elif kind == "dup":
                lines.insert(i, lines[i])
            elif kind == "swap" and len(lines) > 2:
                j = (i + 1) % len(lines)
                lines[i], lines[j] = lines[j], lines[i]
            elif kind == "junk":
                lines.insert(i, text)
            raw = "\n".join(lines).encode("utf-8", "surrogateescape")
            if kind == "cut":
                raw = raw[: a % max(1, len(raw))]
            elif kind == "bom":
                raw = b"\xef\xbb\xbf" + raw
            elif kind == "sep":
                raw = raw.replace(sep.encode(), text.encode("utf-8", "surrogatepass")[:1] or b"|")
        f.write_bytes(raw)
        before = _digest(d)
        code, _, err = _run(["process", d, "-q"])
        _check(code, err, d / "results")
        assert _digest(d, skip="results") == before


OPTION_TEXT = st.one_of(NASTY_TEXT, st.text(max_size=10), st.integers(-(10**12), 10**12).map(str),
                        st.floats().map(repr), st.sampled_from(["3", "2", "0", "-1", "6", "1e9", "0,0,320,240",
                                                                "10,10,100,100", "160,120", "160,120;200,120",
                                                                "-5,0,10,10", "1,2,3", "red", "blue", "dark",
                                                                "hsv:0-10,90-255,60-255", "hsv:bad"]))


@st.composite
def commands(draw):
    which = draw(st.sampled_from(["track", "track", "track", "model", "model", "simulate", "export-trk", "plane"]))
    if which == "track":
        opts = []
        for opt in ("--dots", "--max-gap", "--roi", "--seed", "--colour"):
            if draw(st.booleans()):
                opts += [opt, draw(OPTION_TEXT)]
        return which, opts
    if which == "model":
        opts = []
        for opt in ("--k-n", "--k-t", "--mu", "--radius-mm", "--preload"):
            if opt == "--preload" and draw(st.booleans()):
                continue
            v = draw(st.one_of(st.floats(), st.sampled_from([0.5, 0.16, 0.6, 30.0, 1e308, -1.0, 0.0])))
            opts += [opt, repr(v)]
        return which, opts
    if which == "simulate":  # a valid seed writes the 385-frame sample (slow): only seeds that must be refused
        return which, ["--seed", draw(st.one_of(st.integers(max_value=-1).map(str), st.text(max_size=6)))]
    if which == "export-trk":
        return which, [draw(st.sampled_from(["theta", "video", "missing", "bytes", "text"])), draw(st.binary(max_size=64))]
    return which, [draw(st.sampled_from(["good", "short", "text", "bytes"])), draw(st.binary(max_size=64))]


@given(cmd=commands())
@settings(FUZZ, max_examples=250)
def test_fuzzed_options(base, cmd):
    which, opts = cmd
    with _copy(base) as d:
        out = d.parent / "out"
        if which == "track":
            argv = ["track", d / "video.mp4", "--out", out, "-q", *opts]
        elif which == "model":
            argv, out = ["model", *opts], None
        elif which == "simulate":
            argv = ["simulate", out, *opts]
        elif which == "export-trk":
            kind, junk = opts
            src = {"theta": d.parent / "theta.csv", "video": d / "video.mp4", "missing": d.parent / "nope.csv",
                   "bytes": d.parent / "junk.bin", "text": d.parent / "junk.csv"}[kind]
            if kind == "theta":
                src.write_text("frame,time_s,theta_deg,status,m0_x_px,m0_y_px,m1_x_px,m1_y_px\n"
                               "0,0.0,0.0,tracked,10,10,20,10\n1,0.033,1.0,tracked,10,10,20,10.2\n")
            elif kind == "bytes":
                src.write_bytes(junk)
            elif kind == "text":
                src.write_text(junk.decode("latin-1"), encoding="utf-8")
            argv = ["export-trk", src, "--video", d / "video.mp4", "--out", out / "x"]
        else:
            kind, junk = opts
            pts = d.parent / "known.csv"
            good = "image_x_px,image_y_px,plane_x_mm,plane_y_mm\n100,100,0,0\n300,110,40,0\n310,200,40,30\n90,190,0,30\n"
            pts.write_bytes({"good": good.encode(), "short": good.encode()[:70], "text": junk.decode("latin-1").encode(),
                             "bytes": junk}[kind])
            argv = ["calibrate", "plane", "--points", pts, "--out", out / "plane.json"]
        before = _digest(d.parent, skip="out")
        code, _, err = _run(argv)
        check_dir = out if which in ("track", "simulate") else None
        _check(code, err, check_dir)
        if which in ("export-trk", "plane") and code == 2:
            assert not out.exists() or not any(out.iterdir()), sorted(p.name for p in out.iterdir())
        assert _digest(d.parent, skip="out") == before
