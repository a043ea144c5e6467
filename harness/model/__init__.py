"""The data model at the foot of the harness: what a run and a study are made of, as plain values.

scenario.py: one closed-loop run (Scenario); study.py: study files (msgspec tables, TOML loading,
one-line errors) and the Setup a Scenario carries; defaults.py: the run defaults; candidates.py:
the layout candidates of `place`. Nothing here imports a command, a job or a simulator.
"""
