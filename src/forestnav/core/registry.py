"""A name -> factory registry per plugin kind (Nav2-style plugin strings)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Generic, TypeVar

from forestnav.core.errors import UnknownPluginError

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps a config name to a factory; refuses unknown names with the list of known ones.

    A name may be declared with the module that registers it (`declare`): the module is
    imported on the first lookup, so a run pays the import of the plugins it uses only.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}
        self._modules: dict[str, str] = {}

    def register(self, name: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            if name in self._factories:
                raise ValueError(f"{self.kind} {name!r} registered twice")
            self._factories[name] = factory
            return factory

        return deco

    def declare(self, name: str, module: str) -> None:
        """`module` registers `name` when imported; import it only when the name is looked up."""
        if name in self._modules and self._modules[name] != module:
            raise ValueError(f"{self.kind} {name!r} declared by {self._modules[name]} and {module}")
        self._modules[name] = module

    def names(self) -> list[str]:
        return sorted(self._factories.keys() | self._modules.keys())

    def __contains__(self, name: object) -> bool:
        return name in self._factories or name in self._modules

    def factory(self, name: str) -> Callable[..., T]:
        if name not in self._factories and name in self._modules:
            importlib.import_module(self._modules[name])
        try:
            return self._factories[name]
        except KeyError:
            if name in self._modules:
                raise ValueError(f"{self.kind} {name!r}: {self._modules[name]} did not register it") from None
            raise UnknownPluginError(self.kind, name, self.names()) from None

    def create(self, name: str, *args: object, **kwargs: object) -> T:
        return self.factory(name)(*args, **kwargs)
