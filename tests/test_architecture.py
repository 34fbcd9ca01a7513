"""The package's shape: layers that import one way, imports at module level, modules of one job.

* ``lint-imports`` checks the layers contract of ``pyproject.toml``
  (model <- config <- planning <- engines <- experiments <- bench <- cli);
* no import statement inside a function body, except of the optional
  extras (a missing extra is then a one-line error when it is used, not an
  import failure of the package) and the command modules that the CLI loads
  for the one command it runs (``aoi-des --help`` need not import numpy,
  scipy and pandas);
* no module above 600 lines.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "aoi_des"
OPTIONAL = ("matplotlib", "dask", "distributed", "tqdm", "pyarrow", "psutil")
#: Function-level imports allowed besides the optional extras: (file, module prefix).
CLI_LAZY = (("aoi_des/cli/main.py", "aoi_des.cli."),)
MAX_MODULE_LINES = 600


def function_level_imports() -> list[tuple[str, int, str]]:
    out = []
    for f in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import):
                    mods = [a.name for a in sub.names]
                elif isinstance(sub, ast.ImportFrom):
                    mods = [sub.module or ""]
                else:
                    continue
                rel = f.relative_to(ROOT).as_posix()
                out += [(rel, sub.lineno, m) for m in mods]
    return out


def test_layers_contract_holds() -> None:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    r = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def test_imports_are_at_module_level() -> None:
    bad = [(f, line, m) for f, line, m in function_level_imports()
           if m.split(".")[0] not in OPTIONAL
           and not any(f == ff and m.startswith(prefix) for ff, prefix in CLI_LAZY)]
    assert bad == [], "imports inside functions:\n" + "\n".join(
        f"{f}:{line}: {m}" for f, line, m in bad)


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT).as_posix()
                                        for p in PACKAGE.rglob("*.py")))
def test_modules_have_one_job(path: str) -> None:
    n = len((ROOT / path).read_text().splitlines())
    assert n <= MAX_MODULE_LINES, f"{path} has {n} lines"
