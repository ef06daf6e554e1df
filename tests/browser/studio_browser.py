"""The rating studio in headless Chromium over WebDriver.

Run by scripts/browser-tests.sh (which installs Chromium, its driver and
selenium). Environment: R4_BIN (the r4 command), R4_STUDIO_SCREENSHOTS (where
the screenshot of each view goes), CHROMIUM and CHROMEDRIVER (default
/usr/bin/chromium and /usr/bin/chromedriver, Debian's).

1. rate 20 trajectories with the keyboard (with one undo and re-rating);
2. kill the server with SIGKILL, restart it, and find all 20 ratings, each
   with the class that was pressed;
3. train from the page and see the evaluation picture and the held-out
   accuracy;
4. rate as a second rater (with disagreements) and see the agreement view;
5. export, and train `r4 train` on the exported NPZ and CSV.
"""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import numpy as np
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

R4 = os.environ.get("R4_BIN", "target/release/r4")
SHOTS = os.environ.get("R4_STUDIO_SCREENSHOTS") or tempfile.mkdtemp()
os.makedirs(SHOTS, exist_ok=True)


def log(*a):
    print("studio-browser:", *a, flush=True)


class Studio:
    """One `r4 studio` process."""

    def __init__(self, data, project):
        self.proc = subprocess.Popen(
            [R4, "studio", "--data", data, "--project", project, "--port", "0",
             "--steps", "300", "--ensemble", "2", "--hidden", "32,32"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.url = None
        self.output = []
        deadline = time.time() + 60
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.output.append(line)
            if line.startswith("open "):
                self.url = line.split()[1]
                break
        if self.url is None:
            raise SystemExit("r4 studio printed no URL:\n" + "".join(self.output))
        self.base, self.token = self.url.split("/?token=")

    def api(self, path, body=None):
        req = urllib.request.Request(self.base + path, headers={"X-R4-Token": self.token})
        if body is not None:
            req.data = json.dumps(body).encode()
            req.add_header("Content-Type", "application/json")
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read())

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)


def browser():
    opts = webdriver.ChromeOptions()
    opts.binary_location = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    for a in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
              "--window-size=1400,1050", "--disable-gpu"]:
        opts.add_argument(a)
    # An explicit driver path: selenium must not try to download one.
    driver = os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver")
    d = webdriver.Chrome(service=Service(driver), options=opts)
    d.set_script_timeout(10)
    d.set_page_load_timeout(60)
    return d


def wait(driver, cond, what, timeout=30):
    try:
        return WebDriverWait(driver, timeout, poll_frequency=0.05).until(lambda d: cond(d))
    except Exception as e:
        logs = repr(e)
        try:
            logs = "\n".join(str(x) for x in driver.get_log("browser"))
        except Exception:
            pass
        try:
            driver.save_screenshot(os.path.join(SHOTS, "failure.png"))
            logs += "\nshown: " + text(driver, "traj-index") + ", rated: " + text(driver, "rated-count") + ", status: " + text(driver, "saved") + ", reason: " + text(driver, "reason")
        except Exception:
            pass
        raise SystemExit(f"timed out waiting for {what}\n{logs}")


def text(driver, id_):
    # Read in the page: elements the page re-renders would go stale between
    # finding and reading them.
    return driver.execute_script(
        "const e = document.getElementById(arguments[0]); return e ? e.textContent : '';", id_)


def press(driver, key):
    webdriver.ActionChains(driver).send_keys(key).perform()


def shown(driver):
    t = text(driver, "traj-index")
    return int(t) if t.isdigit() else None


def rate_shown(driver, key, rated_before):
    """Presses `key` on the shown trajectory and waits for the saved count."""
    i = shown(driver)
    press(driver, key)
    wait(driver, lambda d: text(d, "rated-count") == str(rated_before + 1)
         and "saved" in text(d, "saved") and shown(d) != i,
         f"rating {rated_before + 1} to be saved")
    return i


def main():
    tmp = tempfile.mkdtemp()
    data = os.path.join(tmp, "arm.npz")
    project = os.path.join(tmp, "project")
    subprocess.run([R4, "gen", "--n", "80", "--classes", "3", "--seed", "3", "--out", data],
                   check=True, stdout=subprocess.DEVNULL)
    truth = np.load(data)["rating"].astype(int)

    studio = Studio(data, project)
    driver = browser()
    try:
        driver.get(studio.url)
        wait(driver, lambda d: shown(d) is not None, "the first trajectory")
        assert driver.find_elements(By.CSS_SELECTOR, "#plots .uplot"), "no uPlot charts"
        assert driver.find_element(By.ID, "arm").is_displayed(), "the arm is not drawn"

        # 1. Twenty ratings by keyboard; the 10th is undone and re-rated.
        pressed = {}
        rated = 0
        undone = False
        while rated < 20:
            i = shown(driver)
            key = str(truth[i] + 1)
            rate_shown(driver, key, rated)
            log(f"rated trajectory {i} with key {key}")
            pressed[i] = truth[i]
            rated += 1
            if rated == 10 and not undone:
                undone = True
                press(driver, "u")
                wait(driver, lambda d: text(d, "rated-count") == "9" and shown(d) == i,
                     "undo to go back to the undone trajectory")
                rated = 9
                del pressed[i]
        # Skip and arrow keys move without rating.
        before = shown(driver)
        press(driver, Keys.ARROW_RIGHT)
        wait(driver, lambda d: shown(d) == (before + 1) % 80, "→ to move")
        press(driver, Keys.ARROW_LEFT)
        wait(driver, lambda d: shown(d) == before, "← to move back")
        press(driver, "s")
        wait(driver, lambda d: shown(d) not in (None, before), "s to skip")
        assert text(driver, "rated-count") == "20"
        driver.save_screenshot(os.path.join(SHOTS, "rate.png"))
        log("rated 20 trajectories by keyboard")

        # 2. SIGKILL, restart, every acknowledged rating is back.
        studio.kill9()
        studio = Studio(data, project)
        state = studio.api("/api/state")
        assert state["rated"] == 20, state
        for i, r in pressed.items():
            got = studio.api(f"/api/traj/{i}")["ratings"]
            assert [g["rating"] for g in got] == [r], (i, r, got)
        driver.get(studio.url)
        wait(driver, lambda d: text(d, "rated-count") == "20", "20 ratings after the restart")
        log("all 20 ratings survived kill -9")

        # 3. Train from the page.
        driver.find_element(By.ID, "tab-train").click()
        steps = driver.find_element(By.ID, "steps")
        steps.clear()
        steps.send_keys("300")
        driver.find_element(By.ID, "train-start").click()
        wait(driver, lambda d: d.execute_script(
            "const i = document.getElementById('train-picture');"
            "return !i.hidden && i.complete && i.naturalWidth > 0;"), "the evaluation picture", 300)
        acc = text(driver, "heldout-acc")
        assert acc != "", "no held-out accuracy"
        assert "done" in text(driver, "train-message"), text(driver, "train-message")
        # λ, chosen on validation splits as `r4 train` does by default (or its
        # fallback on so few ratings), is shown with the result.
        l2 = text(driver, "train-l2")
        assert l2.startswith(("0.01", "0.1")) and ("chosen" in l2), l2
        # So is the output activation chosen with it.
        output = text(driver, "train-output")
        assert output.startswith(("linear", "softplus")), output
        driver.save_screenshot(os.path.join(SHOTS, "train.png"))
        log("trained from the page; held-out pairwise accuracy", acc, "; λ", l2, "; output", output)

        # 4. A second rater: ten ratings, three of them one class off.
        driver.find_element(By.ID, "tab-rate").click()
        box = driver.find_element(By.ID, "rater")
        box.clear()
        box.send_keys("bob", Keys.TAB)
        driver.find_element(By.ID, "strategy").send_keys("in order")
        driver.find_element(By.TAG_NAME, "body").click()
        driver.execute_script("document.activeElement.blur()")
        wait(driver, lambda d: d.execute_script("return localStorage.getItem('r4-rater')") == "bob",
             "the rater name to be kept")
        # Start bob from the first trajectory ann rated (each arrow press
        # waits for the page to show the next trajectory).
        first = min(pressed)
        for _ in range(200):
            if shown(driver) == first:
                break
            before = shown(driver)
            press(driver, Keys.ARROW_RIGHT)
            wait(driver, lambda d: shown(d) == (before + 1) % 80, "→ to move")
        bob_pressed = {}
        while len(bob_pressed) < 10:
            i = shown(driver)
            # Blind rating: the first rater's rating is not shown to bob before he rates.
            here = text(driver, "ratings-here")
            assert "rater →" not in here, here
            if i in pressed:
                assert "hidden until you rate" in here, here
            r = int(truth[i])
            if len(bob_pressed) % 3 == 0:
                r = (r + 1) % 3
            press(driver, str(r + 1))
            wait(driver, lambda d: shown(d) != i and "saved" in text(d, "saved"), "bob's rating")
            bob_pressed[i] = r
        assert text(driver, "mine-count") == "10", text(driver, "mine-count")
        # Three keys typed at once make three ratings, none dropped.
        queued = []
        for key in "123":
            queued.append(shown(driver))
            press(driver, key)
        wait(driver, lambda d: text(d, "mine-count") == "13" and "saved" in text(d, "saved"),
             "three quick keys to make three ratings")
        for i in range(80):
            got = [g["rating"] for g in studio.api(f"/api/traj/{i}")["ratings"] if g["rater"] == "bob"]
            want = [bob_pressed[i]] if i in bob_pressed else []
            if i not in bob_pressed and got:
                want = got  # one of the three quick keys
            assert got == want, (i, got, want)
        quick = sum(1 for i in range(80) for g in studio.api(f"/api/traj/{i}")["ratings"]
                    if g["rater"] == "bob") - len(bob_pressed)
        assert quick == 3, quick
        driver.find_element(By.ID, "tab-raters").click()
        wait(driver, lambda d: d.find_elements(By.ID, "alpha") and text(d, "alpha") not in ("", "–"),
             "Krippendorff's alpha")
        agreement = studio.api("/api/agreement")
        both = len(set(bob_pressed) & set(pressed))
        assert agreement["pairs"] and agreement["pairs"][0]["common"] >= both, (agreement, both)
        driver.save_screenshot(os.path.join(SHOTS, "raters.png"))
        log("two raters: alpha", text(driver, "alpha"))

        # 5. Export, and r4 train reads what was exported.
        driver.find_element(By.ID, "tab-export").click()
        driver.find_element(By.ID, "export-start").click()
        wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "#export-result a"), "the export links")
        driver.save_screenshot(os.path.join(SHOTS, "export.png"))
        out = os.path.join(project, "export")
        for name in ["ratings.npz", "ratings.csv"]:
            subprocess.run([R4, "train", "--data", os.path.join(out, name), "--out",
                            os.path.join(tmp, name + ".r4"), "--steps", "20", "--ensemble", "1",
                            "--quiet"], check=True, stdout=subprocess.DEVNULL)
        subprocess.run([R4, "train", "--data", data, "--ratings", os.path.join(out, "labels.csv"),
                        "--out", os.path.join(tmp, "labels.r4"), "--steps", "20", "--ensemble", "1",
                        "--quiet"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # The export holds exactly the ratings given.
        import csv
        with open(os.path.join(out, "raters.csv")) as f:
            rows = list(csv.DictReader(f))
        ann_rows = {int(r["trajectory"]): int(r["rating"]) for r in rows if r["rater"] != "bob"}
        bob_rows = {int(r["trajectory"]): int(r["rating"]) for r in rows if r["rater"] == "bob"}
        assert ann_rows == {i: int(v) for i, v in pressed.items()}, (ann_rows, pressed)
        assert {i: bob_rows[i] for i in bob_pressed} == bob_pressed and len(bob_rows) == 13, bob_rows
        log("exported files train with r4 train; raters.csv holds exactly the ratings pressed")
    finally:
        driver.quit()
        studio.proc.kill()
    log("ok; screenshots in", SHOTS)


if __name__ == "__main__":
    sys.exit(main())
