"""Real POV-Ray renders at tiny sizes, checked by their pixels; POV-Ray failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from povballoon.cli import main
from povballoon.errors import RenderError
from povballoon.render.povray import RenderSettings, render_frame

TINY = Path(__file__).parent / "fixtures" / "good" / "tiny.yaml"


@pytest.mark.povray
def test_tiny_render_has_balloon_at_centre_and_background_at_corner(tmp_path):
    assert main(["render", str(TINY), "-o", str(tmp_path), "--frames", "2", "--jobs", "1"]) == 0
    png = tmp_path / "frame_0002.png"
    pixels = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert pixels.shape == (24, 32, 3)
    # background colour [0.2, 0.6, 0.9] is sRGB: exactly these bytes in the picture
    np.testing.assert_allclose(pixels[0, 0], [51, 153, 230], atol=2)
    r, g, b = pixels[12, 16]
    assert r > 90 and r > 2.5 * g and r > 2.5 * b, (r, g, b)
    assert not list(tmp_path.glob(".*partial*"))


@pytest.mark.povray
def test_povray_parse_error_is_reported_with_its_lines(tmp_path):
    pov = tmp_path / "frame_0001.pov"
    pov.write_text("#version 3.7;\nsphere { 0, 1 pigment { color rgb 1 }\n")
    with pytest.raises(RenderError) as info:
        render_frame(pov, tmp_path / "frame_0001.png", RenderSettings(8, 8, None), frame=1)
    message = str(info.value)
    assert "frame 1" in message and str(pov) in message
    assert "Parse Error" in message
    assert not (tmp_path / "frame_0001.png").exists()


def test_missing_povray_is_a_clear_message(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("POVBALLOON_POVRAY", "no-such-povray-binary")
    assert main(["render", str(TINY), "-o", str(tmp_path), "--frames", "1"]) == 1
    err = capsys.readouterr().err
    assert "POV-Ray is not installed" in err and "apt-get install povray" in err
    assert "Traceback" not in err
