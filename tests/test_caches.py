"""The registry of the package's caches: every process-wide cache is listed, sized and emptied
through it (the benchmark and the tests never reach into a module for one)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import aoi_des
from aoi_des import caches
from aoi_des.caches import LruCache
from aoi_des.engines import kinds, pool, streams  # noqa: F401  (they register their caches)
from aoi_des.experiments import provenance  # noqa: F401
from aoi_des.planning import closed_loop, designs  # noqa: F401

PACKAGE = Path(aoi_des.__file__).resolve().parent


def test_an_lru_cache_forgets_its_least_recently_used_entry() -> None:
    c: LruCache[int] = LruCache("tests.lru", 2, "a test cache")
    try:
        c.put("a", 1)
        c.put("b", 2)
        assert c.get("a") == 1  # "a" is now the most recent
        c.put("c", 3)
        assert "b" not in c and c.values() == [1, 3] and len(c) == 2
        assert c.get_or_make("d", lambda: 4) == 4 and c.get_or_make("d", lambda: 5) == 4
        # None is a value like any other (an infeasible design is remembered as None).
        assert c.get_or_make("none", lambda: None) is None and "none" in c
    finally:
        caches._REGISTRY.pop("tests.lru")


def test_the_registry_lists_every_module_cache_and_empties_them() -> None:
    names = {c.name for c in caches.caches()}
    assert {"config.scenario.best_snr", "engines.kinds.designs", "engines.pool.plans",
            "engines.pool.order_caches", "engines.streams.blocks",
            "planning.closed_loop.rolling_dp", "planning.closed_loop.cycles",
            "planning.designs.exact",
            "planning.designs.flights", "experiments.provenance.source_hash"} <= names
    aoi_des.load_scenario("paper")  # fills the best-SNR cache
    assert caches.cache("config.scenario.best_snr").__len__() >= 1
    assert caches.clear(["config.scenario.best_snr"]) == ["config.scenario.best_snr"]
    assert len(caches.cache("config.scenario.best_snr")) == 0
    with pytest.raises(KeyError, match="no cache named 'nosuch'"):
        caches.clear(["nosuch"])
    with pytest.raises(ValueError, match="registered already"):
        LruCache("config.scenario.best_snr", 1, "a second cache of the same name")


def test_no_module_keeps_a_cache_outside_the_registry() -> None:
    # Module-level OrderedDicts and lru_cache functions are caches; each must be registered.
    unregistered = []
    for f in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(f.read_text())
        for node in tree.body:
            if isinstance(node, ast.AnnAssign | ast.Assign) and node.value is not None \
                    and "OrderedDict(" in ast.unparse(node.value):
                unregistered.append(f"{f.relative_to(PACKAGE)}:{node.lineno}")
            if isinstance(node, ast.FunctionDef):
                decos = [ast.unparse(d) for d in node.decorator_list]
                if any("lru_cache" in d or d.endswith("cache") for d in decos) \
                        and not any(d.startswith("register_function") for d in decos):
                    unregistered.append(f"{f.relative_to(PACKAGE)}:{node.lineno}")
    assert unregistered == []
