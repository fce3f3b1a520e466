"""The default configuration files of dockctl, shipped as package data (``dockctl.configs``).

Read them through ``importlib.resources`` (``dockctl.host.configuration.find_config``), never by
a path relative to the source tree: installed from a wheel they live in site-packages.
"""
