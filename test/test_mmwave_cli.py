"""Configuring the radar over a serial port: a pseudo-terminal plays the AWR1843's CLI."""
from __future__ import annotations

import os
import threading
import tty

import pytest

from radarpose_ros.core.radar.mmwave_cli import MmwaveCliError, cfg_commands, configure_radar


class FakeRadarCli(threading.Thread):
    """Reads commands from the pty master like the SDK demo: echo, then Done or an error, then a prompt."""

    def __init__(self, reject: str | None = None, silent_on: str | None = None, boot_noise: bytes = b""):
        super().__init__(daemon=True)
        self.master, slave = os.openpty()
        tty.setraw(slave)  # a serial line, not a terminal: no echo, no line editing
        self.port = os.ttyname(slave)
        self._slave = slave
        self.reject, self.silent_on = reject, silent_on
        self.received: list[str] = []
        if boot_noise:
            os.write(self.master, boot_noise)

    def run(self) -> None:
        pending = b""
        while True:
            try:
                chunk = os.read(self.master, 1024)
            except OSError:
                return
            if not chunk:
                return
            pending += chunk
            while b"\n" in pending:
                raw, pending = pending.split(b"\n", 1)
                line = raw.decode().strip()
                self.received.append(line)
                if self.silent_on and line.startswith(self.silent_on):
                    continue
                reply = f"{line}\r\n"
                if self.reject and line.startswith(self.reject):
                    reply += "Error -1\r\n"
                elif line.startswith("bogus"):
                    reply += f"'{line}' is not recognized as a CLI command\r\n"
                else:
                    reply += "Done\r\n"
                os.write(self.master, (reply + "mmwDemo:/>").encode())

    def close(self) -> None:
        os.close(self._slave)
        os.close(self.master)


@pytest.fixture
def radar(request):
    cli = FakeRadarCli(**getattr(request, "param", {}))
    cli.start()
    yield cli
    cli.close()


@pytest.mark.parametrize("radar", [{"boot_noise": b"\x00\xffxWR18xx MMW Demo 03.06\r\nmmwDemo:/>"}], indirect=True)
def test_every_line_is_sent_and_confirmed(radar, study_cfg_path):
    configure_radar(radar.port, study_cfg_path, timeout_s=2.0)
    assert radar.received == [command for _, command in cfg_commands(study_cfg_path)]
    assert radar.received[-1] == "sensorStart"


@pytest.mark.parametrize("radar", [{"reject": "profileCfg"}], indirect=True)
def test_a_rejected_line_is_named(radar, study_cfg_path):
    with pytest.raises(MmwaveCliError, match=r"awr1843_pose.cfg:12: the radar rejected 'profileCfg 0 77.*Error -1"):
        configure_radar(radar.port, study_cfg_path, timeout_s=2.0)
    assert "sensorStart" not in radar.received  # nothing after the failing line


@pytest.mark.parametrize("radar", [{"silent_on": "frameCfg"}], indirect=True)
def test_silence_is_a_timeout_naming_the_line(radar, study_cfg_path):
    with pytest.raises(MmwaveCliError, match=r":16: no answer from the radar to 'frameCfg"):
        configure_radar(radar.port, study_cfg_path, timeout_s=0.5)


def test_missing_port():
    with pytest.raises(MmwaveCliError, match="cannot open the radar's CLI port /dev/does-not-exist"):
        configure_radar("/dev/does-not-exist", __file__)
