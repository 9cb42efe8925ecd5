"""Simulated robots behind one interface (`Env`), and scripted experts for prior data."""

from vgsd_ros.envs.base import ActionSpec, Env


ENV_NAMES = ("pointmass", "kitchen")


def make_env(name: str, **kwargs) -> Env:
    """An environment by name: ``pointmass`` or ``kitchen`` (Franka Kitchen)."""
    if name == "pointmass":
        from vgsd_ros.envs.pointmass import PointMass

        return PointMass(**kwargs)
    if name == "kitchen":
        from vgsd_ros.envs.kitchen import Kitchen

        return Kitchen(**kwargs)
    raise ValueError(f"env: expected one of {', '.join(ENV_NAMES)}, got {name!r}")


__all__ = ["ENV_NAMES", "ActionSpec", "Env", "make_env"]
