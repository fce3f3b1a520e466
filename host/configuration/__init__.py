"""Where dockctl finds its configuration files (see ``files.py``)."""

from __future__ import annotations

from dockctl.host.configuration.files import (
    CONFIG_PACKAGE,
    ConfigFile,
    ConfigSource,
    find_config,
    init_configs,
    packaged_config_names,
    resolved_configs,
    resolved_configs_line,
)

__all__ = [
    "CONFIG_PACKAGE",
    "ConfigFile",
    "ConfigSource",
    "find_config",
    "init_configs",
    "packaged_config_names",
    "resolved_configs",
    "resolved_configs_line",
]
