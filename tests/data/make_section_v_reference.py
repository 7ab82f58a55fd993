"""Write section_v_clean_reference.csv: the clean Section V run in process, every 100 ms.

Run after a change that is meant to change the results (the rule file, the physics, the
controller), and say why in the commit:

    python tests/data/make_section_v_reference.py
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))     # the repository, for `tests`

from tests.study.section_v.test_in_process import REFERENCE, REFERENCE_COLUMNS, read_columns  # noqa: E402
from triwheel.study.section_v.run import run_system  # noqa: E402
from triwheel.study.section_v.scenario import section_v_system  # noqa: E402


def main():
    with tempfile.TemporaryDirectory() as tmp:
        result = run_system(section_v_system(), tmp, in_process=True, figures=False,
                            record_interval=0.1)
        if result.exit_code != 0:
            raise SystemExit(f"the clean run failed: {result.summary.get('error')}")
        names = ("time", *REFERENCE_COLUMNS)
        data = read_columns(Path(tmp) / "results.csv", names)
    table = np.column_stack([data[n] for n in names])
    np.savetxt(REFERENCE, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    print(f"{REFERENCE}: {len(table)} rows")


if __name__ == "__main__":
    main()
