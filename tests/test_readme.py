"""Every command the README shows, run as a reader would run it: each `$ ...` line
of its console blocks and each of its Python blocks, in a fresh folder. Read from
README.md itself, so a command added there is tested without touching this file."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _blocks(lang: str) -> list[str]:
    return [body for tag, body in re.findall(r"^```(\w*)\n(.*?)^```", README.read_text(), re.S | re.M) if tag == lang]


def console_commands() -> list[str]:
    return [line[2:].strip() for block in _blocks("console") for line in block.splitlines() if line.startswith("$ ")]


def _env() -> dict:
    env = dict(os.environ)
    # The lwrsim of this interpreter first (the README's commands assume it is installed).
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    return env


def _fresh_folder(tmp_path: Path, command: str) -> Path:
    """A folder for the command, with the source tree's files it names (e.g.
    tests/data/...) linked in, as a reader in a checkout would have them."""
    for token in command.split():
        if "/" in token and not token.startswith(("-", "/")) and (ROOT / token).exists():
            top = token.split("/")[0]
            if not (tmp_path / top).exists():
                (tmp_path / top).symlink_to(ROOT / top)
    return tmp_path


def test_the_readme_shows_commands():
    assert len(console_commands()) >= 5 and _blocks("python"), "README.md lost its console or Python block"


# Commands that open a window: run here without a display, where they must refuse
# and say what to use instead (tests/test_viz.py plays the window itself on Xvfb).
INTERACTIVE = ("lwrsim view",)


def _run_command(command: str, cwd: Path) -> None:
    env = _env()
    interactive = command.startswith(INTERACTIVE)
    if interactive:
        for key in ("DISPLAY", "WAYLAND_DISPLAY"):
            env.pop(key, None)
    p = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    report = f"$ {command}\nexit {p.returncode}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    assert "Traceback" not in p.stderr, report
    if interactive:
        assert p.returncode == 2 and "animate" in p.stderr and "report" in p.stderr, report
        return
    assert p.returncode == 0, report
    # An output it says it wrote is a complete one.
    for written in re.findall(r"written to (\S+)/", p.stdout):
        assert (cwd / written / ".lwrsim-run").is_file(), f"{written} is not a complete output directory"


def _console_blocks() -> list[list[str]]:
    return [[line[2:].strip() for line in block.splitlines() if line.startswith("$ ")] for block in _blocks("console")]


@pytest.mark.slow
@pytest.mark.parametrize("block", _console_blocks(), ids=lambda b: b[0].split(" #")[0].strip() if b else "empty")
def test_readme_console_block(block, tmp_path):
    """A console block's commands in order, in one folder, as a reader types them
    (a later command may use what an earlier one wrote, e.g. runs/joint)."""
    for command in block:
        _run_command(command, _fresh_folder(tmp_path, command))


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_readme_python_block(index, tmp_path):
    """Python blocks 1..index run as one script, as a reader pastes them into one
    session (a later block uses the names an earlier one defined)."""
    code = "\n".join(_blocks("python")[: index + 1])
    for token in re.findall(r"[\"']([\w./-]+)[\"']", code):  # files of the source tree it names
        _fresh_folder(tmp_path, token)
    script = tmp_path / "readme_example.py"
    script.write_text(code)
    p = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600
    )
    assert p.returncode == 0, f"{code}\nexit {p.returncode}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
