"""dtfcn view's pages in a real browser (Debian's chromium, chromedriver and
python3-selenium): no console errors, the timeline holds the segments the
server gave, play and seeking redraw the take, clicking a segment moves the
scrubber to its start, keys work, and the index page lists and filters.

    view_browser_test.py PAGES_DIR RECORDS_DIR SCREENSHOTS_DIR

PAGES_DIR: take pages and index.html from `dtfcn view`; RECORDS_DIR: each
take's `dtfcn segment --format json` record as <page name>.json.
"""
import json
import os
import sys
import tempfile
import time
import unittest

from selenium import webdriver
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

PAGES, RECORDS, SHOTS = sys.argv[1:4]


def browser():
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--window-size=1280,1100", f"--user-data-dir={tempfile.mkdtemp(prefix='dtfcn-chromium-')}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = webdriver.ChromeService(executable_path="/usr/bin/chromedriver") if hasattr(webdriver, "ChromeService") \
        else webdriver.chrome.service.Service(executable_path="/usr/bin/chromedriver")
    return webdriver.Chrome(service=service, options=options)


class TakePageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.driver = browser()
        cls.pages = sorted(p for p in os.listdir(PAGES) if p.endswith(".html") and p != "index.html")
        assert cls.pages, f"no take pages in {PAGES}"

    @classmethod
    def tearDownClass(cls):
        cls.driver.quit()

    def open(self, page):
        self.driver.get("file://" + os.path.abspath(os.path.join(PAGES, page)))
        self.driver.get_log("browser")  # what earlier pages logged
        self.driver.refresh()
        time.sleep(0.3)

    def js(self, script, *args):
        return self.driver.execute_script(script, *args)

    def frame(self):
        return int(self.driver.find_element(By.ID, "scrubber").get_attribute("value"))

    def stage(self):
        return self.js("return document.getElementById('stage').toDataURL()")

    def no_console_errors(self):
        errors = [e for e in self.driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        self.assertEqual(errors, [], "console errors")

    def test_each_page_shows_the_servers_segments_plays_and_seeks(self):
        for page in self.pages:
            with self.subTest(page=page):
                self.open(page)
                self.no_console_errors()
                with open(os.path.join(RECORDS, page[:-len(".html")] + ".json")) as f:
                    record = json.load(f)
                expected = [(s["label"], int(s["start_frame"]), int(s["end_frame"])) for s in record["segments"]]
                rows = self.driver.find_elements(By.CSS_SELECTOR, "#segments tbody tr")
                shown = [(r.get_attribute("data-label"), int(r.get_attribute("data-start")),
                          int(r.get_attribute("data-end"))) for r in rows]
                self.assertEqual(shown, expected)
                # The timeline draws each segment in its label's colour (the
                # pixel in the middle of every segment wider than 3 px).
                drawn = self.js("""
                    const t = document.getElementById('timeline'), g = t.getContext('2d'), out = [];
                    for (const [label, start, end] of take.segments) {
                      if (xOf(end) - xOf(start) < 4) continue;
                      const p = g.getImageData(Math.round((xOf(start) + xOf(end)) / 2), 8 + 5, 1, 1).data;
                      const hex = '#' + [p[0], p[1], p[2]].map(v => v.toString(16).padStart(2, '0')).join('');
                      out.push([hex.toUpperCase(), colorOf(label).toUpperCase()]);
                    }
                    return out;""")
                self.assertTrue(drawn)
                for got, want in drawn:
                    if got != "#000000":  # the cursor may sit on it
                        self.assertEqual(got, want)
                if record.get("truth") is not None or "c3d" in page:
                    self.assertTrue(self.js("return take.truth !== null && take.truth.segments.length > 0"),
                                    f"{page}: a C3D with foot events has a truth bar")
                self.driver.save_screenshot(os.path.join(SHOTS, page[:-len(".html")] + ".png"))

                body = self.driver.find_element(By.TAG_NAME, "body")
                before, at = self.stage(), self.frame()
                body.send_keys(" ")
                time.sleep(0.6)
                body.send_keys(" ")
                self.assertGreater(self.frame(), at, "play moves the frame")
                self.assertNotEqual(self.stage(), before, "play redraws the take")
                drawn_at = self.stage()
                body.send_keys(Keys.SHIFT, Keys.ARROW_RIGHT)
                self.assertNotEqual(self.stage(), drawn_at, "seeking a second on redraws the take")
                body.send_keys(Keys.END)
                self.assertEqual(self.frame(), int(record["num_frames"]) - 1)
                body.send_keys(Keys.HOME)
                self.assertEqual(self.frame(), 0)
                status = self.driver.find_element(By.ID, "status").text
                self.assertIn(f"Frame 0 of {record['num_frames']}", status)
                self.assertIn(expected[0][0], status, "the readout states the label under the cursor")

                # Clicking a segment (its row, then its bar) moves the scrubber to its start.
                last = rows[-1].find_element(By.TAG_NAME, "button")
                last.click()
                self.assertEqual(self.frame(), expected[-1][1])
                self.js("seek(0)")
                label, start, end = max(expected, key=lambda s: s[2] - s[1])
                timeline = self.driver.find_element(By.ID, "timeline")
                # Offsets from the canvas' centre, in CSS pixels, of the model bar's middle there.
                dx, dy = self.js("const t = document.getElementById('timeline'), s = t.clientWidth / t.width;"
                                 f"return [((xOf({start}) + xOf({end})) / 2 - t.width / 2) * s,"
                                 " (8 + 11 - t.height / 2) * (t.clientHeight / t.height)];")
                ActionChains(self.driver).move_to_element_with_offset(timeline, int(dx), int(dy)).click().perform()
                self.assertEqual(self.frame(), start, f"clicking the {label} bar seeks to its start")
                self.no_console_errors()


class IndexPageTest(unittest.TestCase):
    def test_the_index_lists_every_take_and_filters_by_label(self):
        driver = browser()
        try:
            driver.get("file://" + os.path.abspath(os.path.join(PAGES, "index.html")))
            time.sleep(0.3)
            collection = driver.execute_script("return collection")
            rows = driver.find_elements(By.CSS_SELECTOR, "#takes tbody tr")
            self.assertEqual(len(rows), len(collection["takes"]))
            links = sorted(r.find_element(By.TAG_NAME, "a").get_attribute("href").rsplit("/", 1)[-1] for r in rows)
            self.assertEqual(links, sorted(t["page"] for t in collection["takes"]))
            for page in links:
                self.assertTrue(os.path.exists(os.path.join(PAGES, page)), page)
            labels = sorted({l for t in collection["takes"] for l in t["shares"]},
                            key=lambda l: sum(l in t["shares"] for t in collection["takes"]))
            driver.save_screenshot(os.path.join(SHOTS, "index.png"))
            box = driver.find_element(By.ID, "filter")
            for label in (labels[0], "no-such-label"):
                box.clear()
                box.send_keys(label)
                visible = [r for r in driver.find_elements(By.CSS_SELECTOR, "#takes tbody tr") if r.is_displayed()]
                having = [t for t in collection["takes"] if any(label in l for l in t["shares"])]
                self.assertEqual(len(visible), len(having), label)
                self.assertIn(f"{len(having)} of {len(rows)} takes", driver.find_element(By.ID, "count").text)
                if label == labels[0]:
                    driver.save_screenshot(os.path.join(SHOTS, "index_filtered.png"))
            self.assertEqual([e for e in driver.get_log("browser") if e["level"] == "SEVERE"], [])
        finally:
            driver.quit()


if __name__ == "__main__":
    os.makedirs(SHOTS, exist_ok=True)
    unittest.main(argv=sys.argv[:1], verbosity=2)
