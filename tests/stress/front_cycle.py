"""Instructions per controller cycle through an FMU (set 4 inputs, get 8 outputs, doStep), for valgrind.

Not a test. Run it under callgrind with N = 0 and N = 1000 and divide the difference by 1000:

    valgrind --tool=callgrind python3 tests/stress/front_cycle.py build/fmus 0
    valgrind --tool=callgrind python3 tests/stress/front_cycle.py build/fmus 1000

The calls go through the master's FmuSlave (its ctypes step calls).
"""

import sys
from pathlib import Path

from triwheel.core.fmi import FmuLibrary, FmuSlave

INPUTS = ["varphi_3", "phi", "u1", "u2"]
OUTPUTS = ["tau1", "tau2", "theta_hat1", "theta_hat2", "theta_hat3", "theta_hat4", "s1", "s2", "tau1_demand",
           "tau2_demand"]


def main(fmus: Path, cycles: int) -> None:
    slave = FmuSlave("DynamicController", FmuLibrary().load(fmus / "DynamicController.fmu"), {})
    slave.bind(INPUTS, OUTPUTS)
    slave.initialize(0.0)
    slave.do_step(0.0, 0.01)
    for k in range(cycles):
        slave.set_inputs([0.1, 0.01 * (k % 7), 0.2, 0.01])
        slave.get_outputs()
        slave.do_step((k + 1) * 0.01, 0.01)
    slave.terminate()


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
