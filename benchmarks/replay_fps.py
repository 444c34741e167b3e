"""Frames per second of the replay page in headless Chromium, for 1,000 UAVs (2D and 3D)
and for 9.

    python benchmarks/replay_fps.py [--seconds 3] [--big-steps 20] [--small-steps 100]

Flies three real runs, quickly: the built-in `scale-1000` scenario (1,000 UAVs, the `fast`
preset, Budget(generations=1), --big-steps steps), `3d-scale-1000` (1,000 UAVs in 3D,
Budget(generations=1), --big-steps steps, drawn from the top: one fill per height colour)
and `obstacle-blocking` (9 UAVs, Budget(generations=5), --small-steps steps). Writes each
replay page, opens it in the system Chromium (Debian `chromium` + `chromium-driver`, driven
by selenium; software rendering, --disable-gpu), plays it for --seconds with trails and
margins on, and prints the page's own measure: animation frames drawn per second
(requestAnimationFrame callbacks over their time span) and the mean time one frame's drawing
took. The browser paces frames to the display rate (60 Hz headless), so fps tops out there;
the draw time says how much headroom is left. Depends on the machine and its load; not part
of the test run.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import tempfile
import time
from pathlib import Path

from eospp.optimizers.budget import Budget
from eospp.results.replay import SPEEDS, write_replay
from eospp.scenario import builtin_scenario
from eospp.world.loop import run
from eospp.world.record import RunResult

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1280,800")


def flown(name: str, steps: int, generations: int) -> RunResult:
    scenario = builtin_scenario(name)
    scenario = dataclasses.replace(scenario, run=dataclasses.replace(scenario.run,
                                                                     max_steps=steps))
    return run(scenario, "eospp", seed=1, budget=Budget(generations=generations))


def measure(driver, page: Path, result: RunResult, seconds: float) -> tuple[float, float]:
    """(frames per second, mean draw time in ms) while playing `page` for `seconds`."""
    driver.get(page.resolve().as_uri())
    # the fastest playback speed that still lasts the whole measurement
    fitting = [s for s in SPEEDS if result.steps * result.tau / s >= seconds + 0.5]
    speed = max(fitting) if fitting else min(SPEEDS)
    driver.execute_script(f"document.getElementById('speed').value = '{speed:g}';"
                          "window.eosppReplay.play()")
    time.sleep(seconds)
    fps, draw_ms = driver.execute_script(
        "const r = window.eosppReplay; r.pause(); return [r.fps(), r.drawMs()]")
    return float(fps), float(draw_ms)


def main() -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--big-steps", type=int, default=20)
    parser.add_argument("--small-steps", type=int, default=100)
    args = parser.parse_args()

    runs = {"scale-1000": flown("scale-1000", args.big_steps, 1),
            "3d-scale-1000": flown("3d-scale-1000", args.big_steps, 1),
            "obstacle-blocking": flown("obstacle-blocking", args.small_steps, 5)}
    work = Path(tempfile.mkdtemp(prefix="eospp-replay-fps-"))
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={work / 'profile'}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        print(f"{'scenario':<18} {'UAVs':>5} {'steps':>5} {'HTML kB':>8} {'fps':>6} "
              f"{'draw ms':>8}")
        for name, result in runs.items():
            page = work / f"{name}.html"
            write_replay(result, page)
            fps, draw_ms = measure(driver, page, result, args.seconds)
            print(f"{name:<18} {result.positions.shape[1]:>5} {result.steps:>5} "
                  f"{page.stat().st_size / 1000:>8.1f} {fps:>6.1f} {draw_ms:>8.2f}")
    finally:
        driver.quit()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
