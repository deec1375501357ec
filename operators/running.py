"""Which of this extension's renders are running now: the sidebar's modal renders and
F12 renders of the engine (no bpy).

Each render forks its own pool of workers and keeps its own buffers, so a second one
beside the first takes twice the memory (and halves the speed of both): the sidebar
refuses while an F12 render runs, F12 refuses while a sidebar render runs. Both
modules import this one (neither imports the other, so there is no import cycle).
"""
from __future__ import annotations

#: ids of the sidebar's modal renders in progress (``operators.render``)
SIDEBAR = set()
#: ids of the engine's F12 / animation renders in progress (``operators.engine``)
F12 = set()

SIDEBAR_BUSY = ("A Symplectic render from the sidebar is running: wait for it or press "
                "Esc in its window to stop it")
F12_BUSY = ("A Symplectic F12 render is running: wait for it or press Esc in the render "
            "window to stop it")


def sidebar_running() -> bool:
    return bool(SIDEBAR)


def f12_running() -> bool:
    return bool(F12)
