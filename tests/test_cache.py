"""The kernel cache: where it lives, what dpctl trusts in it, how it survives damage, the notice."""

from __future__ import annotations

import io
import json
import os
import pickle
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import KERNEL_CACHE, PAPER, cli_environment

import dpctl
from dpctl import cache

POSIX = pytest.mark.skipif(sys.platform == "win32", reason="POSIX owners and modes")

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


_SHOW = ("import os, sys, dpctl; from dpctl.cache import location; l = location(); "
         "print(os.environ.get('NUMBA_CACHE_DIR'), l.kernel_dir, l.source, l.problem, sep='|')")


def _show(env: dict[str, str]) -> list[str]:
    out = subprocess.run([sys.executable, "-c", _SHOW], check=True, capture_output=True,
                         text=True, env=env).stdout
    return out.strip().split("|")


def test_import_points_numba_at_the_cache(tmp_path: Path) -> None:
    """``import dpctl`` sets NUMBA_CACHE_DIR to dpctl's kernel folder, writing nothing; a child
    that inherits dpctl's value but is given another DPCTL_CACHE_DIR follows the latter."""
    kernel = str(tmp_path / "kernel")
    assert _show(cli_environment(DPCTL_CACHE_DIR=str(tmp_path))) == [
        kernel, kernel, "DPCTL_CACHE_DIR", "None"]
    assert not any(tmp_path.iterdir()), "importing dpctl must not write anything"
    assert os.environ["NUMBA_CACHE_DIR"] == str(KERNEL_CACHE.kernel_dir)  # this session's


def test_a_numba_cache_dir_of_the_users_is_used_as_it_is(tmp_path: Path) -> None:
    mine = tmp_path / "numba"
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "dp"), NUMBA_CACHE_DIR=str(mine))
    env.pop(cache.OWN_NUMBA_VAR)
    assert _show(env) == [str(mine), str(mine), "NUMBA_CACHE_DIR", "None"]
    shown = subprocess.run([sys.executable, "-c", "from dpctl import cache; "
                            "print('\\n'.join(cache.describe()))"], check=True,
                           capture_output=True, text=True, env=env).stdout
    assert f"numba caches in {mine}, the NUMBA_CACHE_DIR you set" in shown
    assert not (tmp_path / "dp").exists() and not mine.exists()


def test_kernel_is_cached_outside_the_package(warm_kernel: None) -> None:
    files = cache.cache_files(KERNEL_CACHE.kernel_dir)
    assert sum(p.suffix == ".nbi" for p in files) >= 2
    assert sum(p.suffix == ".nbc" for p in files) >= 2
    assert cache.unsafe(KERNEL_CACHE.kernel_dir) is None
    package = Path(dpctl.__file__).parent
    assert cache.cache_files(package) == [], "numba wrote into the installed package"


@POSIX
def test_what_numba_writes_is_private_under_a_group_writable_umask(tmp_path: Path) -> None:
    old = os.umask(0o002)
    try:
        with cache.private_umask():
            (tmp_path / "d").mkdir()
            (tmp_path / "d" / "f.nbi").write_bytes(b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "d" / "f.nbi").stat().st_mode & 0o777 == 0o644
    assert cache.unsafe(tmp_path / "d") is None


def test_unusable_cache_dir_falls_back_to_a_temporary_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = cli_environment(DPCTL_CACHE_DIR=str(blocker / "cache"), TMPDIR=str(temp))
    env.pop(cache.TEMP_ENV_VAR, None)
    child = ("import subprocess, sys; " + _SHOW + "; sys.stdout.flush(); "
             "subprocess.run([sys.executable, '-c', " + repr(_SHOW) + "])")
    res = subprocess.run([sys.executable, "-c", child], check=True, capture_output=True,
                         text=True, env=env)
    parent, kid = (line.split("|") for line in res.stdout.strip().splitlines())
    numba_dir, kernel_dir, _, problem = parent
    assert numba_dir == kernel_dir and Path(kernel_dir).parent == temp
    assert Path(kernel_dir).name.startswith("dpctl-kernel-")
    assert "is a file, not a folder" in problem
    assert kid[:2] == parent[:2], "a child process must reuse its parent's temporary folder"
    assert list(temp.iterdir()) == [], "the temporary folder must be removed at exit"
    # the console script leaves with os._exit: it removes the folder itself
    shown = subprocess.run([sys.executable, "-m", "dpctl", "cache", "--clear"],
                           capture_output=True, text=True, env=env)
    assert shown.returncode == 0 and "not usable" in shown.stdout
    assert list(temp.iterdir()) == []


def test_a_folder_that_cannot_be_inspected_is_unusable(monkeypatch: pytest.MonkeyPatch) -> None:
    def denied(self: Path) -> bool:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "exists", denied)
    assert cache._unwritable(Path("/srv/x/dpctl")) == (
        "/srv/x/dpctl cannot be inspected (Permission denied)")


# -- trust: nothing is loaded from a folder or file another user can write ---------------------

class _Planted:
    """A pickle whose loading leaves a marker file (what a planted cache file could do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (exec, (f"open({str(self.marker)!r}, 'w').close()",))


def _plant(folder: Path, marker: Path) -> list[Path]:
    """numba's cache files of the session's kernel, at their own names under `folder`, each
    replaced by a pickle that runs code when loaded."""
    planted = []
    for src in cache.cache_files(KERNEL_CACHE.kernel_dir):
        dest = folder / src.relative_to(KERNEL_CACHE.kernel_dir)
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(pickle.dumps(_Planted(marker)))
        planted.append(dest)
    return planted


def _private_copy(tmp_path: Path) -> Path:
    """A private copy of the session's compiled kernel, offered as a parent's temporary folder
    (as a sweep worker inherits it), so that the run after a refusal loads instead of compiling."""
    copy = tmp_path / "private"
    shutil.copytree(KERNEL_CACHE.kernel_dir, copy)
    copy.chmod(0o700)
    return copy


@POSIX
@pytest.mark.parametrize("hostile", ["world-writable folder", "foreign file",
                                     "group-writable file", "symbolic link"])
def test_a_cache_others_can_write_is_never_loaded(tmp_path: Path, warm_kernel: None,
                                                  hostile: str) -> None:
    if hostile == "foreign file" and os.geteuid() != 0:
        pytest.skip("making a file of another owner needs root")
    folder = tmp_path / "cache" / "kernel"
    marker = tmp_path / "planted-code-ran"
    planted = _plant(folder, marker)
    folder.chmod(0o777 if hostile == "world-writable folder" else 0o700)
    if hostile == "foreign file":
        os.chown(planted[0], 65534, 65534)
    elif hostile == "group-writable file":
        planted[0].chmod(0o664)
    elif hostile == "symbolic link":
        planted[0].unlink()
        planted[0].symlink_to(planted[1])
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "cache"),
                          DPCTL_KERNEL_TEMP_DIR=str(_private_copy(tmp_path)))
    res = subprocess.run([sys.executable, "-m", "dpctl", "run", str(PAPER / "fig4.yaml"),
                          "--no-log", "--quiet"], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert not marker.exists(), "the planted cache file was loaded"
    assert res.stderr.count("cannot keep the compiled kernel") == 1, res.stderr
    reason = {"world-writable folder": f"{folder} can be written by other users (mode 777)",
              "foreign file": "belongs to another user (uid 65534)",
              "group-writable file": "can be written by other users (mode 664)",
              "symbolic link": "is a symbolic link"}[hostile]
    assert reason in res.stderr
    assert "compiling the simulation kernel" not in res.stderr, "the private copy was not used"


_POOL = """
import os, shutil, sys
from concurrent.futures import ProcessPoolExecutor
from dpctl import cache
from dpctl.sweep.backends import _worker_init, mp_context


def where():
    return str(cache.location().kernel_dir), os.environ["NUMBA_CACHE_DIR"]


if __name__ == "__main__":
    mine = cache.location().kernel_dir  # a temporary folder of this process's own
    shutil.copytree(sys.argv[1], mine, dirs_exist_ok=True)  # compiled: the workers only load
    cache.kernel_module()  # says why, once: the workers do not repeat it
    with ProcessPoolExecutor(1, mp_context=mp_context(), initializer=_worker_init,
                             initargs=(os.getpid(),)) as pool:
        print(mine, *pool.submit(where).result(), sep="|")
"""


@POSIX
@pytest.mark.parametrize("method", ["forkserver", "spawn"])
def test_sweep_workers_share_the_parents_temporary_folder(tmp_path: Path, warm_kernel: None,
                                                          method: str) -> None:
    folder = tmp_path / "cache" / "kernel"
    folder.mkdir(parents=True)
    folder.chmod(0o777)  # not to be trusted: the parent makes a private temporary folder
    script = tmp_path / "pool.py"
    script.write_text(_POOL)
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "cache"),
                          DPCTL_SWEEP_START_METHOD=method)
    env.pop(cache.TEMP_ENV_VAR, None)
    res = subprocess.run([sys.executable, str(script), str(KERNEL_CACHE.kernel_dir)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    parent, worker, worker_numba = res.stdout.strip().splitlines()[-1].split("|")
    assert Path(parent).name.startswith("dpctl-kernel-")
    assert worker == worker_numba == parent
    assert res.stderr.count("cannot keep the compiled kernel") == 1, res.stderr
    assert "compiling the simulation kernel" not in res.stderr


# -- damage: a cache numba cannot read, or cannot write ----------------------------------------

_TOY = '''
from numba import njit

@njit(cache=True)
def leaf(x):
    return x * 2.0

@njit(cache=True)
def top(x):
    return leaf(x) + 1.0
'''

_CALL = """
import sys
sys.path.insert(0, sys.argv[1])
from dpctl import cache
import toy
print(cache.first_call(toy.top, (1.0,)) if sys.argv[2] == "first_call" else toy.top(1.0))
"""


def _toy(tmp_path: Path, how: str = "first_call", limit_bytes: int | None = None
         ) -> subprocess.CompletedProcess[str]:
    """Call a small cached numba function in a fresh process whose dpctl cache is
    tmp_path/cache (numba caches it in the kernel folder, as it does the kernel)."""
    (tmp_path / "toy.py").write_text(_TOY)

    def limit() -> None:
        if limit_bytes is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return subprocess.run([sys.executable, "-c", _CALL, str(tmp_path), how],
                          capture_output=True, text=True, preexec_fn=limit, timeout=300,
                          env=cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "cache")))


@pytest.mark.parametrize("damage", ["truncated index", "junk index", "truncated code",
                                    "junk code", "empty code"])
@pytest.mark.slow
def test_a_cache_file_numba_cannot_read_is_removed_and_recompiled(tmp_path: Path,
                                                                   damage: str) -> None:
    assert _toy(tmp_path).stdout.strip() == "3.0"
    files = cache.cache_files(tmp_path / "cache" / "kernel")
    suffix = ".nbi" if "index" in damage else ".nbc"
    target = next(p for p in files if ".top-" in p.name and p.suffix == suffix)
    size = target.stat().st_size
    if damage.startswith("truncated"):
        os.truncate(target, size // 2)
    elif damage.startswith("junk"):
        target.write_bytes(np.random.default_rng(1).bytes(size))
    else:
        os.truncate(target, 0)
    plain = _toy(tmp_path, how="plain")  # what numba does by itself
    assert plain.returncode != 0 and ("Unpickling" in plain.stderr or "EOF" in plain.stderr)
    res = _toy(tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "3.0"
    assert res.stderr.count("could not be read") == 1, res.stderr
    assert _toy(tmp_path, how="plain").stdout.strip() == "3.0", "the cache was not rebuilt"


@POSIX
def test_a_cache_that_cannot_be_written_is_said_once_and_the_call_works(tmp_path: Path) -> None:
    """numba raises OSError when it cannot save (here: a file-size limit, EFBIG, as a full
    disk gives ENOSPC) after it compiled the function; calling again finds it."""
    plain = _toy(tmp_path, how="plain", limit_bytes=1000)
    assert plain.returncode != 0 and "File too large" in plain.stderr  # numba by itself
    shutil.rmtree(tmp_path / "cache")
    res = _toy(tmp_path, limit_bytes=1000)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "3.0"
    assert res.stderr.count("cannot keep the compiled kernel (File too large") == 1, res.stderr


_COLD = """
import json, sys
from dpctl.cli import main  # first: numba must be imported after dpctl set NUMBA_CACHE_DIR
from numba.core.registry import CPUDispatcher
code = main(["run", sys.argv[1], "--no-log", "--quiet"])
from dpctl.core import kernel
functions = {n: d for n in dir(kernel) if isinstance(d := getattr(kernel, n), CPUDispatcher)}
print(json.dumps({
    "code": code,
    "reloaded": sorted(n for n, d in functions.items() if d.stats.cache_hits),
    "compiled": sum(len(d.stats.cache_misses) for d in functions.values()),
    "inlined_and_cached": sorted(n for n, d in functions.items()
                                 if d.targetoptions.get("forceinline")
                                 and type(d._cache).__name__ != "NullCache"),
}))
"""


@pytest.mark.slow
def test_a_cold_run_from_a_damaged_cache_says_so_compiles_and_passes(tmp_path: Path,
                                                                     warm_kernel: None) -> None:
    """The one cold compile of the suite: `dpctl run` over a copy of the kernel cache whose
    files are truncated or junk says so once, removes them, compiles with the notice, and
    passes. The compile reloads nothing from numba's cache: a callee loaded from the cache is
    linked as machine code, which LLVM cannot inline (the JIT's RK4 then ran 1.5x slower);
    the helpers LLVM inlines are not cached at all."""
    folder = tmp_path / "kernel"
    shutil.copytree(KERNEL_CACHE.kernel_dir, folder)
    rng = np.random.default_rng(7)
    for i, p in enumerate(cache.cache_files(folder)):
        if i % 2:
            os.truncate(p, p.stat().st_size // 3)
        else:
            p.write_bytes(rng.bytes(p.stat().st_size))
    res = subprocess.run([sys.executable, "-c", _COLD, str(PAPER / "fig7.yaml")],
                         capture_output=True, text=True, timeout=900,
                         env=cli_environment(DPCTL_CACHE_DIR=str(tmp_path)))
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["code"] == 0 and "PASS fig7" in res.stdout
    assert res.stderr.count("could not be read") == 1, res.stderr
    assert "dpctl: compiling the simulation kernel, about" in res.stderr
    assert "dpctl: compiled the simulation kernel in" in res.stderr
    assert report["compiled"] > 20, "the compile was not cold"
    assert report["reloaded"] == []
    assert report["inlined_and_cached"] == []


# -- dpctl cache ------------------------------------------------------------------------------

def test_cache_command_shows_and_clears_only_kernel_files(tmp_path: Path) -> None:
    sub = tmp_path / "kernel" / "core_0123"
    sub.mkdir(parents=True)
    (sub / "kernel.f-10.py311.nbi").write_bytes(b"x" * 1000)
    (sub / "kernel.f-10.py311.1.nbc").write_bytes(b"y" * 1000)
    old = tmp_path / "kernel" / cache.OLD_NATIVE_SUBDIR  # what earlier versions left
    old.mkdir()
    (old / f"{cache.OLD_NATIVE_PREFIX}0a1b.cpython-311-x86_64-linux-gnu.so").write_bytes(
        b"z" * 1000)
    (old / f"{cache.OLD_NATIVE_PREFIX}2c3d.failed").write_bytes(b"w" * 72)
    stale = old / ".build-k9x2" / "objects"  # a build killed with -9
    stale.mkdir(parents=True)
    (stale / "kernel.o").write_bytes(b"o" * 952)
    (old / ".build-k9x2" / "probe.c").write_bytes(b"c" * 24)
    keep = tmp_path / "kernel" / "notes.txt"
    keep.write_text("not numba's")
    other = old / "mine.so"
    other.write_text("not dpctl's")
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path))
    script = ("import sys; from dpctl import cache; print('\\n'.join(cache.describe())); "
              "print('cleared', *cache.clear_cache()) if sys.argv[1:] else None; "
              "print('\\n'.join(cache.describe()))")

    def dpctl_cache(*args: str) -> str:
        res = subprocess.run([sys.executable, "-c", script, *args],
                             capture_output=True, text=True, env=env, check=True)
        return res.stdout

    shown = dpctl_cache()
    assert f"kernel cache: {tmp_path / 'kernel'}" in shown and "DPCTL_CACHE_DIR" in shown
    assert "size: 4.0 KiB in 6 file(s)" in shown  # 4048 bytes
    assert "kernel: compiled" in shown
    assert "cleared 6 4048" in dpctl_cache("--clear")
    assert not sub.exists() and keep.read_text() == "not numba's"
    assert [p.name for p in old.iterdir()] == ["mine.so"]
    after = dpctl_cache()
    assert "empty" in after and "kernel: not compiled yet" in after


def test_cache_clear_command_removes_stale_build_folders(tmp_path: Path) -> None:
    stale = tmp_path / "kernel" / cache.OLD_NATIVE_SUBDIR / ".build-abc"
    stale.mkdir(parents=True)
    (stale / "kernel.o").write_bytes(b"o" * 2048)
    res = subprocess.run([sys.executable, "-m", "dpctl", "cache", "--clear"],
                         capture_output=True, text=True, check=True,
                         env=cli_environment(DPCTL_CACHE_DIR=str(tmp_path)))
    assert "cleared: 1 file(s), 2.0 KiB" in res.stdout
    assert list((tmp_path / "kernel").iterdir()) == []


# -- numba names the kernel relies on ----------------------------------------------------------

def test_numba_still_provides_to_fixed_tuple() -> None:
    """The kernel imports `to_fixed_tuple` from numba.np.unsafe.ndarray, which numba does not
    document (see the kernel's docstring): this fails when numba drops or changes it."""
    from numba import njit
    from numba.np.unsafe.ndarray import to_fixed_tuple

    @njit
    def three(a):  # noqa: ANN001, ANN202
        return to_fixed_tuple(a, 3)

    assert three(np.array([1.5, -2.0, 3.25])) == (1.5, -2.0, 3.25)


# -- the notice -------------------------------------------------------------------------------

def _sleeper(seconds: float):
    return lambda: time.sleep(seconds)


def test_notice_when_work_is_slow_plain_lines() -> None:
    out = io.StringIO()
    took = cache.run_with_notice(_sleeper(0.3), "compiling X", out, done="took {:.1f} s",
                                 after_s=0.05, tty=False)
    assert out.getvalue().startswith("compiling X\ntook 0.")
    assert out.getvalue().endswith(" s\n") and out.getvalue().count("\n") == 2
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
