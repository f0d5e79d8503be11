"""Independent balloons' membrane chains solved in processes (scene/parallel.py): the frames
are byte-identical to a serial solve's, and the parallel pass is what solved them."""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np
import pytest

from povballoon.errors import SolveError
from povballoon.pipeline import compile_frames
from povballoon.render import farm_chains
from povballoon.scene import parallel
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads
from povballoon.workspace import Workspace

from test_workspace import Recorder

TWO = """\
version: 1
output: {width: 48, height: 36, frames: 4, fps: 4}
camera: {location: [0, 0, -7], look_at: [0, 0, 0], angle: 40}
balloons:
  - id: left
    axis: {base: [-1.3, -1, 0], direction: [0, 1, 0]}
    resolution: {around: 24, along: 16}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}
      - {at: 2.0, pole: true}
  - id: right
    axis: {base: [1.3, -1, 0], direction: [0, 1, 0]}
    resolution: {around: 24, along: 16}
    physics: {model: mooney-rivlin, shear_modulus: 1.5, alpha: 0.1, thickness: 0.012}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.8, points: [[0.8, 0], [0, 0.9], [-0.8, 0], [0, -0.9]]}
      - {at: 1.9, pole: true}
  - id: plain
    axis: {base: [0, 1.2, 0], direction: [0, 1, 0]}
    resolution: {around: 16, along: 10}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 1.0, pole: true}
timeline:
  - {balloon: left, action: inflate, frames: [1, 4], volume: [1, 2.5]}
  - {balloon: right, action: inflate, frames: [1, 4], volume: [1, 1.8]}
"""


def _frames(tmp_path, name: str, workers: int) -> tuple[list[bytes], Workspace]:
    ws = Workspace(out_dir=tmp_path / name)
    ws.use(loads(TWO))
    told = []
    ws.rehearse([1, 2, 3, 4], workers=workers, on_frame=told.append)
    assert told == [1, 2, 3, 4]
    paths = ws.compile([1, 2, 3, 4])
    return [p.read_bytes() for p in paths], ws


def test_independent_chains_solved_in_processes_give_the_serial_frames(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache-serial"))
    serial, ws_serial = _frames(tmp_path, "serial", workers=1)
    assert ws_serial.cache.made["equilibria"] == 8              # 2 balloons x frames 1-4

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache-parallel"))
    side_by_side, ws_parallel = _frames(tmp_path, "parallel", workers=2)
    assert ws_parallel.cache.made["equilibria"] == 0            # the processes solved every frame
    assert side_by_side == serial                               # byte-identical .pov text
    for balloon in ws_serial.storyboard.balloons[:2]:
        a = ws_serial.builder.equilibrium(balloon, 4)
        b = ws_parallel.builder.equilibrium(balloon, 4)
        assert np.array_equal(a.x, b.x) and a.pressure == b.pressure


def test_joined_balloons_are_one_group():
    """A join's flow reads both balloons' states: their chains are solved in one process."""
    assert parallel.groups(loads(TWO)) == [("left",), ("right",)]
    joined = TWO.replace("frames: [1, 4], volume: [1, 2.5]", "frames: [1, 2], volume: [1, 2.5]").replace(
        "frames: [1, 4], volume: [1, 1.8]", "frames: [1, 2], volume: [1, 1.8]")
    joined += "  - {action: join, balloons: [left, right], frames: [3, 4], conductance: 50}\n"
    assert parallel.groups(loads(joined)) == [("left", "right")]


def _waited(chains: parallel.Chains, balloon_id: str, frame: int, seconds: float = 20.0) -> bool:
    """chains.wait(balloon_id, frame) returned within ``seconds``."""
    waiter = threading.Thread(target=chains.wait, args=(balloon_id, frame), daemon=True)
    waiter.start()
    waiter.join(seconds)
    return not waiter.is_alive()


def test_a_group_s_frames_are_read_as_its_process_stores_them_and_a_stop_ends_it():
    """Chains.wait returns at a process's word that it has stored a frame, while it goes on
    solving (a streamed render starts on frame 1 then, not after every group's last frame);
    close(stop=True), after a failure or an interrupt, ends the processes still running and
    starts none of those waiting for a worker; a group whose process ended is not waited for."""
    # a process that reads its task, stores frame 1 and is slow to go on
    slow = [sys.executable, "-c", "import sys, time; sys.stdin.buffer.read(); print(1, flush=True); time.sleep(120)"]
    chains = parallel.Chains([(("a", "b"), b"task"), (("c",), b"task")], slow, dict(os.environ), workers=1)
    assert _waited(chains, "b", 1)
    running = list(chains._running)
    assert len(running) == 1 and running[0].poll() is None          # still solving; "c" waits its turn
    assert not _waited(chains, "a", 2, seconds=0.5)
    start = time.monotonic()
    chains.close(stop=True)
    assert time.monotonic() - start < 20.0
    assert running[0].poll() is not None and len(chains._running) == 1   # "c" never started
    # a group that ended short of a frame: the caller solves it itself (and fails where it failed)
    ended = parallel.Chains([(("a",), b"task")], [sys.executable, "-c", "import sys; sys.stdin.buffer.read()"],
                            dict(os.environ), workers=1)
    assert _waited(ended, "a", 3)
    ended.close()


def test_a_streamed_render_of_independent_balloons_reads_what_their_processes_stored(tmp_path, monkeypatch):
    """render streams over the processes: every frame rendered, no state solved in this
    process, and the scenes the bytes of a compile that solved every frame first."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    out = tmp_path / "out"
    ws = Workspace(out_dir=out)
    ws.use(loads(TWO))
    assert ws._to_solve([1, 2, 3, 4])
    log: list = []
    report = ws.render(backend=Recorder(log, out, threading.Event()), assemble=False, jobs=2)
    assert report.rendered == [1, 2, 3, 4] and [e[1] for e in log] == [1, 2, 3, 4]
    assert ws.cache.made["equilibria"] == 0
    fresh = tmp_path / "fresh"
    compile_frames(ws.storyboard, fresh, [1, 2, 3, 4], FrameBuilder(ws.storyboard))
    for f in range(1, 5):
        name = f"frame_{f:04d}.pov"
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name


@pytest.fixture(scope="module")
def farm():
    """A Dask client of a two-worker local cluster (processes: no memory shared with this one)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        yield client


def _watched(monkeypatch) -> list:
    """The FarmChains started from now on, each told ``first_let_go``: how many chunks were in
    when the last wait for frame 1 returned."""
    made: list = []

    class Watched(farm_chains.FarmChains):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.first_let_go = None
            made.append(self)

        def wait(self, balloon_id, frame):
            super().wait(balloon_id, frame)
            if frame == 1:
                self.first_let_go = self.collected

    monkeypatch.setattr(farm_chains, "FarmChains", Watched)
    return made


@pytest.mark.povray
def test_with_a_farm_the_chains_are_solved_there_in_chunks_and_stream_back(farm, tmp_path, monkeypatch):
    """render on a Dask cluster: the balloons' chains are the farm's tasks (one frame a chunk
    here), whose states come back as bytes into this process's stores -- nothing solved here,
    no frame solved twice there, frame 1 let go before the last chunk is in, and the scenes the
    bytes of a compile that solved every frame in this process; after an edit, the farm goes on
    from the states stored here."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(farm_chains, "CHUNK", 1)
    made = _watched(monkeypatch)
    out = tmp_path / "out"
    ws = Workspace(out_dir=out)
    ws.use(loads(TWO))
    report = ws.render(scheduler=farm.scheduler.address, assemble=False)      # as `render --scheduler`
    assert report.rendered == [1, 2, 3, 4]
    (chains,) = made
    assert ws.cache.made["equilibria"] == 0                     # this process solved nothing
    assert chains.made["equilibria"] == 8                       # the farm: 2 balloons x 4 frames, once each
    assert chains.collected == 8 and chains.first_let_go < 8
    fresh = tmp_path / "fresh"
    compile_frames(ws.storyboard, fresh, [1, 2, 3, 4], FrameBuilder(ws.storyboard))
    for f in range(1, 5):
        name = f"frame_{f:04d}.pov"
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name
    # an edit of the right balloon's volume from frame 2 on: the farm goes on from its stored
    # frame 1 (3 equilibria), the left balloon's states are all at hand (none)
    edited = TWO.replace("volume: [1, 1.8]", "volume: [1, 2.0]")
    ws.use(loads(edited))
    report = ws.render(scheduler=farm.scheduler.address, assemble=False)
    assert report.rendered == [2, 3, 4] and len(made) == 2          # frame 1 as it was
    assert ws.cache.made["equilibria"] == 0 and made[1].made["equilibria"] == 3
    compile_frames(ws.storyboard, fresh, [1, 2, 3, 4], FrameBuilder(ws.storyboard))
    for f in range(1, 5):
        name = f"frame_{f:04d}.pov"
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name


def test_a_chain_that_fails_on_the_farm_fails_here_at_its_place(farm, tmp_path, monkeypatch):
    """A Gent skin that locks at frame 3: the farm's chunk stops there with frames 1-2 solved
    (the chunks after it start nothing); this process reads those and meets the failure itself,
    the located error a serial solve gives."""
    from test_workspace import LOCKS

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(farm_chains, "CHUNK", 2)
    made = _watched(monkeypatch)
    ws = Workspace(out_dir=tmp_path / "out")
    ws.use(loads(LOCKS))
    with pytest.raises(SolveError) as failed:
        ws.rehearse([1, 2, 3, 4, 5, 6], farm=farm)
    assert failed.value.path == "timeline[0].volume" and "frame 3" in str(failed.value)
    (chains,) = made
    assert chains.made["equilibria"] == 2 and ws.cache.made["equilibria"] == 0
    # frames 1-2 are stored here now: the next pass's first task goes on from their bytes
    again = Workspace(out_dir=tmp_path / "out")
    again.use(loads(LOCKS))
    with pytest.raises(SolveError) as failed:
        again.rehearse([1, 2, 3, 4, 5, 6], farm=farm)
    assert failed.value.path == "timeline[0].volume" and "frame 3" in str(failed.value)
    assert len(made) == 2 and made[1].made["equilibria"] == 0 and made[1].made["membrane"] == 1
    assert again.cache.made["equilibria"] == 0


def test_a_farm_whose_workers_would_make_other_bits_does_not_solve(farm, monkeypatch):
    """Workers with other code or another factorisation than this process's: the chains are
    solved here (their states would not be the bits this process's stores promise)."""
    client, own = farm_chains._farm_client(farm)
    assert client is farm and not own
    monkeypatch.setattr("povballoon.render.cache.code_fingerprint", lambda: "another povballoon")
    assert farm_chains._farm_client(farm) == (None, False)


def test_a_chain_cut_into_chunks_stores_the_bytes_of_one_run():
    """solve_chunk, the farm's task, in this process: frames 1-2 and then 3-4 from the first
    chunk's answer (its states as bytes, as the farm hands them over) write the very entries
    one run over 1-4 writes, byte for byte, and the second chunk solves only its own frames."""
    board = loads(TWO)
    whole = farm_chains.solve_chunk(board, ("left", "right"), 1, 4, None)
    first = farm_chains.solve_chunk(board, ("left", "right"), 1, 2, None)
    second = farm_chains.solve_chunk(board, ("left", "right"), 3, 4, first)
    assert whole[0] == 4 and first[0] == 2 and second[0] == 4
    assert second[2]["equilibria"] == 4                         # 2 balloons x frames 3-4
    assert whole[1] == {**first[1], **second[1]}
