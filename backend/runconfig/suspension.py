"""A run's suspension policy (SuspensionConfig): when a transient holds the rig safe instead of
ending the run, and how the run resumes or aborts (backend.worker.suspension). A module of its
own, beside the run configuration and the protocol, which both take it (RunConfig.suspension,
a saved protocol's own policy) without importing each other.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class SuspensionConfig(BaseModel):
    """When a run holds the rig safe instead of ending, and how it resumes
    (backend.worker.suspension): a lost link, a sensor fault and a pressure that does not
    follow its command for pressure_error_s (s) vent the rig; a force above soft_force_fraction
    of the hard limit for soft_force_s (s) relaxes it under control; the condition clear for
    resume_after_s (s) resumes the run at the start of its cycle; held past max_hold_s (s), it
    is aborted. enabled false: any of these ends the run as before (failed or aborted)."""

    model_config = _STRICT
    enabled: bool = True
    resume_after_s: float = Field(2.0, ge=0, le=3600)
    max_hold_s: float = Field(300.0, gt=0, le=86_400)
    soft_force_fraction: float = Field(0.8, ge=0, lt=1, description="0: no soft limit")
    soft_force_s: float = Field(2.0, ge=0, le=3600)
    pressure_error_pa: float | None = Field(40e3, gt=0, le=1e6, description="None: not watched")
    pressure_error_s: float = Field(3.0, ge=0, le=3600)


def policy_fields(value: Any) -> dict[str, Any]:
    """A partial policy (the fields a lab's settings or a protocol set), each field checked as a
    run's `suspension` field is (pydantic's ValidationError naming a wrong one): the fields as
    given, in their types; the rest stay SuspensionConfig's defaults."""
    checked = SuspensionConfig.model_validate(value)
    return checked.model_dump(include=set(value))
