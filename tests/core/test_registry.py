"""Registries: declared plugins import on first use, and every built-in name resolves."""

from __future__ import annotations

import subprocess
import sys

import pytest

from forestnav.control.base import CONTROLLERS
from forestnav.core.errors import UnknownPluginError
from forestnav.core.registry import Registry
from forestnav.estimation.base import ESTIMATORS
from forestnav.plugins import BUILTIN_PLUGINS, load_plugins


def test_every_declared_builtin_resolves_to_a_factory_registered_by_its_module() -> None:
    load_plugins()
    for kind, registry in (("controller", CONTROLLERS), ("estimator", ESTIMATORS)):
        declared = BUILTIN_PLUGINS[kind]
        assert set(declared) <= set(registry.names())
        for name, module in declared.items():
            factory = registry.factory(name)
            assert module in sys.modules
            assert callable(factory)


def test_declared_module_is_not_imported_until_its_name_is_looked_up() -> None:
    code = (
        "import sys\n"
        "from forestnav.plugins import load_plugins\n"
        "from forestnav.control.base import CONTROLLERS\n"
        "load_plugins()\n"
        "assert 'stanley' in CONTROLLERS.names()\n"
        "assert 'forestnav.control.stanley' not in sys.modules\n"
        "CONTROLLERS.factory('stanley')\n"
        "assert 'forestnav.control.stanley' in sys.modules\n"
        "assert 'forestnav.control.bang_bang' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_unknown_name_lists_declared_and_registered_names() -> None:
    reg: Registry[object] = Registry("widget")
    reg.declare("lazy_one", "forestnav.core.angles")
    reg.register("eager")(object)
    with pytest.raises(UnknownPluginError) as err:
        reg.factory("nope")
    assert "eager" in str(err.value) and "lazy_one" in str(err.value)


def test_a_declared_module_that_does_not_register_its_name_is_an_error() -> None:
    reg: Registry[object] = Registry("widget")
    reg.declare("ghost", "forestnav.core.angles")
    with pytest.raises(ValueError, match="did not register"):
        reg.factory("ghost")


def test_two_modules_declaring_one_name_is_refused() -> None:
    reg: Registry[object] = Registry("widget")
    reg.declare("a", "m1")
    with pytest.raises(ValueError, match="declared by m1 and m2"):
        reg.declare("a", "m2")
