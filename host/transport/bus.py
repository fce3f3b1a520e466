"""Bus selection the python-can way, plus the embedded no-hardware default.

Order of precedence (python-can's own): command-line options, then python-can's environment
variables (``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``, ``CAN_CONFIG``), then its
configuration file (``~/can.conf`` …). When none names an interface, ``dockctl`` runs
*embedded*: the virtual axes start in this process on a python-can ``virtual`` channel, found
through the ``dockctl.backends`` entry point so that host/ never imports virtual_axes/.

udp_multicast is accepted only on an interface-local (``ff?1:``) IPv6 group: python-can's
default groups (site-scope ``ff15:…`` and IPv4 ``239.74.163.2``) leave the machine.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

import can
from can import util
from dockctl.host.errors import BusError, InputError

logger = logging.getLogger(__name__)

LOCAL_GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"
DEFAULT_UDP_PORT = 43113


@dataclass(frozen=True)
class BusConfig:
    """Where the drives are: a python-can bus, or ``embedded`` (virtual axes in this process).

    Attributes:
        interface: python-can interface name, or ``None`` for the embedded backend.
        kwargs: further ``can.Bus`` keyword arguments (channel, bitrate, port, …).
    """

    interface: str | None
    kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def embedded(self) -> bool:
        return self.interface is None

    def describe(self) -> str:
        if self.embedded:
            return "embedded virtual axes"
        extra = ", ".join(f"{k}={v}" for k, v in sorted(self.kwargs.items()))
        return f"{self.interface} ({extra})"


def _check_udp_group(channel: str) -> None:
    try:
        addr = ipaddress.ip_address(channel)
    except ValueError as err:
        raise InputError(f"udp_multicast channel {channel!r} is not an IP address") from err
    if not (addr.version == 6 and addr.is_multicast and (addr.packed[1] & 0x0F) == 0x1):
        raise InputError(
            f"udp_multicast channel {channel} would leave this machine; use an interface-local "
            f"IPv6 group such as {LOCAL_GROUP}"
        )


def resolve_bus(
    interface: str | None = None,
    channel: str | None = None,
    bitrate: int | None = None,
    port: int | None = None,
    *,
    use_python_can_config: bool = True,
) -> BusConfig:
    """Resolve the bus from options, python-can's environment and config file.

    Args:
        interface: python-can interface (``virtual``, ``udp_multicast``, ``socketcan``, …).
        channel: the interface's channel (for udp_multicast the group address).
        bitrate: nominal bit rate in bit/s (ignored by virtual buses).
        port: UDP port for udp_multicast.
        use_python_can_config: also read python-can's environment variables and config file.

    Returns:
        The resolved configuration; ``interface is None`` means embedded.

    Raises:
        InputError: an unsafe or malformed combination.
    """
    merged: dict[str, Any] = {}
    if use_python_can_config and interface is None:
        file_cfg = util.load_file_config() or {}
        env_cfg = util.load_environment_config() or {}
        merged.update({k: v for k, v in file_cfg.items() if v is not None})
        merged.update({k: v for k, v in env_cfg.items() if v is not None})
    if interface is not None:
        merged["interface"] = interface
    if channel is not None:
        merged["channel"] = channel
    if bitrate is not None:
        merged["bitrate"] = bitrate
    if port is not None:
        merged["port"] = port
    iface = merged.pop("interface", None)
    if iface is None:
        if merged.get("channel") is not None:
            raise InputError("--channel given without --interface")
        return BusConfig(None, {})
    if iface == "udp_multicast":
        merged.setdefault("channel", LOCAL_GROUP)
        merged.setdefault("port", DEFAULT_UDP_PORT)
        _check_udp_group(str(merged["channel"]))
        merged.pop("bitrate", None)
    if "bitrate" in merged:
        try:
            merged["bitrate"] = int(merged["bitrate"])
        except (TypeError, ValueError) as err:
            raise InputError(f"bitrate {merged['bitrate']!r} is not an integer") from err
    if "port" in merged:
        try:
            merged["port"] = int(merged["port"])
        except (TypeError, ValueError) as err:
            raise InputError(f"port {merged['port']!r} is not an integer") from err
        if not 1 <= merged["port"] <= 65535:
            raise InputError(f"port {merged['port']} is outside 1..65535")
    return BusConfig(str(iface), merged)


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the python-can bus of a non-embedded configuration.

    Raises:
        BusError: the interface could not be opened.
    """
    if config.embedded:
        raise BusError("embedded configuration has no external bus; start the backend first")
    kwargs = dict(config.kwargs)
    if config.interface == "virtual":
        kwargs.setdefault("receive_own_messages", False)
    try:
        bus = can.Bus(interface=config.interface, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as err:
        raise BusError(f"cannot open CAN bus {config.describe()}: {err}") from err
    if config.interface == "udp_multicast":
        _enlarge_receive_buffer(bus)
    logger.info("opened CAN bus %s", config.describe())
    return bus


def _enlarge_receive_buffer(bus: can.BusABC, size_bytes: int = 4 << 20) -> None:
    """Best effort: a 4 MiB socket receive buffer for udp_multicast.

    The host hears every frame on the group, its own included (8 axes × 250 Hz setpoints come
    back to it); the default buffer drops frames in bursts on a loaded machine. The kernel caps
    the size at net.core.rmem_max; python-can has no option for it.
    """
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size_bytes)
    except OSError as err:
        logger.info("could not enlarge the udp receive buffer: %s", err)


def load_embedded_backend(name: str = "embedded") -> Any:
    """Return the class registered under ``dockctl.backends`` (the virtual axes by default)."""
    for ep in entry_points(group="dockctl.backends"):
        if ep.name == name:
            return ep.load()
    raise BusError(f"no '{name}' backend installed (is the dockctl package installed with pip -e .?)")


def add_bus_arguments(parser: Any) -> None:
    """Add ``--interface/--channel/--bitrate/--port`` to an argparse parser."""
    g = parser.add_argument_group("bus (default: embedded virtual axes in this process)")
    g.add_argument("--interface", help="python-can interface: virtual, udp_multicast, socketcan, …")
    g.add_argument("--channel", help="python-can channel (udp_multicast: an ff11:… group)")
    g.add_argument("--bitrate", type=int, help="nominal bit rate, bit/s (default 1000000)")
    g.add_argument("--port", type=int, help=f"udp_multicast port (default {DEFAULT_UDP_PORT})")


def bus_from_args(args: Any) -> BusConfig:
    """Resolve the bus from parsed ``add_bus_arguments`` options."""
    return resolve_bus(args.interface, args.channel, args.bitrate, args.port)
