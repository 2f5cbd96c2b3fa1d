"""Runs store their RunConfig (version 1) and the run they replay; rig profiles.

Every run's `config` (the loop settings' dict with the object, mode, seed and rig mixed in)
becomes the RunConfig v1 JSON (backend/runconfig/model.py). Runs stored before the offset-free
law ran the paper's: they convert to law "paper" with their stored weights and horizon and no
terminal pressure weight, which is what ran. Their simulated rig had the default options.
`source_run_id` links a replay to the run it replays (it may outlive that run). The
`rig_profile` table holds identified rigs (controller/identification/rig_profile.py).

The conversion is written out here (not imported from the app) so the migration keeps doing
exactly this whatever the code becomes. Generated skeleton by hand (a data migration), read;
batch mode for SQLite.

Revision ID: 0003_run_config
Revises: 0002_safety
"""

from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

revision: str = "0003_run_config"
down_revision: str | None = "0002_safety"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_GAINS = ("mass_kg", "damping_n_s_per_m", "stiffness_n_per_m", "force_setpoint_n", "dead_zone")


def _weights(old: dict[str, Any] | None) -> dict[str, Any]:
    if not old:
        return {"horizon": "cycle"}  # model.md's weights and the horizon of that time
    Q, R, F_T = old["Q"], old["R"], old.get("F_T")
    out = {
        "q_position_per_m2": Q[0][0],
        "q_velocity_s2_per_m2": Q[1][1],
        "r_per_pa2": R[0][0],
        "terminal_scale": (F_T[0][0] / Q[0][0]) if F_T and Q[0][0] else 5.0,
        "horizon": old.get("horizon", "cycle"),
        "receding_horizon_s": old.get("receding_horizon_s", 1.0),
    }
    if "terminal_pressure_weight" in old:
        out["terminal_pressure_weight"] = old["terminal_pressure_weight"]
    return out


def _object(old: dict[str, Any]) -> dict[str, Any]:
    spec = old.get("object_spec") or {"kind": "preset", "name": old.get("object", "none")}
    if spec.get("kind") == "three_phase":
        name = str(spec.get("name", old.get("object", "calibration:0")))
        ident = int(name.split(":", 1)[1]) if ":" in name else 0
        return {
            "kind": "calibration",
            "calibration_id": max(ident, 1),
            "params": spec["params"],
            "contact_m": list(spec["contact_m"]),
        }
    return {"kind": "preset", "name": spec.get("name", "none")}


def from_legacy(old: dict[str, Any]) -> dict[str, Any]:
    """A pre-RunConfig `config` dict as RunConfig v1."""
    if old.get("version") == 1:
        return old
    trajectory = dict(old.get("trajectory") or {})
    trajectory.setdefault("kind", "raised_cosine")
    admittance = old.get("admittance", {})
    law = old.get("law", "paper")
    weights = _weights(old.get("weights"))
    if "law" not in old:
        weights["terminal_pressure_weight"] = 0.0  # the paper law as it ran then
    bellow = old.get("bellow", {})
    return {
        "version": 1,
        "mode": old.get("mode", "custom"),
        "trajectory": trajectory,
        "admittance": {
            "enabled": bool(old.get("admittance_enabled", True)),
            "gains": {k: admittance[k] for k in _GAINS if k in admittance},
            "ramp_s": old.get("gain_ramp_s", 1.0),
        },
        "controller": {
            "law": law,
            "weights": weights,
            "assumed_delay_s": old.get("assumed_delay_s"),
            "velocity_filter_s": old.get("velocity_filter_s", 0.02),
        },
        "rate_hz": old.get("rate_hz", 18.0),
        "duration_s": old.get("duration_s", 60.0),
        "realtime": bool(old.get("realtime", True)),
        "object": _object(old),
        "limits": {
            "force_limit_n": old.get("force_limit_n", 5.0),
            "pressure_min_pa": bellow.get("pressure_min_pa", -80e3),
            "pressure_max_pa": bellow.get("pressure_max_pa", 150e3),
        },
        "rig": old.get("rig", "sim"),
        "simulation": {"seed": int(old.get("seed", 1))},
    }


def upgrade() -> None:
    op.create_table(
        "rig_profile",
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("notes", sa.String(length=10_000), nullable=False),
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.Column("source_run_id", sa.Integer(), nullable=True),
        sa.Column("rate_hz", sa.Float(), nullable=False),
        sa.Column("delay_s", sa.Float(), nullable=False),
        sa.Column("identification", sa.JSON(), nullable=True),
        sa.ForeignKeyConstraint(
            ["source_run_id"],
            ["run.id"],
            name="fk_rig_profile_source_run_id",
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id"),
    )
    # A plain column, no foreign key: adding one to `run` makes SQLite's batch mode rebuild the
    # table, and dropping the old `run` then cascades to every sample that references it.
    with op.batch_alter_table("run", schema=None) as batch_op:
        batch_op.add_column(sa.Column("source_run_id", sa.Integer(), nullable=True))
    conn = op.get_bind()
    run = sa.table("run", sa.column("id", sa.Integer), sa.column("config", sa.JSON))
    for ident, config in conn.execute(sa.select(run.c.id, run.c.config)).all():
        if config:
            conn.execute(run.update().where(run.c.id == ident).values(config=from_legacy(config)))


def downgrade() -> None:
    # The v1 configs stay as they are: the old dict cannot be rebuilt from them exactly.
    with op.batch_alter_table("run", schema=None) as batch_op:
        batch_op.drop_column("source_run_id")
    op.drop_table("rig_profile")
