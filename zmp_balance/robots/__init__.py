"""Robot descriptions written by the project (docs/humanoid.md).

``humanoid``: a 50 kg, 1.70 m humanoid rooted at the pelvis, as an MJCF (``humanoid.xml``: free
joint ``floating_base``, rotor inertia, motors, the keyframe ``stand``) and its URDF twin
(``humanoid.urdf``: no world link; whoever loads it adds the free joint). The files ship inside
the package (``package_data``) and in ``share/zmp_balance/robots`` (``data_files``).
"""

from __future__ import annotations

from pathlib import Path

ROBOTS_DIR = Path(__file__).resolve().parent
SUFFIXES = {"mjcf": ".xml", "urdf": ".urdf"}


def available() -> tuple[str, ...]:
    """Names of the robots shipped here (those with an MJCF file), sorted."""
    return tuple(sorted(p.stem for p in ROBOTS_DIR.glob("*.xml")))


def model_path(name: str, fmt: str = "mjcf") -> Path:
    """Absolute path of robot ``name``'s description in format ``fmt`` ("mjcf" or "urdf").

    Resolved next to this module, so it works from a source checkout, an editable install and
    an installed package alike. Raises ValueError for an unknown format and FileNotFoundError
    (listing the robots there are) for an unknown name.
    """
    try:
        suffix = SUFFIXES[fmt]
    except KeyError:
        raise ValueError(f"unknown model format '{fmt}' (one of: {', '.join(SUFFIXES)})") from None
    path = ROBOTS_DIR / f"{name}{suffix}"
    if not path.is_file():
        raise FileNotFoundError(f"no {fmt} model '{name}' in {ROBOTS_DIR} "
                                f"(robots: {', '.join(available()) or 'none'})")
    return path
