"""The beam and its plants: beam data, the FE model and its modal reduction, the plant protocol,
and the four plants behind it (fe, modal, exudyn, mujoco)."""
