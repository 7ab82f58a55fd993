"""Co-simulation of the components: a generic core (``core``) and the Section V study (``study``).

``run_system`` and ``section_v_system`` (the study's entry points) are available here too.
"""

__all__ = ["RunResult", "run_system", "section_v_system"]


def __getattr__(name):
    # the study's entry points, imported only when asked for: importing the core alone
    # (``triwheel.orchestration.core``) then loads nothing of the study
    if name in __all__:
        from . import study
        return getattr(study, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
