"""Loading scenarios: from a file or text, and the scenarios shipped with railvib."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    try:
        import tomli as _toml  # type: ignore[no-redef, import-not-found]
    except ModuleNotFoundError:
        _toml = None  # type: ignore[assignment]

from railvib.scenario.parse import _validate
from railvib.scenario.schema import (CRITERIA, GROUND_MODELS, ROUGHNESS_PRESETS, TRACK_PRESETS,
                                     TRAIN_PRESETS, Scenario, _ground_preset_names)
from railvib.scenario.values import ScenarioError, _suggest

#: Scenario files shipped with railvib (python/railvib/scenarios/*.toml).
_BUILTIN_DIR = "scenarios"


def _parse(text: str, source: str) -> dict:
    if _toml is None:  # pragma: no cover - Python 3.10 without tomli
        raise ImportError("reading scenario files needs the TOML parser tomllib (Python >= 3.11) "
                          "or, on Python 3.10, the package tomli: pip install tomli")
    try:
        return _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ScenarioError([f"not valid TOML: {exc}"], source=source) from None


def load_scenario(path_or_text, name: str | None = None) -> Scenario:
    """Read and validate a scenario.

    Parameters
    ----------
    path_or_text : str or os.PathLike
        A path to a ``.toml`` file, or the TOML text itself (a string with a
        newline or an ``=`` sign is taken as text).
    name : str, optional
        Name to use if the file has no ``name`` key (default: the file stem,
        or "scenario" for text).

    Raises
    ------
    ScenarioError
        With one message per problem (``.errors``).
    """
    if isinstance(path_or_text, str) and ("\n" in path_or_text or "=" in path_or_text):
        text, default = path_or_text, "scenario"
    else:
        path = Path(path_or_text)
        text, default = _read_scenario_file(path), path.stem
        default = name or default
        return _validate(_relative_to(_parse(text, f"scenario file {str(path)!r}"), path.parent), default)
    default = name or default
    return _validate(_parse(text, f"scenario {default!r}"), default)


def _relative_to(data: dict, folder: Path) -> dict:
    """The scenario with its file paths (ground.mesh) relative to ``folder``, the scenario file's."""
    ground = data.get("ground")
    if isinstance(ground, dict) and isinstance(ground.get("mesh"), str) and not Path(ground["mesh"]).is_absolute():
        ground["mesh"] = str((folder / ground["mesh"]).resolve())
    return data


def _read_scenario_file(path: Path) -> str:
    """The text of a scenario file; errors name the path (OSError subclasses, or a
    ScenarioError for a file that is not UTF-8 text)."""
    import errno

    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "scenario path is a folder, not a TOML file", str(path))
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, "scenario file not found", str(path))
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScenarioError([f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column "
                             f"{column} cannot be decoded; save the file as UTF-8"],
                            source=f"scenario file {str(path)!r}") from None


def builtin_scenario_names() -> tuple[str, ...]:
    """Names of the scenarios shipped with railvib (sorted)."""
    folder = resources.files("railvib").joinpath(_BUILTIN_DIR)
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def builtin_scenario(name: str) -> Scenario:
    """A scenario shipped with railvib (see :func:`builtin_scenario_names`)."""
    names = builtin_scenario_names()
    if name not in names:
        raise ValueError(f"name = {name!r}: must be one of {', '.join(map(repr, names))}"
                         + _suggest(name, names))
    text = resources.files("railvib").joinpath(_BUILTIN_DIR, f"{name}.toml").read_text("utf-8")
    return _validate(_parse(text, f"scenario {name!r}"), name)


def list_presets() -> dict[str, tuple[str, ...]]:
    """Preset names by category (for ``railvib presets``)."""
    return {
        "trains": tuple(TRAIN_PRESETS),
        "tracks": tuple(TRACK_PRESETS),
        "grounds": _ground_preset_names(),
        "roughness": ROUGHNESS_PRESETS,
        "ground_models": GROUND_MODELS,
        "criteria": CRITERIA,
        "scenarios": builtin_scenario_names(),
    }
