"""namo_bt.bench: ``namo-bench``, the experiments and benchmarks.

The paper's experiment grids (``experiments``) run by local workers (``worker``) or on a Ray
cluster (``ray_backend``), with a reaper for lost robot processes (``reaper``); the bypass-time
data collection (``collect``), belief coverage (``coverage``), the first-decision calibration and
hindsight reference (``calibration``), the leg fit of ``namounc_expected`` (``legs``), LaMB's
planning cost (``lamb_cost``), the soak (``soak``), the paper's bypass-time regression experiment
(``regression``), the tables of ``docs/results.md`` (``results_doc``), and the speed benchmarks of ``namo-bench perf``
(``perf`` and its sections ``perf_*``). ``cli`` is the command's argument parser.
"""
