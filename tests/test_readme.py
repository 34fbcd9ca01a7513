"""The README's Python API example runs as written (STYLE.md habit 10: examples that run)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_a_python_example() -> None:
    assert python_blocks()


@pytest.mark.parametrize("index", range(len(python_blocks())))
def test_readme_python_block_runs(index: int, tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the example writes its files into the working folder
    namespace: dict[str, object] = {}
    exec(compile(python_blocks()[index], f"README.md python block {index}", "exec"), namespace)
    res = namespace["res"]
    assert list(res.summary.policy) == ["dp", "greedy", "random",  # type: ignore[attr-defined]
                                        "random-round"]
    assert (tmp_path / "out" / "r.csv.meta.json").exists()
    assert (tmp_path / "quick.csv").exists() and (tmp_path / "quick.csv.meta.json").exists()
