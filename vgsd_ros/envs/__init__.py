"""Simulated robots behind one interface (`Env`), and scripted experts for prior data."""

from vgsd_ros.envs.base import ActionSpec, Env


def make_env(name: str, **kwargs) -> Env:
    """An environment by name: ``pointmass`` (or ``kitchen`` once it exists)."""
    if name == "pointmass":
        from vgsd_ros.envs.pointmass import PointMass

        return PointMass(**kwargs)
    raise ValueError(f"env: expected 'pointmass', got {name!r}")


__all__ = ["ActionSpec", "Env", "make_env"]
