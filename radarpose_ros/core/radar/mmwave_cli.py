"""Configuring the AWR1843 through its mmWave SDK CLI serial port (pyserial). No ROS import.

The demo firmware echoes each command, answers ``Done`` when it accepted it or
a line with ``Error`` / ``not recognized`` when it did not, then prints its
prompt. Bytes left over from boot are discarded before the first command.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from radarpose_ros.core.errors import RadarposeError

ACCEPTED = ("Done",)
REJECTED = ("Error", "error", "not recognized", "Invalid", "invalid")


class MmwaveCliError(RadarposeError, RuntimeError):
    """The radar's CLI could not be opened or rejected a line; names the line."""


def cfg_commands(path: str | Path) -> list[tuple[int, str]]:
    """(line number, command) of every non-empty, non-comment line."""
    commands = []
    for number, raw in enumerate(Path(path).read_text().splitlines(), start=1):
        line = raw.split("%", 1)[0].strip()
        if line:
            commands.append((number, line))
    return commands


def configure_radar(port: str, cfg_path: str | Path, baud: int = 115200, timeout_s: float = 2.0,
                    log: Callable[[str], None] | None = None) -> None:
    """Send a .cfg to the radar line by line, each confirmed by ``Done``."""
    log = log or (lambda _: None)
    try:
        import serial  # pyserial, only needed when a radar is configured
    except ImportError:
        raise MmwaveCliError("pyserial is not installed (pip install pyserial==3.5)") from None
    try:
        link = serial.Serial(port, baud, timeout=0.05)
    except (serial.SerialException, OSError) as error:
        raise MmwaveCliError(f"cannot open the radar's CLI port {port}: {error}") from None
    try:
        _discard_stray_bytes(link)
        for number, command in cfg_commands(cfg_path):
            link.write(command.encode("ascii") + b"\n")
            link.flush()
            reply = _await_verdict(link, timeout_s)
            if reply is None:
                raise MmwaveCliError(f"{cfg_path}:{number}: no answer from the radar to '{command}' within "
                                     f"{timeout_s:g} s (wrong port or baud rate, or the radar is not running "
                                     "the mmWave SDK demo)")
            if not any(word in reply for word in ACCEPTED):
                raise MmwaveCliError(f"{cfg_path}:{number}: the radar rejected '{command}': {reply.strip()}")
        log(f"radar configured from {cfg_path} over {port}")
    finally:
        link.close()


def _discard_stray_bytes(link, quiet_s: float = 0.1, limit_s: float = 1.0) -> None:
    """Read until the line has been quiet for ``quiet_s`` (boot banners, a half-sent prompt)."""
    link.reset_input_buffer()
    deadline = time.monotonic() + limit_s
    last = time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - last < quiet_s:
        if link.read(256):
            last = time.monotonic()


def _await_verdict(link, timeout_s: float) -> str | None:
    """The first reply line that says Done or an error; None on timeout."""
    deadline = time.monotonic() + timeout_s
    pending = b""
    while time.monotonic() < deadline:
        pending += link.read(256)
        *lines, pending = pending.split(b"\n")
        for raw in lines:
            line = raw.decode("ascii", errors="replace").strip()
            if any(word in line for word in ACCEPTED + REJECTED):
                return line
    return None
