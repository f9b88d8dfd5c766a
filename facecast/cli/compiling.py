"""The note "compiling (first run only)": said once when numba has compiled for a second.

numba compiles a kernel on its first call unless its cache (``cache=True``: ``__pycache__``
beside the module, or ``NUMBA_CACHE_DIR``) already holds it; loading a cached kernel is no
compile. numba's event API announces every real compile ("numba:compile", cache hits excluded),
so a clock that runs only while a compile runs can tell, without guessing, when compiling has
taken more than a second: then a timer says so, once, while the user waits. Nothing is said
when nothing compiles, and numba is never imported for it: the clock is attached when a command
first imports numba (an import hook on numba's event module), or at once if numba is loaded.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import ModuleType

from facecast.cli.common import note

__all__ = ["NOTE", "CompileClock", "compile_note"]

#: What the command says on standard error.
NOTE = "compiling (first run only)"

#: numba's module that broadcasts its compile events.
EVENT_MODULE = "numba.core.event"


class CompileClock:
    """Adds up the time spent inside compiles and calls ``say`` once it passes ``delay`` s."""

    def __init__(self, say: Callable[[], None], delay: float = 1.0) -> None:
        self._say, self._delay = say, delay
        self._lock = threading.Lock()
        self._depth = 0  # compiles nest: a kernel compiles the kernels it calls
        self._spent = 0.0
        self._since = 0.0
        self._timer: threading.Timer | None = None
        self.said = False

    @property
    def spent(self) -> float:
        """Seconds spent in compiles that have ended."""
        with self._lock:
            return self._spent

    def start(self) -> None:
        """A compile begins."""
        with self._lock:
            self._depth += 1
            if self._depth > 1 or self.said:
                return
            self._since = time.monotonic()
            self._timer = threading.Timer(max(0.0, self._delay - self._spent), self._fire)
            self._timer.daemon = True
            self._timer.start()

    def end(self) -> None:
        """A compile ends."""
        with self._lock:
            self._depth = max(0, self._depth - 1)
            if self._depth == 0 and self._timer is not None:
                self._timer.cancel()
                self._timer = None
                self._spent += time.monotonic() - self._since

    def stop(self) -> None:
        """Cancel a pending timer (the command is over)."""
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None

    def _fire(self) -> None:
        with self._lock:
            if self._depth == 0 or self.said:
                return
            self.said = True
        self._say()


def _listener(event: ModuleType, clock: CompileClock):
    """A numba event listener that drives the clock."""

    class Listener(event.Listener):
        def on_start(self, _event) -> None:
            clock.start()

        def on_end(self, _event) -> None:
            clock.end()

    return Listener()


class _AfterImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Runs ``hook(module)`` right after the module ``name`` is first executed."""

    def __init__(self, name: str, hook: Callable[[ModuleType], None]) -> None:
        self._name, self._hook = name, hook
        self._loader: importlib.abc.Loader | None = None

    def find_spec(self, fullname, path, target=None):
        """The module's own spec, with this object as its loader (other names: not ours)."""
        if fullname != self._name:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        self._loader, spec.loader = spec.loader, self
        return spec

    def create_module(self, spec):
        """The wrapped loader's module."""
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        """Execute the module with its own loader, then run the hook."""
        module.__loader__ = module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        self._hook(module)


@contextmanager
def compile_note(say: Callable[[], None] = lambda: note(NOTE),
                 delay: float = 1.0) -> Iterator[CompileClock]:
    """While inside, say the note once numba compiles for more than ``delay`` seconds."""
    clock = CompileClock(say, delay)
    attached: list[tuple[ModuleType, object]] = []

    def attach(event: ModuleType) -> None:
        listener = _listener(event, clock)
        event.register("numba:compile", listener)
        attached.append((event, listener))

    finder = None
    if EVENT_MODULE in sys.modules:
        attach(sys.modules[EVENT_MODULE])
    else:
        finder = _AfterImport(EVENT_MODULE, attach)
        sys.meta_path.insert(0, finder)
    try:
        yield clock
    finally:
        clock.stop()
        if finder is not None and finder in sys.meta_path:
            sys.meta_path.remove(finder)
        for event, listener in attached:
            event.unregister("numba:compile", listener)
