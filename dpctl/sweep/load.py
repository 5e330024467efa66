"""Loading a sweep file: parse and validate the YAML with positions, resolve the base scenario,
then expand the rows (`dpctl.sweep.expand`). The models stay in `dpctl.sweep.models`."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.scenario.loader import parse_yaml, read_text, validation_problems
from dpctl.sweep.expand import expand
from dpctl.sweep.models import Sweep, SweepFile, _problems_at, check_path, resolve_base


def sweep_from_text(text: str, file: str = "<string>", base_dir: Path | None = None) -> Sweep:
    """Validate sweep YAML text, expand and validate every row; raise InputError."""
    data, smap = parse_yaml(text, file)
    problems: list[Problem] = []
    raw_vary = data.get("sweep", {}).get("vary") if isinstance(data.get("sweep"), dict) else None
    for path in raw_vary if isinstance(raw_vary, dict) else ():
        msg = check_path(str(path))
        if msg is not None:
            problems.append(_problems_at(smap, ("sweep", "vary", path), f"sweep.vary.{path}",
                                         msg, key=True))
    try:
        spec = SweepFile.model_validate(data).sweep
    except ValidationError as exc:
        problems += validation_problems(exc, smap, SweepFile)
        problems.sort(key=lambda p: (p.line, p.col))
        raise InputError(problems) from None

    for path, axis in spec.vary.items():
        if axis.distribution is not None and spec.combine != "random":
            problems.append(_problems_at(
                smap, ("sweep", "vary", path, "distribution"), f"sweep.vary.{path}.distribution",
                f"a distribution needs combine: random (this sweep combines by {spec.combine});"
                " use values or range"))
    used = [("heatmaps", ax) for hm in spec.report.heatmaps or [] for ax in (hm.x, hm.y)]
    for key, ax in [*used, *(("lines", ln.axis) for ln in spec.report.lines or [])]:
        if ax not in spec.vary:
            problems.append(_problems_at(smap, ("sweep", "report", key), f"sweep.report.{key}",
                                         f"'{ax}' is not an axis of this sweep"))

    bdata, base_file = resolve_base(spec.base, smap, file, base_dir, ("sweep", "base"),
                                    spec.name, problems)
    if problems or bdata is None:
        problems.sort(key=lambda p: (p.file != file, p.file, p.line, p.col))
        raise InputError(problems)

    sweep = Sweep(spec=spec, file=file, text=text, smap=smap, base_data=bdata,
                  base_file=base_file, raw=data["sweep"])
    expand(sweep)  # fills rows and fingerprint; raises InputError on invalid rows
    return sweep


def load_sweep(path: str | Path) -> Sweep:
    """Load, validate and expand a sweep file."""
    p = Path(path)
    return sweep_from_text(read_text(p), str(p))
