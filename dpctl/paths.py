"""Expanding the PATH arguments of the commands: files, folders and globs."""

from __future__ import annotations

import contextlib
import errno
import glob
import hashlib
import os
import re
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem

LINK_LOOP = "is a symbolic link loop (it points back to itself); fix or remove the link"


def natural_key(p: Path) -> list[Any]:
    """Sort key that puts fig9 before fig10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(p))]


def expand_paths(
    paths: list[str], patterns: tuple[str, ...], what: str,
    claim_dir: Callable[[Path], bool] | None = None,
) -> list[Path]:
    """Files as given; folders searched recursively for `patterns` (hidden files skipped);
    globs expanded; duplicates dropped, order kept. `claim_dir(folder)` may take a folder whole
    (it is returned as is). Every path that yields nothing is an InputError, all at once."""
    out: list[Path] = []
    problems: list[Problem] = []
    for raw in paths:
        p = Path(raw)
        broken = link_problem(p)
        if broken:
            problems.append(Problem(raw, 1, 1, "", broken))
        elif p.is_dir():
            if claim_dir is not None and claim_dir(p):
                out.append(p)
                continue
            found = sorted({q for pat in patterns for q in p.rglob(pat)
                            if not q.name.startswith(".")}, key=natural_key)
            links = {q: why for q in found if (why := link_problem(q))}
            problems += [Problem.in_file(str(q), why) for q, why in links.items()]
            found = [q for q in found if q not in links]
            if not found and not problems:
                problems.append(Problem.in_file(raw, f"folder holds no {what}"))
            out.extend(found)
        elif p.exists():
            out.append(p)
        elif any(c in raw for c in "*?["):
            matches = sorted((Path(m) for m in glob.glob(raw, recursive=True)), key=natural_key)
            if not matches:
                problems.append(Problem.in_file(raw, "pattern matches no file"))
            out.extend(m for m in matches if m.is_file() or link_problem(m))
        else:
            problems.append(Problem.in_file(raw, "no such file or folder"))
    if problems:
        raise InputError(problems)
    unique: dict[Path, Path] = {}
    for p in out:
        unique.setdefault(resolved(p), p)
    return list(unique.values())


def link_problem(p: Path) -> str | None:
    """'is a symbolic link loop' / 'is a dangling symbolic link' for a broken link, else None."""
    p = Path(p)
    if not p.is_symlink() or p.exists():
        return None
    try:
        p.resolve(strict=True)
    except (RuntimeError, OSError) as exc:
        if not isinstance(exc, OSError) or exc.errno == errno.ELOOP:
            return LINK_LOOP
    return "is a dangling symbolic link (its target does not exist)"


def resolved(p: Path) -> Path:
    """p resolved (absolute, links followed); a link loop raises InputError naming it."""
    try:
        return p.resolve()
    except (RuntimeError, OSError):
        raise InputError([Problem(str(p), 1, 1, "", LINK_LOOP)]) from None


# -- names that become file names ------------------------------------------------------------

#: the characters a name that becomes a file name may hold
SAFE_NAME_CHARS = "A-Za-z0-9._+-"
#: longest name that becomes a file name (leaves room for suffixes under NAME_MAX = 255)
MAX_NAME_LEN = 120
_SAFE_NAME = re.compile(rf"[A-Za-z0-9_+-][{SAFE_NAME_CHARS}]*")
_UNSAFE_RUN = re.compile(rf"[^{SAFE_NAME_CHARS}]+")


def name_problem(name: str) -> str | None:
    """Why `name` cannot name a file (None if it can): safe alphabet, length cap, no leading dot."""
    if not name:
        return "must not be empty"
    if len(name) > MAX_NAME_LEN:
        return (f"is {len(name)} characters long; at most {MAX_NAME_LEN} (it names the log "
                "file)")
    if not _SAFE_NAME.fullmatch(name):
        bad = sorted({c for c in name if not re.fullmatch(f"[{SAFE_NAME_CHARS}]", c)})
        shown = " ".join(repr(c) for c in bad[:8])
        why = f"holds {shown}" if bad else "starts with '.'"
        return (f"{why}: a name may hold only letters A-Z a-z, digits, and . _ + - and must not "
                "start with '.' (it names the log file)")
    return None


def safe_file_name(name: Any, fallback: str = "unnamed") -> str:
    """`name` made safe as a file name: unsafe runs as '_', no leading '.', at most MAX_NAME_LEN
    characters (a long name keeps a hash of the whole)."""
    text = str(name) if name is not None else ""
    clean = _UNSAFE_RUN.sub("_", text).lstrip(".") or fallback
    if len(clean) > MAX_NAME_LEN:
        digest = hashlib.sha256(text.encode("utf-8", "replace")).hexdigest()[:10]
        clean = f"{clean[:MAX_NAME_LEN - 11]}-{digest}"
    return clean


def output_under(out_dir: Path, name: Any, suffix: str, sub: str = "") -> Path:
    """`out_dir/sub/<safe name><suffix>`, checked to stay under out_dir once resolved."""
    base = Path(out_dir) / sub if sub else Path(out_dir)
    path = base / f"{safe_file_name(name)}{suffix}"
    root = Path(out_dir).resolve()
    if not path.resolve().is_relative_to(root):
        raise InputError([Problem(str(path), 1, 1, "", f"would be written outside {out_dir} "
                                  "(a symlink inside it?); choose another --out")])
    return path


# -- output locations ------------------------------------------------------------------------

def _first_existing(p: Path) -> Path:
    q = p
    while not q.exists() and not q.is_symlink() and q != q.parent:
        q = q.parent
    return q


def _writable_dir_problem(d: Path) -> str | None:
    """Why files cannot be created in folder d (None if a probe file can be)."""
    if d.is_symlink() and not d.exists():
        return f"{d} is a dangling symbolic link"
    if not d.is_dir():
        return f"{d} is not a folder"
    probe = d / f".dpctl-probe-{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as exc:
        return f"cannot create files in {d}: {exc.strerror}"
    try:
        os.write(fd, b"x")
    except OSError as exc:
        return f"cannot write in {d}: {exc.strerror}"
    finally:
        os.close(fd)
        with contextlib.suppress(OSError):
            probe.unlink()
    return None


def required_out(out: Path | None) -> Path:
    """The results folder a command was given; a usage error when --out is missing."""
    if out is None:
        raise InputError([Problem.usage("--out", "is required: give the results folder, "
                                        "--out DIR")])
    return out


def check_output_dir(path: Path, option: str) -> list[Problem]:
    """Problems with a folder an output goes into (or its first existing ancestor); nothing is
    created."""
    if path.is_symlink() and not path.exists():
        return [Problem(str(path), 1, 1, option, "is a dangling symbolic link; give a folder")]
    if path.exists():
        if not path.is_dir():
            return [Problem(str(path), 1, 1, option, "exists and is not a folder")]
        why = _writable_dir_problem(path)
    else:
        anc = _first_existing(path)
        why = (f"{anc} (a parent of it) is not a folder" if anc.exists() and not anc.is_dir()
               else _writable_dir_problem(anc))
    return [] if why is None else [Problem(str(path), 1, 1, option, why)]


def check_output_file(path: Path, option: str) -> list[Problem]:
    """Problems with a file to write: not a folder, and its folder writable."""
    if path.is_dir():
        return [Problem(str(path), 1, 1, option, "is a folder; give the file to write")]
    if path.exists() and not path.is_file():
        return [Problem(str(path), 1, 1, option, "exists and is not a regular file")]
    return check_output_dir(path.parent, option)


def check_distinct(outputs: dict[str, Path], inputs: list[Path]) -> list[Problem]:
    """No output may be an input, nor the same file as another output (compared resolved)."""
    problems: list[Problem] = []
    ins = {p.resolve(): p for p in inputs}
    seen: dict[Path, str] = {}
    for option, path in outputs.items():
        r = path.resolve()
        if r in ins:
            problems.append(Problem(str(path), 1, 1, option, f"is the input file {ins[r]}; "
                                    "it would be overwritten: give another file"))
        elif r in seen:
            problems.append(Problem(str(path), 1, 1, option, f"is also the {seen[r]} file; "
                                    "give each output its own file"))
        seen.setdefault(r, option)
    return problems
