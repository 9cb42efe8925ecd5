"""Simulated robots behind one interface (`Env`), and scripted experts for prior data."""

from vgsd_ros.envs.base import ActionSpec, Env

ENV_NAMES = ("pointmass", "kitchen")


def env_class(name: str) -> type[Env]:
    """The environment class by name: ``pointmass`` or ``kitchen`` (Franka Kitchen)."""
    if name == "pointmass":
        from vgsd_ros.envs.pointmass import PointMass

        return PointMass
    if name == "kitchen":
        from vgsd_ros.envs.kitchen import Kitchen

        return Kitchen
    raise ValueError(f"env: expected one of {', '.join(ENV_NAMES)}, got {name!r}")


def make_env(name: str, **kwargs) -> Env:
    """An environment by name (``env_class``)."""
    return env_class(name)(**kwargs)


def control_period_of(name: str) -> float:
    """Seconds between commands of environment ``name``, without building its simulator."""
    return float(env_class(name).control_period)


__all__ = ["ENV_NAMES", "ActionSpec", "Env", "control_period_of", "env_class", "make_env"]
