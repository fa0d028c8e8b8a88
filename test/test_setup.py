"""`make setup` explains missing prerequisites in one sentence, before touching anything."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def run_setup(path_dirs: list[Path]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=os.pathsep.join(str(p) for p in path_dirs))
    return subprocess.run([sys.executable, str(REPO / "tools" / "setup_env.py")], env=env,
                          capture_output=True, text=True, timeout=60)


def test_missing_cmake_is_one_sentence(tmp_path):
    result = run_setup([tmp_path])
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "setup failed: cmake was not found on PATH; install it (Debian: apt-get install cmake) and run make setup again."
    ]


def test_missing_compiler_is_one_sentence(tmp_path):
    (tmp_path / "cmake").symlink_to(shutil.which("cmake"))
    result = run_setup([tmp_path])
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no C compiler was found" in lines[0]


def test_second_setup_is_quick_and_changes_nothing():
    stamps = REPO / ".venv" / ".radarpose-stamps"
    before = {p.name: p.read_text() for p in stamps.iterdir()}
    result = subprocess.run([sys.executable, str(REPO / "tools" / "setup_env.py")], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""  # every step was up to date
    assert {p.name: p.read_text() for p in stamps.iterdir()} == before
