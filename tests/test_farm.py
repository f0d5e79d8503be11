"""Rendering on a Dask cluster: bytes in, PNG bytes out, same pictures, same cache."""

from __future__ import annotations

import pytest

from povballoon.render.farm import _safe_relative, render_scene
from povballoon.pipeline import render_frames
from povballoon.render.backend import LocalBackend, RenderPlan
from povballoon.render.povray import RenderSettings
from povballoon.storyboard import load

from render_helpers import STRIP

distributed = pytest.importorskip("distributed")


def test_scene_names_cannot_leave_the_scene_folder():
    assert str(_safe_relative("tex/decal.png")) == "tex/decal.png"
    for bad in ("/etc/passwd", "../x.inc", "a/../../x"):
        with pytest.raises(ValueError):
            _safe_relative(bad)


@pytest.mark.povray
def test_worker_task_reports_povray_errors_as_data():
    png, stats, error, lines = render_scene("frame_0001.pov", b"sphere { 0, 1 pigment { rgb 1 }\n", {},
                                            RenderSettings(8, 8, None, threads=1))
    assert png is None and stats is None
    assert "POV-Ray failed" in error and any("Parse Error" in line for line in lines)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        yield cluster


@pytest.mark.povray
def test_dask_backend_gives_the_local_bytes_and_shares_the_cache(cluster, tmp_path):
    board = load(STRIP)
    local_dir, farm_dir = tmp_path / "local", tmp_path / "farm"
    local = render_frames(board, local_dir, backend=LocalBackend(RenderPlan(cores=1, processes=2)))
    farm = render_frames(board, farm_dir, scheduler=cluster.scheduler_address)
    assert farm.rendered == local.rendered == [1, 2, 3, 4, 5, 6]
    assert "2 worker(s)" in farm.backend
    for f in range(1, 7):
        name = f"frame_{f:04d}.png"
        assert (farm_dir / name).read_bytes() == (local_dir / name).read_bytes()
    assert (farm_dir / "animation.gif").read_bytes() == (local_dir / "animation.gif").read_bytes()
    # the manifest made on the farm is good locally: nothing to render
    again = render_frames(board, farm_dir, backend=LocalBackend(RenderPlan(cores=1, processes=2)))
    assert again.rendered == [] and again.cached == [1, 2, 3, 4, 5, 6]
    # and the other way round
    again = render_frames(board, local_dir, scheduler=cluster.scheduler_address)
    assert again.rendered == []


@pytest.mark.povray
def test_a_membrane_balloon_renders_the_same_bytes_on_the_farm(cluster, tmp_path):
    """The client solves the membrane (frames in order, each once) and sends scenes; the
    workers only render them: the farm's PNGs are the local ones."""
    from povballoon.storyboard import loads
    from test_physics_downstream import spec

    board = loads(spec(volume=6))
    local_dir, farm_dir = tmp_path / "local", tmp_path / "farm"
    local = render_frames(board, local_dir, backend=LocalBackend(RenderPlan(cores=1, processes=2)))
    farm = render_frames(board, farm_dir, scheduler=cluster.scheduler_address)
    assert farm.rendered == local.rendered == [1, 2, 3, 4]
    for f in range(1, 5):
        for suffix in (".pov", ".png"):
            name = f"frame_{f:04d}{suffix}"
            assert (farm_dir / name).read_bytes() == (local_dir / name).read_bytes(), name
    assert (local_dir / "frame_0004.png").read_bytes() != (local_dir / "frame_0001.png").read_bytes()


@pytest.mark.povray
def test_a_streamed_render_on_the_farm_gives_the_local_bytes(cluster, tmp_path, monkeypatch):
    """Through the workspace the client solves the membrane frame by frame and sends each
    frame's scene as soon as its state exists (workspace.py: the render streams, into a
    staging folder committed at the end): the same scenes and PNGs as a local render that
    solved every frame first."""
    from povballoon.storyboard import loads
    from povballoon.workspace import Workspace
    from test_physics_downstream import spec

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    board = loads(spec(volume=6))
    local_dir, farm_dir = tmp_path / "local", tmp_path / "farm"
    render_frames(board, local_dir, backend=LocalBackend(RenderPlan(cores=1, processes=2)))
    ws = Workspace(out_dir=farm_dir)
    ws.use(board)
    assert ws._to_solve([1, 2, 3, 4])                       # nothing solved yet: it streams
    farm = ws.render(scheduler=cluster.scheduler_address)
    assert farm.rendered == [1, 2, 3, 4] and farm.pngs[0] == farm_dir / "frame_0001.png"
    for f in range(1, 5):
        for suffix in (".pov", ".png"):
            name = f"frame_{f:04d}{suffix}"
            assert (farm_dir / name).read_bytes() == (local_dir / name).read_bytes(), name
    assert (farm_dir / "animation.gif").read_bytes() == (local_dir / "animation.gif").read_bytes()
