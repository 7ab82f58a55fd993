"""The contract between the FMU's C front (front/fmi2_front.c), the glue (glue.py) and pythonfmu.

Python side of it, in one place: the glue uses it at run time, ``front.py`` checks it at build
time (:func:`check`), and the C front's ``#define``s repeat these names (a test compares them).

- **Handover**: each slave the glue makes is left, as a weak reference, in the attribute
  ``last`` of the module :data:`HANDOVER_MODULE`; after pythonfmu's fmi2Instantiate (or
  fmi2Reset) returns, the front takes it if its ``instance_name`` and ``resources`` are this
  instance's and its :data:`PROTOCOL_ATTRIBUTE` is :data:`PROTOCOL`, and sets ``last`` to None.
- **Attachment**: the front then gives the slave a list in :data:`REFUSALS_ATTRIBUTE`.
- **Refusal**: a slave refuses a call (a step it cannot take, a fixed parameter set during the
  run) with :func:`refuse`: with a front attached the reason goes into that list, the call
  returns normally, and the front answers fmi2Error with the reason logged under the category
  :data:`ERROR_CATEGORY`; without a front :func:`refuse` says so (False) and the caller keeps
  pythonfmu's behaviour (a raise is fmi2Fatal; ``do_step`` returning False is fmi2Discard).
- **pythonfmu**: the front forwards every call to pythonfmu's library and relies on how
  :data:`PYTHONFMU_VERSION` behaves (the slave made within fmi2Instantiate and fmi2Reset, the
  logger called within the call, :data:`FINALIZE_SYMBOL`); another release is not taken.
- **Errors the master reads**: messages the front itself logs (refusals, calls in the wrong
  FMI state) are the plain reason, status fmi2Error, category :data:`ERROR_CATEGORY`; Python
  errors are fmi2Fatal with pythonfmu's own text ("Fatal py exception encountered: ...").
"""

#: The module through which the front takes the slave just made.
HANDOVER_MODULE = "triwheel_fmi_front"
#: The slave's class attribute naming the protocol version it speaks.
PROTOCOL_ATTRIBUTE = "fmi_front_protocol"
#: 2: refusals through REFUSALS_ATTRIBUTE (1: handover only).
PROTOCOL = 2
#: The list the front attaches to a slave it took; refusal reasons are appended to it.
REFUSALS_ATTRIBUTE = "fmi_front_refusals"
#: The FMI 2.0 log category of the front's own error messages.
ERROR_CATEGORY = "logStatusError"
#: The pythonfmu release the front is written for (``pyproject.toml`` pins it).
PYTHONFMU_VERSION = "0.7.0"
#: The library pythonfmu exports beside the FMI functions, which the front calls at exit.
FINALIZE_SYMBOL = "finalizePythonInterpreter"


def front_attached(slave) -> bool:
    """True if a C front took ``slave`` (it has the refusal list)."""
    return isinstance(getattr(slave, REFUSALS_ATTRIBUTE, None), list)


def refuse(slave, reason: str) -> bool:
    """Refuse the current FMI call with ``reason``: True if the front will answer fmi2Error with it,
    False if there is no front (the caller then keeps pythonfmu's behaviour)."""
    refusals = getattr(slave, REFUSALS_ATTRIBUTE, None)
    if not isinstance(refusals, list):
        return False
    refusals.append(str(reason))
    return True


def check() -> str:
    """'' if the installed pythonfmu is the one the front was written for, else why not."""
    try:
        import pythonfmu
    except ImportError as exc:
        return f"pythonfmu cannot be imported ({exc})"
    if pythonfmu.__version__ != PYTHONFMU_VERSION:
        return (f"the C front is written for pythonfmu {PYTHONFMU_VERSION}; "
                f"this is pythonfmu {pythonfmu.__version__}")
    return ""
