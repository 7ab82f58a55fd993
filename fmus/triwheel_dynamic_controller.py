"""FMU ``DynamicController``: adaptive sliding-mode control (37)-(40), 100 Hz."""

try:                                   # inside the FMU: the package that travels in resources/
    from triwheel_dynamic_controller_lib.fmus.glue import ComponentSlave
except ImportError:                    # from the source tree / an installed triwheel
    from triwheel.fmus.glue import ComponentSlave


class DynamicController(ComponentSlave):
    """Adaptive sliding-mode controller: tracks the corrected references (y_c, u_c) with torques tau."""

    kind = "DynamicController"
    default_step = 1e-2
    description = "Adaptive sliding-mode controller of the privileged variables (eqs. 37-40)"
