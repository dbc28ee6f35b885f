"""hopperlab explore: the atlas as one self-contained page, checked in a real headless
Chromium driven by Selenium (Debian's chromium and chromium-driver; .ci/run installs them).

The expected numbers are read from the atlas store by xarray (what the page must show), and
what a colour must mean comes from the physics (spectral radius below 1: stable, blue; above:
red; no gait: grey), not from the page's own colour table."""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

import hopperlab as hl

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


def _array(v):
    """A trace's array as Plotly writes it: a list, or a typed array {dtype, bdata, shape}."""
    if isinstance(v, dict) and "bdata" in v:
        import base64

        a = np.frombuffer(base64.b64decode(v["bdata"]), dtype=v["dtype"])
        shape = v.get("shape")
        return a.reshape([int(n) for n in str(shape).split(",")]) if shape else a
    return np.array(v, dtype=float)


def _data(page):
    text = page.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="atlas-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def test_page_is_self_contained(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", text)  # Plotly inlined: opens offline
    assert not re.search(r"<link[^>]+href=", text)
    assert "Plotly.newPlot" in text and len(text) > 1_000_000


def test_page_carries_the_stored_numbers(page, ds):
    data = _data(page)
    assert data["branches"] == ["lower", "upper"]
    np.testing.assert_allclose(data["x"], ds.k.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["y"], np.degrees(ds.beta2.values), rtol=0, atol=1e-9)
    for b in data["branches"]:
        sub = ds.sel(branch=b)
        for j in range(ds.sizes["beta2"]):
            for i in range(ds.sizes["k"]):
                pt = sub.isel(k=i, beta2=j)
                n = int(pt.n_pieces)
                got = data["points"][b]["eig"][j][i]
                assert len(got) == n
                for p in range(n):
                    want = pt.eigenvalues.values[p]
                    np.testing.assert_allclose([complex(*z) for z in got[p]], want[np.isfinite(want)],
                                               rtol=0, atol=1e-15)
    # paths on a 3 × 3 grid of each branch's gaits: every stance of the three strides starts
    # at the touchdown height sin β2 (eq. 6), stored to 5 decimals
    for b in data["branches"]:
        assert data["paths"][b]
        for p in data["paths"][b]:
            assert int(ds.status.sel(branch=b).isel(k=p["i"], beta2=p["j"])) == 0
            z = p["stance"][2]
            starts = [z[0]] + [z[n + 1] for n in range(len(z) - 1) if z[n] is None]
            assert len(starts) == 3
            np.testing.assert_allclose(starts, np.sin(ds.beta2.values[p["j"]]), atol=2e-5)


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
])
def test_bad_input_is_one_line(atlas_dir, capsys, args, words):
    args = [a.replace("{atlas}", str(atlas_dir)) for a in args]
    run = _command(capsys, *args)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hopperlab: error:") and words in lines[0]
    assert "Traceback" not in run.stderr


# ---- in the browser ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser(page):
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
    try:
        driver.get(page.as_uri())
        _wait(driver, "return document.querySelectorAll('#map-upper .heatmaplayer image').length > 0")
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
        const r = gd.getBoundingClientRect(), D = window.hopperlab.data;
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
    assert f"k = {float(pt.k):.6g}" in text
    assert f"beta2 (deg) = {np.degrees(float(pt.beta2)):.6g}" in text
    assert f"δ2 = {float(pt.delta2):.6f} rad" in text
    assert f"spectral radius = {float(pt.spectral_radius):.6f}" in text
    assert "status: stable" in text
    assert f"{pt.eigenvalues.values[0][0].real:.6f}" in text
    [(i, j), *_] = _clear_cells(ds, "upper", lambda p: int(p.status) == 10)
    assert "status: no gait" in _hover_text(browser, "upper", i, j)


def test_click_draws_the_eigenvalues(browser, ds):
    from selenium.webdriver.common.action_chains import ActionChains

    [*_, (i, j)] = _clear_cells(ds, "lower", lambda p: bool(p.stable))
    gd = browser.find_element("id", "map-lower")
    x, y, cx, cy = _pixel(browser, "lower", i, j)
    ActionChains(browser).move_to_element_with_offset(gd, int(round(x - cx)), int(round(y - cy))).click().perform()
    traces = _wait(browser, "const e = document.getElementById('eig');"
                            " return e.data && e.data.length > 1 ? e.data.map(t => [t.name, t.x, t.y]) : null;")
    pt = ds.sel(branch="lower").isel(k=i, beta2=j)
    circle, *pieces = traces
    assert circle[0] == "unit circle"
    np.testing.assert_allclose(np.hypot(circle[1], circle[2]), 1.0, atol=1e-12)
    assert len(pieces) == int(pt.n_pieces)
    for p, (name, re_, im_) in enumerate(pieces):
        want = pt.eigenvalues.values[p]
        np.testing.assert_allclose(np.array(re_) + 1j * np.array(im_), want[np.isfinite(want)],
                                   rtol=0, atol=1e-15)
        leg, side = int(pt.piece_leg.values[p]), int(pt.piece_side.values[p])
        assert name == f"leg {leg}" + (f", side {side:+d}" if side else "")  # Piece.leg, .side
        assert np.all(np.abs(want[np.isfinite(want)]) < 1)  # a stable gait: inside the circle
    info = browser.find_element("id", "info").text
    assert f"δ2 = {float(pt.delta2):.6f} rad" in info
    # the nearest precomputed path is drawn, and the cell is marked on its map
    path = _wait(browser, "const p = document.getElementById('path');"
                          " return p.data ? p.data.map(t => t.name) : null;")
    assert {"stance", "flight", "feet"} <= set(path)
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
        words = data["points"][b]["status"]
        assert [words[j][i] == "not computed" for j in range(3) for i in range(3)] == \
            [j != 1 for j in range(3) for i in range(3)]  # only beta2 = 1.25 (block 1) computed
        nc = next(t for t in data["maps"][b]["data"] if t.get("name") == "not computed" and t["type"] == "heatmap")
        assert (np.isfinite(_array(nc["z"])) == np.array([[j != 1] * 3 for j in range(3)])).all()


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


def test_one_colour_scale_and_outlines_along_cell_edges(page, ds):
    data = _data(page)
    tops = {b: next(t for t in data["maps"][b]["data"] if t.get("name") == "gaits")["zmax"]
            for b in data["branches"]}
    rho = ds.spectral_radius.values
    assert len(set(tops.values())) == 1  # both maps on one scale, up to the largest radius (≤ 4)
    assert tops["lower"] == pytest.approx(min(4.0, max(1.5, np.nanmax(rho))))
    # every segment of the outline separates a stable cell from one that is not (or from the
    # border), and there is one per such pair of cells: counted here with numpy from the store
    xs, ys = np.array(data["x"]), np.array(data["y"])
    xe = np.concatenate([[1.5 * xs[0] - 0.5 * xs[1]], (xs[1:] + xs[:-1]) / 2, [1.5 * xs[-1] - 0.5 * xs[-2]]])
    ye = np.concatenate([[1.5 * ys[0] - 0.5 * ys[1]], (ys[1:] + ys[:-1]) / 2, [1.5 * ys[-1] - 0.5 * ys[-2]]])
    stable = ds.stable.sel(branch="lower").transpose("beta2", "k").values
    padded = np.pad(stable, 1)
    pairs = int(np.sum(padded[:, 1:] != padded[:, :-1]) + np.sum(padded[1:] != padded[:-1]))
    line = next(t for t in data["maps"]["lower"]["data"] if t.get("name") == "stable cells")
    segs = [(line["x"][n], line["y"][n], line["x"][n + 1], line["y"][n + 1])
            for n in range(0, len(line["x"]), 3)]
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
    assert _data(out / "explore.html")["paths"] == {"lower": [], "upper": []}
    _one_error(_explore(capsys, out, "--at", "g=0.4"), "0.3666666667")  # not on the axis: its values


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
    ActionChains(browser).move_to_element_with_offset(gd, int(round(xy[0] - xy[2])),
                                                      int(round(xy[1] - xy[3]))).click().perform()
    sel = _wait(browser, "const t = document.getElementById('map-lower').data.find(t => t.name === 'selected');"
                         " return t.x.length ? [t.x[0], t.y[0]] : null;")
    k, beta2 = ds.k.values, np.degrees(ds.beta2.values)
    assert sel[0] == pytest.approx(k[np.argmin(np.abs(k - px))])
    assert sel[1] == pytest.approx(beta2[np.argmin(np.abs(beta2 - py))])
