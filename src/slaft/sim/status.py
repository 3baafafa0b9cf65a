"""How a run ends: a status with a human sentence (never a silent NaN)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

__all__ = ["RunStatus", "StatusReport"]

# integer codes of the compiled loop (plants return ST_STALL / ST_SINGULAR, see
# slaft.models.plants.template); ST_PAD marks padding slots of a block of runs
ST_OK, ST_COLLISION, ST_STALL, ST_SINGULAR, ST_DIVERGED = 0, 1, 2, 3, 4
ST_PAD = -1


class RunStatus(StrEnum):
    """Every way a run can end."""

    OK = "ok"
    COLLISION = "collision"
    STALL = "stall"
    SINGULAR = "singular"
    DIVERGED = "diverged"

    @classmethod
    def from_code(cls, code: int) -> RunStatus:
        """Map the kernel's integer code to the enum."""
        return {
            ST_OK: cls.OK,
            ST_COLLISION: cls.COLLISION,
            ST_STALL: cls.STALL,
            ST_SINGULAR: cls.SINGULAR,
            ST_DIVERGED: cls.DIVERGED,
        }[int(code)]


@dataclass(frozen=True)
class StatusReport:
    """Status of one run, with the time and agents of the event."""

    status: RunStatus
    time: float | None = None
    agent: int | None = None
    other: int | None = None
    limit: float | None = None
    plant: str | None = None

    @property
    def message(self) -> str:
        """A sentence saying how the run ended."""
        s, t = self.status, self.time
        if s is RunStatus.OK:
            return "Success: the run reached t_end."
        if s is RunStatus.COLLISION:
            return (
                f"Failure: neighbours {self.agent} and {self.other} came closer than the "
                f"safety distance {self.limit:g} m at t = {t:.3f} s."
            )
        if s is RunStatus.STALL and self.plant == "unicycle":
            return (
                f"Failure: agent {self.agent}'s speed command fell to v_min = {self.limit:g} m/s "
                f"or below at t = {t:.3f} s (the unicycle would stop or move backwards)."
            )
        if s is RunStatus.STALL:
            return (
                f"Failure: agent {self.agent}'s speed fell to v_min = {self.limit:g} m/s or below "
                f"at t = {t:.3f} s (a fixed-wing cannot fly that slowly; ω has 1/v)."
            )
        if s is RunStatus.SINGULAR:
            return (
                f"Failure: agent {self.agent}'s flight-path angle reached ±{self.limit:g}° at "
                f"t = {t:.3f} s (eq. 3d_unicycle has 1/cos α)."
            )
        return f"Failure: the state of agent {self.agent} became non-finite at t = {t:.3f} s."
