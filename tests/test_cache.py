"""The kernel cache lives outside the package; the first call says when it compiles."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import KERNEL_CACHE, PAPER, cli_environment

import dpctl
from dpctl import cache, native, prepare

# -- where ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("platform", "env", "expected"), [
    ("linux", {}, "/h/.cache/dpctl"),
    ("linux", {"XDG_CACHE_HOME": "/xdg"}, "/xdg/dpctl"),
    ("linux", {"XDG_CACHE_HOME": "relative/ignored"}, "/h/.cache/dpctl"),
    ("freebsd14", {}, "/h/.cache/dpctl"),
    ("darwin", {"XDG_CACHE_HOME": "/xdg"}, "/h/Library/Caches/dpctl"),
    ("win32", {"LOCALAPPDATA": "/lad"}, "/lad/dpctl/Cache"),
    ("win32", {}, "/h/AppData/Local/dpctl/Cache"),
])
def test_default_cache_dir_per_platform(platform: str, env: dict, expected: str) -> None:
    assert cache.default_cache_dir(platform, env, Path("/h")) == Path(expected)


def test_env_var_overrides_the_default(tmp_path: Path) -> None:
    assert cache.cache_dir({"DPCTL_CACHE_DIR": str(tmp_path)}) == (tmp_path, "DPCTL_CACHE_DIR")
    home = Path("~").expanduser()
    assert cache.cache_dir({"DPCTL_CACHE_DIR": "~/dp"}) == (home / "dp", "DPCTL_CACHE_DIR")
    assert cache.cache_dir({"DPCTL_CACHE_DIR": " "})[1] == "default"


_SHOW = ("import os, sys; {first}import dpctl, numba.core.config as c; "
         "from dpctl.cache import location; l = location(); "
         "print(c.CACHE_DIR, os.environ['NUMBA_CACHE_DIR'], l.problem, sep='|')")


@pytest.mark.parametrize("first", ["", "import numba; "])
def test_import_points_numba_at_the_cache(tmp_path: Path, first: str) -> None:
    """Whether or not numba was imported before dpctl, numba caches into DPCTL_CACHE_DIR."""
    out = subprocess.run([sys.executable, "-c", _SHOW.format(first=first)], check=True,
                         capture_output=True, text=True,
                         env=cli_environment(DPCTL_CACHE_DIR=str(tmp_path))).stdout
    kernel = str(tmp_path / "kernel")
    assert out.strip().split("|") == [kernel, kernel, "None"]
    assert not any(tmp_path.iterdir()), "importing dpctl must not write anything"


def test_kernel_is_cached_outside_the_package(warm_kernel: None, warm_jit: None) -> None:
    files = [p.name for p in cache.cache_files(KERNEL_CACHE.kernel_dir)]
    assert any(n.startswith("kernel.simulate_one-") and n.endswith(".nbi") for n in files)
    assert any(n.startswith("kernel.simulate_batch-") and n.endswith(".nbc") for n in files)
    package = Path(dpctl.__file__).parent
    assert cache.cache_files(package) == [], "numba wrote into the installed package"
    assert prepare.cache_state(batch=False) == prepare.cache_state(batch=True) == "warm"


_COLD_JIT = """
import json, sys
from dpctl.startup import import_numba_without_blas_probe
import_numba_without_blas_probe()
from numba.core.registry import CPUDispatcher
from dpctl.core import kernel
from dpctl.scenario.loader import load_scenario
from dpctl.pack import pack
from dpctl.simulate import simulate, simulate_packed
scenario = load_scenario(sys.argv[1])
simulate(scenario, log_every=10**9)
simulate_packed([pack(scenario)])  # and the batch entry point, as a sweep compiles it
functions = {n: d for n in dir(kernel) if isinstance(d := getattr(kernel, n), CPUDispatcher)}
print(json.dumps({
    "reloaded": sorted(n for n, d in functions.items() if d.stats.cache_hits),
    "compiled": sum(len(d.stats.cache_misses) for d in functions.values()),
    "inlined_and_cached": sorted(n for n, d in functions.items()
                                 if d.targetoptions.get("forceinline")
                                 and type(d._cache).__name__ != "NullCache"),
}))
"""


def test_a_cold_jit_compile_reloads_nothing_from_numbas_cache(tmp_path: Path) -> None:
    """A callee loaded from numba's cache is linked as machine code, which LLVM cannot inline:
    numba reloaded the closed loop it had just saved, and the JIT's RK4 called it out of line
    four times a sub-step (1.5x the native module's time). The helpers LLVM inlines are not
    cached at all, and a cold compile of both entry points compiles everything they link."""
    out = subprocess.run([sys.executable, "-c", _COLD_JIT, str(PAPER / "fig7.yaml")],
                         check=True, capture_output=True, text=True, timeout=600,
                         env=cli_environment(DPCTL_CACHE_DIR=str(tmp_path),
                                             DPCTL_KERNEL="jit")).stdout
    report = json.loads(out.strip().splitlines()[-1])
    assert report["compiled"] > 20, "the compile was not cold"
    assert report["reloaded"] == []
    assert report["inlined_and_cached"] == []


_CHILD = ("import subprocess, sys; " + _SHOW.format(first="") + "; sys.stdout.flush(); "
          "subprocess.run([sys.executable, '-c', " + repr(_SHOW.format(first="")) + "])")


def test_unusable_cache_dir_falls_back_to_a_temporary_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = cli_environment(DPCTL_CACHE_DIR=str(blocker / "cache"), TMPDIR=str(temp))
    env.pop("DPCTL_KERNEL_TEMP_DIR", None)
    res = subprocess.run([sys.executable, "-c", _CHILD], check=True, capture_output=True,
                         text=True, env=env)
    parent, child = (line.split("|") for line in res.stdout.strip().splitlines())
    config_dir, env_dir, problem = parent
    assert config_dir == env_dir and Path(env_dir).parent == temp
    assert Path(env_dir).name.startswith("dpctl-kernel-")
    assert "is a file, not a folder" in problem
    assert child[:2] == parent[:2], "a child process must reuse its parent's temporary folder"
    assert list(temp.iterdir()) == [], "the temporary folder must be removed at exit"
    # the console script leaves with os._exit: it removes the folder itself
    shown = subprocess.run([sys.executable, "-m", "dpctl", "cache"], capture_output=True,
                           text=True, env=env)
    assert shown.returncode == 0 and "not usable" in shown.stdout
    assert list(temp.iterdir()) == []


def test_a_folder_that_cannot_be_inspected_is_unusable(monkeypatch: pytest.MonkeyPatch) -> None:
    def denied(self: Path) -> bool:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "exists", denied)
    assert cache._unwritable(Path("/srv/x/dpctl")) == (
        "/srv/x/dpctl cannot be inspected (Permission denied)")


def test_prepare_kernel_warns_once_about_an_unusable_cache(
    monkeypatch: pytest.MonkeyPatch, warm_kernel: None,
) -> None:
    loc = cache.CacheLocation(Path("/nowhere"), KERNEL_CACHE.kernel_dir, "DPCTL_CACHE_DIR",
                              "/nowhere is not writable")
    monkeypatch.setattr(cache, "_location", loc)
    monkeypatch.setattr(prepare, "_warned", set())
    err = io.StringIO()
    assert prepare.prepare_kernel(stream=err) is None  # loaded: no compile notice
    prepare.prepare_kernel(stream=err)
    text = err.getvalue()
    assert text.count("cannot keep the compiled kernel") == 1
    assert "/nowhere is not writable" in text and "DPCTL_CACHE_DIR" in text


# -- dpctl cache ------------------------------------------------------------------------------

def test_cache_command_shows_and_clears_only_kernel_files(tmp_path: Path) -> None:
    sub = tmp_path / "kernel" / "core_0123"
    sub.mkdir(parents=True)
    (sub / "kernel.f-10.py311.nbi").write_bytes(b"x" * 1000)
    (sub / "kernel.f-10.py311.1.nbc").write_bytes(b"y" * 1000)
    built = tmp_path / "kernel" / native.SUBDIR
    built.mkdir()
    (built / f"{native.PREFIX}0a1b.so").write_bytes(b"z" * 1000)
    (built / f"{native.PREFIX}2c3d.failed").write_bytes(b"w" * 72)
    keep = tmp_path / "kernel" / "notes.txt"
    keep.write_text("not numba's")
    other = built / "mine.so"
    other.write_text("not dpctl's")
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path))

    def dpctl_cache(*args: str) -> str:
        res = subprocess.run([sys.executable, "-m", "dpctl", "cache", *args],
                             capture_output=True, text=True, env=env, check=True)
        return res.stdout

    shown = dpctl_cache()
    assert f"kernel cache: {tmp_path / 'kernel'}" in shown and "DPCTL_CACHE_DIR" in shown
    assert "size: 3.0 KiB in 4 file(s)" in shown
    assert "kernel: the native module is built by the next run" in shown
    assert "cleared: 4 file(s), 3.0 KiB" in dpctl_cache("--clear")
    assert not sub.exists() and keep.read_text() == "not numba's"
    assert [p.name for p in built.iterdir()] == ["mine.so"]
    assert "empty" in dpctl_cache()


# -- the notice -------------------------------------------------------------------------------

def _sleeper(seconds: float):
    return lambda: time.sleep(seconds)


def test_notice_when_work_is_slow_plain_line() -> None:
    out = io.StringIO()
    took = cache.run_with_notice(_sleeper(0.3), "compiling X", out, after_s=0.05, tty=False)
    assert out.getvalue() == "compiling X\n"
    assert took is not None and took >= 0.3


def test_notice_on_a_terminal_spins_then_says_done() -> None:
    out = io.StringIO()
    cache.run_with_notice(_sleeper(0.5), "compiling X", out, done="built in {:.1f} s",
                          after_s=0.05, tty=True)
    text = out.getvalue()
    assert text.startswith("compiling X\n")
    frames = [chunk[0] for chunk in text.split("\r")[1:-1]]
    assert len(frames) >= 3 and set(frames) <= set("|/-\\") and len(set(frames)) >= 3
    assert text.split("\r")[-1].startswith("built in 0.") and text.endswith("\n")


def test_no_notice_when_work_is_fast() -> None:
    out = io.StringIO()
    assert cache.run_with_notice(_sleeper(0.0), "compiling X", out, after_s=0.5) is None
    assert out.getvalue() == ""


def test_errors_of_the_work_reach_the_caller() -> None:
    def broken() -> None:
        time.sleep(0.1)
        raise ValueError("boom")

    out = io.StringIO()
    with pytest.raises(ValueError, match="boom"):
        cache.run_with_notice(broken, "compiling X", out, after_s=0.01, tty=False)


def test_warm_run_prints_no_notice(tmp_path: Path, cli_env: dict[str, str]) -> None:
    res = subprocess.run([sys.executable, "-m", "dpctl", "run", str(PAPER / "fig4.yaml"),
                          "--no-log", "--quiet"], capture_output=True, text=True, env=cli_env,
                         cwd=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "compiling" not in res.stderr and res.stderr == ""
