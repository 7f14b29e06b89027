"""The operator page in a real headless Chromium against the running service (selenium + Debian's
chromium and chromium-driver, installed by scripts/install-browser.sh).

Checks what an operator sees and does: the page loads and logs in with ``?token=``, the embedded 3D view
connects, the graphs receive cycles, holding a key streams twists at ~50 Hz that reach the service (and move
the object once the core is loaded), releasing it stops the stream, Space holds. Takes a screenshot of the
page; ``VROBOT_UPDATE_SCREENSHOT=1`` saves it as the README's docs/console.png (a plain test run leaves the
working tree alone).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from config.loader import load_cell
from tests.console.console_harness import TOKEN, RunningService, running_service

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "console.png"
"""The README's picture, rewritten only with ``VROBOT_UPDATE_SCREENSHOT=1``."""

webdriver = pytest.importorskip("selenium.webdriver")
if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
    pytest.skip("run scripts/install-browser.sh (Debian chromium + chromium-driver)", allow_module_level=True)

from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402


def wait_for(cond: Callable[[], Any], timeout_s: float = 15.0, what: str = "condition") -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def service() -> Iterator[RunningService]:
    with running_service(load_cell("config/pipe.yaml")) as rs:
        yield rs


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    profile = tempfile.mkdtemp(prefix="vrobot-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--window-size=1400,900",
    ):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


class CommandSpy:
    """Records every operator command the service receives, then lets the service handle it as usual."""

    def __init__(self, service: Any) -> None:
        self.messages: list[tuple[float, Any]] = []
        self._real = service.handle_command

        def spy(msg: Any, **how: Any) -> None:  # how: the raw text and its source, which the recording keeps
            self.messages.append((time.monotonic(), msg))
            self._real(msg, **how)

        service.handle_command = spy

    def of_type(self, name: str) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.messages if type(m).__name__ == name]


def test_operator_page_drives_the_service(service: RunningService, browser: Any, tmp_path: Path) -> None:
    spy = CommandSpy(service.service)
    browser.get(f"{service.base_url}/?token={TOKEN}")
    js = browser.execute_script
    wait_for(lambda: js("return window.operatorConsole?.welcome?.role") == "operator", what="operator welcome")
    assert "token" not in browser.current_url, "the token is taken out of the address bar"
    wait_for(lambda: js("return window.operatorConsole.lastState !== null"), what="first state")

    # the 3D view (viser) connects inside the iframe
    frame = browser.find_element(By.ID, "view")
    assert frame.get_attribute("src").endswith(f":{service.console.port}/")
    browser.switch_to.frame(frame)
    wait_for(lambda: "Connected" in browser.find_element(By.TAG_NAME, "body").text, 30.0, "viser connected")
    browser.switch_to.default_content()

    # the graphs receive new cycles while the page is open
    history = service.console.console.history
    n0 = len(history)
    wait_for(lambda: len(history) >= n0 + 3, what="graph updates")

    # software WebGL (no GPU here) can take a loaded 2-core machine's whole CPU and throttle the page's timers:
    # measure the input stream with the 3D view hidden (it stops drawing), show it again for the picture
    js("document.getElementById('view').style.display = 'none'")

    core_loaded = service.service.core is not None
    if core_loaded:
        service.call(service.service.resume)
        wait_for(lambda: not js("return window.operatorConsole.lastState.held"), what="resumed")
    y0 = float(service.service.target.position[1])

    # hold W for one second: +y twists stream at ~50 Hz and reach the service
    browser.find_element(By.ID, "panel").click()
    t_press = time.monotonic()
    ActionChains(browser).key_down("w").pause(1.0).key_up("w").perform()
    t_release = time.monotonic()
    time.sleep(0.3)
    twists = [(t, m) for t, m in spy.of_type("TwistCommand") if t >= t_press]
    moving = [(t, m) for t, m in twists if m.linear[1] > 0.0]
    assert 30 <= len(moving) <= 70, f"{len(moving)} twists in ~1 s (50 Hz expected)"
    assert all(m.linear[0] == 0.0 and m.linear[2] == 0.0 for _, m in moving)
    assert moving[-1][0] <= t_release + 0.1, "the stream stops when the key is released"
    assert [m.linear for t, m in twists if t > t_release + 0.1] in ([], [(0.0, 0.0, 0.0)], [[0.0, 0.0, 0.0]])
    if core_loaded:
        y1 = wait_for(lambda: (y := float(service.service.target.position[1])) > y0 + 1e-3 and y, what="motion")
        assert y1 > y0
        wait_for(lambda: js("return window.operatorConsole.lastState.object.position[1]") > y0 - 1e-6)
    else:
        # the core has not landed: the service holds and refuses the twists; the page shows why
        assert float(service.service.target.position[1]) == pytest.approx(y0)
        wait_for(lambda: js("return window.operatorConsole.errors.some(e => e.startsWith('held'))"), what="held")

    # Space holds: the service latches a hold and the page shows it
    ActionChains(browser).send_keys(" ").perform()
    wait_for(lambda: spy.of_type("HoldCommand"), what="hold command")
    wait_for(lambda: service.service.held, what="service held")
    wait_for(lambda: js("return window.operatorConsole.lastState.held") is True, what="page shows held")
    y_held = float(service.service.target.position[1])
    ActionChains(browser).key_down("w").pause(0.5).key_up("w").perform()
    time.sleep(0.3)
    assert float(service.service.target.position[1]) == pytest.approx(y_held), "a hold stops the object"

    js("document.getElementById('view').style.display = ''")
    time.sleep(3.0)  # let the view reconnect and draw a few frames before the picture
    shot = SCREENSHOT if os.environ.get("VROBOT_UPDATE_SCREENSHOT") == "1" else tmp_path / "console.png"
    assert browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
