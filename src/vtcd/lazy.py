"""Lazy public names for a package (PEP 562): a name is imported from its module on first use."""

from __future__ import annotations

import importlib


def lazy_exports(package: str, module_of: dict[str, str], namespace: dict):
    """``(__getattr__, __dir__)`` for `package`, whose public names live in the modules that
    `module_of` gives (name -> module); a looked-up name is cached in `namespace`."""

    def __getattr__(name: str):
        module = module_of.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(module_of))

    return __getattr__, __dir__
