"""Where the packaged MJCF models live, in a source checkout or an installed copy."""

from __future__ import annotations

from pathlib import Path


def models_dir() -> Path:
    """Return the folder holding ``aircraft/`` and ``worlds/``.

    In a source checkout (or an editable install) that is ``<repo>/models``;
    in an installed wheel the same files are shipped as ``uavsim/models``.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "models", here.parent / "models"):
        if (candidate / "aircraft").is_dir():
            return candidate
    raise FileNotFoundError(
        f"models folder not found next to {here}: expected {here / 'models'} "
        f"or {here.parent / 'models'} to contain 'aircraft/'"
    )


def model_path(relative: str) -> Path:
    """Path of a file under the models folder, e.g. ``aircraft/x8/scene.xml``."""
    path = models_dir() / relative
    if not path.exists():
        raise FileNotFoundError(f"model file {relative!r} not found under {models_dir()}")
    return path


def scenarios_dir() -> Path:
    """The shipped scenario TOML files (``uavsim/scenarios``, package data)."""
    return Path(__file__).resolve().parent / "scenarios"


def scenario_path(name: str) -> Path:
    """Path of the shipped scenario ``name`` (``head_on`` -> .../uavsim/scenarios/head_on.toml)."""
    path = scenarios_dir() / f"{name}.toml"
    if not path.exists():
        names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
        raise FileNotFoundError(f"scenario {name!r}: not a shipped scenario ({', '.join(names)})")
    return path


def resolve_scenario(arg: str) -> Path:
    """A scenario file path, or the bare name of a shipped one (``head_on`` -> .../head_on.toml)."""
    p = Path(arg)
    if p.exists() or p.suffix:
        return p
    shipped = scenarios_dir() / f"{arg}.toml"
    if shipped.exists():
        return shipped
    names = sorted(x.stem for x in scenarios_dir().glob("*.toml"))
    raise FileNotFoundError(f"scenario {arg!r}: no such file, and not a shipped scenario ({', '.join(names)})")
