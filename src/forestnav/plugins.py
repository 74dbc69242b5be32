"""Where each built-in plugin lives, declared to its registry without importing it.

One table, so the registries know every name wherever one is looked up; a module is
imported the first time its name is used (a run pays for the plugins it selects, not all).
"""

from __future__ import annotations

BUILTIN_PLUGINS: dict[str, dict[str, str]] = {
    "controller": {
        "nonlinear": "forestnav.control.nonlinear",
        "bang_bang": "forestnav.control.bang_bang",
        "heading_pid": "forestnav.control.heading_pid",
        "cte_pid": "forestnav.control.cte_pid",
        "vector_field": "forestnav.control.vector_field",
        "pure_pursuit": "forestnav.control.pure_pursuit",
        "stanley": "forestnav.control.stanley",
    },
    "estimator": {
        "gnss_compass": "forestnav.estimation.simple",
        "ekf": "forestnav.estimation.ekf",
    },
}


def load_plugins() -> None:
    """Declare the built-in controllers and estimators (planners register in `planning.base`)."""
    from forestnav.control.base import CONTROLLERS
    from forestnav.estimation.base import ESTIMATORS
    from forestnav.planning import base as _planners  # noqa: F401  (registers the planners)

    for name, module in BUILTIN_PLUGINS["controller"].items():
        CONTROLLERS.declare(name, module)
    for name, module in BUILTIN_PLUGINS["estimator"].items():
        ESTIMATORS.declare(name, module)
