"""The old static YAMLs, merged for *plain* pyvisa-sim (kept for ``tests/shaker_daq``).

Plain pyvisa-sim cannot be a faithful twin: a setter's error is a literal reply (it shifts
every later reply by one), ``*RST``/``*CLS`` are static and there is no header path; the
README no longer offers it as a dry run. :func:`write_stock_yaml` stays only as the fixture of
``tests/shaker_daq/test_real_path.py`` (the CLI's real-instrument path) until that test
moves to the twins.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import yaml

__all__ = ["write_stock_yaml", "yaml_path"]


def yaml_path(name: str) -> Path:
    """Filesystem path of a packaged device YAML (``"generator.yaml"``, ...)."""
    ref = importlib.resources.files("simulators").joinpath("yaml", name)
    with importlib.resources.as_file(ref) as path:
        return Path(path)


def write_stock_yaml(path) -> str:
    """Write both static YAMLs merged into one file; returns ``f"{path}@sim"``."""
    merged = {"spec": "1.1", "devices": {}, "resources": {}}
    for name in ("generator", "acquisition"):
        with open(yaml_path(f"{name}.yaml"), encoding="utf-8") as fp:
            data = yaml.safe_load(fp)
        merged["devices"].update(data["devices"])
        merged["resources"].update(data["resources"])
    Path(path).write_text(yaml.safe_dump(merged, sort_keys=False), encoding="utf-8")
    return f"{path}@sim"
