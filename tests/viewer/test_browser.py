"""The viewer and the report in a real browser (Debian's headless chromium, over CDP).

Skips with the reason when chromium or websocket-client is missing; ``.ci/run``
installs chromium. Screenshots go to ``$SPNKIT_SCREENSHOTS`` (or the test's tmp dir)
and their paths are printed.
"""

import json

import numpy as np
import pytest

from .browser import Browser, find_chromium, screenshot_dir

CHROMIUM = find_chromium()
pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install "
                       "chromium; .ci/run does it)"),
]
websocket = pytest.importorskip("websocket", reason="websocket-client is not installed "
                                "(pip install -e '.[test]')")


@pytest.fixture(scope="module")
def page():
    browser = Browser(CHROMIUM)
    p = browser.page()
    yield p
    p.close()
    browser.close()


VISIBLE = """[...document.querySelectorAll('svg#map circle.place')].find(c => {
  c.scrollIntoView({block: 'center'}); const r = c.getBoundingClientRect();
  return document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2) === c;
}).dataset.index"""


def _check_viewer(page, index_html, n_places, shot):
    page.events.clear()
    page.open(index_html)
    assert page.eval("document.querySelectorAll('svg#map circle.place').length") == n_places
    assert page.eval("document.getElementById('panel').hidden") is True
    # the first place not hidden under another marker, clicked where the user sees it
    i = page.eval(VISIBLE)
    page.click(f"svg#map circle.place[data-index='{i}']")
    assert page.eval("document.getElementById('panel').hidden") is False
    title = page.eval("document.getElementById('ptitle').textContent")
    assert title.startswith(f"Place #{i}: ")
    assert page.eval("document.querySelectorAll('#bars .bar').length") >= 2
    assert page.eval("document.querySelectorAll('#hist rect').length") > 0
    path = page.screenshot(shot)
    print(f"screenshot: {path}")
    assert page.errors() == []
    return i, title


def test_viewer_in_chromium(page, small_map, tmp_path):
    from spnkit_dgsm.semantic_map import write_semantic_map

    out = write_semantic_map(small_map, tmp_path / "m")["html"]
    i, title = _check_viewer(page, out, len(small_map.input.x),
                             screenshot_dir(tmp_path) / "viewer.png")
    assert title.endswith(small_map.predicted[int(i)].replace("_", " "))
    # place 0 has precomputed completions: pick view 3, the panel reports the masked view
    page.eval("window.semanticMap.pin(0)")
    page.click("#views button[data-view='3']")
    info = page.eval("document.getElementById('cinfo').textContent")
    assert info.startswith("View 3 masked")
    comp = small_map.completion[0, 3]
    same = int(np.sum(comp == small_map.input.polar[0][:, 21:28]))
    assert f": {same} of 147 cells" in info
    # zoom in with the wheel: the view box shrinks around the pointer
    before = page.eval("document.getElementById('map').viewBox.baseVal.width")
    x, y = page.eval("(() => { const m = document.getElementById('map'); m.scrollIntoView();"
                     "const r = m.getBoundingClientRect(); return [r.x + r.width / 2,"
                     "r.y + Math.min(r.height, 400) / 2]; })()")
    page.send("Input.dispatchMouseEvent", type="mouseWheel", x=x, y=y, deltaX=0, deltaY=-400)
    after = page.eval("document.getElementById('map').viewBox.baseVal.width")
    assert after < 0.7 * before
    assert page.errors() == []


@pytest.mark.slow  # a tiny 2-fold reproduce run (about 40 s on a quiet machine)
def test_report_links_the_floor_maps(page, floor_input, tmp_path):
    from spnkit_dgsm.data import write_ros_map
    from spnkit_dgsm.reproduce import reproduce

    data = tmp_path / "data"
    for name, sl in (("lab4", slice(0, None, 3)), ("lab7", slice(1, None, 3))):
        d = data / name
        d.mkdir(parents=True)
        write_ros_map(floor_input.grid, d / "map.yaml")
        with (d / "places.csv").open("w") as fh:
            fh.write("x,y,label\n")
            for x, y, lab in zip(floor_input.x[sl], floor_input.y[sl], floor_input.label[sl]):
                fh.write(f"{x},{y},{lab}\n")
    out = tmp_path / "report"
    reproduce(out, data=data, quick=True, baselines=False, max_iter=2, progress=False)
    text = (out / "report.md").read_text()
    assert "| 1 | lab4 |" in text and "| 2 | lab7 |" in text
    page.events.clear()
    page.open(out / "report.html")
    links = page.eval("[...document.querySelectorAll('ul.semantic-maps a')]"
                      ".filter(a => a.textContent.startsWith('lab')).map(a => a.getAttribute('href'))")
    assert links == ["maps/lab4/index.html", "maps/lab7/index.html"]
    page.screenshot(screenshot_dir(tmp_path) / "report.png")
    assert page.errors() == []
    n = json.loads((out / "maps/lab7/summary.json").read_text())["n_places"]
    assert n == len(floor_input.x[1::3])
    _check_viewer(page, out / links[1], n, screenshot_dir(tmp_path) / "report_map.png")
