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

import contextlib
import json
from pathlib import Path
from typing import Any

import yaml

from dpctl import __version__
from dpctl.atomic import atomic_path, write_text_atomic
from dpctl.errors import InputError, Problem
from dpctl.falsify.models import Loaded

#: files a falsification or an envelope writes under fixed names (besides kept scenarios)
OUTPUTS = {
    "falsify": ("evaluations.parquet", "convergence.png", "convergence.svg", "summary.md",
                "summary.html", "falsify.yaml"),
    "envelope": ("points.parquet", "envelope.csv", "envelope.png", "envelope.svg",
                 "summary.md", "summary.html", "envelope.yaml"),
    "tune": ("tuned.yaml", "falsify-tuned.yaml", "falsify-start.yaml", "rounds.csv",
             "cases.csv", "rounds.png", "rounds.svg", "summary.md", "summary.html", "tune.yaml"),
}
#: scenario files an output of `kind` writes under generated names (globs)
GENERATED = {"tune": ("case-*-start.yaml", "case-*-tuned.yaml",
                      "counterexample-start-seed*.yaml")}


def _earlier_files(out: Path, kind: str) -> list[Path]:
    """The files an earlier output of `kind` in `out` wrote (its JSON lists them; older ones
    and an interrupted one that has no JSON yet: the fixed names, the `GENERATED` ones and, for
    falsify, the ``*.yaml``/``*.mcap`` scenario files named after the definition's name)."""
    marker = out / f"{kind}.json"
    names: set[str] = set(OUTPUTS[kind])
    with contextlib.suppress(OSError, ValueError, TypeError, AttributeError):
        doc = json.loads(marker.read_text(encoding="utf-8"))
        names.update(str(n) for n in doc.get("files", []) if isinstance(n, str))
        for c in doc.get("cases", []) or [doc.get("worst", {})]:
            names.update(str(c[k]) for k in ("yaml", "log") if isinstance(c.get(k), str))
    with contextlib.suppress(OSError, yaml.YAMLError, AttributeError, TypeError):
        name = yaml.safe_load((out / f"{kind}.yaml").read_text(encoding="utf-8"))[kind]["name"]
        if kind == "falsify" and isinstance(name, str):
            names.update(p.name for p in out.glob(f"{glob_escape(name)}-*")
                         if p.suffix in (".yaml", ".mcap"))
    for pattern in GENERATED.get(kind, ()):
        names.update(p.name for p in out.glob(pattern))
    files = [out / n for n in sorted(names) if "/" not in n and "\\" not in n
             and n not in ("", ".", "..")]
    return [p for p in files if p.is_file() or p.is_symlink()]


def glob_escape(name: str) -> str:
    import glob

    return glob.escape(name)


def prepare_out(out: Path, kind: str, force: bool) -> None:
    """Create `out`, refusing a non-empty folder unless `force` and it holds our own output.

    With `force`, the earlier output's files are removed first (its JSON, the marker, last),
    so that an interrupted new run can never leave the new definition beside the old results;
    nothing else in the folder is touched.
    """
    marker = out / f"{kind}.json"
    definition = out / f"{kind}.yaml"
    if out.exists() and not out.is_dir():
        raise InputError([Problem.usage("--out", f"{out} exists and is not a folder")])
    if out.exists() and any(out.iterdir()):
        if not (marker.is_file() or definition.is_file()):
            raise InputError([Problem.usage("--out", (
                f"{out} is not empty and holds no earlier `dpctl {kind}` output; choose a new or "
                "empty folder"))])
        if not force:
            raise InputError([Problem.usage("--out", (
                f"{out} already holds a `dpctl {kind}` output; pass --force to replace it, or "
                "choose another folder"))])
        old = _earlier_files(out, kind)
        for p in sorted(old, key=lambda p: p.name in (marker.name, definition.name)):
            p.unlink(missing_ok=True)
        marker.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)


def write_definition(out: Path, loaded: Loaded) -> Path:
    return write_text_atomic(out / f"{loaded.kind}.yaml", (
        f"# {loaded.name}: the {loaded.kind} file run into this folder, self-contained (base "
        f"inlined).\n# From {loaded.file}.\n"
        + yaml.safe_dump(loaded.definition(), sort_keys=False, allow_unicode=True)))


def write_json(path: Path, doc: dict[str, Any]) -> Path:
    doc = {"dpctl_version": __version__, **doc}
    return write_text_atomic(path, json.dumps(doc, indent=2, allow_nan=False) + "\n")


# -- typed tables (the sweep's convention: dpctl.sweep.columns, dpctl.sweep.store) -----------

#: one column: (name, Arrow type name, unit, description)
Column = tuple[str, str, str, str]


def _arrow(type_name: str) -> Any:
    import pyarrow as pa

    return {"float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(),
            "string": pa.string(), "list<float64>": pa.list_(pa.float64()),
            "list<string>": pa.list_(pa.string())}[type_name]


def _cell(type_name: str, v: Any) -> Any:
    """A value coerced to its column's type (None stays null; NaN floats stay NaN)."""
    if v is None:
        return None
    if type_name == "float64":
        return float(v)
    if type_name == "int64":
        return int(v)
    if type_name == "bool":
        return bool(v)
    if type_name == "string":
        return str(v)
    if type_name == "list<float64>":
        return [float(x) for x in v]
    return [str(x) for x in v]


def typed_table(columns: list[Column], records: list[dict[str, Any]],
                meta: dict[str, str]) -> Any:
    """An Arrow table with one typed field per column (unit and description in the field's
    metadata; never a null-typed or object column), `meta` as the schema's metadata."""
    import pyarrow as pa

    fields = [pa.field(n, _arrow(t), metadata={"unit": u, "description": d})
              for n, t, u, d in columns]
    arrays = [pa.array([_cell(t, r.get(n)) for r in records], type=_arrow(t))
              for n, t, _, _ in columns]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


def _write_parquet(path: Path, table: Any) -> Path:
    import pyarrow.parquet as pq

    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


def write_table(path: Path, columns: list[Column], records: list[dict[str, Any]],
                meta: dict[str, str]) -> Path:
    """Records as a typed Parquet table (`typed_table`)."""
    return _write_parquet(path, typed_table(columns, records, meta))


def write_evaluations(path: Path, records: list[dict[str, Any]], space: Any,
                      objective: str) -> Path:
    """A falsification's evaluations as ``evaluations.parquet`` (`dpctl.falsify.tables`)."""
    from dpctl.falsify.tables import evaluation_columns, evaluation_meta

    return write_table(path, evaluation_columns(space), records,
                       evaluation_meta(space, objective))


def write_points(path: Path, points: list[dict[str, Any]], axis_path: str,
                 axis_values: list[Any], limit_path: str, tolerance: float) -> Path:
    """An envelope's points as ``points.parquet`` (`dpctl.falsify.tables`)."""
    from dpctl.falsify.tables import envelope_meta, point_columns, point_record

    cols = point_columns(axis_path, axis_values, limit_path)
    recs = [point_record(p, axis_path, limit_path, cols[0][1]) for p in points]
    return write_table(path, cols, recs, envelope_meta(axis_path, limit_path, tolerance))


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
