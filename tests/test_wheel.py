"""Installed from its wheel, povballoon compiles and renders (not only from a checkout).

The wheel is built from this checkout, installed without dependencies into a
fresh virtualenv whose only other packages are the test venv's site-packages
(added as a plain path, so the checkout's editable install is *not* seen), and
run from a folder outside the checkout: the templates must come out of the
installed package.  (Regression: the templates folder was a namespace package
and a ``MultiplexedPath`` is not a directory name, so every compile failed.)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The ``povballoon`` console script of a fresh venv holding only the wheel."""
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    # build from a copy: a build must not leave build/ or *.egg-info in the checkout
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "out", "build", "dist", "*.egg-info",
                                                             "__pycache__", ".pytest_cache", ".hypothesis", "node_modules"))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(work / "dist"), str(src)],
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-3000:]
    wheel = next((work / "dist").glob("povballoon-*.whl"))
    with zipfile.ZipFile(wheel) as zf:
        assert "povballoon/templates/frame.pov.j2" in zf.namelist()
        assert "povballoon/editor/static/editor.js" in zf.namelist()
        # every module of the checkout's package (pyproject.toml lists the packages by name:
        # a new folder left out of that list imports in the checkout and fails installed)
        modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "povballoon").rglob("*.py")}
        missing = sorted(modules - set(zf.namelist()))
        assert not missing, f"not in the wheel (add their packages to pyproject.toml): {missing}"

    env_dir = work / "venv"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    # the test venv's third-party packages, as a plain path: its .pth files (the
    # editable install of this checkout among them) are not processed
    (Path(purelib) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    installed = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                                "-q", str(wheel)], capture_output=True, text=True)
    if installed.returncode != 0 and "no such option: --python" in installed.stderr:
        installed = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                                    "--target", purelib, str(wheel)], capture_output=True, text=True)
    assert installed.returncode == 0, installed.stderr[-3000:]
    script = env_dir / "bin" / "povballoon"
    if not script.exists():           # pip --target writes no console script
        script.write_text(f"#!{python}\nfrom povballoon.cli import main\nraise SystemExit(main())\n")
        script.chmod(0o755)
    where = subprocess.run([str(python), "-I", "-c", "import povballoon; print(povballoon.__file__)"],
                           capture_output=True, text=True, cwd=work, check=True).stdout
    assert where.startswith(purelib), f"imported from {where!r}, not from the wheel in {purelib}"
    return script


def _run(script: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return subprocess.run([str(script), *args], capture_output=True, text=True, cwd=cwd, env=env)


def test_the_installed_wheel_compiles_like_the_checkout(installed, tmp_path):
    from povballoon.scene.build import FrameBuilder
    from povballoon.storyboard import load

    spec = ROOT / "tests" / "fixtures" / "render" / "strip.yaml"
    result = _run(installed, "compile", str(spec), "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    expected = FrameBuilder(load(spec)).frame_pov(3)
    assert (tmp_path / "out" / "frame_0003.pov").read_text(encoding="utf-8") == expected


@pytest.mark.povray
def test_the_installed_wheel_renders_a_frame(installed, tmp_path):
    spec = ROOT / "tests" / "fixtures" / "render" / "strip.yaml"
    result = _run(installed, "render", str(spec), "-o", str(tmp_path / "out"), "--frames", "2", "--quiet",
                  cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    from PIL import Image
    with Image.open(tmp_path / "out" / "frame_0002.png") as image:
        assert image.size == (32, 24)
        # the balloon is there: red pixels in the middle, the blue background at the corner
        r, g, b = image.convert("RGB").getpixel((16, 12))
        assert r > 2 * b and r > 2 * g
        r, g, b = image.convert("RGB").getpixel((0, 0))
        assert b > r


def test_the_installed_wheel_serves_the_editor_page(installed, tmp_path):
    """The page's files come out of the installed package (povballoon/editor/static)."""
    import http.client
    import re
    import signal

    spec = tmp_path / "strip.yaml"
    shutil.copy(ROOT / "tests" / "fixtures" / "render" / "strip.yaml", spec)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    proc = subprocess.Popen([str(installed), "edit", str(spec), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    try:
        m = re.match(r"povballoon editor: http://127\.0\.0\.1:([0-9]+)/\?token=(\S+)", proc.stdout.readline())
        assert m
        for path in ("/", "/static/editor.js", "/static/view3d.js", "/static/editor.css"):
            conn = http.client.HTTPConnection("127.0.0.1", int(m.group(1)), timeout=10)
            conn.request("GET", path, headers={"X-Povballoon-Token": m.group(2)})
            response = conn.getresponse()
            assert response.status == 200 and len(response.read()) > 500, path
            conn.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
