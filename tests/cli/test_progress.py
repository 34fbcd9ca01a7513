"""Progress bars: on stderr only when it is a terminal, never with ``--quiet``.

The real program runs in a subprocess whose stderr is a pseudo-terminal
(the ``pty`` module, with a window size so that tqdm has columns) or a
pipe. ``AOI_DES_PROGRESS_DELAY=0`` draws a bar at once; the default delay
(about 2 s) keeps a short run silent.
"""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios
import threading
from pathlib import Path

import pytest

from aoi_des.cli.progress import DELAY_VARIABLE, delay_s, wanted
from aoi_des.config.schema import bundled_dir

AOI_DES = [sys.executable, "-m", "aoi_des"]
SHORT_SIMULATE = ["simulate", "--replications", "300", "--jobs", "1"]


def _env(delay: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != DELAY_VARIABLE}
    if delay is not None:
        env[DELAY_VARIABLE] = delay
    return env


def run_in_terminal(argv: list[str], delay: str | None = "0") -> tuple[int, str, str]:
    """(status, stdout, stderr) of ``aoi-des ARGV`` with stderr a pseudo-terminal."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    p = subprocess.Popen([*AOI_DES, *argv], stdout=subprocess.PIPE, stderr=slave,
                         env=_env(delay))
    os.close(slave)
    chunks: list[bytes] = []

    def read() -> None:
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # the child closed its end (EIO on Linux)
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=read)
    reader.start()
    out, _ = p.communicate(timeout=300)
    reader.join(10)
    os.close(master)
    return p.returncode, out.decode(), b"".join(chunks).decode(errors="replace")


def run_piped(argv: list[str], delay: str | None = "0") -> tuple[int, str, str]:
    p = subprocess.run([*AOI_DES, *argv], capture_output=True, text=True, env=_env(delay),
                       timeout=300, check=False)
    return p.returncode, p.stdout, p.stderr


def test_simulate_bar_in_a_terminal() -> None:
    rc, out, err = run_in_terminal(SHORT_SIMULATE)
    assert rc == 0, err
    assert "simulating:" in err and "300/300" in err and "rep/s" in err
    assert out.startswith("scenario 'paper'")


def test_simulate_no_bar_when_piped() -> None:
    rc, out, err = run_piped(SHORT_SIMULATE)
    assert rc == 0
    assert err == ""
    assert out.startswith("scenario 'paper'")


def test_simulate_no_bar_with_quiet() -> None:
    rc, _, err = run_in_terminal([*SHORT_SIMULATE, "--quiet"])
    assert rc == 0
    assert "simulating" not in err and "rep" not in err


def test_simulate_short_run_draws_no_bar_with_the_default_delay() -> None:
    # 300 vectorized replications take milliseconds: well under the 2 s delay.
    rc, _, err = run_in_terminal(SHORT_SIMULATE, delay=None)
    assert rc == 0
    assert "simulating" not in err


def test_campaign_bar_in_a_terminal_only(tmp_path: Path) -> None:
    camp = str(bundled_dir() / "quick_campaign.toml")
    args = ["campaign", "run", camp, "--jobs", "1", "--set", "replications.count=20"]
    rc, _, err = run_in_terminal([*args, "--store", str(tmp_path / "a.sqlite")])
    assert rc == 0, err
    assert "replications:" in err
    rc, _, err = run_piped([*args, "--store", str(tmp_path / "b.sqlite")])
    assert rc == 0 and "replications:" not in err
    rc, _, err = run_in_terminal([*args, "--store", str(tmp_path / "c.sqlite"), "--quiet"])
    assert rc == 0 and "replications:" not in err


def _small_scenario(tmp_path: Path) -> Path:
    """The paper scenario with one task near the BS: a brute-force plan takes seconds."""
    text = (bundled_dir() / "paper.toml").read_text()
    path = tmp_path / "small.toml"
    path.write_text(text[: text.index("[[tasks]]")]
                    + '[[tasks]]\nname = "A"\nposition_m = [60.0, 30.0]\n')
    return path


def test_brute_force_plan_counts_its_searches_in_a_terminal(tmp_path: Path) -> None:
    argv = ["plan", str(_small_scenario(tmp_path)), "--set", "timing.horizon_slots=2000",
            "--cycle-method", "brute-force", "--policy", "greedy"]
    rc, out, err = run_in_terminal(argv)
    assert rc == 0, err
    assert "planning, brute-force cycle searches: 1 [" in err
    assert "== policy greedy" in out
    rc, _, err = run_in_terminal([*argv, "--quiet"])
    assert rc == 0 and "brute-force" not in err


def test_no_brute_force_bar_for_the_other_cycle_methods() -> None:
    rc, _, err = run_in_terminal(["plan", "--policy", "greedy"])
    assert rc == 0 and "planning" not in err


def test_wanted_follows_quiet_and_the_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    class Tty:
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", Tty())
    assert wanted() and not wanted(quiet=True)
    monkeypatch.setattr(sys, "stderr", None)
    assert not wanted()


@pytest.mark.parametrize(("value", "expected"), [(None, 2.0), ("0", 0.0), ("0.5", 0.5),
                                                 ("-1", 2.0), ("soon", 2.0)])
def test_delay_from_the_environment(monkeypatch: pytest.MonkeyPatch, value: str | None,
                                    expected: float) -> None:
    monkeypatch.delenv(DELAY_VARIABLE, raising=False)
    if value is not None:
        monkeypatch.setenv(DELAY_VARIABLE, value)
    assert delay_s() == expected
