from __future__ import annotations

import gc
import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def gc_sees_only_new_objects():
    """`gc.freeze()` for the test: what was alive before it (the whole suite's caches when it runs in one
    process: a full collection of them took 1.5-2 s) moves out of the cyclic collector's sight, so the test's
    `gc.collect()` calls traverse only the objects made since (what such a test checks: that those are freed, or
    hold no cycle); unfrozen after. Reference counting frees as before."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


#: The test modules that ground through `chain_support.small_grounder` (trained once per process).
_CHAIN_MODULES = {"test_chain", "test_conversation", "test_grounding_semantics", "test_noise", "test_shell"}


@pytest.hookimpl(tryfirst=True)  # (before xdist's own hook reads the groups into the test ids)
def pytest_collection_modifyitems(config, items):
    """With pytest-xdist's ``--dist loadgroup`` (pyproject's addopts) a module's tests run in one worker, so its
    module-scoped fixtures are built once; and the modules of the trained chain share one worker, so it is
    trained once."""
    for item in items:
        module = item.module.__name__
        item.add_marker(pytest.mark.xdist_group("chain" if module in _CHAIN_MODULES else module))
