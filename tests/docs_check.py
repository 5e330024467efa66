"""Run every command and code block of README.md and docs/*.md, in the order written.

    python tests/docs_check.py              # all documents, in a fresh copy of the repository
    python tests/docs_check.py --list       # what would run, and what is skipped (and why)

The documents are read in order (README.md, then docs/*.md by name) and every fenced block is
handled by its language, in a fresh copy of the repository's tracked files in an empty
temporary folder, with the `dpctl` and `python` of the running interpreter:

- ``sh`` / ``bash``: every line (a trailing backslash continues it) is one command, run by
  bash with ``pipefail`` from the copy's root; it must exit 0, or with a status the block's
  marker allows;
- ``python``: executed in one interpreter per document, so its blocks share their names as a
  reader's session would;
- ``yaml``: parsed; a scenario, sweep, falsify or envelope file is validated by dpctl (a
  scenario fragment is merged into the paper's fig7 first);
- ``text``: output, synopses and file trees: shown, not run.

A block without a language is an error (say what it is). A marker on the line before a block
changes how it is handled:

- ``<!-- docs-check: skip: REASON -->``: not run; listed with its reason;
- ``<!-- docs-check: exit 0,1 -->``: the statuses its commands may end with (a verdict).

Afterwards every output a command names (``--out``, ``--json``, ``--junit``, and the default
``runs/`` and ``report/`` folders) must still be there and be ignored by git, and no two
commands may write into the same output (except ``dpctl run`` logs, which accumulate in one
folder, and a sweep resumed with ``--resume``). Exit status: 0 all passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
MARKER = re.compile(r"<!--\s*docs-check:\s*(.*?)\s*-->\s*$")
#: a Markdown link or image to a file of the repository: [text](path) or ![alt](path)
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)\s]*)?\)")
LANGUAGES = {"sh", "bash", "python", "yaml", "text"}
#: options that name an output of a dpctl command, and the default output of a command
OUTPUT_OPTIONS = ("--out", "--json", "--junit", "--write")
DEFAULT_OUTPUT = {"run": "runs", "report": "report"}
#: commands whose --out folder may be shared (their files accumulate by name)
SHARED_OUT = {"run"}
COMMAND_TIMEOUT_S = 1800
SENTINEL = "@@docs-check-done@@"


@dataclass
class Block:
    """One fenced block of a document."""

    doc: str
    line: int
    language: str
    text: str
    skip: str | None = None
    statuses: tuple[int, ...] = (0,)

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"


@dataclass
class Outcome:
    passed: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    outputs: dict[str, str] = field(default_factory=dict)  # output path -> where it was written


def documents(root: Path) -> list[Path]:
    """README.md, then docs/*.md by name."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def blocks_of(path: Path, root: Path) -> list[Block]:
    """The fenced blocks of one document, with their markers."""
    text = path.read_text(encoding="utf-8")
    name = str(path.relative_to(root))
    out = []
    for m in FENCE.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        before = text[:m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        block = Block(name, line, m.group(1).lower(), m.group(2))
        marker = MARKER.search(before)
        if marker:
            directive = marker.group(1)
            if directive.startswith("skip"):
                block.skip = directive.partition(":")[2].strip() or "no reason given"
            elif directive.startswith("exit"):
                block.statuses = tuple(int(s) for s in re.findall(r"\d+", directive))
            else:
                raise SystemExit(f"{block.where}: unknown docs-check marker {directive!r}")
        out.append(block)
    return out


def commands_of(block: Block) -> list[str]:
    """The commands of a shell block: one per line, backslash continuations joined."""
    lines: list[str] = []
    pending = ""
    for raw in block.text.splitlines():
        if raw.rstrip().endswith("\\"):
            pending += raw.rstrip()[:-1] + " "
            continue
        line = (pending + raw).strip()
        pending = ""
        if line and not line.startswith("#"):
            lines.append(line)
    return lines


def outputs_of(command: str) -> list[tuple[str, str]]:
    """(dpctl subcommand, output path) for every output a command line names."""
    found = []
    for part in re.split(r"&&|\|\||;|\|", command):
        try:
            words = shlex.split(part, comments=True)
        except ValueError:
            continue
        if len(words) < 2 or words[0] != "dpctl":
            continue
        sub = words[1]
        named = False
        for i, w in enumerate(words):
            for opt in OUTPUT_OPTIONS:
                value = None
                if w == opt and i + 1 < len(words):
                    value = words[i + 1]
                elif w.startswith(opt + "="):
                    value = w.split("=", 1)[1]
                if value is not None:
                    found.append((sub, value.rstrip("/")))
                    named = named or opt == "--out"
        if not named and sub in DEFAULT_OUTPUT and "--no-log" not in words:
            found.append((sub, DEFAULT_OUTPUT[sub]))
    return found


class PythonSession:
    """One interpreter per document: blocks run in order in one namespace."""

    DRIVER = (
        "import json, sys, traceback\n"
        "ns = {'__name__': '__docs__'}\n"
        "for line in sys.stdin:\n"
        "    job = json.loads(line)\n"
        "    ok = True\n"
        "    try:\n"
        "        exec(compile(job['code'], job['name'], 'exec'), ns)\n"
        "    except BaseException:\n"
        "        traceback.print_exc()\n"
        "        ok = False\n"
        "    sys.stdout.flush()\n"
        f"    sys.stderr.write('{SENTINEL} ' + ('ok' if ok else 'error') + '\\n')\n"
        "    sys.stderr.flush()\n"
    )

    def __init__(self, cwd: Path, env: dict[str, str]):
        self.proc = subprocess.Popen([sys.executable, "-u", "-c", self.DRIVER], cwd=cwd, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)

    def run(self, code: str, name: str) -> tuple[bool, str]:
        assert self.proc.stdin is not None and self.proc.stderr is not None
        self.proc.stdin.write(json.dumps({"code": code, "name": name}) + "\n")
        self.proc.stdin.flush()
        err = []
        for line in self.proc.stderr:
            if line.startswith(SENTINEL):
                return line.split()[1] == "ok", "".join(err)
            err.append(line)
        return False, "".join(err) + "(the interpreter ended)"

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def check_yaml(block: Block, copy: Path) -> str | None:
    """Parse a YAML block; validate it when it is a whole dpctl file or a scenario fragment.

    Returns the problem, or None."""
    import yaml

    try:
        data = yaml.safe_load(block.text)
    except yaml.YAMLError as exc:
        return f"not valid YAML: {exc}"
    if not isinstance(data, dict):
        return None
    kind = next((k for k in ("sweep", "falsify", "envelope", "tune") if k in data), None)
    if kind is None:
        from dpctl.scenario.models import Scenario

        if not set(data) <= set(Scenario.model_fields):
            return None  # not a dpctl file (e.g. a CI system's configuration): parsed only
        fig7 = yaml.safe_load((copy / "scenarios" / "paper" / "fig7.yaml").read_text())
        if "name" not in data:  # a fragment: what it adds to a scenario
            data = _merged(fig7, data)
        text = yaml.safe_dump(data, sort_keys=False)
        folder = copy / "scenarios" / "paper"
    else:
        text = block.text
        folder = copy / "scenarios" / kind
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"docs-check-{block.doc.replace('/', '-')}-{block.line}.yaml"
    target.write_text(text, encoding="utf-8")
    try:
        res = subprocess.run(["dpctl", "validate", str(target)], cwd=copy, capture_output=True,
                             text=True, timeout=300)
    finally:
        target.unlink()
    return None if res.returncode == 0 else f"dpctl validate: {res.stderr.strip()}"


def _merged(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def broken_links(doc: Path, root: Path) -> list[str]:
    """Links and images of a document that name a file of the repository which is not there
    (relative to the document, as GitHub and every Markdown viewer resolve them)."""
    text = FENCE.sub("", doc.read_text(encoding="utf-8"))
    out = []
    for m in LINK.finditer(text):
        target = m.group(1)
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        if not (doc.parent / target).exists():
            line = text.count("\n", 0, m.start()) + 1
            out.append(f"{doc.relative_to(root)}: a link to {target}, which does not exist "
                       f"(relative to the document; fenced blocks left out, line ~{line})")
    return out


def run_all(root: Path, copy: Path, env: dict[str, str], only: str | None) -> Outcome:
    result = Outcome()
    for doc in documents(root):
        result.failed += broken_links(doc, root)
        blocks = blocks_of(doc, root)
        if only and only not in str(doc):
            continue
        session: PythonSession | None = None
        for b in blocks:
            if b.skip is not None:
                result.skipped.append(f"{b.where} ({b.language}): {b.skip}")
                continue
            if b.language not in LANGUAGES:
                result.failed.append(f"{b.where}: a block without a known language "
                                     f"({b.language or 'none'}); use one of "
                                     f"{', '.join(sorted(LANGUAGES))}")
                continue
            if b.language == "text":
                continue
            if b.language == "yaml":
                problem = check_yaml(b, copy)
                (result.failed if problem else result.passed).append(
                    f"{b.where} yaml" + (f": {problem}" if problem else ""))
            elif b.language == "python":
                if session is None:
                    session = PythonSession(copy, env)
                t0 = time.perf_counter()
                ok, err = session.run(b.text, b.where)
                line = f"{b.where} python ({time.perf_counter() - t0:.1f} s)"
                (result.passed if ok else result.failed).append(
                    line + ("" if ok else f":\n{err}"))
            else:
                run_shell(b, copy, env, result)
            print(f"  {b.where} {b.language}", file=sys.stderr, flush=True)
        if session is not None:
            session.close()
    return result


def run_shell(b: Block, copy: Path, env: dict[str, str], result: Outcome) -> None:
    for cmd in commands_of(b):
        for sub, path in outputs_of(cmd):
            key = os.path.normpath(path)
            earlier = result.outputs.get(key)
            resumes = sub == "sweep" and "--resume" in cmd
            if earlier is not None and not (sub in SHARED_OUT and earlier.startswith(sub + " "))\
                    and not resumes:
                result.failed.append(f"{b.where}: `{cmd}` writes into {path}, which "
                                     f"{earlier.split(' ', 1)[1]} already wrote: give it its "
                                     "own output")
            result.outputs.setdefault(key, f"{sub} {b.where}")
        t0 = time.perf_counter()
        try:
            res = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=copy, env=env,
                                 capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                                 stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            result.failed.append(f"{b.where}: `{cmd}` did not finish in {COMMAND_TIMEOUT_S} s")
            continue
        took = time.perf_counter() - t0
        if res.returncode in b.statuses:
            result.passed.append(f"{b.where}: `{cmd}` exit {res.returncode} ({took:.1f} s)")
        else:
            tail = "\n".join((res.stdout + res.stderr).strip().splitlines()[-15:])
            result.failed.append(f"{b.where}: `{cmd}` exited {res.returncode} (expected "
                                 f"{' or '.join(map(str, b.statuses))}):\n{tail}")


def check_outputs(copy: Path, result: Outcome) -> None:
    """Every named output is still there and git-ignored."""
    for path, where in result.outputs.items():
        target = copy / path
        if not target.exists():
            result.failed.append(f"{where.split(' ', 1)[1]}: its output {path} is gone after "
                                 "the documents ran (a later command removed or replaced it)")
            continue
        ignored = subprocess.run(["git", "check-ignore", "-q", path], cwd=copy).returncode == 0
        if not ignored:
            result.failed.append(f"{where.split(' ', 1)[1]}: its output {path} is not "
                                 "git-ignored (.gitignore)")


def fresh_copy(root: Path, into: Path) -> Path:
    """A clone of the repository's current tracked files (uncommitted edits included)."""
    copy = into / "dpctl"
    subprocess.run(["git", "clone", "-q", str(root), str(copy)], check=True)
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=root, check=True,
                             capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, tracked):
        src = root / rel
        if src.is_file():
            (copy / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, copy / rel)
    return copy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repo", type=Path, default=ROOT)
    ap.add_argument("--list", action="store_true", help="list the blocks and markers only")
    ap.add_argument("--only", help="only documents whose path contains this")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copy")
    args = ap.parse_args(argv)
    root = args.repo.resolve()
    if args.list:
        for doc in documents(root):
            for b in blocks_of(doc, root):
                what = f"skip: {b.skip}" if b.skip else f"exit {b.statuses}"
                print(f"{b.where:28} {b.language or '(none)':7} {what}")
        return 0
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="dpctl-docs-"))
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("GITHUB_ACTIONS", None)
    env.pop("GITHUB_STEP_SUMMARY", None)
    try:
        copy = fresh_copy(root, tmp)
        result = run_all(root, copy, env, args.only)
        if not args.only:
            check_outputs(copy, result)
    finally:
        if args.keep:
            print(f"kept {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    for line in result.skipped:
        print(f"SKIP {line}")
    for line in result.failed:
        print(f"FAIL {line}")
    print(f"(the documents took {time.perf_counter() - t0:.0f} s)")
    print(f"docs-check: {len(result.passed)} passed, {len(result.failed)} failed, "
          f"{len(result.skipped)} skipped")
    return 1 if result.failed else 0


if __name__ == "__main__":
    sys.exit(main())
