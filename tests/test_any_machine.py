"""Nothing of hopperlab's own needs a POSIX-only module: with fcntl, termios, pwd, grp and
resource unavailable to the package (as on Windows), every module imports and the writers
make their files (an atomic file, a published set, an atlas store)."""

import json
import subprocess
import sys
import textwrap

import numpy as np
from guards import HANG

BLOCK = textwrap.dedent('''
    import builtins

    POSIX_ONLY = {"fcntl", "termios", "pwd", "grp", "resource", "posix"}
    _import = builtins.__import__

    def windows_import(name, globals=None, locals=None, fromlist=(), level=0):
        """POSIX-only modules are not there for hopperlab's own imports."""
        importer = (globals or {}).get("__name__", "")
        if level == 0 and name.split(".")[0] in POSIX_ONLY and importer.startswith("hopperlab"):
            raise ImportError(f"No module named {name!r} (blocked: POSIX only)")
        return _import(name, globals, locals, fromlist, level)

    builtins.__import__ = windows_import
''')


def _run(code: str, tmp_path) -> subprocess.CompletedProcess:
    script = tmp_path / "run.py"
    script.write_text(BLOCK + textwrap.dedent(code))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=HANG, cwd=tmp_path)  # a guard against a hang only


def test_the_blocker_blocks(tmp_path):
    """The check below can fail: a hopperlab-named module importing fcntl is refused."""
    (tmp_path / "hopperlab_probe.py").write_text("import fcntl\n")
    r = _run("import sys; sys.path.insert(0, '.'); import hopperlab_probe\n", tmp_path)
    assert r.returncode != 0 and "blocked: POSIX only" in r.stderr


def test_every_module_imports_and_writes_without_posix_modules(tmp_path):
    r = _run('''
        import json, pkgutil, importlib
        from pathlib import Path
        import numpy as np
        import hopperlab as hl
        names = [m.name for m in pkgutil.walk_packages(hl.__path__, "hopperlab.")
                 if m.name != "hopperlab.__main__"]  # that one runs the command line
        for name in names:
            importlib.import_module(name)
        for name in hl.__all__:
            getattr(hl, name)
        from hopperlab.util.atomic import Staging, write_atomic
        write_atomic(Path("one.txt"), "whole")
        with Staging(Path("set")) as st:
            write_atomic(st / "a.csv", "1\\n")
            write_atomic(st / "summary.json", json.dumps({"files": {"a.csv": ""}}))
            st.publish(manifest="summary.json")
        ds = hl.atlas("slip3d", {"k": [9.0, 10.0]}, out=Path("atlas"))
        d2 = float(ds.delta2.sel(k=10.0, branch="lower"))
        print(json.dumps({"modules": len(names), "delta2": d2}))
    ''', tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.splitlines()[-1])
    assert out["modules"] > 40
    assert (tmp_path / "one.txt").read_text() == "whole"
    assert (tmp_path / "set" / "a.csv").read_text() == "1\n"
    assert (tmp_path / "atlas" / "atlas.zarr" / "zarr.json").exists()
    # route: the Appendix's analytic map gives 3D-SLIP's lower gait at k = 10
    from hopperlab.kernels.appendix import sagittal_fixed_points

    assert np.isclose(out["delta2"], sagittal_fixed_points(10.0)[0], atol=1e-9)
