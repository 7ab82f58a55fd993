"""The Section V study on the co-simulation core: the scenario and its run (``section_v``), sweeps
(``sweeps``), the report (``report``), other tools (``portability``), the command line (``cli``),
and the Python API (``api``, re-exported by ``triwheel``)."""
