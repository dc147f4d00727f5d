"""Issue 13 end to end: ``dragons sim --serve``, ``dragons host`` and ``dragons view`` as three
processes on 127.0.0.1, the page opened in headless Chromium (Debian's package through its
own chromedriver; .ci/run installs it), and checked from the page's own DOM (``#drawn``:
what it drew, field coordinates): the robots drawn move as the simulator's ground truth
does, a skill chosen on the page is the host's, a click on Halt stops them, Pause and Step
drive the simulator, a click on the field places the ball there, and a screenshot is
written."""

from __future__ import annotations

import time

import numpy as np
import pytest

from baselines.view_demo import Stack, browser, browser_missing, drawn, wait_drawn

if browser_missing() is None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import Select

pytestmark = pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing()))


def _by_robot(rows) -> dict:
    return {(r[0], r[1]): np.array(r[2:4]) for r in rows}


def _truth_at_host_time(state) -> dict:
    """The drawn ground truth moved on by its velocity to the instant of the host's
    snapshot drawn with it (the two datagrams of one page frame are a few frames apart)."""
    dt = state["host_t"] - state["truth_clock"]
    return {(r[0], r[1]): np.array(r[2:4]) + dt * np.array(r[4:6]) for r in state["truth"]}


def test_page_draws_the_simulator_and_halt_stops_it(tmp_path):
    with Stack(tmp_path, seconds=60.0) as stack:
        driver = browser(tmp_path / "profile")
        try:
            driver.get(stack.url)
            first = wait_drawn(driver, lambda s: s["truth"] and s["robots"] and s["host_frame"])
            assert {(0, i) for i in range(3)} <= set(_by_robot(first["robots"]))
            time.sleep(1.5)
            second = drawn(driver)
            est0, est1 = _by_robot(first["robots"]), _by_robot(second["robots"])
            tru0, tru1 = _truth_at_host_time(first), _truth_at_host_time(second)
            ours = [(0, i) for i in range(3)]
            moved_est = {k: est1[k] - est0[k] for k in ours}
            moved_tru = {k: tru1[k] - tru0[k] for k in ours}
            print(
                "drawn moves (tracker):",
                moved_est,
                "truth:",
                moved_tru,
                "host - truth",
                first["host_t"] - first["truth_clock"],
                second["host_t"] - second["truth_clock"],
            )
            assert max(np.hypot(*v) for v in moved_tru.values()) > 0.1  # normal play: they run
            for k in ours:  # the drawn estimate follows the ground truth
                assert np.hypot(*(est1[k] - tru1[k])) < 0.15, (k, est1[k], tru1[k])
                assert np.hypot(*(moved_est[k] - moved_tru[k])) < 0.15, k
            assert second["strategy"] == "normal_play"

            # the skill per role, from the page to the host's control port and back
            wait_drawn(driver, lambda s: driver.find_elements("id", "skill-attack"))
            Select(driver.find_element("id", "skill-attack")).select_by_value("circle_pass")
            wait_drawn(driver, lambda s: s["skills"]["attack"] == "circle_pass", timeout=5.0)

            driver.find_element("id", "halt").click()
            halted = wait_drawn(driver, lambda s: (s["referee"], s["strategy"]) == ("HALT", "halt"))
            time.sleep(1.0)  # the robots brake
            a = _by_robot(drawn(driver)["truth"])
            time.sleep(0.5)
            b = _by_robot(drawn(driver)["truth"])
            still = max(np.hypot(*(b[k] - a[k])) for k in ours)
            print("after Halt, truth moved in 0.5 s (m):", still, "from", halted["host_frame"])
            assert still < 0.02

            driver.find_element("id", "sim-pause").click()
            time.sleep(0.5)
            f0 = drawn(driver)["sim_frame"]
            time.sleep(0.5)
            assert drawn(driver)["sim_frame"] == f0  # paused
            driver.find_element("id", "sim-step").click()
            wait_drawn(driver, lambda s: s["sim_frame"] == f0 + 1, timeout=5.0)
            driver.find_element("id", "sim-run").click()
            wait_drawn(driver, lambda s: s["sim_frame"] > f0 + 10, timeout=5.0)

            # place the ball with a click on the field (robots halted: it stays there)
            Select(driver.find_element("id", "place")).select_by_value("ball")
            canvas = driver.find_element("id", "field")
            dx, dy = driver.execute_script(
                "const r = arguments[0].getBoundingClientRect(), k = r.width / arguments[0].width;"
                "return [(px(1.5) - arguments[0].width / 2) * k,"
                "        (py(-1.0) - arguments[0].height / 2) * k];", canvas)  # fmt: skip
            ActionChains(driver).move_to_element_with_offset(canvas, dx, dy).click().perform()

            def near(xy, tol):
                return np.hypot(xy[0] - 1.5, xy[1] + 1.0) < tol

            wait_drawn(driver, lambda s: near(s["truth_ball"], 0.05) and near(s["ball"], 0.1),
                       timeout=5.0)  # fmt: skip

            shot = tmp_path / "results" / "view.png"
            shot.parent.mkdir()
            driver.save_screenshot(str(shot))
            assert shot.stat().st_size > 10_000
            assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
            assert not errors, errors
            fetched = driver.execute_script(
                "return performance.getEntriesByType('resource').map(e => e.name)"
            )
            print("page resources:", fetched)
            assert fetched and all(u.startswith(stack.url) for u in fetched)  # no CDN
        finally:
            driver.quit()


def test_page_replays_a_log_with_its_timeline(tmp_path):
    """``dragons view --log``: the page's timeline plays, pauses, seeks and changes speed; the
    robot drawn stands where the log had it at the timeline's time."""
    import os
    import re
    import subprocess
    import sys

    from baselines.view_demo import ROOT
    from tests.host.test_view import _log

    log = tmp_path / "game.log"
    _log(log, frames=600)  # blue 0 at x = -2 + t, 10 s
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = (tmp_path / "view.log").open("w")
    proc = subprocess.Popen([sys.executable, "-m", "baselines.cli", "view", "--log", str(log),
                             "--port", "0", "--seconds", "40"], stdout=out,
                            stderr=subprocess.STDOUT, env=env)  # fmt: skip
    driver = None
    try:
        deadline = time.monotonic() + 20
        while not (m := re.search(r"(http://[\d.]+:\d+/)", (tmp_path / "view.log").read_text())):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        driver = browser(tmp_path / "profile")
        driver.get(m.group(1))
        first = wait_drawn(driver, lambda s: s["replay"] and s["robots"])
        assert driver.find_element("id", "replay").is_displayed()
        driver.find_element("id", "replay-play").click()  # pause
        paused = wait_drawn(driver, lambda s: not s["replay"]["playing"])
        time.sleep(0.3)
        assert drawn(driver)["replay"]["t"] == paused["replay"]["t"]  # the timeline stands
        assert paused["replay"]["t"] >= first["replay"]["t"]

        driver.execute_script(  # the slider dragged to 7.5 s
            "const s = document.getElementById('replay-seek'); s.value = 7.5;"
            "s.dispatchEvent(new Event('change'));"
        )
        at = wait_drawn(driver, lambda s: abs(s["replay"]["t"] - 7.5) < 1e-6)
        x = {(r[0], r[1]): r[2] for r in at["robots"]}[(0, 0)]
        assert abs(x - (-2.0 + 7.5)) < 0.05, x

        Select(driver.find_element("id", "replay-speed")).select_by_visible_text("4")
        driver.find_element("id", "replay-play").click()  # play at 4x
        wait_drawn(driver, lambda s: s["replay"]["speed"] == 4 and s["replay"]["playing"])
        t0, w0 = drawn(driver)["replay"]["t"], time.monotonic()
        time.sleep(0.5)
        t1, w1 = drawn(driver)["replay"]["t"], time.monotonic()
        rate = (t1 - t0) / (w1 - w0)
        print("replay rate at 4x:", rate)
        assert 2.5 < rate < 5.5 or t1 == pytest.approx(599 / 60)  # or it reached the end
    finally:
        if driver is not None:
            driver.quit()
        proc.terminate()
        proc.wait(timeout=10)
        out.close()
