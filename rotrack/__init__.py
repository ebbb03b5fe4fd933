"""rotrack: unattended rotation tracking for soft-robotics grasping labs.

The public Python API (docs/api.md).  Importing :mod:`rotrack` is cheap: the
names below are loaded on first use, so ``import rotrack`` does not pull in
pandas, scipy, OpenCV or rerun until a function that needs them is called.

Layers (docs/architecture.md), imports flowing one way::

    rotrack (errors, fileio, validate, model)   foundation, no rotrack imports
      <- rotrack.calibration                    logs, camera/plane, fingers, stiffness, friction
      <- rotrack.tracker                        video, colour, detection, tracking, synthetic scenes
      <- rotrack.analysis                       experiments, sync, events, campaign, viewer, CLI

>>> import rotrack
>>> rotrack.__version__
'0.2.0'
"""

from __future__ import annotations

import importlib
import os as _os

__version__ = "0.2.0"

# A source checkout keeps the design card's layout (tracker/, calibration/ and
# analysis/ beside this folder); an installed wheel has them inside it
# (pyproject.toml's package-dir mapping).  Let the checkout resolve the same
# names, so that ``python -m pytest`` or a notebook started in the checkout
# imports this tree rather than failing on ``rotrack.tracker``.
_here = _os.path.dirname(_os.path.abspath(__file__))
_root = _os.path.dirname(_here)
if not _os.path.isdir(_os.path.join(_here, "tracker")) and all(
    _os.path.isfile(_os.path.join(_root, sub, "__init__.py")) for sub in ("tracker", "calibration", "analysis")
):
    __path__.append(_root)  # type: ignore[name-defined]  # noqa: F821

#: public name -> module that defines it (loaded lazily, PEP 562)
_API = {
    "InputError": "rotrack.errors",
    "track_video": "rotrack.tracker.track",
    "TrackParams": "rotrack.tracker.track",
    "ColourSpec": "rotrack.tracker.colour",
    "parse_colour": "rotrack.tracker.colour",
    "track_video_template": "rotrack.tracker.template",
    "TemplateParams": "rotrack.tracker.template",
    "VideoReader": "rotrack.tracker.video",
    "probe": "rotrack.tracker.video",
    "FingerParams": "rotrack.model",
    "predictions": "rotrack.model",
    "process_experiment": "rotrack.analysis.pipeline",
    "load_experiment": "rotrack.analysis.manifest",
    "run_campaign": "rotrack.analysis.campaign",
    "run_batch": "rotrack.analysis.batch",
    "simulate_experiment": "rotrack.analysis.simulate",
    "ExperimentSpec": "rotrack.analysis.simulate",
    "calibrate_camera": "rotrack.calibration.camera",
    "plane_from_points": "rotrack.calibration.plane",
    "plane_from_ellipse": "rotrack.calibration.plane",
    "load_point_map": "rotrack.calibration.plane",
    "learn_colour": "rotrack.calibration.colour_learn",
    "measure_stiffness": "rotrack.calibration.stiffness",
    "measure_friction": "rotrack.calibration.friction",
    "read_friction_table": "rotrack.calibration.frictiontable",
    "friction_for": "rotrack.calibration.frictiontable",
    "read_finger_table": "rotrack.calibration.fingertable",
}
_SUBMODULES = {"errors", "fileio", "model", "tracker", "calibration", "analysis"}

__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"rotrack.{name}")
    raise AttributeError(f"module 'rotrack' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API) | _SUBMODULES)
