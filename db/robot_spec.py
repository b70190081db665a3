"""A robot as the robots table holds it: its spec (workers.model.robot.Robot.as_dict's form; db imports
no workers) as columns, and its record with the spec rebuilt from them."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from db.record_base import Record, aware

#: The longest name a robot may have (robots.name is String(40)).
ROBOT_NAME_MAX = 40
#: The model's fields of a robot's spec ("params"), as workers.model.params.HopperParams names them.
ROBOT_PARAMS = ("m", "g", "l0", "k", "eps", "t_max")


def robot_columns(spec: dict) -> dict:
    """A robot's spec (workers.model.robot.Robot.as_dict's form) as the robots table's columns. It checks
    the shape only (a missing field is a KeyError, a non-number a ValueError): what is physical is the
    service's to decide, with workers' Robot."""
    params, theta, xdot, y = spec["params"], spec["theta"], spec["xdot_range"], spec["y_range"]
    values = {n: params[n] for n in ROBOT_PARAMS}
    values.update(theta_min=theta[0], theta_max=theta[1], p_c_max=spec["p_c_max"], p_r_max=spec["p_r_max"],
                  s1=spec["s1"], s2=spec["s2"], xdot_min=xdot[0], xdot_max=xdot[1], y_min=y[0], y_max=y[1])
    for n, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"robot field {n} must be a number, got {v!r}")
    name = spec["name"]
    if not isinstance(name, str) or not 0 < len(name) <= ROBOT_NAME_MAX:
        raise ValueError(f"a robot's name must be text of 1 to {ROBOT_NAME_MAX} characters, got {name!r}")
    return {"name": name, **{n: float(v) for n, v in values.items()},
            "description": str(spec.get("description") or "")}


@dataclass(frozen=True)
class RobotRecord(Record):
    """A stored robot: `spec` is in workers.model.robot.Robot.from_dict's form (db imports no workers)."""

    id: int
    name: str
    created_at: datetime
    spec: dict

    @classmethod
    def from_orm(cls, obj) -> "RobotRecord":
        spec = {"name": obj.name, "params": {n: getattr(obj, n) for n in ROBOT_PARAMS},
                "theta": [obj.theta_min, obj.theta_max], "p_c_max": obj.p_c_max, "p_r_max": obj.p_r_max,
                "s1": obj.s1, "s2": obj.s2, "xdot_range": [obj.xdot_min, obj.xdot_max],
                "y_range": [obj.y_min, obj.y_max], "description": obj.description}
        return cls(id=obj.id, name=obj.name, created_at=aware(obj.created_at), spec=spec)
