"""The driver lifecycle, ros2_control style: unconfigured -> inactive -> active -> finalized.

- UNCONFIGURED: created, not talking to the device yet.
- INACTIVE: communicating: states are read, safe (idle, zero) commands may be sent,
  anything that moves the rover is refused with ``NotActiveError``.
- ACTIVE: energised: motion commands are accepted.
- FINALIZED: shut down for good; nothing is accepted.

The transitions are data (``TRANSITIONS``); the public methods check them and then call
the private hooks ``_on_configure`` / ``_on_activate`` / ``_on_deactivate`` /
``_on_finalize`` that a driver may override.

>>> class Demo(Lifecycle):
...     pass
>>> d = Demo("demo")
>>> d.configure(); d.activate(); d.state
<LifecycleState.ACTIVE: 'active'>
>>> d.finalize(); d.state
<LifecycleState.FINALIZED: 'finalized'>
"""

from __future__ import annotations

import enum


class LifecycleState(enum.Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FINALIZED = "finalized"


class LifecycleError(RuntimeError):
    """A lifecycle transition or an operation that the current state does not allow."""


class NotActiveError(LifecycleError):
    """A command that would move the rover, refused because the driver is not ACTIVE."""


S = LifecycleState
TRANSITIONS: dict[tuple[str, LifecycleState], LifecycleState] = {
    ("configure", S.UNCONFIGURED): S.INACTIVE,
    ("activate", S.INACTIVE): S.ACTIVE,
    ("deactivate", S.ACTIVE): S.INACTIVE,
    ("finalize", S.UNCONFIGURED): S.FINALIZED,
    ("finalize", S.INACTIVE): S.FINALIZED,
    ("finalize", S.ACTIVE): S.FINALIZED,
}
"""(transition, from state) -> to state. Anything not listed is a ``LifecycleError``."""


class Lifecycle:
    """Base of every device driver: the state, guarded transitions, and guards."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._state = LifecycleState.UNCONFIGURED

    @property
    def state(self) -> LifecycleState:
        return self._state

    def _transition(self, transition: str) -> None:
        target = TRANSITIONS.get((transition, self._state))
        if target is None:
            raise LifecycleError(f"{self.name}: cannot {transition} from {self._state.value}")
        hook = {
            "configure": self._on_configure,
            "activate": self._on_activate,
            "deactivate": self._on_deactivate,
            "finalize": self._on_finalize,
        }[transition]
        hook()
        self._state = target

    def configure(self) -> None:
        self._transition("configure")

    def activate(self) -> None:
        self._transition("activate")

    def deactivate(self) -> None:
        self._transition("deactivate")

    def finalize(self) -> None:
        self._transition("finalize")

    def require_active(self, what: str) -> None:
        """Raise ``NotActiveError`` unless ACTIVE (guard of every motion command)."""
        if self._state is not LifecycleState.ACTIVE:
            raise NotActiveError(
                f"{self.name}: {what} refused: driver is {self._state.value}, not active"
            )

    def require_configured(self, what: str) -> None:
        """Raise ``LifecycleError`` unless INACTIVE or ACTIVE (guard of safe commands)."""
        if self._state not in (LifecycleState.INACTIVE, LifecycleState.ACTIVE):
            raise LifecycleError(f"{self.name}: {what} refused: driver is {self._state.value}")

    def _on_configure(self) -> None:
        """Hook: called before entering INACTIVE from UNCONFIGURED."""

    def _on_activate(self) -> None:
        """Hook: called before entering ACTIVE."""

    def _on_deactivate(self) -> None:
        """Hook: called before leaving ACTIVE for INACTIVE."""

    def _on_finalize(self) -> None:
        """Hook: called before entering FINALIZED."""
