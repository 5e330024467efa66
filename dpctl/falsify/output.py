"""What `dpctl falsify` and `dpctl envelope` write into --out (and nowhere else).

Falsification::

    OUT/falsify.yaml          the falsification, self-contained (base inlined)
    OUT/falsify.json          outcome: per search run best margin, first counterexample, speed
    OUT/evaluations.parquet   every evaluation: decision variables, physical values, margins
    OUT/<name>-worst.yaml     the worst scenario found: `dpctl run` replays it bit for bit
    OUT/<name>-worst.mcap     its log
    OUT/convergence.png/.svg  best margin vs simulations (and the random baseline's)
    OUT/summary.md, summary.html

Envelope::

    OUT/envelope.yaml, envelope.json, points.parquet, envelope.csv, envelope.png/.svg,
    OUT/summary.md, summary.html

An out folder must be new or empty; with `force` it may hold an earlier output of the same
command (its files are replaced, nothing else is touched).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from dpctl import __version__
from dpctl.atomic import atomic_path, write_text_atomic
from dpctl.errors import InputError, Problem
from dpctl.falsify.models import Loaded


def prepare_out(out: Path, kind: str, force: bool) -> None:
    """Create `out`, refusing a non-empty folder unless `force` and it holds our own output."""
    marker = out / f"{kind}.json"
    if out.exists() and not out.is_dir():
        raise InputError([Problem.usage("--out", f"{out} exists and is not a folder")])
    if out.exists() and any(out.iterdir()):
        if not marker.exists():
            raise InputError([Problem.usage("--out", (
                f"{out} is not empty and holds no earlier `dpctl {kind}` output; choose a new or "
                "empty folder"))])
        if not force:
            raise InputError([Problem.usage("--out", (
                f"{out} already holds a `dpctl {kind}` output; pass --force to replace it, or "
                "choose another folder"))])
    out.mkdir(parents=True, exist_ok=True)


def write_definition(out: Path, loaded: Loaded) -> Path:
    return write_text_atomic(out / f"{loaded.kind}.yaml", (
        f"# {loaded.name}: the {loaded.kind} file run into this folder, self-contained (base "
        f"inlined).\n# From {loaded.file}.\n"
        + yaml.safe_dump(loaded.definition(), sort_keys=False, allow_unicode=True)))


def write_json(path: Path, doc: dict[str, Any]) -> Path:
    doc = {"dpctl_version": __version__, **doc}
    return write_text_atomic(path, json.dumps(doc, indent=2, allow_nan=False) + "\n")


def write_table(path: Path, records: list[dict[str, Any]]) -> Path:
    """Records as a Parquet table (columns in first-seen order, missing cells null)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, None] = {}
    for r in records:
        cols.update(dict.fromkeys(r))
    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in records])
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


def write_figure(path: Path, fig: Any) -> Path:
    """The figure as PNG at `path` and as SVG beside it (the HTML page embeds the SVG)."""
    import matplotlib.pyplot as plt

    for p, fmt in ((path, "png"), (path.with_suffix(".svg"), "svg")):
        with atomic_path(p) as tmp:
            fig.savefig(tmp, format=fmt, dpi=110)
    plt.close(fig)
    return path


def md_table(head: list[str], rows: list[list[Any]]) -> list[str]:
    from dpctl.report.render import _md_table

    return _md_table(head, rows)


def html_page(title: str, blocks: list[tuple[str, Any]]) -> str:
    """A self-contained HTML page: blocks of ("h2"|"p"|"table"|"img", content)."""
    from dpctl.report.render import _h, _html_table, figure_html

    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{_h(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}"
             ".pass{color:#070}.fail{color:#a00}</style></head><body>",
             f"<h1>{_h(title)}</h1>"]
    for kind, content in blocks:
        if kind == "table":
            parts.append(_html_table(*content))
        elif kind == "img":
            parts.append(figure_html({"svg": content.with_suffix(".svg")}, content.name,
                                     content.stem))
        else:
            parts.append(f"<{kind}>{_h(content)}</{kind}>")
    parts.append("</body></html>")
    return "\n".join(parts)
