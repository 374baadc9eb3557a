"""Geometry of the quasi-2D bounded heap: box, inclined bottom, feed region, STL mesh.

Coordinates (physics brief section 4): ``x`` streamwise from the feed wall (0) to the
end wall (``W``), ``y`` across the gap (0 to ``T``), ``z`` vertically up. The bottom is
a plane inclined at ``theta`` to the horizontal, high at the feed end:
``z_b(x) = (W - x) tan(theta)``, so it meets the end wall at ``z = 0``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.constants import GRAVITY

#: Extra rise of the heap surface at the feed end allowed for a surface steeper than
#: the bottom (degrees added to the bottom angle), so the heap cannot reach the feed.
SURFACE_STEEPENING_DEG = 7.0


@dataclass(frozen=True)
class HeapGeometry:
    """Derived dimensions of a heap scene, all in m.

    Attributes
    ----------
    width, gap : float
        Heap width ``W`` and gap ``T`` (the walls stand at x = 0, W and y = 0, T).
    angle_deg : float
        Bottom inclination, degrees.
    z_at_feed, z_at_end : float
        Height of the bottom at the feed wall and at the end wall.
    box_lo, box_hi : tuple of float
        Corners of the simulation box; the box overhangs the walls by ``margin``.
    margin : float
        Overhang of the box beyond the walls.
    feed_lo, feed_hi : tuple of float
        Corners of the feed insertion region at the end of the run, its highest place
        (the region rises with the heap: :func:`feed_stages`).
    heap_rise : float
        Largest expected thickness of the deposit at the end of the run.
    feed_z_start : float
        Height of the feed region's lower face at the start of the run, m: the highest
        expected surface at the feed wall of a bare bottom plus the drop height.
    """

    width: float
    gap: float
    angle_deg: float
    z_at_feed: float
    z_at_end: float
    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]
    margin: float
    feed_lo: tuple[float, float, float]
    feed_hi: tuple[float, float, float]
    heap_rise: float
    feed_z_start: float

    def bottom_height(self, x: float) -> float:
        """Height of the bottom plane at streamwise position ``x`` (m), m."""
        return self.z_at_feed + (self.z_at_end - self.z_at_feed) * x / self.width

    def as_dict(self) -> dict[str, object]:
        """Plain-data form for ``scene.json``."""
        return asdict(self)


def feed_region_height(inlet_speed: float, insert_interval: float, d_max: float) -> float:
    """Height of the feed insertion region, m.

    Particles inserted at one event must have left the region before the next, so the
    region is as tall as the distance a particle falls in one insertion interval
    (``v0 dt + g dt^2 / 2``), but at least three largest diameters.

    Parameters
    ----------
    inlet_speed : float
        Downward speed at insertion, m/s.
    insert_interval : float
        Time between insertion events, s.
    d_max : float
        Largest particle diameter, m.
    """
    fall = inlet_speed * insert_interval + 0.5 * GRAVITY * insert_interval**2
    return max(fall, 3.0 * d_max)


def feed_residence_time(inlet_speed: float, height: float) -> float:
    """Time a particle inserted at the top of the feed region takes to fall through it, s.

    It enters at ``inlet_speed`` (m/s, downward) and falls freely: ``v0 t + g t^2 / 2 =
    height`` (``height`` in m). A stream inserted every ``insert_interval`` holds about
    ``t / insert_interval`` events' particles in the region at once.

    >>> round(feed_residence_time(0.0, 0.0049033), 4)
    0.0316
    """
    return (-inlet_speed + math.sqrt(inlet_speed**2 + 2.0 * GRAVITY * height)) / GRAVITY


def heap_geometry(
    *,
    width: float,
    gap: float,
    angle_deg: float,
    feed_length: float,
    height: float | None,
    q: float,
    duration: float,
    d_max: float,
    feed_height: float,
    drop_height: float,
) -> HeapGeometry:
    """Lay out the heap box, bottom and feed region.

    Parameters
    ----------
    width, gap : float
        Heap width and gap, m.
    angle_deg : float
        Bottom inclination, degrees.
    feed_length : float
        Streamwise length of the feed region, m.
    height : float or None
        Box height above the end-wall foot of the bottom, m; ``None`` derives it.
    q : float
        2D bulk feed rate, m^2/s.
    duration : float
        Simulated time, s.
    d_max : float
        Largest particle diameter, m.
    feed_height : float
        Height of the feed region, m (see :func:`feed_region_height`).
    drop_height : float
        Height of the feed region's lower face above the highest expected heap
        surface at the feed wall, m (the scene's ``feed.drop_height``).
    """
    z_at_feed = width * math.tan(math.radians(angle_deg))
    # The deposit rises on average at q / W; allow a surface steeper than the bottom;
    # the feed region stays drop_height above that and rises with it (feed_stages), so
    # the box must hold it where it ends.
    heap_rise = q * duration / width
    feed_z_start = z_at_feed + steepening_rise(width, angle_deg) + drop_height
    feed_z0 = feed_z_start + heap_rise
    margin = 2.0 * d_max
    needed_top = feed_z0 + feed_height + margin
    top = needed_top if height is None else height
    return HeapGeometry(
        width=width,
        gap=gap,
        angle_deg=angle_deg,
        z_at_feed=z_at_feed,
        z_at_end=0.0,
        box_lo=(-margin, -margin, -margin),
        box_hi=(width + margin, gap + margin, top),
        margin=margin,
        feed_lo=(0.0, 0.0, feed_z0),
        feed_hi=(feed_length, gap, feed_z0 + feed_height),
        heap_rise=heap_rise,
        feed_z_start=feed_z_start,
    )


def steepening_rise(width: float, angle_deg: float) -> float:
    """Rise over the heap width of a surface steeper than the bottom by SURFACE_STEEPENING_DEG, m.

    ``width`` in m, ``angle_deg`` the bottom's inclination in degrees.

    >>> round(steepening_rise(0.4, 28.0), 4)
    0.0674
    """
    theta = math.radians(angle_deg)
    return width * (math.tan(theta + math.radians(SURFACE_STEEPENING_DEG)) - math.tan(theta))


def feed_stages(geometry: HeapGeometry, *, q: float, dt: float, insert_every: int, steps_total: int,
                rise_step: float) -> list[dict[str, float]]:
    """Where the feed region stands, stage by stage, as the heap rises.

    LIGGGHTS inserts only into a region that does not move, so the feed is re-placed:
    each stage lasts the time the expected surface takes to rise ``rise_step`` (m) at
    ``q / W`` (``q`` in m^2/s), rounded to whole insertion intervals (``insert_every``
    steps of ``dt`` s), and its region's lower face stands ``drop_height`` above the
    surface expected at the stage's end (the surface never reaches the inlet, and the
    drop is between the drop height and the drop height plus ``rise_step``).

    Returns one dict per stage: ``start_step``, ``z_lo`` and ``z_hi`` (m). The first
    starts at step 0; the last ends at ``steps_total``.
    """
    interval = insert_every * dt
    stage_steps = insert_every * max(1, round(rise_step * geometry.width / q / interval))
    height = geometry.feed_hi[2] - geometry.feed_lo[2]
    stages = []
    for start in range(0, max(1, steps_total), stage_steps):
        end = min(start + stage_steps, steps_total)
        z_lo = geometry.feed_z_start + q * end * dt / geometry.width
        stages.append({"start_step": start, "z_lo": z_lo, "z_hi": z_lo + height})
    return stages


def scene_layout(scene: Mapping[str, Any], d_max: float) -> HeapGeometry:
    """:func:`heap_geometry` of a resolved heap scene whose largest diameter is ``d_max`` (m)."""
    geo, feed = scene["geometry"], scene["feed"]
    return heap_geometry(
        width=geo["width"],
        gap=geo["gap"],
        angle_deg=geo["bottom_angle"],
        feed_length=geo["feed_length"],
        height=geo["height"],
        q=feed["q"],
        duration=scene["run"]["duration"],
        d_max=d_max,
        feed_height=feed_region_height(feed["inlet_speed"], feed["insert_interval"], d_max),
        drop_height=feed["drop_height"],
    )


def required_height(geometry: HeapGeometry) -> float:
    """Smallest box height that keeps the feed region inside the box, m."""
    return geometry.feed_hi[2] + geometry.margin


def bottom_stl_text(geometry: HeapGeometry) -> str:
    """The inclined bottom as an ASCII STL of two triangles.

    The plane spans the box's whole overhang in ``x`` and ``y`` so that no particle can
    slip past its edges next to the walls.

    Parameters
    ----------
    geometry : HeapGeometry
        The heap layout.
    """
    half = 0.5 * geometry.margin
    x0, x1 = -half, geometry.width + half
    y0, y1 = -half, geometry.gap + half
    z0, z1 = geometry.bottom_height(x0), geometry.bottom_height(x1)
    corners = [(x0, y0, z0), (x1, y0, z1), (x1, y1, z1), (x0, y1, z0)]
    # Upward normal of the plane z = z0 + s (x - x0) with slope s = (z1 - z0) / (x1 - x0).
    slope = (z1 - z0) / (x1 - x0)
    norm = math.sqrt(1.0 + slope**2)
    normal = (-slope / norm, 0.0, 1.0 / norm)
    lines = ["solid bottom"]
    for tri in ((0, 1, 2), (0, 2, 3)):
        lines.append(f"  facet normal {normal[0]:.9e} {normal[1]:.9e} {normal[2]:.9e}")
        lines.append("    outer loop")
        for k in tri:
            x, y, z = corners[k]
            lines.append(f"      vertex {x:.9e} {y:.9e} {z:.9e}")
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append("endsolid bottom")
    return "\n".join(lines) + "\n"
