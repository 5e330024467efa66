"""The hybrid controller's modes (sigma), each defined once: number, law, role and colour.

Read by the summaries (`dpctl.summary`), the log message schemas (`dpctl.log.schemas`), the
Foxglove messages (`dpctl.log.foxglove`), the figures (mode colours, `dpctl.report.plots`), the
recompute from a log (`dpctl.report.recompute`), the named metrics (`dpctl.simulate`) and the
sweep's transition columns (`dpctl.sweep.chunk`). The compiled kernel keeps its own integer
constants (numba folds them in); `tests/test_registry.py` ties them to this table.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mode:
    """One mode of the hybrid controller.

    Parameters
    ----------
    number
        The value of sigma (logged in `/dpctl/state.sigma`, `/dpctl/mode.from` / `.to`).
    law
        The kinematic control law it runs, as the paper names it (``gamma1`` ...).
    role
        What the law does, in a few words (None: the law's name says it all).
    colour
        Its colour in every figure (hex RGB, a colour-blind-safe palette).
    """

    number: int
    law: str
    role: str | None
    colour: str

    @property
    def name(self) -> str:
        """'gamma1 (approach)': law and role, as log messages print it."""
        return self.law if self.role is None else f"{self.law} ({self.role})"

    @property
    def label(self) -> str:
        """'σ=1  γ1 (approach)': the figure legend's label."""
        greek = self.law.replace("gamma", "γ")
        return f"σ={self.number}  {greek}" + ("" if self.role is None else f" ({self.role})")


MODES: tuple[Mode, ...] = (
    Mode(1, "gamma1", "approach", "#0072B2"),
    Mode(2, "gamma2", None, "#E69F00"),
    Mode(3, "gamma3", "hold heading", "#009E73"),
)
#: the values sigma takes, in order
NUMBERS: tuple[int, ...] = tuple(m.number for m in MODES)
BY_NUMBER: dict[int, Mode] = {m.number: m for m in MODES}
#: every possible switch a -> b (a != b), as the metrics name it: "1->2", ...
TRANSITIONS: tuple[str, ...] = tuple(f"{a}->{b}" for a in NUMBERS for b in NUMBERS if a != b)
#: the mode that holds the heading at the end of its intervals (the heading criterion's)
HOLD_HEADING = 3
#: the mode a run starts in outside the goal ball
APPROACH = 1


def get(number: int) -> Mode:
    """The mode sigma = `number`; KeyError naming the table if there is none."""
    try:
        return BY_NUMBER[int(number)]
    except KeyError:
        raise KeyError(f"sigma = {number} is not a mode of dpctl.modes.MODES "
                       f"(known: {NUMBERS})") from None


def transition(a: int, b: int) -> str:
    """The metric key of a switch from sigma = a to sigma = b: '1->2'."""
    return f"{a}->{b}"
