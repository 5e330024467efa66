"""The native kernel module: built once, what runs by default, bit for bit the JIT's, and a
clean fallback to the JIT where it cannot be built."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
import sysconfig
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import KERNEL_CACHE, PAPER, SCENARIOS, cli_environment

import dpctl
from dpctl import native
from dpctl.core import kernel as jit_kernel
from dpctl.core import layout as L
from dpctl.pack import pack
from dpctl.simulate import EVENT_CAPACITY, HEADING_BUFFER, simulate_packed

GOLDEN_OPTIONS = Path(__file__).resolve().parent / "data" / "golden" / "scenarios"


def _has_c_compiler() -> bool:
    cc = shlex.split(sysconfig.get_config_var("CC") or "cc")
    return bool(cc) and shutil.which(cc[0]) is not None


def test_the_native_module_is_what_runs(warm_kernel: None) -> None:
    chosen = native.selected()
    f = native.files()
    if _has_c_compiler():
        assert chosen is not jit_kernel and chosen.__name__ == f.name
        assert f.module.is_file() and Path(chosen.__file__) == f.module
    else:  # no compiler: the JIT, and the reason remembered
        assert chosen is jit_kernel
        assert f.failure.is_file()


def test_the_module_name_changes_with_what_its_code_depends_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    name = native.module_name()
    assert name.startswith(native.PREFIX) and name == native.module_name()
    monkeypatch.setattr(native, "SOURCES", native.SOURCES[1:])
    assert native.module_name() != name
    monkeypatch.undo()
    monkeypatch.setattr(native, "_versions", lambda: "numba 0.0.0")
    assert native.module_name() != name


def _scenario_files() -> list[Path]:
    files = sorted((SCENARIOS / "paper").glob("*.yaml")) + sorted(
        GOLDEN_OPTIONS.glob("*.yaml"))  # the paper cases and every kernel option
    assert len(files) >= 14
    return files


def _run(module: object, inputs: object) -> tuple[np.ndarray, ...]:
    n_log = inputs.n_steps // int(inputs.settings[L.S_LOG_EVERY]) + 2
    samples = np.zeros((n_log, L.N_LOG))
    events = np.zeros((EVENT_CAPACITY, L.N_EVENT))
    metrics = np.zeros(L.N_METRICS)
    ns, ne = module.simulate_one(
        inputs.plant, inputs.controller, inputs.settings, inputs.current_t, inputs.current_speed,
        inputs.current_direction, inputs.initial_state, inputs.sensor_noise, samples, events,
        np.zeros(HEADING_BUFFER), metrics)
    return samples[:ns], events[:ne], metrics


@pytest.mark.skipif(not _has_c_compiler(), reason="no C compiler: the JIT is the only kernel")
def test_native_and_jit_agree_bit_for_bit(warm_kernel: None, warm_jit: None) -> None:
    module = native.selected()
    assert module is not jit_kernel
    packed = []
    for f in _scenario_files():
        inputs = pack(dpctl.load_scenario(f))
        packed.append(inputs)
        for a, b, what in zip(_run(module, inputs), _run(jit_kernel, inputs),
                              ("samples", "events", "metrics"), strict=True):
            assert a.shape == b.shape and a.tobytes() == b.tobytes(), f"{f.name}: {what}"
    batch = simulate_packed(packed)  # the native batch entry point
    alone = np.stack([_run(jit_kernel, p)[2] for p in packed])
    assert batch.tobytes() == alone.tobytes()


def test_the_kernel_releases_the_gil(warm_kernel: None) -> None:
    s = dpctl.load_scenario(PAPER / "fig7.yaml").model_copy(deep=True)
    s.simulation.duration_s = 400.0
    inputs = pack(s)
    ticks = 0
    worker = threading.Thread(target=simulate_packed, args=([inputs],))
    t0 = time.perf_counter()
    worker.start()
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    took = time.perf_counter() - t0
    assert took > 0.05, "the run was too short to tell"
    assert ticks > 0.2 * took / 0.001, "the main thread starved while the kernel ran"


def _fake_setuptools(folder: Path) -> Path:
    """A folder whose `setuptools` cannot be imported (as in a venv made without it)."""
    folder.mkdir()
    (folder / "setuptools.py").write_text("raise ImportError('no setuptools here')\n")
    return folder


def test_a_failed_build_falls_back_to_the_jit_once(tmp_path: Path, warm_kernel: None,
                                                   warm_jit: None) -> None:
    kernel_dir = tmp_path / "cache" / "kernel"
    shutil.copytree(KERNEL_CACHE.kernel_dir, kernel_dir,  # numba's cache, warm, no module
                    ignore=shutil.ignore_patterns(native.SUBDIR))
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "cache"),
                          PYTHONPATH=str(_fake_setuptools(tmp_path / "fake")))
    env.pop(native.ENV_VAR, None)

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "dpctl", *args], capture_output=True,
                              text=True, env=env, cwd=tmp_path, timeout=600)

    first = run("run", str(PAPER / "fig4.yaml"), "--no-log", "--quiet", "--json", "a.json")
    assert first.returncode == 0, first.stderr
    assert "could not build the native kernel" in first.stderr
    assert "ImportError: The 'setuptools' package is required" in first.stderr
    assert "numba's JIT" in first.stderr and "Traceback" not in first.stderr
    again = run("run", str(PAPER / "fig4.yaml"), "--no-log", "--quiet", "--json", "b.json")
    assert again.returncode == 0 and again.stderr == "", "the failure is said once"
    assert "could not be built: " in run("cache").stdout
    jit = json.loads((tmp_path / "b.json").read_text())
    env.pop("PYTHONPATH")
    native_run = run("run", str(PAPER / "fig4.yaml"), "--no-log", "--quiet", "--json",
                     "c.json")
    assert native_run.returncode == 0
    assert json.loads((tmp_path / "c.json").read_text())["results"] == jit["results"]
    assert not list((kernel_dir / native.SUBDIR).glob(native.PREFIX + "*.so"))
    assert "cleared" in run("cache", "--clear").stdout
    assert not list((kernel_dir / native.SUBDIR).glob("*.failed"))
    # with setuptools back, the next run builds the module (from nothing: the build neither
    # reads nor writes numba's cache), leaving no temporary files
    temp = tmp_path / "tmp"
    temp.mkdir()
    env["TMPDIR"] = str(temp)
    built = run("run", str(PAPER / "fig4.yaml"), "--no-log", "--quiet", "--json", "d.json")
    assert built.returncode == 0, built.stderr
    assert "could not build" not in built.stderr
    assert len(list((kernel_dir / native.SUBDIR).glob(native.PREFIX + "*.so"))) == 1
    assert list(temp.iterdir()) == [], "the build left files in the temporary folder"
    assert json.loads((tmp_path / "d.json").read_text())["results"] == jit["results"]


def test_dpctl_kernel_jit_never_builds(tmp_path: Path, warm_kernel: None,
                                      warm_jit: None) -> None:
    kernel_dir = tmp_path / "cache" / "kernel"
    shutil.copytree(KERNEL_CACHE.kernel_dir, kernel_dir,
                    ignore=shutil.ignore_patterns(native.SUBDIR))
    env = cli_environment(DPCTL_CACHE_DIR=str(tmp_path / "cache"), DPCTL_KERNEL="jit")
    res = subprocess.run([sys.executable, "-m", "dpctl", "run", str(PAPER / "fig4.yaml"),
                          "--no-log", "--quiet"], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=600)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert not (kernel_dir / native.SUBDIR).exists()
    shown = subprocess.run([sys.executable, "-m", "dpctl", "cache"], capture_output=True,
                           text=True, env=env, check=True).stdout
    assert "kernel: numba's JIT (DPCTL_KERNEL=jit)" in shown
