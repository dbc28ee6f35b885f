"""hopperlab as a user gets it: a wheel and an sdist built from the repository's tracked files
(the wheel from the sdist, as ``python -m build`` does), accepted by ``twine check --strict``;
the wheel installed into a fresh virtual environment (not editable) and its command run from
another directory by a user who cannot write the installed package, its numbers checked
against eq. (20) and a scipy quadrature, its compiled kernels cached where that user can write.

One wheel and one environment serve every test here. Its kernel cache starts from this test
run's compiled kernels less the stride kernel, which the installed package compiles."""

import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tarfile
import tempfile
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from conftest import deflated_turning_quartic
from guards import HANG

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
NAME, VERSION = PROJECT["name"], PROJECT["version"]
NOBODY = 65534  # uid and gid of the unprivileged user (nobody / nogroup)
STRAY = ("__pycache__", ".pyc", ".nbi", ".nbc", "hopperlab-kernels")
G, K, BETA2 = 0.4, 10.0, 2 * np.pi / 5


def _run(cmd, *, cwd, env=None, check=True, timeout=HANG, **kw):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout, **kw)
    if check:
        assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


def _kernel_files(where: Path) -> dict[str, tuple[int, int]]:
    """Every numba cache file (index .nbi, data .nbc) under ``where``: path → (size, mtime)."""
    return {str(p.relative_to(where)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in where.rglob("*") if p.suffix in (".nbi", ".nbc")}


# ---------------------------------------------------------------- fixtures (one per module)

@pytest.fixture(scope="module")
def scratch():
    """A directory under the system's temporary directory that the unprivileged user can
    enter (mkdtemp makes it 0700)."""
    d = Path(tempfile.mkdtemp(prefix="hopperlab-wheel-"))
    d.chmod(0o755)
    yield d
    for p in [d, *d.rglob("*")]:  # the read-only package: writable again, so it can go
        if p.is_dir() and not p.is_symlink():
            p.chmod(p.stat().st_mode | stat.S_IWUSR)
    shutil.rmtree(d)


@pytest.fixture(scope="module")
def tracked():
    """The repository's tracked files present in the working tree (what is tested is the
    working tree, as a fresh clone of it would hold it)."""
    r = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True)
    if r.returncode != 0:
        pytest.skip("not a git checkout: the tracked files are unknown")
    return sorted(f for f in r.stdout.decode().split("\0") if f and (ROOT / f).is_file())


@pytest.fixture(scope="module")
def dist(scratch, tracked):
    """sdist and wheel built from a copy of the tracked files, with a developer's leftovers
    planted in the copy (bytecode, a kernel cache) that neither may carry."""
    tree = scratch / "tree"
    for f in tracked:
        (tree / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, tree / f)
    leftovers = tree / "src" / NAME / "kernels" / "__pycache__"
    kernels = leftovers / "hopperlab-kernels" / ("0" * 24)
    kernels.mkdir(parents=True)
    (leftovers / "stride.cpython-311.pyc").write_bytes(b"\0")
    for suffix in (".nbi", ".1.nbc"):
        (kernels / f"stride.stride_kernel-1.py311{suffix}").write_bytes(b"\0")
    # No build isolation: the setuptools of this environment (the test extra carries the
    # build-system's bound, and build refuses to run if it is not met) builds without a
    # download, so this works offline and on a fresh machine after `make test`'s install.
    # With no --sdist/--wheel, build makes the sdist and then the wheel from the sdist: the
    # sdist is shown to hold what builds the wheel.
    out = scratch / "dist"
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", out, tree], cwd=tree)
    wheel, = out.glob("*.whl")
    sdist, = out.glob("*.tar.gz")
    return wheel, sdist


@pytest.fixture(scope="module")
def venv(scratch, dist):
    """A fresh virtual environment (no system site-packages) with the wheel and its
    dependencies installed; the installed package and site-packages are made read-only."""
    wheel, _ = dist
    env_dir = scratch / "venv"
    # without pip: this environment's pip installs into it (pip --python), which saves
    # ensurepip's few seconds; umask 022 so the unprivileged user can read what is installed
    _run([sys.executable, "-m", "venv", "--without-pip", env_dir], cwd=scratch, umask=0o022)
    python = env_dir / "bin" / "python"
    # binaries only (nothing is built from source); no bytecode compiled at install (a third of
    # the install's time; the interpreter compiles what it imports)
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet",
          "--disable-pip-version-check", "--no-compile", "--only-binary", ":all:", wheel],
         cwd=scratch, umask=0o022)
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                     cwd=scratch).stdout.strip())
    package = site / NAME
    for p in [site, package, *package.rglob("*")]:
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    return env_dir, site, package


@pytest.fixture(scope="module")
def unprivileged():
    """The command prefix that runs a process as a user who cannot write the installed
    package: setpriv to nobody as root (root ignores file permissions), none otherwise."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv (util-linux): no unprivileged user to "
                    "run as, and root writes a read-only directory all the same")
    return ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", "--"]


def _user_dir(path: Path) -> Path:
    """A directory the unprivileged user owns."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() == 0:
        os.chown(path, NOBODY, NOBODY)
    return path


def _env(venv_dir: Path, home: Path, **extra) -> dict[str, str]:
    """A clean environment: nothing of this process's (no VIRTUAL_ENV, PYTHONPATH or
    NUMBA_CACHE_DIR) leaks into the installed command."""
    return {"PATH": f"{venv_dir / 'bin'}:/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8",
            **{k: str(v) for k, v in extra.items()}}


@pytest.fixture(scope="module")
def gait_runs(scratch, venv, unprivileged):
    """`hopperlab gait slip3d` run twice by the unprivileged user from a directory outside
    the repository, with NUMBA_CACHE_DIR set. The cache there starts with this test run's
    compiled kernels but the model record's constructor (the same sources, so the same
    digest): the first run loads what it finds and compiles that kernel, the smallest a gait
    needs, the second loads all. (A whole stride kernel compiled from a package copy:
    test_faults' read-only install.)"""
    from hopperlab.kernels.cache import cache_dir

    env_dir, site, package = venv
    home, work, numba = (_user_dir(scratch / n) for n in ("home-a", "work", "numba-cache"))
    warm = cache_dir()
    seeded = numba / "hopperlab-kernels" / warm.name
    shutil.copytree(warm, seeded, ignore=shutil.ignore_patterns("record.new_record-*"))
    for p in [seeded.parent, *seeded.parent.rglob("*")]:
        if os.geteuid() == 0:
            os.chown(p, NOBODY, NOBODY)
    env = _env(env_dir, home, XDG_CACHE_HOME=home / ".cache", NUMBA_CACHE_DIR=numba)
    probe = _run(unprivileged + [env_dir / "bin" / "python", "-c",
                                 "import sys; open(sys.argv[1], 'w')", package / "probe"],
                 cwd=work, env=env, check=False)
    assert probe.returncode != 0 and "PermissionError" in probe.stderr  # truly read-only
    cmd = unprivileged + [env_dir / "bin" / "hopperlab", "gait", "slip3d", "--k", K, "--json"]
    seed = _kernel_files(numba)
    first = _run(cmd, cwd=work, env=env)
    after_first = _kernel_files(numba)
    compiled = {Path(p).name.split("-")[0] for p in set(after_first) - set(seed)}
    second = _run(cmd, cwd=work, env=env)
    return dict(first=first, second=second, after_first=after_first, compiled=compiled,
                after_second=_kernel_files(numba), numba=numba, home=home, site=site)


# ---------------------------------------------------------------- the artefacts

def test_wheel_and_sdist_pass_twine_and_carry_the_package_only(dist, tracked):
    wheel, sdist = dist
    _run([sys.executable, "-m", "twine", "check", "--strict", wheel, sdist], cwd=wheel.parent)
    assert wheel.name == f"{NAME}-{VERSION}-py3-none-any.whl"
    modules = {f.removeprefix("src/") for f in tracked if f.startswith(f"src/{NAME}/")}
    # the modules, the catalogue's model files (package data), the explorer's plotly.js with
    # its licence, and the PEP 561 marker
    assert modules and all(m.endswith(".py") or m.startswith(f"{NAME}/hoppers/real/")
                           and m.endswith(".toml") or m == f"{NAME}/py.typed" for m in modules
                           if not m.startswith(f"{NAME}/plots/vendor/"))
    assert {m for m in modules if m.startswith(f"{NAME}/plots/vendor/")} == {
        f"{NAME}/plots/vendor/plotly-cartesian.min.js", f"{NAME}/plots/vendor/plotly-LICENSE"}

    names = zipfile.ZipFile(wheel).namelist()
    info = f"{NAME}-{VERSION}.dist-info/"
    assert {n for n in names if not n.startswith(info)} == modules  # every file, nothing else
    assert {n.removeprefix(info) for n in names if n.startswith(info)} <= {
        "METADATA", "WHEEL", "RECORD", "entry_points.txt", "top_level.txt", "licenses/LICENSE"}
    assert "MIT License" in zipfile.ZipFile(wheel).read(info + "licenses/LICENSE").decode()
    meta = zipfile.ZipFile(wheel).read(info + "METADATA").decode()
    assert "License-Expression: MIT" in meta and "Classifier: Intended Audience" in meta
    assert "Description-Content-Type: text/markdown" in meta
    assert "hopperlab = hopperlab.cli.main:main" in zipfile.ZipFile(wheel).read(
        info + "entry_points.txt").decode()

    top = f"{NAME}-{VERSION}/"
    members = {m.name.removeprefix(top) for m in tarfile.open(sdist).getmembers() if m.isfile()}
    assert {f"src/{m}" for m in modules} | {"pyproject.toml", "README.md", "LICENSE",
                                            "CITATION.cff", "CHANGELOG.md"} <= members
    assert not any(s in m for m in members for s in STRAY)
    assert not any(m.startswith(("tests/", "docs/", "examples/", "benchmarks/")) for m in members)


def test_the_install_is_a_fresh_environment_and_not_editable(scratch, venv):
    env_dir, site, package = venv
    assert "include-system-site-packages = false" in (env_dir / "pyvenv.cfg").read_text()
    probe = ("import json, sys, importlib.metadata as md, hopperlab, numba\n"
             "d = md.distribution('hopperlab')\n"
             "print(json.dumps(dict(hopperlab=hopperlab.__file__, numba=numba.__file__, "
             "path=sys.path, direct_url=json.loads(d.read_text('direct_url.json')))))")
    work = _user_dir(scratch / "work")
    # NUMBA_CACHE_DIR: root would write a cache directory into the read-only package
    r = _run([env_dir / "bin" / "python", "-c", probe], cwd=work,
             env=_env(env_dir, scratch, NUMBA_CACHE_DIR=scratch / "root-cache"))
    out = json.loads(r.stdout)
    assert Path(out["hopperlab"]).parent == package and Path(out["numba"]).is_relative_to(site)
    assert not any(p and Path(p).resolve().is_relative_to(ROOT) for p in out["path"])
    assert "dir_info" not in out["direct_url"] and out["direct_url"]["url"].endswith(".whl")
    assert not list(site.glob("__editable__*"))
    assert not [p for p in site.glob("*.pth") if "hopperlab" in p.read_text()]


def test_version_is_the_project_version(scratch, venv):
    env_dir, _, _ = venv
    r = _run([env_dir / "bin" / "hopperlab", "--version"], cwd=_user_dir(scratch / "work"),
             env=_env(env_dir, scratch, NUMBA_CACHE_DIR=scratch / "root-cache"))
    assert r.stdout.strip() == f"hopperlab {VERSION}"


# ---------------------------------------------------------------- the installed command

def _sweep_by_quad(theta, k):
    """Δψ(θ, k) of eq. (17) by scipy's adaptive quad with the algebraic weight
    (ζ − ζ_b)^(−1/2) (the route of tests/test_appendix.py): nothing of hopperlab's."""
    zb, R = deflated_turning_quartic(k, np.sin(theta) ** 2)
    val, _ = quad(lambda z: 1.0 / (z * np.sqrt(np.polyval(R, z))), zb, 1.0, weight="alg",
                  wvar=(-0.5, 0.0), epsabs=1e-14, epsrel=1e-14, limit=200)
    return 2 * np.sin(theta) * val


def test_installed_gait_matches_eq20_and_the_quadrature(gait_runs):
    """Gravity-free stance (the default), β1 = 0 and a sagittal gait: the Appendix map is exact
    and eq. (20) gives its eigenvalues in closed form (docs/hoppers.md, the Appendix map)."""
    out = json.loads(gait_runs["first"].stdout)
    assert out["model"] == "slip3d" and out["branch"] == "lower"
    assert out["beta2"] == pytest.approx(BETA2, abs=1e-15) and out["g"] == G
    assert out["delta1"] == 0.0 and out["v"] == 1.0
    d = out["delta2"]
    # route: the sagittal fixed-point condition Δψ(β2 − δ2, k) = π − 2β2 by scipy's quad
    assert _sweep_by_quad(BETA2 - d, K) == pytest.approx(np.pi - 2 * BETA2, abs=1e-10)
    # route: eq. (20), δ1 measured by eq. (7) at both touchdowns: λ1 = sin(β+δ)/sin(β−δ) out of
    # plane; λ2 = 1 + (1 + g cos β / tan δ) ∂Δψ/∂θ in plane, ∂Δψ/∂θ by a fourth-order central
    # difference of the quad route
    h, th = 1e-3, BETA2 - d
    dpsi = (-_sweep_by_quad(th + 2 * h, K) + 8 * _sweep_by_quad(th + h, K)
            - 8 * _sweep_by_quad(th - h, K) + _sweep_by_quad(th - 2 * h, K)) / (12 * h)
    lam1 = np.sin(BETA2 + d) / np.sin(BETA2 - d)
    lam2 = 1.0 + (1.0 + G * np.cos(BETA2) / np.tan(d)) * dpsi
    assert [im for _, im in out["eigenvalues"]] == [0.0, 0.0]
    assert sorted(re for re, _ in out["eigenvalues"]) == pytest.approx(sorted([lam1, lam2]),
                                                                        abs=1e-8)
    assert out["spectral_radius"] == pytest.approx(lam1, abs=1e-8) and out["stable"] is False


def test_read_only_install_caches_kernels_in_numba_cache_dir_and_loads_them(gait_runs):
    before, after = gait_runs["after_first"], gait_runs["after_second"]
    kernels = {Path(p).name.split("-")[0] for p in before}
    assert {"stride.stride_kernel", "batch.newton_kernel", "stance.integrate_stance"} <= kernels
    assert "record.new_record" in gait_runs["compiled"]  # compiled by the installed package
    assert all(p.startswith("hopperlab-kernels/") for p in before)
    assert not _kernel_files(gait_runs["site"])  # nothing in the installed package
    assert not _kernel_files(gait_runs["home"])  # nor in the user's cache: NUMBA_CACHE_DIR wins
    # the second run loads: no file written, none rewritten, the same answer
    assert after == before
    assert gait_runs["second"].stdout == gait_runs["first"].stdout
    # the first run says it compiles, and, stderr not being a terminal, a line every 10 s
    # while it does (a sign of life where no progress bar is drawn)
    err = gait_runs["first"].stderr
    seconds = float(re.search(r"compiled in ([0-9.]+) s", err).group(1))
    assert "compiling the stride kernels" in err
    assert err.count("still compiling:") == int(seconds // 10) or seconds % 10 < 0.5


@pytest.mark.parametrize("where", ["XDG_CACHE_HOME", "HOME"])
def test_without_numba_cache_dir_kernels_cache_in_the_user_cache(scratch, venv, unprivileged,
                                                                 where):
    """No NUMBA_CACHE_DIR: $XDG_CACHE_HOME/hopperlab, else ~/.cache/hopperlab. One small kernel
    (the Appendix's sweep angle) compiles in a second and shows where every kernel goes."""
    env_dir, site, _ = venv
    home = _user_dir(scratch / f"home-{where}")
    extra = {"XDG_CACHE_HOME": home / "xdg"} if where == "XDG_CACHE_HOME" else {}
    expected = home / "xdg" / "hopperlab" if extra else home / ".cache" / "hopperlab"
    r = _run(unprivileged + [env_dir / "bin" / "python", "-c",
                             "from hopperlab.kernels.appendix import sweep_angle; "
                             "print(repr(sweep_angle(0.3, 10.0)))"],
             cwd=_user_dir(scratch / "work"), env=_env(env_dir, home, **extra))
    # route: scipy's quad (the value is right, wherever it was compiled)
    assert float(r.stdout) == pytest.approx(_sweep_by_quad(0.3, 10.0), abs=1e-12)
    files = _kernel_files(expected)
    assert any("appendix.sweep_angle" in p for p in files)
    assert len(_kernel_files(home)) == len(files)  # nowhere else in the user's home
    assert not _kernel_files(site)


def test_the_plain_install_is_the_core_and_names_the_extra_an_atlas_needs(scratch, venv):
    """`pip install hopperlab` installs the core alone (no extras): it finds a gait (the tests
    above); an atlas, a figure or the explorer says in one line which extra to install."""
    env_dir, site, _ = venv
    for optional in ("dask", "distributed", "zarr", "xarray", "pandas", "matplotlib", "plotly",
                     "pyarrow", "h5netcdf"):
        assert not (site / optional).exists(), f"{optional} is installed without its extra"
    env = _env(env_dir, scratch, NUMBA_CACHE_DIR=scratch / "root-cache")
    work = _user_dir(scratch / "work")
    r = subprocess.run([env_dir / "bin" / "hopperlab", "atlas", "kangaroo", "--axis", "k=8:9:2",
                        "--out", str(work / "atlas")], cwd=work, env=env, capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "pip install 'hopperlab[atlas]'" in r.stderr
    r = subprocess.run([env_dir / "bin" / "python", "-c",
                        "import hopperlab as hl; hl.atlas('kangaroo', {'k': [8.0, 9.0]})"],
                       cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith(
        "ImportError: this part of hopperlab needs") and "[atlas]" in r.stderr
