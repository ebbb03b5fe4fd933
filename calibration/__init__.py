"""rotrack.calibration: everything measured before an experiment, and the lab logs.

One module per stage (docs/architecture.md): ``logs`` (reading F/T and valve
logs), ``sessions`` (the log specs of a robot calibration session),
``camera``/``plane``/``jsonio`` (lens and plane rectification, their JSON
files), ``colour_learn``, ``pauses``/``stiffness``/``fingertable``/``fingers``
(finger stiffness, the finger table, the model's inputs), ``friction``/
``frictiontable`` (μ and its table), ``pull`` (max-pull runs), ``simlogs``
(generated sessions).  Imports only the foundation (:mod:`rotrack.errors`,
:mod:`rotrack.fileio`, :mod:`rotrack.validate`, :mod:`rotrack.model`), never
:mod:`rotrack.tracker` or :mod:`rotrack.analysis`.
"""
