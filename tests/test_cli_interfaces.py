"""The command line as a user meets it: usage errors without fake file positions, flag help,
shell completion, and colour on a terminal only."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
from pathlib import Path

import pytest

import dpctl
from dpctl.cli import main, paint, use_colour
from dpctl.falsify.models import METHODS

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "scenarios" / "sweeps" / "ci-small.yaml"

SHORT = """name: short
current: {speed_mps: 0.1, direction_deg: 30}
controller:
  knows_current: true
initial: {x: -1.0, y: -0.5}
simulation: {duration_s: 2}
criteria: {enter_within_s: 1}
"""


def _help(capsys, *args: str) -> str:
    """The help of `dpctl *args`, rendered 120 columns wide (pytest-xdist's workers say 80)."""
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "120"
    try:
        assert main([*args, "--help"]) == 0
    finally:
        if before is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = before
    return capsys.readouterr().out


@pytest.mark.parametrize("args, expected", [
    (["sweep", str(SWEEP)], "error: --out is required"),
    (["run", "--fail-fast", "true"], "error: true: no such file or folder"),
    (["sweep", str(SWEEP), "--out", "o", "--workers", "0"],
     "error: --workers must be between 1 and"),
    (["sweep", str(SWEEP), "--out", "o", "--backend", "spark"], "'local', 'dask'"),
    (["sweep"], "error: FILE is required"),
    (["schema", "--which", "nope"], "'nope' is not one of 'scenario', 'dpctl.State', "
     "'dpctl.ModeSwitch', 'dpctl.SignFlip', 'sweep', 'falsify', 'envelope'"),
    (["falsify", "f.yaml"], "error: --out is required"),
    (["falsify", "f.yaml", "--out", "o", "--method", "bogus"], "'bogus' is not one of "
     + ", ".join(f"'{m}'" for m in METHODS)),
    (["falsify", "f.yaml", "--out", "o", "--minimise"], "no such option: --minimise"),
    (["envelope", "f.yaml"], "error: --out is required"),
    (["compare", "a.json"], "error: RESULTS is required"),
])
def test_usage_errors_name_no_file_position(args, expected, capsys, tmp_path,
                                            monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert ":1:1" not in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_usage_error_annotation_names_no_file(capsys, monkeypatch) -> None:
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    assert main(["sweep", str(SWEEP)]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert out == ["::error title=dpctl%3A invalid usage::--out is required: give the results "
                   "folder, --out DIR"]


def test_file_problem_annotation_keeps_its_position(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    f = tmp_path / "bad.yaml"
    f.write_text(SHORT.replace("duration_s: 2", "duration_s: -2"))
    assert main(["validate", str(f)]) == 2
    out = capsys.readouterr().out
    assert "::error file=" in out and ",line=6,col=" in out


def test_file_without_position_is_annotated_without_a_line(capsys, monkeypatch,
                                                            tmp_path) -> None:
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "missing.yaml"]) == 2
    captured = capsys.readouterr()
    assert "missing.yaml" not in captured.err  # printed once: as the annotation
    assert captured.out.strip() == ("::error file=missing.yaml,title=dpctl%3A invalid input::"
                                    "missing.yaml: no such file or folder")


def test_help_lists_choices_flags_and_required(capsys) -> None:
    sweep = _help(capsys, "sweep")
    assert "<local|dask>" in sweep
    assert "required, except with --emit-scenario" in sweep
    assert "* " in sweep and "FILE" in sweep  # the required argument is starred
    from dpctl.cli import COMMANDS
    from dpctl.falsify.models import METHODS
    from dpctl.schemas import all_schemas

    for cmd in COMMANDS:  # one style: metavars (DIR, N, FILE, PATH..., URL, SEED), no types
        text = _help(capsys, cmd)
        for typed in ("<bool>", "list[str]", "<path>", "<int>", "<str>", "{PATH", "{FILE"):
            assert typed not in text, (cmd, typed)
    for cmd in ("falsify", "envelope"):
        text = _help(capsys, cmd)
        out = next(ln for ln in text.splitlines() if "--out " in ln and "DIR" in ln)
        assert "*" in out and "DIR" in out and "[required]" in out, out
        assert "<local|dask>" in text and "URL" in text and "--minimise" not in text
    falsify = _help(capsys, "falsify")
    assert f"<{'|'.join(METHODS)}>" in falsify and "SEED" in falsify
    which = " ".join(_help(capsys, "schema").split())
    for name in all_schemas():
        assert name.removesuffix(".schema.json") in which, name
    run = _help(capsys, "run")
    assert "--fail-fast" in run and "--no-fail-fast" not in run
    assert "--install-completion" in _help(capsys)


def test_shell_completion_completes_commands_and_choices() -> None:
    def complete(words: str, cword: int) -> list[str]:
        env = {**os.environ, "_DPCTL_COMPLETE": "complete_bash", "COMP_WORDS": words,
               "COMP_CWORD": str(cword), "PYTHONPATH": str(ROOT)}
        proc = subprocess.run([sys.executable, "-m", "dpctl"], env=env, capture_output=True,
                              text=True, timeout=60)
        return proc.stdout.split()

    assert complete("dpctl sw", 1) == ["sweep"]
    assert complete("dpctl sweep f.yaml --backend ", 4) == ["local", "dask"]


def test_colour_only_on_a_terminal_without_no_color() -> None:
    master, slave = pty.openpty()
    with os.fdopen(slave, "w") as tty:
        assert use_colour(tty, {})
        assert not use_colour(tty, {"NO_COLOR": "1"})
        assert "\x1b[" in paint("PASS fig7", tty) and "\x1b[" in paint("  FAIL eps_m", tty)
        assert paint("fig7 PASSED", tty) == "fig7 PASSED"
    os.close(master)
    with open(os.devnull, "w") as null:
        assert not use_colour(null, {}) and paint("FAIL x", null) == "FAIL x"


def _run_on_pty(args: list[str], env: dict[str, str]) -> str:
    """Run `dpctl args` with stdout and stderr on a pseudo-terminal; what it printed."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "dpctl", *args], stdout=slave,
                            stderr=slave, env={**os.environ, "PYTHONPATH": str(ROOT), **env})
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 120)
        if not ready:
            proc.kill()
            break
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    return b"".join(chunks).decode()


def test_run_colours_verdicts_and_errors_on_a_tty(tmp_path: Path) -> None:
    f = tmp_path / "short.yaml"
    f.write_text(SHORT)
    bad = tmp_path / "bad.yaml"
    bad.write_text(SHORT.replace("duration_s: 2", "duration_s: -2"))
    env = {"NO_COLOR": "", "TERM": "xterm"}
    out = _run_on_pty(["run", str(f), "--no-log"], env)
    assert "\x1b[31m\x1b[1mFAIL\x1b[0m short" in out or "\x1b[1m\x1b[31mFAIL" in out, out
    assert "\x1b[32m" in out  # a criterion that passed (finite), in green
    err = _run_on_pty(["validate", str(bad)], env)
    assert "\x1b[" in err and "error:" in err
    plain = _run_on_pty(["validate", str(bad)], {"NO_COLOR": "1"})
    assert "error:" in plain and "\x1b[" not in plain
    piped = subprocess.run([sys.executable, "-m", "dpctl", "run", str(f), "--no-log"],
                           capture_output=True, text=True, env={**os.environ, "PYTHONPATH":
                                                                str(ROOT)}, timeout=120)
    assert "FAIL short" in piped.stdout and "\x1b[" not in piped.stdout + piped.stderr


# -- the lazy command group, completion, the way a process ends ----------------------------

def _python(code: str, env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=180, env=env, **kw)


_LOADED = ("import sys\nfrom dpctl.cli import main\nmain({args!r})\n"
           "print('LOADED', sorted(m for m in sys.modules if m.startswith('dpctl.commands.')"
           " or m in ('dpctl.sweep.command', 'dpctl.report.build', 'dpctl.falsify.command',"
           " 'numba', 'pydantic')))")


def test_help_and_run_load_only_what_they_need() -> None:
    """`dpctl --help` imports no command's module (the table's help lines are listed);
    `dpctl run` imports its own module and none of sweep's, report's or falsify's."""
    def loaded(args: list[str]) -> list[str]:
        p = _python(_LOADED.format(args=args))
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("LOADED")][-1]
        return eval(line.removeprefix("LOADED "))  # a printed list of module names

    assert loaded(["--help"]) == ["dpctl.commands.output"]
    run = loaded(["run", "--help"])
    assert "dpctl.commands.run" in run and "numba" not in run
    assert not {"dpctl.sweep.command", "dpctl.report.build", "dpctl.falsify.command",
                "dpctl.commands.sweep", "dpctl.commands.falsify"} & set(run)
    assert "dpctl.falsify.command" in loaded(["falsify", "--help"])


def test_every_command_of_the_table_builds_with_its_table_help() -> None:
    from dpctl.cli import COMMANDS, LazyGroup, command

    group = command()
    assert isinstance(group, LazyGroup)
    ctx = group.make_context("dpctl", ["--help"], resilient_parsing=True)
    for name, spec in COMMANDS.items():
        cmd = group.get_command(ctx, name)
        assert cmd.name == name
        assert cmd.help.split("\n")[0].strip() == spec.help, name  # one help line, one place
        usage = " ".join(cmd.collect_usage_pieces(ctx))
        assert "{" not in usage and "...}..." not in usage, (name, usage)


def _complete(words: str, env_extra: dict | None = None) -> list[str]:
    env = {**os.environ, "COMP_WORDS": words, "COMP_CWORD": str(len(words.split()) - (
        0 if words.endswith(" ") else 1)), "_DPCTL_COMPLETE": "complete_bash"}
    p = subprocess.run([sys.executable, "-m", "dpctl"], env=env, capture_output=True,
                       text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


def test_shell_completion_of_commands_options_and_choices() -> None:
    """Completion as the script of `dpctl --show-completion bash` asks for it (typer's
    ``complete_bash`` instruction of click's ``_DPCTL_COMPLETE`` protocol)."""
    from dpctl.falsify.models import METHODS

    p = subprocess.run([sys.executable, "-m", "dpctl", "--show-completion", "bash"],
                       capture_output=True, text=True, timeout=180,
                       env={**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"})
    assert "_DPCTL_COMPLETE=complete_bash" in p.stdout
    assert _complete("dpctl ru") == ["run"]
    assert _complete("dpctl co") == ["compare"]
    assert _complete("dpctl run --basel") == ["--baseline"]
    assert _complete("dpctl falsify f.yaml --method ") == list(METHODS)
    assert _complete("dpctl envelope f.yaml --backend ") == ["local", "dask"]
    assert "falsify" in _complete("dpctl schema --which ")
    for name in ("validate", "sweep", "report", "cache"):
        assert _complete(f"dpctl {name} --") , name


def test_the_console_script_exits_normally_running_atexit(tmp_path: Path) -> None:
    """No os._exit: atexit handlers run (dpctl.cache.remove_temporary is one), output is
    flushed, and the exit code is the command's."""
    code = ("import atexit, sys\natexit.register(lambda: print('atexit ran', flush=True))\n"
            "sys.argv = ['dpctl'] + sys.argv[1:]\nfrom dpctl.console import entry\nentry()\n")
    script = tmp_path / "entry.py"
    script.write_text(code)
    ok = subprocess.run([sys.executable, str(script), "--version"], capture_output=True,
                        text=True, timeout=180)
    assert ok.returncode == 0 and ok.stdout.splitlines() == [f"dpctl {dpctl.__version__}",
                                                             "atexit ran"]
    bad = subprocess.run([sys.executable, str(script), "validate", str(tmp_path / "no.yaml")],
                         capture_output=True, text=True, timeout=180,
                         env={k: v for k, v in os.environ.items()
                              if not k.startswith("GITHUB_")})
    assert bad.returncode == 2 and "atexit ran" in bad.stdout
    assert "no such file or folder" in bad.stderr
    m = subprocess.run([sys.executable, "-m", "dpctl", "--version"], capture_output=True,
                       text=True, timeout=180)
    assert m.returncode == 0 and m.stdout.strip() == f"dpctl {dpctl.__version__}"
