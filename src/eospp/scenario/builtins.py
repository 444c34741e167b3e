"""The scenarios shipped inside the package (`eospp scenarios`), as TOML files in builtin/."""

from __future__ import annotations

import tomllib
from importlib import resources
from typing import TYPE_CHECKING

from eospp.scenario.errors import ScenarioError

if TYPE_CHECKING:
    from eospp.scenario.model import Scenario


def _folder():
    return resources.files("eospp.scenario").joinpath("builtin")


def builtin_names() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    files = _folder().iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in builtin_names():
        raise ScenarioError(f"unknown scenario {name!r} (built-ins: "
                            f"{', '.join(builtin_names())})")
    return _folder().joinpath(f"{name}.toml").read_text("utf-8")


def builtin_scenario(name: str) -> Scenario:
    """A built-in scenario by name (`calm`, `obstacle`, `obstacle-blocking`, `wind`, …)."""
    text = builtin_text(name)  # an unknown name answers before the model is imported
    from eospp.scenario.reader import parse_scenario  # the model and numpy: not to list names

    return parse_scenario(text, default_name=name, source=f"{name}.toml")


def builtin_description(name: str) -> str:
    """The one-line `description` of a built-in scenario, read without building it."""
    return str(tomllib.loads(builtin_text(name)).get("description", ""))
