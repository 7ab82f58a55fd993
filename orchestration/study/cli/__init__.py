"""The ``triwheel`` command line: the parser and its exit codes (``main``), the commands
(``commands``), the console script that holds signals while it loads (``entry``)."""
