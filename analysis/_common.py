"""Helpers shared by the analysis scripts: output folder, CSV + PNG writing."""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def parser(description: str) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--quick", action="store_true", help="small, fast version (used by the tests)")
    ap.add_argument("--out", default="out", help="folder for the CSV and PNG files (default out/)")
    return ap


def out_dir(path: str) -> Path:
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def save_csv(df: pd.DataFrame, folder: Path, name: str) -> Path:
    f = folder / f"{name}.csv"
    df.to_csv(f, index=False)
    print(f"wrote {f}")
    return f


def save_png(fig, folder: Path, name: str) -> Path:  # type: ignore[no-untyped-def]
    f = folder / f"{name}.png"
    fig.savefig(f, dpi=130, bbox_inches="tight")
    print(f"wrote {f}")
    return f


def pyplot():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def campaign_figure(name: str, doc: str, quick_overrides: dict
                    ) -> tuple[argparse.Namespace, Path, pd.DataFrame]:
    """Command line of a campaign-figure script (``--store``, ``--jobs``), and the summary."""
    ap = parser(doc.splitlines()[0])
    ap.add_argument("--store", default=None, help="campaign store to read (default: run it)")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args()
    out = out_dir(args.out)
    df = campaign_summary(name, args.store, out, args.quick, quick_overrides, args.jobs)
    return args, out, df


def campaign_summary(name: str, store: str | None, out: Path, quick: bool,
                     quick_overrides: dict, jobs: int | None = None) -> pd.DataFrame:
    """Summary of a campaign store; runs the campaign first when needed.

    With ``store`` given and existing, the store is only read (run the
    campaign with ``aoi-des campaign run``). Otherwise the bundled campaign
    ``name`` runs into ``out/<name>.sqlite`` (with ``quick_overrides`` in
    ``--quick`` mode, into ``out/<name>_quick.sqlite``); re-running resumes.
    """
    from aoi_des.experiments.campaign import load_campaign
    from aoi_des.experiments.reports import campaign_summary as summary
    from aoi_des.experiments.runner import run_campaign

    if store is not None and Path(store).exists():
        return summary(store)
    path = Path(store) if store else out / f"{name}{'_quick' if quick else ''}.sqlite"
    camp = load_campaign(name, overrides=quick_overrides if quick else None)
    rec = run_campaign(camp, path, n_jobs=jobs, progress=False)
    print(f"campaign {name}: {rec.status}, store {path}")
    return summary(path)
