"""The browser replay: a self-contained page that draws the run's own positions.

The pure-Python tests read the HTML; the browser tests open it in headless Chromium (Debian's
`chromium` + `chromium-driver`, driven by selenium with the system chromedriver: nothing is
downloaded) and skip, saying so, where that browser is not installed.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp.results.replay import (
    PALETTE_SIZE,
    POSITION_SCALE,
    replay_data,
    replay_html,
    write_replay,
)
from eospp.results.storage import load_trajectory, save_trajectory, write_run, written_files
from eospp.scenario.model import Obstacle
from eospp.world.record import RunResult

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
# drawn positions are the stored millimetres mapped to pixels and back: 0.5 mm of rounding
# plus floating-point error, so 1 mm is a bound the page must meet
TOLERANCE = 1.0 / POSITION_SCALE  # m
HOSTILE = "</script><script>alert(1)</script><!--"


@pytest.fixture(scope="module")
def result() -> RunResult:
    """40 steps of the built-in obstacle-blocking scenario (9 UAVs, one obstacle)."""
    scenario = eospp.builtin_scenario("obstacle-blocking")
    scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, max_steps=40))
    return eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=5))


@pytest.fixture(scope="module")
def result3d() -> RunResult:
    """20 steps of the built-in 3d-city (27 UAVs, seven buildings, a 3D wind) with a sphere
    added above the start block."""
    scenario = eospp.builtin_scenario("3d-city")
    sphere = Obstacle(center=(25.0, 25.0, 25.0), radius=3.0)
    scenario = dataclasses.replace(scenario, obstacles=(*scenario.obstacles, sphere),
                                   run=dataclasses.replace(scenario.run, max_steps=20))
    return eospp.run(scenario, "eospp", seed=1, budget=eospp.Budget(generations=5))


def _embedded(page: str) -> dict:
    match = re.search(r'<script type="application/json" id="eospp-data">(.*?)</script>', page,
                      re.DOTALL)
    assert match is not None
    return json.loads(match.group(1))


def test_page_fetches_nothing_from_the_network(result: RunResult) -> None:
    page = replay_html(result)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page, re.IGNORECASE)
    assert not re.search(r"https?://", page)
    assert not re.search(r"@import|url\(", page)
    assert "default-src 'none'" in page


def test_page_embeds_every_step_of_the_run(result: RunResult) -> None:
    data = _embedded(replay_html(result))
    steps, n = result.steps, result.positions.shape[1]
    assert data["steps"] == steps == 40
    assert len(data["positions"]) == (steps + 1) * n * 2
    assert len(data["sum_distance"]) == len(data["headings"]) // n == steps
    stored = np.asarray(data["positions"], dtype=float).reshape(steps + 1, n, 2) / POSITION_SCALE
    assert np.abs(stored - result.positions).max() <= 0.5 / POSITION_SCALE + 1e-12


def test_hostile_scenario_name_cannot_end_the_script(result: RunResult) -> None:
    page = replay_html(dataclasses.replace(result, scenario=HOSTILE))
    assert "alert(1)</script>" not in page and "<script>alert" not in page
    assert page.count("</script>") == 2  # the data block and the program, nothing injected
    assert page.count("<!--") == 0
    assert _embedded(page)["scenario"] == HOSTILE  # JSON escapes decode to the same name
    assert "<title>eospp replay: &lt;/script&gt;" in page


def test_the_policy_runs_only_the_pages_own_script_and_allows_no_base(
        result: RunResult) -> None:
    import base64
    import hashlib

    page = replay_html(result)
    policy = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', page)[1]
    directives = dict(d.strip().split(" ", 1) for d in policy.split(";"))
    program = re.search(r"<script>(.*?)</script>", page, re.DOTALL)[1]
    digest = base64.b64encode(hashlib.sha256(program.encode("utf-8")).digest()).decode()
    assert directives["script-src"] == f"'sha256-{digest}'"  # no 'unsafe-inline'
    assert directives["base-uri"] == "'none'" and directives["default-src"] == "'none'"
    assert directives["form-action"] == "'none'"


def test_violation_steps_are_marked(result: RunResult) -> None:
    min_sep = result.min_separation.copy()
    min_sep[[3, 17]] = result.d_uav - 0.1
    min_clear = result.min_clearance.copy()
    min_clear[25] = result.d_obs - 0.2
    unsafe = dataclasses.replace(result, min_separation=min_sep, min_clearance=min_clear)
    assert replay_data(unsafe)["violations"] == [3, 17, 25]


def test_non_finite_positions_are_refused(result: RunResult) -> None:
    positions = result.positions.copy()
    positions[5, 2, 0] = np.nan
    with pytest.raises(ValueError, match=r"^positions: "):
        replay_html(dataclasses.replace(result, positions=positions))


def test_write_replay_replaces_the_file_whole(result: RunResult, tmp_path: Path) -> None:
    path = tmp_path / "run" / "replay.html"
    write_replay(result, path)
    write_replay(result, path)
    assert path.read_text(encoding="utf-8") == replay_html(result)
    assert [p.name for p in path.parent.iterdir()] == ["replay.html"]


# the keys of a 2D page's data (version 1): a 3D page adds to them, a 2D one keeps them
KEYS_2D = {"version", "scenario", "planner", "seed", "outcome", "collision", "steps", "n", "m",
           "tau", "d_uav", "d_obs", "s_max", "arrival_tolerance", "bounds", "scale", "trail",
           "positions", "obstacles", "radii", "targets", "assignment", "active", "levels",
           "headings", "sum_distance", "min_separation", "min_clearance", "violations",
           "wind_onset"}


def test_a_2d_page_keeps_its_data_keys(result: RunResult) -> None:
    data = replay_data(result)
    assert set(data) == KEYS_2D and data["version"] == 1


def test_a_3d_page_embeds_positions_and_buildings_in_three_dimensions(
        result3d: RunResult) -> None:
    data = _embedded(replay_html(result3d))
    steps, n, c = result3d.steps, result3d.positions.shape[1], len(result3d.cylinder_radii)
    assert set(data) - KEYS_2D == {"dimension", "elevations", "c", "cylinder_centers",
                                   "cylinder_radii", "cylinder_z", "max_vertical_speed",
                                   "palette"}
    assert (data["dimension"], steps, n, c, data["m"]) == (3, 20, 27, 7, 1)
    stored = np.asarray(data["positions"], dtype=float).reshape(steps + 1, n, 3) / POSITION_SCALE
    assert np.abs(stored - result3d.positions).max() <= 0.5 / POSITION_SCALE + 1e-12
    assert np.ptp(stored[..., 2]) > 0.1  # the run climbs or sinks: z is not a constant
    obstacles = np.asarray(data["obstacles"], dtype=float).reshape(steps + 1, 1, 3)
    assert np.abs(obstacles / POSITION_SCALE - result3d.obstacle_centers).max() <= 0.5e-3
    targets = np.asarray(data["targets"], dtype=float).reshape(-1, 3) / POSITION_SCALE
    assert np.abs(targets - result3d.target_points).max() <= 0.5e-3
    assert np.asarray(data["bounds"]).shape == (3, 2)
    elevations = np.array([np.nan if e is None else e for e in data["elevations"]])
    assert np.allclose(elevations.reshape(steps, n), result3d.elevations, atol=0.5e-4,
                       equal_nan=True)
    centers = np.asarray(data["cylinder_centers"], dtype=float).reshape(c, 2) / POSITION_SCALE
    z = np.asarray(data["cylinder_z"], dtype=float).reshape(c, 2) / POSITION_SCALE
    assert np.abs(centers - result3d.cylinder_centers).max() <= 0.5e-3
    assert np.abs(z - result3d.cylinder_z).max() <= 0.5e-3
    assert data["cylinder_radii"] == result3d.cylinder_radii.tolist()
    assert data["max_vertical_speed"] == 1.0
    assert len(data["palette"]) == PALETTE_SIZE and len(set(data["palette"])) == PALETTE_SIZE


def test_write_run_writes_a_3d_replay(result3d: RunResult, tmp_path: Path) -> None:
    write_run(result3d, tmp_path)
    assert "replay.html" in written_files(3)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written_files(3))
    assert _embedded((tmp_path / "replay.html").read_text(encoding="utf-8"))["dimension"] == 3


# --- in a real browser -------------------------------------------------------------------

CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1280,800")


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """Headless system Chromium under selenium, with network events logged."""
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip("no Chromium: apt-get install chromium chromium-driver")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="eospp-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)  # with the driver path given, selenium
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):  # manager is never run
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _open(driver, path: Path) -> list[str]:
    """Load the page; return what it asked for: requested URLs other than the page itself,
    and console messages (where a refused request is reported)."""
    driver.get("about:blank")
    driver.get_log("performance"), driver.get_log("browser")  # drop the start-up tab's
    url = path.resolve().as_uri()
    driver.get(url)
    driver.execute_script("return document.readyState")
    time.sleep(0.3)  # let a late request (a font, an image) be logged
    asked = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            requested = message["params"]["request"]["url"]
            if requested != url and not requested.startswith("data:"):
                asked.append(requested)
    asked += [entry["message"] for entry in driver.get_log("browser")]
    asked += driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)")
    return asked


def test_browser_check_catches_a_request(browser, result: RunResult, tmp_path: Path) -> None:
    """The control for the test below: a page that tries to load an image is caught."""
    page = replay_html(result).replace("<body>", '<body><img src="http://127.0.0.1:9/x.png">')
    path = tmp_path / "leaky.html"
    path.write_text(page, encoding="utf-8")
    assert any("127.0.0.1:9" in asked for asked in _open(browser, path))


def test_browser_draws_the_recorded_positions(browser, result: RunResult,
                                              tmp_path: Path) -> None:
    from PIL import Image

    save_trajectory(result, tmp_path / "trajectory.npz")
    positions = load_trajectory(tmp_path / "trajectory.npz")["positions"]
    write_replay(result, tmp_path / "replay.html")
    assert _open(browser, tmp_path / "replay.html") == []

    hook = "return window.eosppReplay"
    assert browser.execute_script(f"{hook}.steps") == result.steps
    browser.execute_script(f"{hook}.play()")
    # it plays: two animation frames τ apart at least, however slow the renderer is now
    deadline = time.monotonic() + 30.0
    while browser.execute_script(f"{hook}.step") == 0:
        assert time.monotonic() < deadline, "the replay did not advance in 30 s of play"
        time.sleep(0.05)
    browser.execute_script(f"{hook}.pause()")
    for k in (0, result.steps // 2, result.steps):
        browser.execute_script(f"window.eosppReplay.setStep({k})")
        assert browser.execute_script(f"{hook}.step") == k
        drawn = np.asarray(browser.execute_script(f"{hook}.drawnPositions()"))
        assert drawn.shape == positions[k].shape
        assert np.abs(drawn - positions[k]).max() <= TOLERANCE, k
    # zoomed in about a point, the pixels move and still map back to the same positions
    mid = result.steps // 2
    browser.execute_script("window.eosppReplay.setStep(arguments[0])", mid)
    before = np.asarray(browser.execute_script(f"{hook}.drawnPixels()"))
    browser.execute_script("""
        const map = document.getElementById('map'), r = map.getBoundingClientRect();
        map.dispatchEvent(new WheelEvent('wheel', {deltaY: -400, clientX: r.left + 200,
                                                   clientY: r.top + 150, cancelable: true}));""")
    after = np.asarray(browser.execute_script(f"{hook}.drawnPixels()"))
    spread = np.ptp(after, axis=0) / np.ptp(before, axis=0)
    assert np.all(spread > 1.5)
    drawn = np.asarray(browser.execute_script(f"{hook}.drawnPositions()"))
    assert np.abs(drawn - positions[mid]).max() <= TOLERANCE
    assert _open(browser, tmp_path / "replay.html") == []

    shot = tmp_path / "replay.png"
    browser.save_screenshot(str(shot))
    image = np.asarray(Image.open(shot).convert("RGB"))
    colours = np.unique(image.reshape(-1, 3), axis=0)
    background = np.all(image == image[0, 0], axis=-1)
    assert len(colours) > 50 and background.mean() < 0.9
    assert (np.abs(image.astype(int) - [31, 119, 180]).sum(axis=-1) < 40).sum() > 20  # UAVs


def test_browser_tooltip_names_the_uav_under_the_pointer(browser, result: RunResult,
                                                         tmp_path: Path) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    write_replay(result, tmp_path / "replay.html")
    _open(browser, tmp_path / "replay.html")
    browser.execute_script("window.eosppReplay.setStep(20)")
    x, y = browser.execute_script("return window.eosppReplay.drawnPixels()")[4]
    canvas = browser.find_element(By.ID, "map")
    box = canvas.rect
    ActionChains(browser).move_to_element_with_offset(
        canvas, round(x - box["width"] / 2), round(y - box["height"] / 2)).perform()
    tip = browser.find_element(By.ID, "tip")
    assert tip.is_displayed()
    text = tip.text
    assert text.startswith("UAV 4 · step 20")
    # expected from what the page stores (mm, 1e-4 rad), so a rounding edge cannot flip a digit
    stored = np.rint(result.positions[:, 4] * POSITION_SCALE) / POSITION_SCALE
    targets = np.rint(result.target_points * POSITION_SCALE) / POSITION_SCALE
    target = int(result.assignment[20, 4])
    distance = np.linalg.norm(targets[target] - stored[20])
    speed = np.linalg.norm(stored[21] - stored[20]) / result.tau
    heading = np.degrees(np.round(result.headings[20, 4], 4)) % 360
    assert f"#{target} " in text and f"{distance:.2f} m to target" in text
    assert f"{speed:.2f} m/s executed 20→21" in text
    assert f"{heading:.1f}° commanded" in text


def test_browser_shows_a_hostile_name_as_text(browser, result: RunResult,
                                              tmp_path: Path) -> None:
    write_replay(dataclasses.replace(result, scenario=HOSTILE), tmp_path / "replay.html")
    assert _open(browser, tmp_path / "replay.html") == []  # an alert would fail this call
    title = browser.execute_script("return document.getElementById('title').textContent")
    assert title.startswith(HOSTILE)
    assert browser.execute_script("return document.scripts.length") == 2


def test_browser_refuses_an_injected_inline_script(browser, result: RunResult,
                                                  tmp_path: Path) -> None:
    """Were the escaping ever to let a script element through, the policy refuses to run it
    (its text has not the page's hash), while the page's own program runs."""
    injected = "<script>document.documentElement.dataset.injected = 'ran'</script>"
    path = tmp_path / "injected.html"
    path.write_text(replay_html(result).replace("<body>", f"<body>{injected}"),
                    encoding="utf-8")
    asked = _open(browser, path)
    assert browser.execute_script("return document.documentElement.dataset.injected") is None
    assert any("Content Security Policy" in line for line in asked), asked
    title = browser.execute_script("return document.getElementById('title').textContent")
    assert title.startswith(result.scenario)  # drawn by the page's own, hashed, program


def test_browser_toggles_hide_trails_margins_and_curve(browser, result: RunResult,
                                                       tmp_path: Path) -> None:
    from selenium.webdriver.common.by import By

    write_replay(result, tmp_path / "replay.html")
    _open(browser, tmp_path / "replay.html")
    browser.execute_script("window.eosppReplay.setStep(30)")
    inked = """const c = document.getElementById('map'), g = c.getContext('2d');
        const px = g.getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < px.length; i += 4) if (px[i] < 200 || px[i + 1] < 200) n++;
        return n;"""
    drawn = {"all": browser.execute_script(inked)}
    for box in ("trails", "margins"):
        browser.find_element(By.ID, box).click()
        drawn[box] = browser.execute_script(inked)
    assert drawn["all"] > drawn["trails"] > drawn["margins"] > 0

    width = browser.find_element(By.ID, "map").rect["width"]
    browser.find_element(By.ID, "curve").click()
    assert not browser.find_element(By.ID, "side").is_displayed()
    assert browser.find_element(By.ID, "map").rect["width"] > width + 200


def test_browser_draws_a_3d_run_from_the_top_and_the_side(browser, result3d: RunResult,
                                                         tmp_path: Path) -> None:
    """Top view: x, y where the UAVs are drawn, z as their colour; side views: x-z and y-z
    where they are drawn; buildings shaded darker the taller they are."""
    save_trajectory(result3d, tmp_path / "trajectory.npz")
    positions = load_trajectory(tmp_path / "trajectory.npz")["positions"]  # (T+1, N, 3)
    write_replay(result3d, tmp_path / "replay.html")
    assert _open(browser, tmp_path / "replay.html") == []

    hook = "return window.eosppReplay"
    assert browser.execute_script(f"{hook}.dimension") == 3
    assert browser.execute_script(f"{hook}.axes") == [0, 1]
    (z0, z1), stored = result3d.bounds[2], np.rint(positions * POSITION_SCALE) / POSITION_SCALE
    for k in (0, result3d.steps // 2, result3d.steps):
        browser.execute_script("window.eosppReplay.setStep(arguments[0])", k)
        drawn = np.asarray(browser.execute_script(f"{hook}.drawnPositions()"))
        assert np.abs(drawn - positions[k][:, :2]).max() <= TOLERANCE, k
        colours = np.asarray(browser.execute_script(f"{hook}.drawnColours()"))
        expected = np.clip(np.floor((stored[k][:, 2] - z0) / (z1 - z0) * PALETTE_SIZE), 0,
                           PALETTE_SIZE - 1)
        assert np.array_equal(colours, expected), k
    assert "(dropped out)" not in browser.execute_script(f"{hook}.describe(4)")
    x, y, z = stored[result3d.steps, 4]
    assert f"position  ({x:.2f}, {y:.2f}, {z:.2f}) m" in browser.execute_script(
        f"{hook}.describe(4)")

    # buildings from the top: grey, and darker the taller (building 2 is 35 m, 3 is 18 m)
    pixels = np.asarray(browser.execute_script(f"{hook}.drawnPixels()"))
    drawn = np.asarray(browser.execute_script(f"{hook}.drawnPositions()"))
    scale = np.ptp(pixels[:, 0]) / np.ptp(drawn[:, 0])  # px per m; y is drawn upwards
    origin = pixels[0] - scale * drawn[0] * [1, -1]
    shade = []
    for k in (2, 3):
        (cx, cy), r = result3d.cylinder_centers[k], result3d.cylinder_radii[k]
        px, py = origin + scale * np.array([cx, cy + 0.6 * r]) * [1, -1]  # above the label
        shade.append(browser.execute_script(
            "const g = document.getElementById('map').getContext('2d');"
            "return Array.from(g.getImageData(arguments[0] * devicePixelRatio,"
            " arguments[1] * devicePixelRatio, 1, 1).data);", px, py)[:3])
    assert all(len(set(rgb)) == 1 for rgb in shade), shade
    assert shade[0][0] + 40 < shade[1][0] < 240, shade
    # hovering a building names it with its z range
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = browser.find_element(By.ID, "map")
    box = canvas.rect
    ActionChains(browser).move_to_element_with_offset(
        canvas, round(px - box["width"] / 2), round(py - box["height"] / 2)).perform()
    tip = browser.find_element(By.ID, "tip")
    assert tip.is_displayed() and tip.text.startswith("building 3 ")
    assert "z         0.00–18.00 m" in tip.text

    for view, axes in (("xz", [0, 2]), ("yz", [1, 2])):
        browser.execute_script("window.eosppReplay.setView(arguments[0])", view)
        assert browser.execute_script(f"{hook}.axes") == axes
        for k in (0, result3d.steps):
            browser.execute_script("window.eosppReplay.setStep(arguments[0])", k)
            drawn = np.asarray(browser.execute_script(f"{hook}.drawnPositions()"))
            assert np.abs(drawn - positions[k][:, axes]).max() <= TOLERANCE, (view, k)
    assert _open(browser, tmp_path / "replay.html") == []


def test_browser_draws_the_current_legs_targets_in_their_colours(browser,
                                                                 tmp_path: Path) -> None:
    """A lit two-leg show: at each step the page draws the targets of the leg being flown
    (not the first leg's throughout), and each UAV in the light the exports carry."""
    import eospp
    from eospp.results.lights import light_keys, sample_colors, target_colors
    from eospp.scenario import parse_scenario

    text = (Path(__file__).parent / "test_show_export.py").read_text()
    show = text.split('SHOW = """')[1].split('"""')[0]
    scenario = parse_scenario(show)
    lit = eospp.run(scenario, "eospp", seed=2, budget=eospp.Budget(generations=4))
    colors = target_colors(scenario)
    write_replay(lit, tmp_path / "replay.html", colors)
    assert _open(browser, tmp_path / "replay.html") == []
    expected = sample_colors(light_keys(lit, colors), len(lit.positions))
    second = int(np.flatnonzero(lit.assignment[:, 0] >= 6)[0])
    hook = "return window.eosppReplay"
    for k in (0, second, lit.steps):
        browser.execute_script(f"window.eosppReplay.setStep({k})")
        rows = browser.execute_script(f"{hook}.drawnTargets()")
        assert sorted(rows) == sorted(lit.assignment[k].tolist()), k
        assert np.array_equal(np.asarray(browser.execute_script(f"{hook}.lights()")),
                              expected[k]), k
    browser.execute_script(f"window.eosppReplay.setStep({lit.steps})")
    shot = tmp_path / "lit.png"
    browser.save_screenshot(str(shot))
    from PIL import Image

    image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    green = (np.abs(image - [0, 255, 0]).sum(axis=-1) < 60).sum()
    red = (np.abs(image - [255, 0, 0]).sum(axis=-1) < 60).sum()
    assert green > 20 and red == 0  # the last leg's colours, none of the first's
