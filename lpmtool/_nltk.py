"""Import the parts of NLTK that lpmtool parses with, without NLTK's package ``__init__``.

``import nltk`` runs ``nltk/__init__.py``, which imports nearly all of NLTK: taggers, chunkers, classifiers,
corpus readers, and through them scipy.stats, scikit-learn and pandas (≈ 1.4 s of CPU here, most of a cold
``lpmtool ground``). lpmtool needs only the CFG, the tree and the chart parser. `install()` puts a *lazy*
``nltk`` package in ``sys.modules``: submodules (``nltk.grammar``, ``nltk.tree``, ``nltk.parse.chart``,
``nltk.metrics.agreement`` ...) import normally from the real package folder, and the first access to any other
attribute (``nltk.word_tokenize``, ``nltk.__version__``) runs the real ``__init__`` into the same module object,
so code that wants all of NLTK still gets it, with the same classes.

Importing this module installs it (``lpmtool.language`` imports it first); nothing changes if NLTK was
imported before.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from typing import Any


class _LazyPackage(types.ModuleType):
    """A package whose ``__init__`` runs on the first attribute it does not have yet."""

    def __getattr__(self, name: str) -> Any:
        if not name.startswith("__") and _is_submodule(self, name):  # `from nltk import redos`
            return importlib.import_module(f"{self.__name__}.{name}")
        if not self.__dict__.get("_lpmtool_initialised"):
            self.__dict__["_lpmtool_initialised"] = True
            with open(self.__file__, "rb") as fh:
                code = compile(fh.read(), self.__file__, "exec")
            exec(code, self.__dict__)  # the package's own __init__, in its own module object
        try:
            return self.__dict__[name]
        except KeyError:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}") from None


def _is_submodule(package: types.ModuleType, name: str) -> bool:
    import os

    return any(os.path.exists(os.path.join(folder, name + ".py")) or os.path.isdir(os.path.join(folder, name))
               for folder in package.__path__)


def _lazy_package(name: str) -> types.ModuleType | None:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.submodule_search_locations is None or spec.origin is None:
        return None
    module = _LazyPackage(name)
    module.__file__ = spec.origin
    module.__path__ = list(spec.submodule_search_locations)
    module.__package__ = name
    module.__spec__ = spec
    module.__loader__ = spec.loader
    sys.modules[name] = module
    parent, _, child = name.rpartition(".")
    if parent:
        setattr(sys.modules[parent], child, module)
    return module


def install() -> None:
    """Make ``nltk`` (and ``nltk.parse``) lazy packages, then import what lpmtool uses from them."""
    if "nltk" in sys.modules:
        return
    if _lazy_package("nltk") is None:
        return  # not installed: the ordinary import reports it
    _lazy_package("nltk.parse")
    import nltk.grammar
    import nltk.parse.chart
    import nltk.tree

    nltk = sys.modules["nltk"]
    # the names lpmtool reads as `nltk.X`, bound without running the package's __init__
    for attr, value in {"CFG": nltk.grammar.CFG, "Nonterminal": nltk.grammar.Nonterminal,
                        "Production": nltk.grammar.Production, "Tree": nltk.tree.Tree,
                        "ChartParser": nltk.parse.chart.ChartParser}.items():
        nltk.__dict__.setdefault(attr, value)
    sys.modules["nltk.parse"].__dict__.setdefault("ChartParser", nltk.parse.chart.ChartParser)


install()
