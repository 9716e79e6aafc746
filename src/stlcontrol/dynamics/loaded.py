"""A system built by the user's own Python function (scenario ``kind = "python"``).

``model = "module:function"`` names a function of the file ``module.py`` in the scenario's
folder (``pkg.module`` is ``pkg/module.py``); the function is called with the [system]
table's other keys as keyword arguments and must return a
:class:`~stlcontrol.dynamics.base.ControlAffineSystem` (e.g. from
:func:`~stlcontrol.dynamics.models.custom_system`). The module is imported with its folder
on ``sys.path`` (so it may import its neighbours) under a name derived from its path, once
per file version.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from ..errors import DynamicsError
from .base import ControlAffineSystem

_MODEL = re.compile(r"([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*):([A-Za-z_]\w*)\Z")
_loaded: dict[tuple[str, int, int], ModuleType] = {}


def _import_file(path: Path, where: str) -> ModuleType:
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key in _loaded:
        return _loaded[key]
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:12]
    name = f"_stlcontrol_model_{digest}_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise DynamicsError(f"{where}: {path} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    folder = str(path.parent)
    sys.path.insert(0, folder)
    sys.modules[name] = module  # pickling the module's functions finds them by this name
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        sys.modules.pop(name, None)
        raise DynamicsError(f"{where}: importing {path} raised {type(exc).__name__}: {exc}"
                            ) from exc
    finally:
        try:
            sys.path.remove(folder)
        except ValueError:
            pass
    _loaded[key] = module
    return module


def python_model(model: str, folder: str | None = None, **params: Any) -> ControlAffineSystem:
    """The system returned by the function ``model`` (``"module:function"``) of a file in
    ``folder`` (default: the working directory), called with ``params``.

    Raises
    ------
    DynamicsError
        Naming the ``model`` key and what went wrong: a malformed value, no such file, an
        import error, no such function, keys the function does not take, an exception
        raised by the function, or a returned value that is not a system.
    """
    where = f"model = {model!r}"
    if not isinstance(model, str) or not _MODEL.match(model.strip()):
        raise DynamicsError(f"{where} must be 'module:function' (e.g. 'bicycle:make': the"
                            " function make of bicycle.py in the scenario's folder)")
    if folder is not None and not isinstance(folder, str):
        raise DynamicsError(f"folder = {folder!r} must be a path (a string)")
    mod_name, fn_name = model.strip().split(":")
    base = Path(folder) if folder is not None else Path.cwd()
    path = (base / Path(*mod_name.split("."))).with_suffix(".py")
    if not path.is_file():
        raise DynamicsError(f"{where}: no file {path} (the module is looked up in"
                            f" {base}, the scenario's folder unless [system] sets folder)")
    module = _import_file(path.resolve(), where)
    fn = getattr(module, fn_name, None)
    if not callable(fn):
        found = sorted(n for n, v in vars(module).items()  # its own, not imported ones
                       if inspect.isfunction(v) and not n.startswith("_")
                       and v.__module__ == module.__name__)
        raise DynamicsError(f"{where}: {path.name} has no function {fn_name!r}; its"
                            f" functions: {', '.join(found) or 'none'}")
    try:
        bound = inspect.signature(fn).bind(**params)
    except TypeError as exc:
        raise DynamicsError(f"{where}: the [system] keys {sorted(params)} do not fit"
                            f" {fn_name}{inspect.signature(fn)}: {exc}") from None
    try:
        system = fn(*bound.args, **bound.kwargs)
    except Exception as exc:
        raise DynamicsError(f"{where}: {fn_name}() raised {type(exc).__name__}: {exc}"
                            ) from exc
    if not isinstance(system, ControlAffineSystem):
        raise DynamicsError(f"{where}: {fn_name}() returned {type(system).__name__}, not a"
                            " system (a ControlAffineSystem: build one with"
                            " stlcontrol.dynamics.custom_system)")
    return system
