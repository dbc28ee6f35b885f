"""hopperlab explore: the atlas in the browser, as one self-contained page and served from
127.0.0.1, checked in a real headless Chromium driven by Selenium (Debian's chromium and
chromium-driver; .ci/run installs them) against a real `hopperlab explore --serve` process.

The expected numbers are read from the atlas store by xarray (what the page must show), and
what a colour must mean comes from the physics (spectral radius below 1: stable, blue; above:
red; no gait: grey), not from the page's own colour table. A path must start each stance at
the touchdown height sin β2 (eq. 6) and leave from the stored gait."""

import base64
import gzip
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

import hopperlab as hl
from guards import HANG

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
# .ci/run sets this, so that a machine without the browser fails instead of skipping
REQUIRED = os.environ.get("HOPPERLAB_BROWSER_TESTS") == "required"


@pytest.fixture(scope="module")
def atlas_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas")
    hl.atlas("kangaroo", {"k": list(np.linspace(5, 14, 10)), "beta2": list(np.linspace(1.1, 1.4, 5))},
             out=out, workers=0)
    return out


@pytest.fixture(scope="module")
def three_dir(tmp_path_factory):
    """An atlas with a third axis (g), for the slider."""
    out = tmp_path_factory.mktemp("three")
    hl.atlas("kangaroo", {"k": list(np.linspace(5, 14, 8)), "beta2": list(np.linspace(1.1, 1.4, 4)),
                          "g": [0.3, 0.4, 0.5]}, out=out, workers=0)
    return out


@pytest.fixture(scope="module")
def page(atlas_dir):
    run = subprocess.run([sys.executable, "-m", "hopperlab", "explore", str(atlas_dir),
                          "--paths", "3"], capture_output=True, text=True, cwd=atlas_dir)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == str(atlas_dir / "explore.html")
    return atlas_dir / "explore.html"


@pytest.fixture(scope="module")
def ds(atlas_dir):
    import xarray as xr

    return xr.open_zarr(atlas_dir / "atlas.zarr").load()


@pytest.fixture(scope="module")
def ds3(three_dir):
    import xarray as xr

    return xr.open_zarr(three_dir / "atlas.zarr").load()


def _data(page):
    text = page.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="atlas-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def _decode(d, name, dtype, shape):
    """A slice's array as the page decodes it: little-endian bytes of ``dtype`` in base64."""
    return np.frombuffer(base64.b64decode(d[name]), dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape)


def test_page_is_self_contained(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", text)  # plotly.js inlined: opens offline
    assert not re.search(r"<link[^>]+href=\"(?!data:)", text)  # no icon fetched either
    assert "plotly.js (cartesian - minified) v4.1.1" in text and "Plotly.react" in text


def _check_slice(sl, ds, sel, cells):
    """Every array of a slice against the store's values at ``sel`` (xarray)."""
    ny, nx = ds.sizes["beta2"], ds.sizes["k"]
    for b, d in sl["branches"].items():
        sub = ds.sel(branch=b).isel(**sel).transpose("beta2", "k", ...)
        status = _decode(d, "status", "i1", (ny, nx))
        np.testing.assert_array_equal(status, sub.status.values)
        np.testing.assert_array_equal(_decode(d, "stable", "i1", (ny, nx)), sub.stable.values)
        rho = _decode(d, "rho", "f4", (ny, nx))
        ok = sub.status.values == 0
        np.testing.assert_array_equal(rho[ok], sub.spectral_radius.values[ok].astype(np.float32))
        assert np.isnan(rho[~ok]).all()
        kinds = sub.boundary_kind.values
        assert sorted(zip(d["boundaries"]["j"], d["boundaries"]["kind"])) == sorted(
            (j, int(k)) for j, row in enumerate(kinds) for k in row if k >= 0)
        if cells:
            shape = (ny, nx) + sub.eigenvalues.shape[2:]
            eig = _decode(d, "eig", "f8", shape + (2,))
            want = sub.eigenvalues.values
            np.testing.assert_array_equal(eig[..., 0][ok], want.real[ok])  # bit for bit
            np.testing.assert_array_equal(eig[..., 1][ok], want.imag[ok])
            np.testing.assert_array_equal(_decode(d, "n_pieces", "i1", (ny, nx)), sub.n_pieces.values)


def test_page_carries_the_stored_numbers(page, ds):
    data = _data(page)
    meta = data["meta"]
    assert meta["branches"] == ["lower", "upper"] and meta["later"] == []
    np.testing.assert_allclose(meta["x"], ds.k.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(meta["y"], np.degrees(ds.beta2.values), rtol=0, atol=1e-9)
    assert list(data["slices"]) == [""]
    _check_slice(data["slices"][""], ds, {}, cells=True)
    # paths on a 3 × 3 grid of each branch's cells: every stance of the three strides starts
    # at the touchdown height sin β2 (eq. 6), stored to 5 decimals
    assert data["paths"]
    for key, p in data["paths"].items():
        b, _, ij = key.split("/")
        i, j = map(int, ij.split(","))
        assert int(ds.status.sel(branch=b).isel(k=i, beta2=j)) == 0
        z = p["stance"][2]
        starts = [z[0]] + [z[n + 1] for n in range(len(z) - 1) if z[n] is None]
        assert len(starts) == 3
        np.testing.assert_allclose(starts, np.sin(ds.beta2.values[j]), atol=2e-5)
    assert {k.split("/")[0] for k in data["paths"]} == {"lower", "upper"}


def test_a_page_file_holds_every_slice_of_a_third_axis(three_dir, ds3, capsys):
    run = _explore(capsys, three_dir, "--paths", "0", "--at", "g=0.4")
    assert run.returncode == 0, run.stderr
    data = _data(three_dir / "explore.html")
    assert data["meta"]["index"] == [1]  # opens at g = 0.4
    assert [a["name"] for a in data["meta"]["later"]] == ["g"]
    assert sorted(data["slices"]) == ["0", "1", "2"]
    for n in range(3):
        _check_slice(data["slices"][str(n)], ds3, {"g": n}, cells=True)
    assert data["paths"] == {}


def _command(capsys, *args):
    """``hopperlab ARGS`` in this process (its own parser, checks and run, without a
    process's start-up): the exit status and what it printed, as a finished process has."""
    from hopperlab.cli.main import main

    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, cap.out, cap.err)


@pytest.mark.parametrize("args, words", [
    (["explore", "/nonexistent-atlas"], "no atlas here"),
    (["explore", "{atlas}", "--paths", "30"], "--paths 30"),
    (["explore", "{atlas}", "--out", "x.png"], "give FILE.html"),
    (["explore", "{atlas}", "--at", "D=0.3"], "D is not an axis after the atlas's first two"),
    (["explore", "{atlas}", "--at", "nonsense"], "NAME=VALUE"),
    (["explore", "{atlas}", "--serve", "--out", "x.html"], "give one"),
    (["explore", "{atlas}", "--port", "8000"], "--port is for --serve"),
    (["explore", "{atlas}", "--serve", "--port", "70000"], "--port 70000"),
    (["explore", "{atlas}", "--at", "beta1=2meter"], "is not an angle"),
])
def test_bad_input_is_one_line(atlas_dir, capsys, args, words):
    args = [a.replace("{atlas}", str(atlas_dir)) for a in args]
    run = _command(capsys, *args)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hopperlab: error:") and words in lines[0]
    assert "Traceback" not in run.stderr


# ---- in the browser ----------------------------------------------------------------------

def _chromium(url):
    """A real headless Chromium on ``url``, once its maps are drawn."""
    if not (CHROMIUM and DRIVER):
        if REQUIRED:
            pytest.fail("chromium and chromedriver are required (HOPPERLAB_BROWSER_TESTS=required)")
        pytest.skip("no chromium / chromedriver on this machine (Debian: apt install chromium "
                    "chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="hopperlab-chromium-")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run",
              "--force-device-scale-factor=1", "--window-size=1400,1400",
              f"--user-data-dir={profile}"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(DRIVER))
    driver.get(url)
    _wait(driver, "return document.body.dataset.slice !== undefined"
                  " && document.querySelectorAll('.map .heatmaplayer image').length > 0")
    return driver, profile


@pytest.fixture(scope="module")
def browser(page):
    driver, profile = _chromium(page.as_uri())
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _wait(driver, script, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for: {script}")


def _pixel(driver, branch, i, j):
    """Where cell (k index i, beta2 index j) of a branch's map is in the window (CSS px)."""
    return driver.execute_script("""
        const gd = document.getElementById('map-' + arguments[0]), L = gd._fullLayout;
        const r = gd.getBoundingClientRect(), D = window.hopperlab.meta;
        return [r.left + L._size.l + L.xaxis.l2p(D.x[arguments[1]]),
                r.top + L._size.t + L.yaxis.l2p(D.y[arguments[2]]),
                r.left + r.width / 2, r.top + r.height / 2];""", branch, i, j)


def _clear_cells(ds, branch, want):
    """Cells of ``branch`` for which ``want(point)`` holds, away from every boundary marker
    of their row (more than one cell along k) and from the design star (so that hovering
    the cell finds the cell)."""
    k = ds.k.values
    step = k[1] - k[0]
    sub = ds.sel(branch=branch)
    out = []
    for j in range(ds.sizes["beta2"]):
        ps = sub.boundary_p.values[j][sub.boundary_kind.values[j] >= 0]
        for i in range(ds.sizes["k"]):
            if np.any(np.abs(ps - k[i]) <= step) or (abs(k[i] - 10) < step and abs(ds.beta2.values[j] - 2 * np.pi / 5) < 0.05):
                continue
            if want(sub.isel(k=i, beta2=j)):
                out.append((i, j))
    return out


def test_loads_without_console_errors(browser):
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == []


def test_map_is_drawn_in_its_colours(browser, ds):
    from io import BytesIO

    from PIL import Image

    shot = Image.open(BytesIO(browser.get_screenshot_as_png())).convert("RGB")
    checked = 0
    for b in ("lower", "upper"):
        cases = {
            "stable": _clear_cells(ds, b, lambda p: bool(p.stable)),
            "unstable": _clear_cells(ds, b, lambda p: int(p.status) == 0 and float(p.spectral_radius) > 1.5),
            "no gait": _clear_cells(ds, b, lambda p: int(p.status) == 10),
        }
        for what, cells in cases.items():
            for i, j in cells[:3]:
                x, y, _, _ = _pixel(browser, b, i, j)
                r, g, bl = shot.getpixel((int(round(x)), int(round(y))))
                if what == "stable":
                    assert bl > r + 10, (b, i, j, (r, g, bl))
                elif what == "unstable":
                    assert r > bl + 40, (b, i, j, (r, g, bl))
                else:
                    assert max(r, g, bl) - min(r, g, bl) < 8 and 180 < r < 240, (b, i, j, (r, g, bl))
                checked += 1
    # the kangaroo at beta2 1.1–1.4 has gaits stable, unstable and none on its lower branch
    assert checked >= 7


def _hover_text(driver, branch, i, j):
    from selenium.webdriver.common.action_chains import ActionChains

    gd = driver.find_element("id", f"map-{branch}")
    x, y, cx, cy = _pixel(driver, branch, i, j)
    ActionChains(driver).move_to_element_with_offset(gd, int(round(x - cx)), int(round(y - cy))).perform()
    return _wait(driver, f"const h = document.querySelector('#map-{branch} .hoverlayer .hovertext');"
                         " return h ? h.textContent : null;")


def test_hover_shows_the_point_numbers(browser, ds):
    [(i, j), *_] = _clear_cells(ds, "lower", lambda p: bool(p.stable))
    text = _hover_text(browser, "lower", i, j)
    pt = ds.sel(branch="lower").isel(k=i, beta2=j)
    line = browser.find_element("id", "hover").text
    for shown in (text, line):
        assert f"k = {float(pt.k):.6g}" in shown
        assert f"beta2 (deg) = {np.degrees(float(pt.beta2)):.6g}" in shown
        # the map's values are float32: four places, exactly as numpy rounds that float32
        assert f"spectral radius {np.float32(pt.spectral_radius):.4f}" in shown
    assert line.startswith("lower branch: ") and "status: stable" in line
    [(i, j), *_] = _clear_cells(ds, "upper", lambda p: int(p.status) == 10)
    _hover_text(browser, "upper", i, j)
    assert "status: no gait" in _wait(browser, "const t = document.getElementById('hover').textContent;"
                                               " return t.startsWith('upper') ? t : null;")


def _click(driver, branch, i, j):
    from selenium.webdriver.common.action_chains import ActionChains

    driver.execute_script("delete document.body.dataset.cell")
    gd = driver.find_element("id", f"map-{branch}")
    x, y, cx, cy = _pixel(driver, branch, i, j)
    ActionChains(driver).move_to_element_with_offset(gd, int(round(x - cx)), int(round(y - cy))).click().perform()
    assert _wait(driver, "return document.body.dataset.cell || null") == f"{branch}/{i},{j}"


def _check_eigenvalues(driver, pt):
    """The eigenvalue panel against the store's cell ``pt``, bit for bit."""
    traces = driver.execute_script("return document.getElementById('eig').data.map(t => [t.name, t.x, t.y]);")
    circle, *pieces = traces
    assert circle[0] == "unit circle"
    np.testing.assert_allclose(np.hypot(circle[1], circle[2]), 1.0, atol=1e-12)
    assert len(pieces) == int(pt.n_pieces)
    for p, (name, re_, im_) in enumerate(pieces):
        want = pt.eigenvalues.values[p]
        np.testing.assert_array_equal(np.array(re_) + 1j * np.array(im_), want[np.isfinite(want)])
        leg, side = int(pt.piece_leg.values[p]), int(pt.piece_side.values[p])
        assert name == f"leg {leg}" + (f", side {side:+d}" if side else "")  # Piece.leg, .side


def test_click_draws_the_eigenvalues_and_the_stored_path(browser, page, ds):
    stored = {tuple(map(int, k.split("/")[2].split(","))) for k in _data(page)["paths"] if k.startswith("lower/")}
    stable = _clear_cells(ds, "lower", lambda p: bool(p.stable))
    with_path = [c for c in stable if c in stored]
    without = [c for c in stable if c not in stored]
    assert with_path and without  # the kangaroo's lower branch: both kinds of stable cells
    for (i, j), has_path in ((with_path[-1], True), (without[0], False)):
        _click(browser, "lower", i, j)
        pt = ds.sel(branch="lower").isel(k=i, beta2=j)
        _check_eigenvalues(browser, pt)
        assert np.all(np.abs(pt.eigenvalues.values[:int(pt.n_pieces)]) < 1)  # stable: inside
        info = browser.find_element("id", "info").text
        assert f"δ2 = {float(pt.delta2):.6f} rad" in info and "status: stable" in info
        path = browser.execute_script("const p = document.getElementById('path');"
                                      " return p.data ? p.data.map(t => t.name) : p.textContent;")
        if has_path:
            assert {"stance", "flight", "feet"} <= set(path)
        else:
            assert path == "No path stored for this cell: hopperlab explore --serve simulates any cell's."
        sel = browser.execute_script("const d = document.getElementById('map-lower').data;"
                                     " return d.find(t => t.name === 'selected');")
        assert sel["x"] == [pytest.approx(float(pt.k))]
        assert sel["y"] == [pytest.approx(np.degrees(float(pt.beta2)))]


def test_progress_on_a_terminal_one_line_otherwise(atlas_dir, tmp_path, capsys):
    from terminal import stderr_on_a_terminal

    out = tmp_path / "page.html"
    argv = [sys.executable, "-m", "hopperlab", "explore", str(atlas_dir), "--paths", "2",
            "--out", str(out)]
    code, tty = stderr_on_a_terminal(argv)
    assert code == 0 and "\rexplore: paths 1/8" in tty
    assert tty.rstrip().splitlines()[-1].split("\r")[-1].startswith("hopperlab explore: ")
    run = _command(capsys, *argv[3:])  # not a terminal
    assert run.returncode == 0 and run.stderr.startswith("hopperlab explore: ")
    assert len(run.stderr.strip().splitlines()) == 1
    run = _command(capsys, *argv[3:], "--quiet")
    assert run.returncode == 0 and run.stderr == ""


# ---- stores as an interrupted or damaged run leaves them -----------------------------------

def _explore(capsys, *args):
    return _command(capsys, "explore", *args)


def _one_error(run, words):
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2, run.stderr
    assert len(lines) == 1 and lines[0].startswith("hopperlab: error:") and words in lines[0], lines


def test_an_interrupted_atlas_shows_its_points_not_computed(tmp_path, capsys):
    from hopperlab.atlases.grid import make_grid
    from hopperlab.atlases.store import blocks, compute_block, mark_done, prepare, spec

    # what an interrupted run leaves: the whole store made, one block of rows written and marked
    grid = make_grid(hl.family("kangaroo"), {"k": [6.0, 8.0, 10.0], "beta2": [1.2, 1.25, 1.3]})
    out = tmp_path / "part"
    prepare(out, grid, 1)
    compute_block(spec(grid), str(out), 1, 1)
    mark_done(out, blocks(grid, 1)[1])
    run = _explore(capsys, out, "--paths", "2")
    assert run.returncode == 0, run.stderr
    data, text = _data(out / "explore.html"), (out / "explore.html").read_text(encoding="utf-8")
    assert "(3 of 9 points of the store computed)" in text
    for b in ("lower", "upper"):
        status = _decode(data["slices"][""]["branches"][b], "status", "i1", (3, 3))
        # only beta2 = 1.25 (block 1) computed; the others read as not computed (-1)
        assert ((status == -1) == np.array([[j != 1] * 3 for j in range(3)])).all()


def test_a_block_written_but_not_yet_marked_done_is_shown_not_computed(tmp_path, capsys):
    """An atlas still being written: a block whose points are in the store but which is not
    yet marked done may be half written (its variables land one by one), so the page shows
    it as not computed rather than reading its parts, or calling the store damaged."""
    from hopperlab.atlases.grid import make_grid
    from hopperlab.atlases.store import blocks, compute_block, mark_done, prepare, spec

    grid = make_grid(hl.family("kangaroo"), {"k": [6.0, 8.0, 10.0], "beta2": [1.2, 1.25, 1.3]})
    out = tmp_path / "growing"
    prepare(out, grid, 1)
    compute_block(spec(grid), str(out), 0, 1)
    compute_block(spec(grid), str(out), 1, 1)
    mark_done(out, blocks(grid, 1)[1])  # block 0 written, not yet marked
    run = _explore(capsys, out, "--paths", "0")
    assert run.returncode == 0, run.stderr
    data = _data(out / "explore.html")
    for b in ("lower", "upper"):
        status = _decode(data["slices"][""]["branches"][b], "status", "i1", (3, 3))
        assert ((status == -1) == np.array([[j != 1] * 3 for j in range(3)])).all()


@pytest.mark.parametrize("damage, words", [
    ("chunk", "cannot be read as a hopperlab atlas"),
    ("metadata", "cannot be read as a hopperlab atlas"),
    ("variable", "is damaged: block 0 is marked done"),
])
def test_a_damaged_store_is_one_line(atlas_dir, tmp_path, capsys, damage, words):
    bad = tmp_path / "bad"
    shutil.copytree(atlas_dir, bad)
    (bad / "explore.html").unlink(missing_ok=True)
    store = bad / "atlas.zarr"
    if damage == "chunk":
        chunk = next(p for p in (store / "spectral_radius").rglob("*") if p.is_file() and p.name != "zarr.json")
        chunk.write_bytes(b"junk")
    elif damage == "metadata":
        (store / "zarr.json").write_text("garbage")
    else:  # the variable's chunks gone: its points read back as the fill value, not computed
        for p in (store / "status" / "c").rglob("*"):
            if p.is_file():
                p.unlink()
    run = _explore(capsys, bad)
    _one_error(run, words)
    assert "Traceback" not in run.stderr and not (bad / "explore.html").exists()


def test_one_colour_scale_and_outlines_along_cell_edges(browser, ds):
    maps = {b: browser.execute_script(f"return document.getElementById('map-{b}').data"
                                      ".filter(t => ['gaits', 'stable cells'].includes(t.name))"
                                      ".map(t => [t.name, t.zmax, t.x, t.y]);")
            for b in ("lower", "upper")}
    tops = {b: next(t[1] for t in m if t[0] == "gaits") for b, m in maps.items()}
    rho = ds.spectral_radius.values
    assert len(set(tops.values())) == 1  # both maps on one scale, up to the largest radius (≤ 4)
    assert tops["lower"] == pytest.approx(min(4.0, max(1.5, np.nanmax(rho))))
    # every segment of the outline separates a stable cell from one that is not (or from the
    # border), and there is one per such pair of cells: counted here with numpy from the store
    xs, ys = ds.k.values, np.degrees(ds.beta2.values)
    xe = np.concatenate([[1.5 * xs[0] - 0.5 * xs[1]], (xs[1:] + xs[:-1]) / 2, [1.5 * xs[-1] - 0.5 * xs[-2]]])
    ye = np.concatenate([[1.5 * ys[0] - 0.5 * ys[1]], (ys[1:] + ys[:-1]) / 2, [1.5 * ys[-1] - 0.5 * ys[-2]]])
    stable = ds.stable.sel(branch="lower").transpose("beta2", "k").values
    padded = np.pad(stable, 1)
    pairs = int(np.sum(padded[:, 1:] != padded[:, :-1]) + np.sum(padded[1:] != padded[:-1]))
    _, _, lx, ly = next(t for t in maps["lower"] if t[0] == "stable cells")
    segs = [(lx[n], ly[n], lx[n + 1], ly[n + 1]) for n in range(0, len(lx), 3)]
    assert len(segs) == pairs > 0
    for x0, y0, x1, y1 in segs:
        assert any(np.isclose(x0, xe)) and any(np.isclose(y0, ye))
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        if x0 == x1:  # a vertical edge: the cells left and right of it
            i = int(np.argmin(np.abs(xe - x0)))
            j = int(np.searchsorted(ye, my)) - 1
            assert padded[j + 1, i] != padded[j + 1, i + 1]
        else:
            j = int(np.argmin(np.abs(ye - y0)))
            i = int(np.searchsorted(xe, mx)) - 1
            assert padded[j, i + 1] != padded[j + 1, i + 1]


def test_no_paths_and_a_later_axis_value_as_printed(tmp_path, capsys):
    out = tmp_path / "three"
    hl.atlas("kangaroo", {"k": [8.0, 10.0], "beta2": [1.2, 1.3], "g": list(np.linspace(0.3, 0.5, 4))},
             out=out, workers=0)
    run = _explore(capsys, out, "--paths", "0", "--at", "g=0.366667")  # printed to six digits
    assert run.returncode == 0, run.stderr
    text = (out / "explore.html").read_text(encoding="utf-8")
    assert "no paths precomputed" in text and "g = 0.366667" in text
    assert _data(out / "explore.html")["paths"] == {}
    assert _data(out / "explore.html")["meta"]["index"] == [1]
    _one_error(_explore(capsys, out, "--at", "g=0.4"), "0.3666666667")  # not on the axis: its values


def test_an_angle_not_on_its_axis_is_named_in_degrees_too(tmp_path, capsys):
    out = tmp_path / "angles"
    hl.atlas("kangaroo", {"k": [8.0, 10.0], "beta2": [1.2, 1.3], "beta1": list(np.radians([-5.0, 0.0, 5.0]))},
             out=out, workers=0)
    _one_error(_explore(capsys, out, "--at", "beta1=7deg"),
               "beta1 = 0.1221730476 rad (7°) is not on the atlas's beta1 axis: its values are "
               "-5°, 0°, 5° (-0.0872664626, 0, 0.0872664626 rad)")  # degrees by math.radians
    run = _explore(capsys, out, "--paths", "0", "--at", "beta1=5deg")  # on the axis, with a unit
    assert run.returncode == 0, run.stderr
    assert _data(out / "explore.html")["meta"]["index"] == [2]


def test_a_click_on_a_boundary_marker_selects_the_cell_under_it(browser, ds):
    from selenium.webdriver.common.action_chains import ActionChains

    trace = browser.execute_script("const d = document.getElementById('map-lower')._fullData;"
                                   " const t = d.find(t => t.name === 'fold');"
                                   " return [Array.from(t.x), Array.from(t.y)];")
    n = len(trace[0]) // 2
    px, py = trace[0][n], trace[1][n]  # a fold located on its row (k exact, beta2 in degrees)
    xy = browser.execute_script("""
        const gd = document.getElementById('map-lower'), L = gd._fullLayout, r = gd.getBoundingClientRect();
        return [r.left + L._size.l + L.xaxis.l2p(arguments[0]), r.top + L._size.t + L.yaxis.l2p(arguments[1]),
                r.left + r.width / 2, r.top + r.height / 2];""", px, py)
    gd = browser.find_element("id", "map-lower")
    browser.execute_script("delete document.body.dataset.cell")
    ActionChains(browser).move_to_element_with_offset(gd, int(round(xy[0] - xy[2])),
                                                      int(round(xy[1] - xy[3]))).click().perform()
    _wait(browser, "return document.body.dataset.cell || null")
    sel = browser.execute_script("const t = document.getElementById('map-lower').data.find(t => t.name === 'selected');"
                                 " return [t.x[0], t.y[0]];")
    k, beta2 = ds.k.values, np.degrees(ds.beta2.values)
    assert sel[0] == pytest.approx(k[np.argmin(np.abs(k - px))])
    assert sel[1] == pytest.approx(beta2[np.argmin(np.abs(beta2 - py))])


# ---- served: a real `hopperlab explore --serve` process ------------------------------------

@pytest.fixture(scope="module")
def server(three_dir):
    """`hopperlab explore DIR --serve` as a process; stopped by SIGTERM, as a service
    manager stops it, which must end it cleanly (exit 0, one line)."""
    proc = subprocess.Popen([sys.executable, "-m", "hopperlab", "explore", str(three_dir),
                             "--serve", "--at", "g=0.4"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=three_dir)
    url = proc.stdout.readline().strip()
    assert url.startswith("http://127.0.0.1:") and url.endswith("/"), proc.stderr.read()
    yield url
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=HANG)
    assert proc.returncode == 0, err
    lines = err.strip().splitlines()
    assert lines == [f"hopperlab explore: serving {three_dir} at {url} (Ctrl-C stops)",
                     "hopperlab explore: stopped"]


def _get(url, gzip_ok=False):
    req = urllib.request.Request(url, headers={"Accept-Encoding": "gzip"} if gzip_ok else {})
    try:
        with urllib.request.urlopen(req, timeout=HANG) as r:
            body = r.read()
            return r.status, dict(r.headers), body
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def test_served_slices_and_cells_are_the_store(server, ds3):
    for n in range(3):
        status, _, body = _get(f"{server}slice?index={n}")
        assert status == 200
        _check_slice(json.loads(body), ds3, {"g": n}, cells=False)
    sub = ds3.sel(branch="upper").isel(g=2)
    j, i = map(int, np.argwhere(sub.status.transpose("beta2", "k").values == 0)[0])
    status, _, body = _get(f"{server}cell?branch=upper&index=2&i={i}&j={j}")
    cell = json.loads(body)
    pt = sub.isel(k=i, beta2=j)
    assert cell["status"] == 0 and len(cell["pieces"]) == int(pt.n_pieces)
    for p, piece in enumerate(cell["pieces"]):
        want = pt.eigenvalues.values[p]
        np.testing.assert_array_equal([complex(*z) for z in piece["eig"]], want[np.isfinite(want)])
    assert cell["x"] == [float(pt.delta1), float(pt.delta2)]  # the kangaroo's sagittal state
    # the cell's own path, simulated now: three stances, each from the touchdown height
    # sin β2 (eq. 6) of this cell's beta2
    z = cell["path"]["stance"][2]
    starts = [z[0]] + [z[n + 1] for n in range(len(z) - 1) if z[n] is None]
    np.testing.assert_allclose(starts, [np.sin(float(pt.beta2))] * 3, atol=2e-5)
    assert f"k = {float(pt.k):.6g}" in cell["lines"]


@pytest.mark.parametrize("query, code, words", [
    ("cell?branch=middle&index=0&i=0&j=0", 400, "branch 'middle'"),
    ("cell?branch=lower&index=0&i=99&j=0", 400, "outside the 8 × 4 map"),
    ("slice?index=3", 400, "is not a slice of this atlas"),
    ("slice?index=0,0", 400, "is not a slice of this atlas"),
    ("slice?index=one", 400, "give whole numbers"),
    ("nothing", 404, "not found"),
    ("cell?branch=lower&index=0&i=0", 400, "j = '': give one whole number"),
    ("cell?branch=lower&index=0&i=1,2&j=0", 400, "i = '1,2': give one whole number"),
])
def test_a_bad_request_is_one_line(server, query, code, words):
    status, _, body = _get(server + query)
    assert status == code and body.decode().count("\n") == 1 and words in body.decode()


def test_a_request_for_another_host_is_refused(server):
    """A page elsewhere that resolves its own name to 127.0.0.1 (DNS rebinding) sends its
    own Host: the server answers only to its own names."""
    req = urllib.request.Request(server + "slice?index=0", headers={"Host": "attacker.example"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=HANG)
    assert e.value.code == 403 and e.value.read().decode().count("\n") == 1
    port = server.rsplit(":", 1)[1].strip("/")
    req = urllib.request.Request(server + "slice?index=0", headers={"Host": f"localhost:{port}"})
    with urllib.request.urlopen(req, timeout=HANG) as r:
        assert r.status == 200


def test_a_silent_connection_does_not_hold_up_the_others(server):
    import socket

    host, port = "127.0.0.1", int(server.rsplit(":", 1)[1].strip("/"))
    with socket.create_connection((host, port)) as idle:
        idle.sendall(b"GET /slice?index=0 HTTP/1.1\r\n")  # and nothing more
        status, _, body = _get(server + "slice?index=1")
        assert status == 200 and json.loads(body)["index"] == [1]


def test_a_lost_chunk_is_damage_not_a_silent_nan(three_dir, tmp_path, capsys):
    bad = tmp_path / "lost"
    shutil.copytree(three_dir, bad)
    (bad / "explore.html").unlink(missing_ok=True)
    chunks = [p for p in (bad / "atlas.zarr" / "spectral_radius").rglob("*") if p.is_file() and p.name != "zarr.json"]
    chunks[0].unlink()  # a block's radii read back as the fill value, NaN, beside its gaits
    _one_error(_explore(capsys, bad, "--paths", "0"), "some gaits' numbers read back as missing")
    _one_error(_explore(capsys, bad, "--serve"), "some gaits' numbers read back as missing")


def test_served_answers_are_compressed(server):
    from hopperlab.plots.explore import PLOTLY_JS

    status, headers, body = _get(server + "plotly.js", gzip_ok=True)
    assert status == 200 and headers["Content-Encoding"] == "gzip"
    assert gzip.decompress(body) == PLOTLY_JS.read_bytes() and len(body) < 600_000
    status, headers, body = _get(server + "slice?index=0", gzip_ok=True)
    assert headers["Content-Encoding"] == "gzip" and json.loads(gzip.decompress(body))["index"] == [0]


def test_a_taken_port_is_one_line(three_dir, capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = _explore(capsys, three_dir, "--serve", "--port", port)
    _one_error(run, f"cannot listen on 127.0.0.1:{port}")


@pytest.fixture(scope="module")
def served_browser(server):
    driver, profile = _chromium(server)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def test_served_page_opens_small_without_errors(served_browser):
    errors = [e for e in served_browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == []
    # what the browser fetched to show the first view: the page, plotly.js and one slice
    sizes = served_browser.execute_script(
        "return [performance.getEntriesByType('navigation')[0].transferSize]"
        ".concat(performance.getEntriesByType('resource').map(e => e.transferSize));")
    assert 0 < sum(sizes) < 2_000_000
    assert served_browser.execute_script("return document.body.dataset.slice") == "1"  # --at g=0.4


def test_the_slider_shows_each_slice(served_browser, ds3):
    from selenium.webdriver.common.keys import Keys

    slider = served_browser.find_element("id", "slider-g")
    for key, want in ((Keys.ARROW_RIGHT, 2), (Keys.HOME, 0)):
        slider.send_keys(key)  # a real key press on the range input
        _wait(served_browser, f"return document.body.dataset.slice === '{want}'")
        assert served_browser.find_element("id", "value-g").text == f"g = {ds3.g.values[want]:.6g}"
        for b in ("lower", "upper"):
            z = served_browser.execute_script(
                f"return document.getElementById('map-{b}').data.find(t => t.name === 'gaits').z"
                ".map(r => Array.from(r));")
            sub = ds3.sel(branch=b).isel(g=want).transpose("beta2", "k", ...)
            rho = np.where(sub.status.values == 0, sub.spectral_radius.values, np.nan).astype(np.float32)
            got = np.array([[np.nan if v is None else v for v in row] for row in z], dtype=np.float32)
            top = min(4.0, max(1.5, float(np.nanmax(ds3.spectral_radius.values))))
            np.testing.assert_array_equal(got, np.minimum(rho, np.float32(top)))


def test_a_served_click_simulates_that_cells_path(served_browser, ds3):
    from selenium.webdriver.common.keys import Keys

    served_browser.find_element("id", "slider-g").send_keys(Keys.END)
    _wait(served_browser, "return document.body.dataset.slice === '2'")
    sub = ds3.sel(branch="lower").isel(g=2)
    for j, i in np.argwhere(sub.stable.transpose("beta2", "k").values)[[0, -1]]:
        _click(served_browser, "lower", int(i), int(j))
        pt = sub.isel(k=int(i), beta2=int(j))
        _check_eigenvalues(served_browser, pt)
        path = served_browser.execute_script(
            "const p = document.getElementById('path'); return [p.data.map(t => t.name),"
            " p.layout.title.text, p.data[0].y];")
        assert {"stance", "flight", "feet"} <= set(path[0])
        assert path[1] == (f"path over 3 strides at k = {float(pt.k):.4g}, beta2 (deg) = "
                           f"{np.degrees(float(pt.beta2)):.4g}, g = {float(pt.g):.6g}")  # its slice
