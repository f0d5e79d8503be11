"""`povballoon report`: a balloon's gas, pressure and stretch per frame (docs/contract.md#membrane-physics).

CSV on stdout, header ``frame,volume_ratio,pressure,max_stretch`` (under
``scene.dynamics`` ``,cx,cy,cz,speed`` after it: the centroid of the balloon's
vertices in storyboard units and its speed in units per second), one row per
frame of the storyboard:

* a balloon with membrane ``physics``: the solved equilibrium — the enclosed
  volume over the rest shape's, the gauge pressure (the volume constraint's
  Lagrange multiplier, in the units of ``shear_modulus``) and the largest
  principal stretch of any element;
* a balloon on the thesis' atan law: the puff track's normalised pressure P,
  the measured volume of its skin (fill, puff, twist, squash) over the rest
  shape's, and the largest local linear stretch (the burst criterion's).

From the frame a balloon bursts (the frame that shows the pop) on there is
no balloon: its rows say the frame and leave the other columns empty (read
as NaN by numpy, pandas and spreadsheets); the last intact row is the state
it burst from.  ``--plot FILE.png`` draws pressure against volume ratio with
matplotlib, with the closed-form thin-sphere curve of the balloon's law for
comparison (H/R of the sphere with the rest volume and the mean rest thickness), and
the rows of any balloon a join connects it to (the other side of the flow).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..deform._mesh import surface_volume
from ..deform.stretch import vertex_stretch
from ..scene.build import FrameBuilder
from ..storyboard.model import Balloon, JoinTrack, Storyboard

HEADER = "frame,volume_ratio,pressure,max_stretch"
#: under ``scene.dynamics``: the centroid (storyboard units) and its speed (units per second) too
MOTION_HEADER = HEADER + ",cx,cy,cz,speed"


@dataclass(frozen=True)
class Row:
    """One frame's row; ``chambers``: a modelling balloon's (pressure, volume ratio) per sealed
    chamber, counted from the neck (``header(n)``'s last columns; empty where fewer are sealed)."""

    frame: int
    volume_ratio: float
    pressure: float
    max_stretch: float
    chambers: tuple[tuple[float, float], ...] | None = None
    centroid: tuple[float, float, float] | None = None     # under dynamics: the vertices' mean
    speed: float | None = None                            # and its speed, units per second

    def csv(self, chambers: int = 0) -> str:
        motion = self.centroid is not None
        if self.burst:
            return f"{self.frame},,," + ",,,," * motion + "," * (2 * chambers)
        out = f"{self.frame},{self.volume_ratio:.6f},{self.pressure:.9g},{self.max_stretch:.6f}"
        if motion:
            cx, cy, cz = self.centroid
            out += f",{cx:.6f},{cy:.6f},{cz:.6f},{self.speed:.6f}"
        have = self.chambers or ()
        for i in range(chambers):
            out += f",{have[i][0]:.9g},{have[i][1]:.6f}" if i < len(have) else ",,"
        return out

    @property
    def burst(self) -> bool:
        """No balloon at this frame (it has burst): the values are NaN."""
        return bool(np.isnan(self.volume_ratio))


def report_rows(storyboard: Storyboard, balloon_id: str, builder: FrameBuilder | None = None) -> list[Row]:
    builder = builder or FrameBuilder(storyboard)
    balloon = next(b for b in storyboard.balloons if b.id == balloon_id)
    burst = builder.burst(balloon)
    motion = storyboard.scene.dynamics is not None and balloon.modelling is None
    gone = Row(0, float("nan"), float("nan"), float("nan"), centroid=(float("nan"),) * 3 if motion else None,
               speed=float("nan") if motion else None)
    return [replace(gone, frame=frame) if burst is not None and frame >= burst.frame
            else report_row(builder, balloon, frame)
            for frame in range(1, storyboard.output.frames + 1)]


def report_row(builder: FrameBuilder, balloon: Balloon, frame: int) -> Row:
    """The row of a frame the balloon is intact at (the editor shows it at the frame it is on;
    the caller knows the burst, which under physics takes solving every frame to find)."""
    if balloon.modelling is not None:
        twisted = builder.twisted(balloon)
        at = builder.twisted_frame(balloon, frame)
        rest = twisted.rest_volume
        stretch = float(np.max(twisted.principal_stretches(at)))
        return Row(frame, float(sum(at.gas)) / rest, float(at.pressures[0]), stretch,
                   tuple((float(p), float(v) / rest) for p, v in zip(at.pressures, at.state.volumes)))
    if builder.storyboard.scene.dynamics is not None:
        return _motion_row(builder, balloon, frame)
    if balloon.physics is not None and builder.state(balloon, frame).fill >= 1.0:
        physics = builder.physics(balloon)
        eq = builder.membrane_state(balloon, frame)
        return Row(frame, eq.volume / physics.rest_volume, eq.pressure, builder.max_stretch(balloon, frame))
    rest = builder.rest_surface(balloon)
    skin = builder.intact_skin(balloon, frame)
    pressure = builder.state(balloon, frame).pressure
    return Row(frame, surface_volume(skin) / surface_volume(rest), pressure,
               float(np.max(vertex_stretch(rest, skin))))


def _motion_row(builder: FrameBuilder, balloon: Balloon, frame: int) -> Row:
    """A row under ``scene.dynamics``: a moving balloon's own state (pressure in Pa), or a still
    one's skin (its centroid's speed from the frames either side)."""
    if builder.moves(balloon):
        system = builder.motion_system()
        state = builder.motion_at(frame)
        physics = builder.physics(balloon)
        x = system.positions(state, balloon.id)
        centroid, velocity = system.centroid(state, balloon.id)
        stretch = float(physics.membrane.principal_stretches(x)[:, 0].max())
        return Row(frame, physics.membrane.volume(x) / physics.rest_volume, system.pressure(state, balloon.id),
                   stretch, centroid=tuple(float(c) for c in centroid), speed=float(np.linalg.norm(velocity)))
    skin = builder.intact_skin(balloon, frame)
    rest = builder.rest_surface(balloon)
    centre = skin.vertices.mean(axis=0)
    frames = builder.storyboard.output.frames
    a, b = max(frame - 1, 1), min(frame + 1, frames)
    speed = 0.0
    if b > a:
        ends = [builder.intact_skin(balloon, f).vertices.mean(axis=0) for f in (a, b)]
        speed = float(np.linalg.norm(ends[1] - ends[0]) * builder.storyboard.output.fps / (b - a))
    return Row(frame, surface_volume(skin) / surface_volume(rest), builder.state(balloon, frame).pressure,
               float(np.max(vertex_stretch(rest, skin))), centroid=tuple(float(c) for c in centre), speed=speed)


def header(chambers: int = 0, motion: bool = False) -> str:
    """The CSV header; under ``scene.dynamics`` with cx,cy,cz,speed; a modelling balloon's adds
    pressure_i,volume_i for each of its ``chambers`` (i from 1 at the neck; a volume over the
    whole rest tube's, as volume_ratio)."""
    return (MOTION_HEADER if motion else HEADER) + "".join(f",pressure_{i},volume_{i}"
                                                           for i in range(1, chambers + 1))


def report_csv(rows: list[Row]) -> str:
    chambers = max((len(r.chambers) for r in rows if r.chambers), default=0)
    motion = bool(rows) and rows[0].centroid is not None
    return "\n".join([header(chambers, motion), *(r.csv(chambers) for r in rows)]) + "\n"


def sphere_reference(builder: FrameBuilder, balloon: Balloon, ratios: np.ndarray) -> np.ndarray:
    """The closed-form thin-sphere pressure of the balloon's law at volume ratios ``ratios``."""
    physics = builder.physics(balloon)
    m = physics.membrane
    radius = (3.0 * physics.rest_volume / (4.0 * np.pi)) ** (1.0 / 3.0)
    thickness = float(np.sum(m.weight) / np.sum(m.rest_area))
    return m.law.sphere_pressure(np.cbrt(ratios), thickness / radius)


def joined_to(storyboard: Storyboard, balloon_id: str) -> list[str]:
    """The balloons a join track connects to ``balloon_id``, in timeline order, once each."""
    others = (other for t in storyboard.timeline if isinstance(t, JoinTrack) and balloon_id in t.balloons
              for other in t.balloons if other != balloon_id)
    return list(dict.fromkeys(others))


def plot_png(storyboard: Storyboard, balloon_id: str, rows: list[Row], builder: FrameBuilder) -> bytes:
    """Pressure against volume ratio as PNG bytes (matplotlib, Agg backend)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    balloon = next(b for b in storyboard.balloons if b.id == balloon_id)
    rows = [r for r in rows if not r.burst] or rows[:1]
    ratio = np.array([r.volume_ratio for r in rows])
    pressure = np.array([r.pressure for r in rows])
    fig = Figure(figsize=(6.0, 4.0), dpi=100)
    ax = fig.add_subplot()
    if balloon.physics is not None:
        ax.plot(ratio, pressure, "o-", ms=3, label=f"membrane ({balloon.physics.model})")
        top = float(ratio.max())
        for other in joined_to(storyboard, balloon_id):        # the other side of the flow
            theirs = [r for r in report_rows(storyboard, other, builder) if not r.burst]
            ax.plot([r.volume_ratio for r in theirs], [r.pressure for r in theirs], "s", ms=2.5,
                    color="0.55", label=f"{other}, joined to it")
            top = max(top, max(r.volume_ratio for r in theirs))
        grid = np.linspace(1.0, max(top, 1.0 + 1e-6), 200)
        ax.plot(grid, sphere_reference(builder, balloon, grid), "--", color="0.4",
                label="thin sphere, closed form")
        ax.set_ylabel(f"gauge pressure (units of shear_modulus = {balloon.physics.shear_modulus:g})")
    else:
        ax.plot(ratio, pressure, "o-", ms=3, label="thesis' atan law (puff P)")
        ax.set_ylabel("normalised pressure P")
    ax.set_xlabel("volume / rest volume")
    ax.set_title(f"{balloon_id}: pressure against volume")
    ax.grid(True, alpha=0.3)
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def write_plot(path: Path, png: bytes) -> None:
    from ..atomic import write_atomic
    write_atomic(path, png)
