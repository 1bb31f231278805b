"""Fake pads for tests: an SDL2 virtual joystick behind pygame, and one that rumbles.

:class:`VirtualPad` (``SDL_JoystickAttachVirtual``): pygame bundles its own libSDL2;
loading that same library with ctypes gives the virtual-joystick calls pygame does not
wrap. The pad's axis and button changes then reach pygame as real SDL events when the
queue is pumped. :class:`RumblePad`: a source with motors that records each rumble call.
"""

from __future__ import annotations

import ctypes
import glob
import os

SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1


def _sdl() -> ctypes.CDLL:
    import pygame

    root = os.path.dirname(os.path.dirname(pygame.__file__))
    found = glob.glob(os.path.join(root, "pygame.libs", "libSDL2-2*"))
    if not found:
        raise RuntimeError("pygame's bundled libSDL2 not found")
    lib = ctypes.CDLL(found[0])
    lib.SDL_JoystickAttachVirtual.restype = ctypes.c_int
    lib.SDL_JoystickOpen.restype = ctypes.c_void_p
    lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
    return lib


class VirtualPad:
    """A pad with ``axes`` axes and ``buttons`` buttons, attached at construction."""

    def __init__(self, axes: int = 6, buttons: int = 10):
        import pygame

        pygame.display.init()
        pygame.joystick.init()
        self._sdl = _sdl()
        self.index = self._sdl.SDL_JoystickAttachVirtual(
            SDL_JOYSTICK_TYPE_GAMECONTROLLER, axes, buttons, 0
        )
        if self.index < 0:
            raise RuntimeError("SDL_JoystickAttachVirtual failed")
        self._handle = self._sdl.SDL_JoystickOpen(self.index)
        self.attached = True

    def axis(self, index: int, value: float) -> None:
        """Set an axis to ``value`` in [-1, 1]."""
        raw = max(-32768, min(32767, round(value * 32767)))
        self._sdl.SDL_JoystickSetVirtualAxis(self._handle, index, raw)

    def button(self, index: int, pressed: bool) -> None:
        self._sdl.SDL_JoystickSetVirtualButton(self._handle, index, int(pressed))

    def detach(self) -> None:
        """Unplug the pad (SDL sends JOYDEVICEREMOVED)."""
        if self.attached:
            self._sdl.SDL_JoystickClose(self._handle)
            self._sdl.SDL_JoystickDetachVirtual(self.index)
            self.attached = False


def attached_virtual_pad(monkeypatch, *, axes: int, buttons: int):
    """A :class:`VirtualPad` attached for one test (SDL without a window), detached and
    SDL's joysticks and events cleared after it; the test is skipped where SDL has no
    virtual joystick. For a generator fixture: ``yield from attached_virtual_pad(...)``."""
    import pytest

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    import pygame

    try:
        pad = VirtualPad(axes=axes, buttons=buttons)
    except (OSError, RuntimeError, AttributeError) as exc:
        pytest.skip(f"no SDL virtual joystick: {exc}")
    yield pad
    pad.detach()
    pygame.joystick.quit()
    pygame.event.clear()


class RumblePad:
    """A pad with motors that records its rumble calls ``(low, high, duration_ms)``; its
    mapping (``config``, with the ``[rumble]`` table) is the default file's."""

    def __init__(self):
        from wbmpc.teleop.joystick import JoystickConfig

        self.calls: list[tuple[float, float, int]] = []
        self.config = JoystickConfig.load()

    def rumble(self, low: float, high: float, duration_ms: int) -> bool:
        self.calls.append((low, high, duration_ms))
        return True
