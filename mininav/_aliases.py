"""The import paths of mininav 0.1 (a flat package), kept working after the move to subpackages.

``import mininav.systems`` and the like resolve to the modules' new homes, and
``mn.systems``, ``mn.certificates`` stay attributes (``mn.simulate`` and
``mn.sweep`` are the functions, as before).  The
modules that ``import mininav`` loads anyway are registered at once; the
tooling (``mininav.sweep``, ``mininav.bench``, ``mininav.cli``) is resolved on first import, so
that ``import mininav`` does not load it.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types

__all__ = ["install"]

EAGER = {
    "mininav.systems": "mininav.model.systems",
    "mininav.certificates": "mininav.model.certificates",
    "mininav.simulate": "mininav.sim.continuous",
    "mininav.sampled": "mininav.sim.sampled",
    "mininav.batch": "mininav.filter.batch",
    # mininav 0.2: the pipeline's stages moved into mininav.core, the filter's QP into filter/qp.py.
    "mininav.controller": "mininav.core.controller",
    "mininav.governor": "mininav.core.governor",
    "mininav.safety": "mininav.core.safety",
    "mininav.sampled_design": "mininav.core.sampled",
    "mininav.nominals": "mininav.core.path_nominal",
    "mininav.filter.core": "mininav.filter.qp",
    # the batched twins now live beside their scalar originals
    "mininav.control_batch": "mininav.core.controller",
    "mininav.sampled_batch": "mininav.core.sampled",
}
LAZY = {
    "mininav.sweep": "mininav.tools.sweep",
    "mininav.bench": "mininav.tools.bench",
    "mininav.cli": "mininav.tools.cli",
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec):
        return None  # a placeholder module, replaced in exec_module

    def exec_module(self, module) -> None:
        # The import system returns whatever sys.modules holds under the old name once this
        # returns: the target module itself, with its own name and spec untouched.
        sys.modules[module.__name__] = importlib.import_module(self.target)


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = LAZY.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(new))


#: Names of the package root that are functions and also old module paths: importing the module
#: (``import mininav.sweep``) must not rebind the function (the import system sets the parent's
#: attribute to a submodule it loads).
FUNCTIONS = frozenset({"simulate", "sweep"})


class _Package(types.ModuleType):
    """The class of the ``mininav`` module: ``mn.sweep`` stays the function after ``import mininav.sweep``."""

    def __setattr__(self, name, value) -> None:
        if name in FUNCTIONS and isinstance(value, types.ModuleType):
            return  # the old module path resolves through sys.modules; the name stays the function
        super().__setattr__(name, value)


def install() -> None:
    """Register the old paths (idempotent)."""
    package = sys.modules["mininav"]
    if type(package) is types.ModuleType:
        package.__class__ = _Package
    for old, new in EAGER.items():
        module = sys.modules.setdefault(old, importlib.import_module(new))
        short = old.rpartition(".")[2]
        if not hasattr(package, short):  # mn.simulate and mn.sweep stay the functions
            setattr(package, short, module)
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
