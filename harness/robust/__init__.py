"""`robust`: how much model mismatch the reduced design tolerates (the design nominal, the plant moved).

parameters.py: the mismatch parameters, their search ranges and the worst case's normalised units
(the delayed sampled loop they close is harness.closed_loop.delayed);
margins.py: the exact stability interval of each parameter by root-finding on the abscissa;
worst.py: the smallest destabilising combination in normalised units; simulators.py: the same
margins on a simulator's own linearisation, trials as Dask tasks cached on disk; report.py: tables,
figure and JSON.
"""
