"""A real headless browser for the QC pages: Debian's Chromium driven by Selenium through the system
chromedriver (``./setup.sh`` installs both). Outside CI, a machine without them skips these tests;
in CI (``CI=true``) their absence fails."""

import contextlib
import io
import os
import shutil

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


def need_browser():
    if CHROMIUM and DRIVER:
        return
    msg = "Chromium and chromedriver are needed (Debian: apt install chromium chromium-driver; ./setup.sh does)"
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


@contextlib.contextmanager
def browser(width=1300, height=1000):
    pytest.importorskip("selenium")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    need_browser()
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", f"--window-size={width},{height}",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu-sandbox"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_page_load_timeout(120)
    try:
        yield driver
    finally:
        driver.quit()


def open_page(driver, path):
    """Load a page from disk and wait until its scripts ran (document ready)."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get("file://" + os.path.abspath(path))
    WebDriverWait(driver, 60).until(lambda d: d.execute_script("return document.readyState") == "complete")


def console_errors(driver):
    """Severe console messages (script errors, failed loads) since the last call."""
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]


def element_pixels(element):
    """The element's screenshot as an (h, w, 3) float array."""
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(element.screenshot_as_png), format="png")[..., :3]


def rendered(element, min_std=0.02):
    """Whether the element shows something (not one flat colour)."""
    px = element_pixels(element)
    return float(np.std(px)) > min_std


def full_screenshot(driver, path, width=1300, most=9000):
    """A screenshot of the whole page (the window stretched to the page's height, at most ``most`` px)."""
    h = int(driver.execute_script("return Math.max(document.body.scrollHeight, document.documentElement.scrollHeight)"))
    driver.set_window_size(width, min(most, h + 40))
    driver.execute_script("window.scrollTo(0, 0)")
    driver.save_screenshot(str(path))
    return path
