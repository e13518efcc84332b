"""The explorers in a real JupyterLab, in headless Chromium, under JupyterLab's default settings.

For every notebook with an explorer: run it (quick, explore on), check that the widget views
render (not the text fallback, not "Error displaying widget") and show no error text after the
moves either, drive every control three times over, and check that each move moves its control
and brings a new picture that is complete (no transparent pixel: matplotlib's background is
opaque, so one means a half-drawn canvas); the flow viewer's play must bring pictures. No time
decides the test: a move may take up to 20 s (a deadline against a hang), and the latencies and
the goals (GOAL_*) are reported, never asserted, since a shared machine misses any bound by
timing alone (a move of the noise explorer took 1.08 s on this one, loaded, against 0.54 s).

The latencies measured are written to a JSON, with each explorer's median and maximum, and
summarised at the end: to $BIFLAG_BROWSER_RECORD if set (`make bench-browser` keeps them in the
ignored build/), else into pytest's temporary folder, so that a test run writes nothing into
the tree but a failed CI run's figures can still be read (pytest keeps its last three).
Opt-in (`make test-browser`, `make bench-browser`, which set BIFLAG_BROWSER=1), since it needs
Debian's chromium and chromium-driver.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
if os.environ.get("BIFLAG_BROWSER") != "1":
    pytest.skip("browser test: run it with `make test-browser`", allow_module_level=True)
if not (CHROMIUM and CHROMEDRIVER):
    pytest.skip("browser test: no chromium (apt-get install -y chromium chromium-driver)", allow_module_level=True)

from selenium import webdriver  # noqa: E402  (a test extra, needed only here)
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select  # noqa: E402

#: The goals, reported, not asserted: the median and the longest latency of each explorer in GOAL_EXPLORERS
#: (seconds), and the flow viewer's pictures per second.
GOAL_MEDIAN, GOAL_MAX, GOAL_FPS = 0.1, 0.2, 10.0
REPEATS = 3

# For each notebook, the moves on its explorer: (kind, control label, argument).
MOVES: dict[str, list[tuple[str, str, object]]] = {
    "01_model": [("slider", "l_a", (Keys.ARROW_RIGHT, 1)), ("slider", "l_b", (Keys.ARROW_LEFT, 1)),
                 ("slider", "c_a", (Keys.ARROW_LEFT, 1)), ("toggle", "start", "N"), ("toggle", "start", "S"),
                 ("slider", "R_b", (Keys.ARROW_RIGHT, 1)), ("slider", "R_b", (Keys.ARROW_LEFT, 1))],
    "02_training": [("slider", "frame", (Keys.ARROW_RIGHT, 1)), ("text", "seed", "2"), ("toggle", "mode", "N"),
                    ("dropdown", "R_b", 3), ("text", "seed", "1"), ("toggle", "mode", "S"),
                    ("dropdown", "R_b", 2), ("play", "frame", 2.0)],
    "05_flows_and_dipoles": [("slider", "frame", (Keys.ARROW_RIGHT, 1)), ("play", "frame", 3.0)],
    "06_policies": [("slider", "l_a", (Keys.ARROW_RIGHT, 1)), ("slider", "l_b", (Keys.ARROW_LEFT, 1)),
                    ("slider", "c_a", (Keys.ARROW_RIGHT, 1)), ("toggle", "start", "N"), ("toggle", "start", "S"),
                    ("slider", "R_b", (Keys.ARROW_RIGHT, 1)), ("slider", "R_b", (Keys.ARROW_LEFT, 1))],
    "08_noise": [("slider", "kT", (Keys.ARROW_RIGHT, 2)), ("text", "realization", "3"), ("toggle", "mode", "N"),
                 ("dropdown", "R_b", 4), ("slider", "kT", (Keys.ARROW_RIGHT, 2)), ("text", "realization", "0"),
                 ("toggle", "mode", "S"), ("dropdown", "R_b", 2)],
    "09_rewards": [("toggle", "reward", "dipole"), ("dropdown", "R_b", 1), ("dropdown", "variant", 3),
                   ("dropdown", "variant", 0), ("toggle", "reward", "efficiency"), ("dropdown", "R_b", 0),
                   ("dropdown", "R_b", 2)],
}
#: Explorers held to the latency goal (the flow viewer is held to GOAL_FPS instead).
GOAL_EXPLORERS = {"01_model", "02_training", "06_policies"}
FLOW_VIEWER = "05_flows_and_dipoles"

BAD_TEXT = ["Error displaying widget", "Loading widget", "Error rendering", "VBox(children", "Slider(",
            "Traceback", "Error:"]

# In-page helpers. __bf.watch(i) records, for the explorer in cell i, every picture that loads:
# its time (performance.now()) and its fraction of transparent pixels; __bf.arm() notes the
# time of the next user event in that cell (capture phase, before any widget handles it).
JS = r"""
window.__bf = window.__bf || {};
__bf.nb = () => { for (const w of window.jupyterapp.shell.widgets('main'))
  if (w.context && w.context.path === window.__bfPath && w.content && w.content.widgets) return w; return null; };
__bf.cell = (i) => __bf.nb().content.widgets[i].node;
__bf.control = (i, label) => [...__bf.cell(i).querySelectorAll('.widget-inline-hbox, .widget-toggle-buttons')]
  .find(b => { const l = b.querySelector(':scope > .widget-label');
                return l && l.textContent.trim().split(' ')[0] === label; }) || null;
__bf.readout = (i, label) => { const c = __bf.control(i, label); if (!c) return null;
  const r = c.querySelector('.widget-readout, input, select, .mod-active'); if (!r) return null;
  if (r.tagName === 'SELECT') return r.options[r.selectedIndex].text;
  return r.tagName === 'INPUT' ? r.value : r.textContent.trim(); };
__bf.transparent = (im) => { const c = document.createElement('canvas');
  c.width = im.naturalWidth; c.height = im.naturalHeight; const g = c.getContext('2d'); g.drawImage(im, 0, 0);
  const a = g.getImageData(0, 0, c.width, c.height).data; let z = 0;
  for (let k = 3; k < a.length; k += 4) if (a[k] === 0) z++; return z / (a.length / 4); };
__bf.watch = (i) => { if (__bf.loads) return; __bf.loads = []; __bf.t0 = null;
  const node = __bf.cell(i);
  const hook = (im) => { if (im.__bf) return; im.__bf = true;
    im.addEventListener('load', () => __bf.loads.push({t: performance.now(), transparent: __bf.transparent(im),
                                                       size: [im.naturalWidth, im.naturalHeight]})); };
  node.querySelectorAll('img.widget-image').forEach(hook);
  new MutationObserver(() => node.querySelectorAll('img.widget-image').forEach(hook))
    .observe(node, {subtree: true, childList: true});
  for (const kind of ['keydown', 'mousedown', 'change'])
    node.addEventListener(kind, () => { if (__bf.t0 === null) __bf.t0 = performance.now(); }, true); };
__bf.arm = () => { __bf.t0 = null; __bf.loads.length = 0; };
"""


def js(d, script: str, *args):
    return d.execute_script(JS + script, *args)


def wait_for(predicate, timeout: float, every: float = 0.25):
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab from the project's venv on 127.0.0.1 with a random token; default settings but autosave off."""
    work = tmp_path_factory.mktemp("lab")
    settings = work / "settings" / "@jupyterlab" / "docmanager-extension" / "plugin.jupyterlab-settings"
    settings.parent.mkdir(parents=True)
    settings.write_text(json.dumps({"autosave": False}))  # the notebooks on disk stay as committed
    port, token = free_port(), secrets.token_hex(16)
    bin_dir = Path(sys.executable).parent
    command = [str(bin_dir / "jupyter"), "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
               f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={ROOT / 'notebooks'}",
               "--LabApp.expose_app_in_browser=True"] + (["--allow-root"] if os.geteuid() == 0 else [])
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", JUPYTERLAB_SETTINGS_DIR=str(work / "settings"),
               JUPYTERLAB_WORKSPACES_DIR=str(work / "workspaces"))
    with open(work / "jupyter.log", "w") as log:
        server = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    url = f"http://127.0.0.1:{port}"

    def up():
        try:
            return urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2).status == 200
        except OSError:
            assert server.poll() is None, (work / "jupyter.log").read_text()[-2000:]
            return False

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
                "--window-size=1600,1400", f"--user-data-dir={work / 'chrome'}"):
        options.add_argument(arg)
    driver = None
    try:
        assert wait_for(up, 120, 0.5), "JupyterLab did not start"
        driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
        driver.set_script_timeout(60)
        yield driver, url, token, work
    finally:
        if driver is not None:
            driver.quit()
        os.killpg(server.pid, signal.SIGTERM)  # its own session: the server and the kernels it started
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)


def open_and_run(d, url: str, token: str, name: str, out_dir: Path) -> int:
    """Open a notebook in a fresh workspace, set explore and quick on, run all; the explorer cell's index."""
    d.get(f"{url}/lab/workspaces/test-{name}/tree/{name}.ipynb?reset&token={token}")
    assert wait_for(lambda: d.execute_script("return !!window.jupyterapp;"), 60)
    d.execute_script("window.__bfPath = arguments[0];", f"{name}.ipynb")
    assert wait_for(lambda: js(d, "const w = __bf.nb(), s = w && w.sessionContext.session; return !!(s && "
                                  "s.kernel && s.kernel.status === 'idle' && w.content.widgets.length);"), 180), \
        f"{name}: no idle kernel"
    assert js(d, r"""
      for (const cell of __bf.nb().content.widgets) {
        if (!(cell.model.getMetadata('tags') || []).includes('parameters')) continue;
        cell.model.sharedModel.setSource(cell.model.sharedModel.getSource()
          .replace(/^explore\s*=.*$/m, 'explore = True').replace(/^quick\s*=.*$/m, 'quick = True')
          .replace(/^out_dir\s*=.*$/m, 'out_dir = ' + JSON.stringify(arguments[0])));
        return true; }
      return false;""", str(out_dir))
    # not awaited (the script would time out while a loaded machine compiles the kernels): polled below
    js(d, "window.jupyterapp.shell.activateById(__bf.nb().id);"
          "window.jupyterapp.commands.execute('notebook:run-all-cells'); return true;")
    state = r"""
      const w = __bf.nb(); let pending = 0, error = null;
      w.content.widgets.forEach((cell, i) => { if (cell.model.type !== 'code') return;
        const prompt = cell.node.querySelector('.jp-InputPrompt');  // none in a cell not yet rendered (off screen)
        if (cell.model.executionCount === null || (prompt && prompt.textContent.includes('*'))) pending++;
        for (const o of cell.model.outputs.toJSON())
          if (o.output_type === 'error') error = o.ename + ': ' + o.evalue; });
      return {pending, error, idle: w.sessionContext.session.kernel.status === 'idle'};"""
    done = wait_for(lambda: (s := js(d, state))["idle"] and (s["error"] or not s["pending"]) and s, 900, 1.0)
    assert done and not done["error"], f"{name}: run all failed: {done}"
    index = js(d, r"""let idx = -1; __bf.nb().content.widgets.forEach((cell, i) => {
      if (/widgets\.\w+\(.*\)\s+if\s+explore/.test(cell.model.sharedModel.getSource())) idx = i; }); return idx;""")
    assert index >= 0, f"{name}: no explorer cell"
    js(d, "__bf.nb().content.scrollToItem(arguments[0], 'center'); return true;", index)  # rendered, in view
    return index


def act(d, index: int, kind: str, label: str, arg, arm) -> None:
    """Make the move; arm() is called just before the event that commits it (for a text box, the Enter
    after the typing, since the box sends its value only then: the typing is not the explorer's time)."""
    control = js(d, "return __bf.control(arguments[0], arguments[1]);", index, label)
    assert control is not None, f"no control labelled {label}"
    if kind == "text":
        box = control.find_element(By.CSS_SELECTOR, "input")
        box.send_keys(Keys.CONTROL, "a")
        box.send_keys(str(arg))
        arm()
        box.send_keys(Keys.ENTER)
        return
    arm()
    if kind == "slider":
        key, times = arg
        handle = control.find_element(By.CSS_SELECTOR, ".noUi-handle")
        now, low, high = (handle.get_attribute(f"aria-value{a}") for a in ("now", "min", "max"))
        if now is not None and float(now) >= float(high) and key == Keys.ARROW_RIGHT:
            key = Keys.ARROW_LEFT  # at its end (where a play can leave the frame slider): a step the other way
        elif now is not None and float(now) <= float(low) and key == Keys.ARROW_LEFT:
            key = Keys.ARROW_RIGHT
        d.execute_script("arguments[0].focus();", handle)
        for _ in range(times):
            handle.send_keys(key)
    elif kind == "toggle":
        next(b for b in control.find_elements(By.CSS_SELECTOR, "button") if b.text.strip() == arg).click()
    elif kind == "dropdown":
        Select(control.find_element(By.CSS_SELECTOR, "select")).select_by_index(arg)


def settle(d) -> None:
    """Wait until no picture has loaded for half a second (the last move's are all in)."""
    js(d, "__bf.arm();")
    while wait_for(lambda: js(d, "return __bf.loads.length;"), 0.5, 0.05):
        js(d, "__bf.arm();")


def move(d, index: int, kind: str, label: str, arg) -> dict:
    """One move: the time from the user's event to the first new picture, and the pictures that came."""
    settle(d)
    before = js(d, "return __bf.readout(arguments[0], arguments[1]);", index, label)
    act(d, index, kind, label, arg, arm=lambda: js(d, "__bf.arm();"))
    loads = wait_for(lambda: js(d, "return __bf.t0 !== null && __bf.loads.length && __bf.loads;"), 20, 0.02)
    time.sleep(0.5)  # let any later picture of the same move arrive
    loads, t0 = js(d, "return [__bf.loads, __bf.t0];")
    after = js(d, "return __bf.readout(arguments[0], arguments[1]);", index, label)
    return {"move": f"{kind} {label} {arg}", "before": before, "after": after, "pictures": len(loads),
            "latency": (loads[0]["t"] - t0) / 1000 if loads else None,
            "transparent": max((p["transparent"] for p in loads), default=0.0)}


def play(d, index: int, seconds: float) -> dict:
    """Press play, count the pictures that load in `seconds`, pause."""
    button = js(d, "return __bf.cell(arguments[0]).querySelector('.widget-play button');", index)
    settle(d)
    button.click()
    time.sleep(seconds)
    loads = js(d, "return __bf.loads;")
    button.click()
    time.sleep(0.5)
    return {"move": "play", "pictures": len(loads), "fps": len(loads) / seconds,
            "transparent": max((p["transparent"] for p in loads), default=0.0)}


def figures(report: list[dict]) -> dict:
    """An explorer's measured figures: its moves' latency median and maximum (seconds), its slowest play's
    pictures per second (None without a play button), and every move."""
    latencies = [r["latency"] for r in report if r.get("latency") is not None]
    rates = [r["fps"] for r in report if "fps" in r]
    return {"latency_median": statistics.median(latencies) if latencies else None,
            "latency_max": max(latencies, default=None), "fps_min": min(rates, default=None), "moves": report}


def summary(record: dict[str, dict]) -> str:
    """One line per explorer: its figures against the goals (reported, not asserted)."""
    lines = [f"explorer latency (goal: median < {GOAL_MEDIAN} s, maximum < {GOAL_MAX} s; "
             f"the flow viewer: {GOAL_FPS:g} pictures/s or more)"]
    for name, r in sorted(record.items()):
        if r["latency_median"] is None:
            lines.append(f"  {name:22s} no move brought a picture")
            continue
        line = f"  {name:22s} median {r['latency_median']:.3f} s, maximum {r['latency_max']:.3f} s"
        if name in GOAL_EXPLORERS:
            met = r["latency_median"] < GOAL_MEDIAN and r["latency_max"] < GOAL_MAX
            line += f" (goal {'met' if met else 'NOT met'})"
        if r["fps_min"] is not None:
            line += f"; plays at {r['fps_min']:.1f} pictures/s or more"
            if name == FLOW_VIEWER:
                line += f" (goal {'met' if r['fps_min'] >= GOAL_FPS else 'NOT met'})"
        lines.append(line)
    return "\n".join(lines)


@pytest.fixture(scope="module")
def record(lab):
    """Each explorer's figures, as its test measured them; written and summarised once all have run."""
    measured: dict[str, dict] = {}
    yield measured
    path = Path(os.environ.get("BIFLAG_BROWSER_RECORD") or lab[3] / "latency.json")
    path.write_text(json.dumps(measured, indent=1))
    print(f"\n{summary(measured)}\n(every move: {path})")


@pytest.mark.parametrize("name", sorted(MOVES))
def test_explorer_in_jupyterlab(lab, record, name):
    d, url, token, work = lab
    try:
        check_explorer(d, url, token, work, name, record)
    finally:  # one kernel at a time: the next notebook's latencies must not pay for this one's
        js(d, "const w = __bf.nb(); return w && w.sessionContext.shutdown();")


def bad_text(d, index: int) -> list[str]:
    """The fallback and error texts the explorer's output shows."""
    text = js(d, "return __bf.cell(arguments[0]).querySelector('.jp-Cell-outputArea').innerText;", index)
    return [b for b in BAD_TEXT if b in text]


def check_explorer(d, url: str, token: str, work: Path, name: str, record: dict[str, dict]) -> None:
    index = open_and_run(d, url, token, name, work / "figures")
    assert wait_for(lambda: js(d, "return __bf.cell(arguments[0]).querySelectorAll('img.widget-image').length;",
                               index), 60), f"{name}: the explorer shows no picture"
    assert not bad_text(d, index), f"{name}: fallback or error text: {bad_text(d, index)}"
    assert js(d, "return __bf.cell(arguments[0]).querySelectorAll('.lm-Widget.jupyter-widgets').length;", index)
    js(d, "__bf.watch(arguments[0]);", index)
    report = []
    for _ in range(REPEATS):
        for kind, label, arg in MOVES[name]:
            result = play(d, index, arg) if kind == "play" else move(d, index, kind, label, arg)
            report.append(result)
            print(name, result)
    record[name] = figures(report)  # before the assertions: a failed run's figures are kept too
    moves = [r for r in report if r["move"] != "play"]
    assert not (bad := [r for r in report if not r["pictures"]]), f"{name}: no new picture after {bad}"
    assert not (bad := [r for r in report if r["transparent"]]), f"{name}: a half-drawn picture after {bad}"
    assert not (bad := [r for r in moves if r["after"] == r["before"]]), f"{name}: did not move its control: {bad}"
    if name == FLOW_VIEWER:
        assert all(r["pictures"] > 1 for r in report if r["move"] == "play"), f"{name}: its play does not play"
    assert not bad_text(d, index), f"{name}: error text after the moves: {bad_text(d, index)}"
