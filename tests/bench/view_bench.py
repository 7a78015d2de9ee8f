"""How a `dtfcn view` page holds up in headless Chromium: the time to load
it, to draw one frame (the 3-D view, the timeline with its cursor and the
readout, after a seek to a frame far from the last) and to rebuild the
timeline's buffer (done once, and on nothing else).

    view_bench.py PAGE.html...
"""
import sys
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service


def main() -> None:
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--window-size=1280,1100", f"--user-data-dir={tempfile.mkdtemp(prefix='dtfcn-bench-')}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path="/usr/bin/chromedriver"), options=options)
    try:
        for page in sys.argv[1:]:
            start = time.time()
            driver.get("file://" + page)
            load = time.time() - start
            per_frame = driver.execute_script("""
                const n = 300, t0 = performance.now();
                for (let i = 0; i < n; i++) seek((i * 997) % T);
                return (performance.now() - t0) / n;""")
            buffer = driver.execute_script(
                "const t0 = performance.now(); drawTimelineBuffer(); return performance.now() - t0;")
            frames = driver.execute_script("return T")
            print(f"{page.rsplit('/', 1)[-1]}: {frames} frames, load {load:.2f} s, "
                  f"one frame drawn {per_frame:.2f} ms, timeline buffer {buffer:.1f} ms")
    finally:
        driver.quit()


if __name__ == "__main__":
    main()
