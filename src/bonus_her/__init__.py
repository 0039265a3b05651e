"""Random bonus rewards for DDPG + HER: trainer, evaluator and study pipeline helpers."""

from importlib import metadata

__version__ = "0.1.0"

_RECORDED_PACKAGES = ("torch", "numpy", "mujoco", "gymnasium", "gymnasium-robotics")


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on, recorded with every output."""
    recorded = {"bonus-her": __version__}
    for name in _RECORDED_PACKAGES:
        try:
            recorded[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            recorded[name] = "not installed"
    return recorded
