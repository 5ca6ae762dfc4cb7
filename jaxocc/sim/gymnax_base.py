"""gymnax's `Environment` base class and its spaces, without gymnax's own environments.

    from jaxocc.sim.gymnax_base import environment, spaces   # gymnax.environments.{environment,spaces}

Any import of a gymnax module first runs gymnax's package `__init__`, which imports every gymnax
environment; its Pong pulls in seaborn and matplotlib.pyplot, about 4 of the 7 s that
`import jaxocc` took here (`python -X importtime -c "import jaxocc"`). jaxocc's envs need two of
gymnax's modules. This module loads those two under their own names while the two packages above
them (`gymnax`, `gymnax.environments`) are lazy stand-ins: each runs its real `__init__` into
itself on the first attribute that it lacks (`gymnax.make`, `gymnax.environments.CartPole`), so
`import gymnax; gymnax.make(...)` works as always, and the classes are the same objects either
way (tests/test_import.py). Where gymnax was imported before jaxocc, its modules are used as they are.
"""
from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import pathlib
import sys
import types


class _LazyPackage(types.ModuleType):
    """A package whose `__init__` runs on the first attribute it does not have (its submodules
    import without it: `__path__` is set)."""

    def __getattr__(self, name: str):
        state = self.__dict__.get("_jaxocc_init")
        if state is None or state == "running":  # loaded, or loading: a missing name is missing
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        self.__dict__["_jaxocc_init"] = "running"
        try:
            exec(compile(pathlib.Path(self.__file__).read_text(), self.__file__, "exec"), self.__dict__)
        finally:
            self.__dict__["_jaxocc_init"] = None
        return getattr(self, name)


def _stand_in(name: str, folder: pathlib.Path) -> types.ModuleType:
    init = folder / "__init__.py"
    spec = importlib.machinery.ModuleSpec(name, importlib.machinery.SourceFileLoader(name, str(init)),
                                          origin=str(init), is_package=True)
    spec.submodule_search_locations = [str(folder)]
    spec.has_location = True
    module = _LazyPackage(name)
    module.__file__, module.__path__, module.__spec__, module.__loader__ = str(init), [str(folder)], spec, spec.loader
    module.__package__ = name
    module.__dict__["_jaxocc_init"] = "pending"
    return module


def _load():
    """gymnax.environments.environment and .spaces, with lazy stand-ins above them where gymnax is not loaded."""
    if "gymnax" not in sys.modules:
        spec = importlib.util.find_spec("gymnax")  # finds without importing
        if spec is None or not spec.submodule_search_locations:
            raise ModuleNotFoundError("gymnax is not installed: pip install -e . (jaxocc needs gymnax >= 1.1)")
        root = pathlib.Path(spec.submodule_search_locations[0])
        top, envs = _stand_in("gymnax", root), _stand_in("gymnax.environments", root / "environments")
        top.__dict__["environments"] = envs
        sys.modules["gymnax"], sys.modules["gymnax.environments"] = top, envs
    return (importlib.import_module("gymnax.environments.environment"),
            importlib.import_module("gymnax.environments.spaces"))


environment, spaces = _load()
