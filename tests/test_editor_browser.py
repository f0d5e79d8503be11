"""The editor in a real browser: Debian's chromium driven by Playwright.

One editor and one page for the module (starting chromium costs seconds); the
tests run in file order on the same storyboard copy, each leaving it valid.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from browser_helpers import EditorSession, chromium_missing
from povballoon.editor.api import section_parameters
from povballoon.geometry.splines import closed_section
from povballoon.storyboard import load

SPECS = Path(__file__).resolve().parent.parent / "specs"
NUMBER = re.compile(r"(-?[0-9]+(?:\.[0-9]*)?)")

_missing = chromium_missing()
if _missing and os.environ.get("CI"):
    raise RuntimeError(f"CI=true but the browser tests cannot run: {_missing}")
pytestmark = [pytest.mark.browser, pytest.mark.skipif(_missing is not None, reason=_missing or "")]


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("editor") / "puff.yaml"
    shutil.copy(SPECS / "puff.yaml", path)
    return path


@pytest.fixture(scope="module")
def session(spec):
    s = EditorSession(spec)
    try:
        s.open()
        yield s
    finally:
        s.close()


def select_keyframe(session, index: int) -> None:
    session.page.click(f"#keyframes li:nth-child({index + 1})")
    session.page.wait_for_selector(f"#keyframes li.sel:nth-child({index + 1})")


def python_curve(points) -> np.ndarray:
    spline = closed_section(np.asarray(points, dtype=float))
    return spline(section_parameters(spline.x))


def test_page_shows_the_storyboard(session):
    state = session.state()
    assert state["problems"] == [] and state["file"].endswith("puff.yaml")
    assert session.page.locator("#keyframes li").count() == 8
    assert session.page.text_content("#status") == "saved"
    assert session.errors == []


def test_drag_a_point_redraws_the_spline_and_save_changes_only_that_point(session, spec):
    before = spec.read_text()
    select_keyframe(session, 5)                                # at 1.5, points at radius 0.8
    drawn_before = session.curve()
    np.testing.assert_allclose(drawn_before, python_curve([[0.8, 0], [0, 0.8], [-0.8, 0], [0, -0.8]]), atol=1e-12)
    start = session.screen_of(0.8, 0.0)
    end = session.screen_of(0.95, 0.12)
    mouse = session.page.mouse
    mouse.move(*start)
    mouse.down()
    mouse.move(*end, steps=8)
    # mid-drag (button still down) the curve already follows the point
    session.page.wait_for_function("() => !window.editorBusy()")
    live = session.page.evaluate("() => window.editorUI.drag.value")
    np.testing.assert_allclose(session.curve(), python_curve([live, [0, 0.8], [-0.8, 0], [0, -0.8]]), atol=1e-9)
    mouse.up()
    session.settle()
    state = session.state()
    moved = state["values"]["balloons"][0]["keyframes"][5]["points"]
    assert moved[1:] == [[0, 0.8], [-0.8, 0], [0, -0.8]]
    assert abs(moved[0][0] - 0.95) < 0.01 and abs(moved[0][1] - 0.12) < 0.01, moved
    # the drawn path is the Python spline through the moved points
    np.testing.assert_allclose(session.curve(), python_curve(moved), atol=1e-9)
    assert state["dirty"] is True and session.page.text_content("#status") == "unsaved edits"
    assert spec.read_text() == before

    session.page.click("#save")
    session.page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    after = spec.read_text()
    a, b = before.splitlines(), after.splitlines()
    assert len(a) == len(b)
    changed = [(x, y) for x, y in zip(a, b) if x != y]
    assert len(changed) == 1
    old_tokens, new_tokens = NUMBER.split(changed[0][0]), NUMBER.split(changed[0][1])
    differ = [(i, x, y) for i, (x, y) in enumerate(zip(old_tokens, new_tokens)) if x != y]
    # exactly the two numbers of point 0 changed: "[[0.80, 0]" -> "[[x, y]"
    assert [(x, y) for _, x, y in differ] == [("0.80", f"{moved[0][0]:g}"), ("0", f"{moved[0][1]:g}")]
    assert "# base (the neck) → top; the neck is stiff, the body soft" in after
    assert load(spec).balloons[0].keyframes[5].points[0].tolist() == moved[0]


def test_an_invalid_drag_shows_the_loaders_error_and_save_is_refused(session, spec):
    on_disk = spec.read_bytes()
    select_keyframe(session, 4)                                # at 0.95, radius 0.7
    session.drag(session.screen_of(0.0, 0.7), session.screen_of(-0.3, -1.0), steps=10)
    session.settle()
    problems = session.page.locator("#problems li").all_text_contents()
    assert len(problems) == 1 and "balloons[0].keyframes[4].points: cross-section crosses itself" in problems[0]
    assert problems[0].startswith(str(spec) + ":")
    assert "bad" in session.page.get_attribute("#status", "class")
    assert "bad" in session.page.get_attribute("#curve", "class")
    session.page.click("#save")
    session.page.wait_for_selector("#banner:not([hidden])")
    assert session.page.text_content("#banner").startswith("not saved")
    assert spec.read_bytes() == on_disk
    # drag it back: valid again (the draft is unsaved, but clean of errors)
    session.drag(session.screen_of(-0.3, -1.0), session.screen_of(0.0, 0.7), steps=10)
    session.settle()
    assert session.page.locator("#problems li").count() == 0


def test_click_the_curve_to_add_a_point_then_delete_it(session):
    select_keyframe(session, 3)                                # at 0.45: 4 points, radius 0.33
    before = session.state()["values"]["balloons"][0]["keyframes"][3]
    sec = session.state()["sections"][0][3]
    x, y = sec["curve"][len(sec["curve"]) // 8]              # half way along span 0 -> 1
    session.page.mouse.click(*session.screen_of(x, y))
    session.settle()
    after = session.state()["values"]["balloons"][0]["keyframes"][3]
    assert len(after["points"]) == 5 and after["points"][0] == before["points"][0]
    assert after["points"][2:] == before["points"][1:]
    assert abs(after["points"][1][0] - x) < 0.01 and abs(after["points"][1][1] - y) < 0.01
    assert session.page.evaluate("() => window.editorUI.point") == 1
    session.page.keyboard.press("Delete")
    session.settle()
    assert session.state()["values"]["balloons"][0]["keyframes"][3] == before
    assert session.page.locator("#problems li").count() == 0


def test_press_on_the_curve_and_drag_adds_a_point_there_in_one_step_and_near_a_point_grabs_it(session):
    select_keyframe(session, 3)                                # at 0.45: 4 points, radius 0.33
    before = session.state()["values"]["balloons"][0]["keyframes"][3]
    sec = session.state()["sections"][0][3]
    x, y = sec["curve"][len(sec["curve"]) // 8]              # on span 0 -> 1
    session.drag(session.screen_of(x, y), session.screen_of(x + 0.05, y + 0.04), steps=8)
    session.settle()
    after = session.state()["values"]["balloons"][0]["keyframes"][3]
    assert len(after["points"]) == 5 and after["points"][2:] == before["points"][1:]
    assert abs(after["points"][1][0] - (x + 0.05)) < 0.01 and abs(after["points"][1][1] - (y + 0.04)) < 0.01
    assert session.page.get_attribute("#undo", "title") == "Undo: add point 1 (Ctrl-Z)"
    session.page.mouse.click(5, 740)
    session.page.keyboard.press("Control+z")                   # the insert and its drag: one step
    session.settle()
    assert session.state()["values"]["balloons"][0]["keyframes"][3] == before
    # 6 px from point 0 along the curve: the point is dragged, nothing is added
    px, py = session.screen_of(*before["points"][0])
    session.drag((px, py - 6), (px + 20, py - 6), steps=5)
    session.settle()
    moved = session.state()["values"]["balloons"][0]["keyframes"][3]["points"]
    assert len(moved) == 4 and moved[0][0] > before["points"][0][0] and moved[1:] == before["points"][1:]
    session.page.keyboard.press("Control+z")
    session.settle()
    assert session.state()["values"]["balloons"][0]["keyframes"][3] == before


def reloaded(session) -> None:
    """The page back on the file as it is on disk."""
    session.page.click("#reload")
    session.settle()


def keyframes_of(session) -> list[dict]:
    return session.state()["values"]["balloons"][0]["keyframes"]


def test_keyframe_operations_and_their_undoing_give_back_the_same_bytes(session, spec):
    page = session.page
    reloaded(session)
    before = spec.read_bytes()
    kfs = lambda: keyframes_of(session)  # noqa: E731
    original = kfs()
    select_keyframe(session, 7)                                # the pole at the top
    page.uncheck("#kf-pole")
    session.settle()
    assert "pole" not in kfs()[7] and len(kfs()[7]["points"]) == 4
    assert session.page.locator("#problems li").count() == 0
    page.check("#kf-pole")
    session.settle()
    assert kfs() == original
    select_keyframe(session, 3)
    page.click("#kf-add")                                      # between at 0.45 and 0.95
    session.settle()
    assert [k["at"] for k in kfs()][3:6] == [0.45, 0.7, 0.95]
    page.click("#kf-del")                                      # the new one is selected
    session.settle()
    page.fill("#kf-at", "0.5")
    page.dispatch_event("#kf-at", "change")
    session.settle()
    assert kfs()[3]["at"] == 0.5
    page.fill("#kf-at", "0.45")
    page.dispatch_event("#kf-at", "change")
    session.settle()
    assert kfs() == original
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    assert spec.read_bytes() == before
    assert session.errors == []


def test_the_scrubber_changes_the_3d_mesh(session):
    page = session.page
    picture = lambda: page.evaluate("() => document.getElementById('view3d').toDataURL()")  # noqa: E731
    first = picture()
    assert session.state()["timeline"]["frames"] == 48
    page.focus("#frame")
    page.keyboard.press("End")                                  # frame 48: fully puffed
    page.wait_for_function("() => (window.editorUI.meshVersion || '').endsWith(':48')")
    session.settle()
    assert page.text_content("#frame-no") == "48"
    assert picture() != first
    drawn = page.evaluate("() => window.editorUI.stats.meshes.length")
    page.check("#wire")
    assert picture() != first and drawn >= 2


@pytest.mark.povray
def test_the_render_button_shows_the_frame_png(session):
    page = session.page
    page.click("#render")
    page.wait_for_function("() => document.getElementById('png').naturalWidth > 0", timeout=60_000)
    assert page.evaluate("() => [document.getElementById('png').naturalWidth, document.getElementById('png').naturalHeight]") == [240, 180]
    assert re.match(r"frame 48: [0-9]+ ms", page.text_content("#render-info"))
    # "on every pause": the scrubber stops, the frame renders by itself
    page.check("#render-pause")
    page.evaluate("() => { const f = document.getElementById('frame'); f.value = 40;"
                  " f.dispatchEvent(new Event('input')); }")
    page.wait_for_function("() => /^frame 40: [0-9]+ ms/.test(document.getElementById('render-info').textContent)",
                           timeout=60_000)
    page.uncheck("#render-pause")


def test_an_outside_edit_reloads_the_page(session, spec):
    session.page.click("#reload")                               # drop the unsaved drag-back draft
    session.settle()
    text = spec.read_text()
    spec.write_text(text.replace("- {at: 2.05, points: [[0.62, 0]", "- {at: 2.1, points: [[0.62, 0]"))
    session.page.wait_for_function(
        "() => (window.editorUI.state.values.balloons[0].keyframes[6].at === 2.1)", timeout=10_000)
    assert "changed on disk: reloaded" in session.page.text_content("#banner")
    assert session.page.text_content("#status") == "saved"


def set_field(page, selector: str, value) -> None:
    page.fill(selector, str(value))
    page.dispatch_event(selector, "change")


def test_undo_of_ten_mixed_edits_gives_back_the_file_byte_for_byte(session, spec):
    page = session.page
    reloaded(session)
    original = spec.read_bytes()
    kfs = lambda: keyframes_of(session)  # noqa: E731
    assert page.is_disabled("#undo") or session.state()["undo"] == "reload from disk"

    def done(n):
        session.settle()
        assert session.page.locator("#problems li").count() == 0, n

    select_keyframe(session, 5)                                     # 1. drag a point (one step)
    x, y = kfs()[5]["points"][0]
    session.drag(session.screen_of(x, y), session.screen_of(x + 0.1, y + 0.1), steps=10)
    done(1)
    assert page.get_attribute("#undo", "title") == "Undo: move point 0 (Ctrl-Z)"
    page.mouse.click(*session.screen_of(0.0, 0.8))                  # 2. one point's modulus
    page.wait_for_function("() => window.editorUI.point === 1")
    set_field(page, "#pt-mod", 2.7)
    done(2)
    select_keyframe(session, 4)
    set_field(page, "#kf-at", 0.9)                                  # 3. a keyframe's at
    done(3)
    select_keyframe(session, 2)
    page.click("#kf-del")                                           # 4. a keyframe removed
    done(4)
    select_keyframe(session, 3)
    page.click("#kf-add")                                           # 5. a keyframe added
    done(5)
    select_keyframe(session, 2)                                     # 6. a point added on the curve
    sec = session.state()["sections"][0][2]
    page.mouse.click(*session.screen_of(*sec["curve"][len(sec["curve"]) // 8]))
    done(6)
    n = len(kfs())
    select_keyframe(session, n - 1)                                 # 7. the top pole made a section
    page.uncheck("#kf-pole")
    done(7)
    page.evaluate("() => { const c = document.getElementById('b-color'); c.value = '#3366cc';"
                  " c.dispatchEvent(new Event('change', {bubbles: true})); }")     # 8. the colour
    done(8)
    per = page.evaluate("() => geometry().per")                     # 9. a track's first frame
    x, y = centre(session, "#tracks .handle[data-track='0'][data-part='first']")
    session.drag((x + 2, y), (x + 2 + 5 * per, y), steps=5)
    done(9)
    page.select_option("#track-form label:has-text('law') select", "linear")   # 10. a track's law
    done(10)
    values = session.state()["values"]
    assert values["timeline"][0]["frames"][0] == 6 and values["timeline"][0]["law"] == "linear"
    assert session.state()["values"]["balloons"][0]["material"]["color"] == [0.2, 0.4, 0.8]
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    edited = spec.read_bytes()
    assert edited != original

    page.mouse.click(5, 740)                                        # out of any field
    for i in range(10):                                             # queued one after the other
        page.keyboard.press("Control+z")
    session.settle()
    assert page.is_disabled("#undo") or session.state()["undo"] == "reload from disk"
    assert page.text_content("#status") == "unsaved edits"
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    assert spec.read_bytes() == original

    for i in range(10):                                             # and redo, both spellings
        page.keyboard.press("Control+Shift+z" if i % 2 else "Control+y")
    session.settle()
    assert page.is_disabled("#redo")
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    assert spec.read_bytes() == edited
    spec.write_bytes(original)
    page.click("#reload")
    session.settle()
    assert session.errors == []


def centre(session, selector: str) -> tuple[float, float]:
    """The screen centre of an element, measured at once (the timeline is redrawn whenever
    an answer comes, so a located element may be replaced before a second look)."""
    return tuple(session.page.evaluate(
        "(s) => { const r = document.querySelector(s).getBoundingClientRect();"
        " return [r.left + r.width / 2, r.top + r.height / 2]; }", selector))


def test_the_timeline_edits_tracks_from_the_actions_own_declarations(session, spec):
    from povballoon.storyboard.keys import TRACKS
    page = session.page
    reloaded(session)
    before = spec.read_text()
    options = page.eval_on_selector_all("#track-action option", "os => os.map(o => [o.value, o.disabled])")
    assert [o[0] for o in options] == [k.model.action for k in TRACKS]        # served, not hard-coded
    assert {"inflate", "join"} <= {o[0] for o in options} and "stretch" not in {o[0] for o in options}
    assert dict(options)["inflate"] and dict(options)["join"] and not dict(options)["twist"]   # no physics here

    # drag the puff track's last frame from 48 back to 36
    per = page.evaluate("() => geometry().per")
    x, y = centre(session, "#tracks .handle[data-track='0'][data-part='last']")
    session.drag((x - 2, y), (x - 2 - 12 * per, y), steps=12)
    session.settle()
    assert session.state()["values"]["timeline"][0]["frames"] == [1, 36]
    assert page.text_content("#track-title") == "track 0: red · puff"
    assert page.get_attribute("#undo", "title") == "Undo: drag the last frame of track 0 (puff) (Ctrl-Z)"
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent === 'saved'")
    (old, new), = [(a, b) for a, b in zip(before.splitlines(), spec.read_text().splitlines()) if a != b]
    assert old == "  - {balloon: red, action: puff, frames: [1, 48], pressure: [0, 1], law: deceleration}"
    assert new == "  - {balloon: red, action: puff, frames: [1, 36], pressure: [0, 1], law: deceleration}"
    assert load(spec).timeline[0].last == 36

    # the whole bar moved by 6 frames, then a value changed in its form
    x, y = centre(session, "#tracks .bar[data-track='0']")
    session.drag((x, y), (x + 6 * per, y), steps=6)
    session.settle()
    assert session.state()["values"]["timeline"][0]["frames"] == [7, 42]
    set_field(page, "#track-form label:has-text('pressure') input[data-index='1']", 0.8)   # [0, 1] -> [0, 0.8]
    session.settle()
    assert session.state()["values"]["timeline"][0]["pressure"] == [0, 0.8]

    # a twist track added from the current frame, its angle set, then removed
    page.select_option("#track-action", "twist")
    page.click("#track-add")
    session.settle()
    tracks = session.state()["values"]["timeline"]
    frame = page.evaluate("() => window.editorUI.frame")
    assert len(tracks) == 2 and tracks[1] == {"balloon": "red", "action": "twist",
                                              "frames": [frame, min(48, frame + 12)]}
    assert page.text_content("#track-title") == "track 1: red · twist"
    assert "default" in page.get_attribute("#track-form label:has-text('angle')", "class")
    set_field(page, "#track-form label:has-text('angle') input[data-index='1']", 45)
    session.settle()
    assert session.state()["values"]["timeline"][1]["angle"] == [0, 45]
    assert session.page.locator("#problems li").count() == 0
    page.click("#track-del")
    session.settle()
    assert len(session.state()["values"]["timeline"]) == 1
    for _ in range(5):                                               # back to the saved file
        page.keyboard.press("Control+z")
    session.settle()
    assert session.state()["dirty"] is False
    spec.write_text(before)
    session.page.wait_for_function(
        "() => window.editorUI.state.values.timeline[0].frames[1] === 48", timeout=10_000)
    session.settle()
    assert session.errors == []


def label_boxes(session) -> list[tuple[float, float, float, float]]:
    return [tuple(b) for b in session.page.evaluate(
        """() => [...document.querySelectorAll('#labels text')].map(t => {
               const r = t.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; })""")]


def assert_fitted_and_apart(session, what: str) -> int:
    """The selected section fills the view; its labels' boxes meet neither each other
    nor the view's edge. Returns how many labels are drawn."""
    view = session.page.evaluate("() => { const r = document.getElementById('section')"
                                 ".getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; }")
    curve = session.page.evaluate("() => { const r = document.getElementById('curve')"
                                  ".getBoundingClientRect(); return [r.width, r.height]; }")
    side = min(view[2] - view[0], view[3] - view[1])
    assert 0.6 * side < max(curve) <= side, (what, curve, side)
    boxes = label_boxes(session)
    for i, a in enumerate(boxes):
        assert view[0] <= a[0] and a[2] <= view[2] and view[1] <= a[1] and a[3] <= view[3], (what, a)
        for b in boxes[:i]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (what, a, b)
    return len(boxes)


def test_the_section_view_fits_the_section_and_its_labels_never_overlap(session, spec):
    reloaded(session)
    original = spec.read_text()
    for k, kf in enumerate(keyframes_of(session)):
        if "points" in kf:
            select_keyframe(session, k)
            assert assert_fitted_and_apart(session, f"keyframe {k}") == len(kf["points"])
    # the rolled lip (radius 0.075) is as big on screen as the body (0.8)
    select_keyframe(session, 0)
    lip = session.page.evaluate("() => document.getElementById('curve').getBoundingClientRect().width")
    select_keyframe(session, 5)
    body = session.page.evaluate("() => document.getElementById('curve').getBoundingClientRect().width")
    assert abs(lip - body) < 0.1 * body
    # 48 points with a modulus each: the labels are thinned, never stacked
    n = 48
    t = np.arange(n) * 2 * np.pi / n
    r = 0.5 + 0.08 * np.cos(5 * t)
    points = [[round(float(a), 4), round(float(b), 4)] for a, b in zip(r * np.cos(t), r * np.sin(t))]
    moduli = [round(1.5 + 0.05 * i, 2) for i in range(n)]
    dense = re.sub(r"- \{at: 1.50, .*\}", f"- {{at: 1.50, points: {points}, moduli: {moduli}}}", original)
    assert dense != original
    spec.write_text(dense)
    session.page.wait_for_function(
        "() => window.editorUI.state.values.balloons[0].keyframes[5].points.length === 48", timeout=10_000)
    session.settle()
    select_keyframe(session, 5)
    drawn = assert_fitted_and_apart(session, "48 points")
    assert 16 <= drawn < 48
    hidden = next(i for i in range(n) if session.page.locator(f"#labels text[data-index='{i}']").count() == 0)
    session.page.mouse.click(*session.screen_of(*points[hidden]))  # a selected point's label shows
    session.page.wait_for_function(f"() => window.editorUI.point === {hidden}")
    assert session.page.text_content("#labels text.sel") == f"{hidden} M {moduli[hidden]:g}"
    assert_fitted_and_apart(session, "48 points, one selected")
    spec.write_text(original)
    session.page.wait_for_function(
        "() => window.editorUI.state.values.balloons[0].keyframes[5].points.length === 4", timeout=10_000)
    session.settle()


def test_screenshot(session, tmp_path):
    """The README's picture (``make editor-screenshot`` writes docs/editor.png)."""
    page = session.page
    page.click("#reload")                                      # clears the banner
    session.settle()
    select_keyframe(session, 5)
    page.uncheck("#wire")
    page.evaluate("() => { const f = document.getElementById('frame'); f.value = 36;"
                  " f.dispatchEvent(new Event('input')); }")
    session.settle()
    x, y = session.screen_of(0.0, 0.8)
    page.mouse.click(x, y)                                     # select point 1: its modulus shows
    page.wait_for_function("() => window.editorUI.point === 1")
    page.mouse.click(*centre(session, "#tracks .bar[data-track='0']"))   # the track's form shows
    page.wait_for_function("() => window.editorUI.track === 0")
    from povballoon.render.povray import povray_path
    if povray_path() is not None:
        page.click("#render")
        page.wait_for_function("() => /frame 36: /.test(document.getElementById('render-info').textContent)",
                               timeout=60_000)
    session.settle()
    target = Path(os.environ.get("POVBALLOON_EDITOR_SCREENSHOT", tmp_path / "editor.png"))
    page.screenshot(path=str(target))
    from PIL import Image
    img = Image.open(target).convert("RGB")
    assert img.size == (1280, 760)
    assert len(img.resize((64, 38)).getcolors(maxcolors=1 << 16)) > 50     # not a blank page


PINCH = Path(__file__).resolve().parent / "fixtures" / "good" / "editor_pinch.yaml"

#: pixels of the 3-D canvas by what they show: a finger (its skin colour, any shade), the floor
COUNT_PIXELS = """() => {
    const c = document.getElementById('view3d'), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let finger = 0, floor = 0;
    for (let i = 0; i < d.length; i += 4) {
        const r = d[i], g = d[i + 1], b = d[i + 2];
        if (r > 60 && Math.abs(g / r - 0.79) < 0.04 && Math.abs(b / r - 0.66) < 0.05) finger++;
        if (Math.abs(r - 119) < 8 && Math.abs(g - 134) < 8 && Math.abs(b - 152) < 8) floor++;
    }
    return {finger, floor};
}"""


def show_frame(session, frame: int) -> None:
    session.page.evaluate(f"() => {{ const f = document.getElementById('frame'); f.value = {frame};"
                          " f.dispatchEvent(new Event('input')); }")
    session.page.wait_for_function(f"() => (window.editorUI.meshVersion || '').endsWith(':{frame}')",
                                   timeout=120_000)
    session.settle()


def test_the_3d_view_draws_the_fingers_and_the_floor_and_tells_the_gas(session, tmp_path):
    """The page shows the server's gas (which is `report`'s: test_editor_server) and draws the
    fingers the frame has."""
    spec = tmp_path / "pinch.yaml"
    shutil.copy(PINCH, spec)
    s = EditorSession(spec, beside=session)

    def shown_and_served(frame):
        text = s.page.text_content("#gas")
        m = re.fullmatch(r"red: volume ([0-9.e+-]+) \(([0-9.]+) × rest\) · pressure ([0-9.e+-]+)", text)
        assert m, text
        served = s.page.evaluate(f"async () => (await call('GET', '/api/mesh?frame={frame}')).data")
        gas = served["balloons"][0]["gas"]
        assert float(m.group(1)) == pytest.approx(gas["volume"], rel=1e-3)
        assert float(m.group(2)) == pytest.approx(gas["volume_ratio"], abs=5e-4)
        assert float(m.group(3)) == pytest.approx(gas["pressure"], rel=1e-3)
        return gas, served["fingers"]
    try:
        s.open()
        show_frame(s, 3)                                        # blown up, no finger yet
        before = s.page.evaluate(COUNT_PIXELS)
        gas3, fingers3 = shown_and_served(3)
        show_frame(s, 6)                                        # pinched by two fingers
        after = s.page.evaluate(COUNT_PIXELS)
        gas6, fingers6 = shown_and_served(6)
        assert (len(fingers3), len(fingers6)) == (0, 2)
        assert before["finger"] < 20 < 1000 < after["finger"], (before, after)
        assert before["floor"] > 5000 and after["floor"] > 5000
        assert gas6["pressure"] > gas3["pressure"] > 0
        assert s.errors == []
    finally:
        s.close()


TWIST = Path(__file__).resolve().parent / "fixtures" / "good" / "editor_twist.yaml"
#: the tube strip's joints: their bubble track, screen x and state
JOINTS = """() => [...document.querySelectorAll('#tube line.joint')].map((l) => ({
    track: +l.dataset.track, x: l.getBoundingClientRect().left + l.getBoundingClientRect().width / 2,
    state: l.getAttribute('class').split(' ')[1]}))"""
#: the screen point a share WHERE along the lock's arc
ARC_AT = """() => { const p = document.querySelector('#tube path.lock'), m = p.getScreenCTM();
    const q = p.getPointAtLength(p.getTotalLength() * WHERE);
    return [m.a * q.x + m.c * q.y + m.e, m.b * q.x + m.d * q.y + m.f]; }"""


def test_the_tube_strip_shows_a_modelling_balloons_joints_bubbles_and_locks(session, tmp_path):
    """A modelling balloon's twists on the timeline (issue 23 item 5): its joints along the tube
    from the neck, dashed before their twist, numbered once shut (the numbers its locks count), a
    lock an arc between the two joints it means, each bubble's pressure the served chambers';
    click a lock to select it, drag a joint to move its twist along the tube (one undo step)."""
    spec = tmp_path / "twist.yaml"
    shutil.copy(TWIST, spec)
    s = EditorSession(spec, beside=session)
    try:
        s.open()
        s.settle()
        assert s.page.is_visible("#tube")
        joints = s.page.evaluate(JOINTS)
        assert [j["track"] for j in joints] == [1, 2, 3]                # bubbles at 0.06, 0.12, 0.18
        assert [j["state"] for j in joints] == ["ahead"] * 3           # frame 1: nothing twisted yet
        xs = [j["x"] for j in joints]
        assert xs[0] < xs[1] < xs[2] and xs[1] - xs[0] == pytest.approx(xs[2] - xs[1], abs=1.0)
        ends = s.page.evaluate(ARC_AT.replace("WHERE", "0")), s.page.evaluate(ARC_AT.replace("WHERE", "1"))
        assert [e[0] for e in ends] == pytest.approx([xs[0], xs[2]], abs=1.5)          # joints 1 and 3
        s.page.mouse.click(*s.page.evaluate(ARC_AT.replace("WHERE", "0.5")))
        s.page.wait_for_function("() => window.editorUI.track === 4")              # the lock's track
        grip = centre(s, "#tube rect.grip[data-track='2']")
        s.drag(grip, (grip[0] + 40, grip[1]))
        s.settle()
        moved = s.state()["values"]["timeline"][2]["at"]
        step = (xs[2] - xs[1]) / 0.06                                  # pixels per storyboard unit
        assert moved == pytest.approx(0.12 + 40 / step, abs=1.5e-3)
        assert s.page.evaluate(JOINTS)[1]["x"] == pytest.approx(grip[0] + 40, abs=2.5)
        assert s.page.evaluate("() => window.editorUI.track") == 2
        s.page.click("#undo")                                          # the whole drag is one step
        s.settle()
        assert s.state()["values"]["timeline"][2]["at"] == 0.12
        # frame 13: the first twist shut (numbered 1), the second being pinched, the third ahead; the
        # gas parted in three bubbles, their pressures the frame's chambers, from the neck
        show_frame(s, 13)
        assert [j["state"] for j in s.page.evaluate(JOINTS)] == ["shut", "pinching", "ahead"]
        assert s.page.evaluate("() => [...document.querySelectorAll('#tube text.number')].map((t) => t.textContent)") == ["1"]
        served = s.page.evaluate("async () => (await call('GET', '/api/mesh?frame=13')).data")
        chambers = served["balloons"][0]["gas"]["chambers"]
        shown = s.page.evaluate("() => [...document.querySelectorAll('#tube text.pressure')].map((t) => +t.textContent)")
        assert len(chambers) == len(shown) == 3
        assert shown == pytest.approx([c["pressure"] for c in chambers], rel=5e-3)
        assert s.errors == []
    finally:
        s.close()


COUNT_DRAWN = """() => {
    const c = document.getElementById('view3d'), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const columns = new Array(c.width).fill(false);
    let wire = 0;
    for (let i = 0; i < d.length; i += 4) {
        const r = d[i], g = d[i + 1], b = d[i + 2];
        if (r > g + 40 && r > b + 40) columns[(i / 4) % c.width] = true;   // the balloons' red skin
        if (b > r + 30 && b > g + 20) wire++;                              // the target's blue wire
    }
    let blobs = 0;                                 // runs of columns with skin in them
    columns.forEach((on, x) => { if (on && !columns[x - 1]) blobs++; });
    return {blobs, wire};
}"""


def test_the_design_target_shows_beside_the_designed_balloon(session, tmp_path):
    """A designed storyboard gets the "design target" box; ticked, the view goes to the last
    frame and draws the target beside the balloon (two red shapes apart), or over it as a blue
    wire, and says the server's misfit; unticked, the wire goes."""
    from design_targets import designed_first_guess

    assert session.page.eval_on_selector("#target-row", "e => e.hidden")          # puff.yaml: not designed
    _, designed = designed_first_guess(tmp_path)
    s = EditorSession(designed, beside=session)
    try:
        s.open()
        page = s.page
        assert not page.eval_on_selector("#target-row", "e => e.hidden")
        show_frame(s, 3)
        alone = page.evaluate(COUNT_DRAWN)
        page.check("#target")
        page.wait_for_function("() => !window.editorBusy() && document.getElementById('target-info')"
                               ".textContent.includes('RMS')", timeout=120_000)
        beside = page.evaluate(COUNT_DRAWN)
        served = page.evaluate("async () => (await call('GET', '/api/target')).data")
        match = served["match"]
        assert page.text_content("#target-info") == (
            f"targets/egg.yaml: frame 3 within RMS {100 * match['rms']:.2f}%, max {100 * match['max']:.2f}% "
            "of its size" + ("" if match["within"] else " (beyond the design's 1.00% / 3.00%)"))
        assert (page.get_attribute("#target-info", "class") == "bad") == (not match["within"])
        # the target is drawn beside: the view widens to take both, and shows about twice the skin
        # the target beside: two balloons side by side, with a gap between them
        assert (alone["blobs"], beside["blobs"], beside["wire"]) == (1, 2, 0), (alone, beside)
        page.select_option("#target-mode", "over")
        over = page.evaluate(COUNT_DRAWN)
        assert over["blobs"] == 1 and over["wire"] > 500 and page.evaluate("() => view3d.wireDrawn") > 0, over
        page.uncheck("#target")
        s.settle()
        assert page.evaluate(COUNT_DRAWN)["wire"] == 0 and page.text_content("#target-info") == ""
        assert s.errors == []
    finally:
        s.close()


def test_no_request_left_127_0_0_1(session):
    assert session.requests, "no requests recorded"
    outside = [u for u in session.requests if not u.startswith(session.origin)]
    assert outside == []
    assert session.errors == []
