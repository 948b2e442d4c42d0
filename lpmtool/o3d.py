"""Import Open3D on a fresh machine.

open3d 0.20 links against ``libusb-1.0.so.0``, which a fresh Debian machine lacks. The PyPI package
``libusb-package`` (a dependency of lpmtool) ships that library; loading it with RTLD_GLOBAL before the first
``import open3d`` satisfies the dynamic linker, so the README's pip install is all a machine needs.

Two more things of Open3D's import are not wanted here: in Jupyter it prints "Jupyter environment detected.
Enabling Open3D WebVisualizer." (``OPEN3D_DISABLE_WEB_VISUALIZER`` turns it off), and ``open3d.visualization``
imports its plotly viewer, hence Dash, Flask and plotly (≈ 0.3 s of a cold start, and Dash's "No handler found
for comm target 'dash'" in a notebook). lpmtool never draws with Open3D, so the viewer module is replaced by one
that loads the real one only if one of its functions is called.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import sys
from functools import lru_cache
from types import ModuleType


@lru_cache(maxsize=1)
def open3d() -> ModuleType:
    """The `open3d` module, with libusb preloaded when the system lacks it."""
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
    except OSError:
        import libusb_package

        path = libusb_package.get_library_path()
        if path is not None:
            ctypes.CDLL(os.fspath(path), mode=ctypes.RTLD_GLOBAL)
    os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")
    _defer_plotly_viewer()
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


_PLOTLY_VIEWER = "open3d.visualization.draw_plotly"


def _defer_plotly_viewer() -> None:
    """Put a stand-in for Open3D's plotly viewer in ``sys.modules`` (its functions load the real module)."""
    if _PLOTLY_VIEWER in sys.modules or "open3d" in sys.modules:
        return
    spec = importlib.util.find_spec("open3d")
    if spec is None or not spec.submodule_search_locations:
        return
    path = os.path.join(spec.submodule_search_locations[0], "visualization", "draw_plotly.py")
    stand_in = ModuleType(_PLOTLY_VIEWER)
    stand_in.__file__ = path

    def _real() -> ModuleType:
        real_spec = importlib.util.spec_from_file_location(_PLOTLY_VIEWER, path)
        module = importlib.util.module_from_spec(real_spec)
        real_spec.loader.exec_module(module)
        return module

    for name in ("get_plotly_fig", "draw_plotly", "draw_plotly_server"):
        def deferred(*args, _name=name, **kwargs):  # noqa: ANN002, ANN003
            return getattr(_real(), _name)(*args, **kwargs)

        setattr(stand_in, name, deferred)
    sys.modules[_PLOTLY_VIEWER] = stand_in
