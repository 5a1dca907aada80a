"""Scenarios: data in ``config/scenarios/*.yaml`` plus the generators that lay them out.

A scenario file names a generator, a size (metres), a robot count and generator parameters;
``load_scenario`` may override the robot count, scale the size and pick a seed. Generators
are seeded and reproducible. Every generated scenario is validated before it is returned:
starts and goals keep clear of walls, obstacles and each other, and every goal is reachable
from its start through free space wide enough for the robot (checked on a 5 cm grid); a
generator that places walls at random (``room``) also keeps every route open at the global
planner's inflation radius (``route_margin``), since every method follows the planner's path
and a robot whose goal the planner cannot reach never moves. On a
map (generator ``map``), starts and goals must also lie in free cells: unknown and occupied
regions are filled obstacles (unknown ones unless the scenario says ``unknown: free``).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np
from giant_common.geometry import StaticGeometry, box_walls, clearance, wall_rectangles
from giant_common.robot import shared_params

from giant_common.config import ConfigError, config_dir, flatten, load_yaml, ros_parameters
from giant_sim.mapfile import load_map
from giant_sim.occupancy import (
    UNKNOWN_POLICIES,
    MapGeometry,
    free_space_labels,
    grid_to_geometry,
    occupancy_grid,
)


class ScenarioError(ConfigError):
    """A scenario cannot be loaded or laid out; the message says what and the valid choices."""


@dataclass
class Scenario:
    """A laid-out scenario: static geometry, robot starts (N, 3) and goals (N, 2)."""

    name: str
    geometry: StaticGeometry
    starts: np.ndarray
    goals: np.ndarray
    seed: int = 0
    size: float = 10.0
    description: str = ""

    @property
    def n(self) -> int:
        return len(self.starts)


Layout = tuple[StaticGeometry, np.ndarray, np.ndarray]
SEP = 0.2      # extra gap (m) between generated robots, beyond touching
CLEAR = 0.15   # extra gap (m) between generated robots and static geometry
WALL_THICKNESS = 0.1
"""m: the walls a generator places inside its area (door walls, a room's walls). A thin
interior wall; a zero-thickness wall would have an end no LiDAR beam can return from
(``giant_common.geometry.wall_rectangles``). The outer walls of an area stay lines: they are
seen from inside only and have no free end."""


@lru_cache(maxsize=1)
def route_margin() -> float:
    """m beyond the robot radius that a generated route keeps from walls: the global
    planner's ``inflation.safety_margin`` (config/planner.yaml, read as planner_node reads
    it). A gap wider than the robot but narrower than the planner's inflated zone lets the
    body through and no plan, and a robot without a plan never moves, whatever the method."""
    values = flatten(ros_parameters(config_dir() / "planner.yaml", "planner_node"))
    try:
        return float(values["inflation.safety_margin"])
    except (KeyError, TypeError, ValueError) as e:
        raise ScenarioError(f"{config_dir() / 'planner.yaml'}: planner_node needs a numeric "
                            "inflation.safety_margin (m)") from e


def _face(frm: np.ndarray, to: np.ndarray) -> np.ndarray:
    d = to - frm
    return np.arctan2(d[:, 1], d[:, 0])


def _sample_points(n: int, sampler: Callable[[int], np.ndarray], geom: StaticGeometry,
                   rng: np.random.Generator, radius: float, what: str,
                   keep_from: np.ndarray | None = None, min_from: float = 0.0,
                   tries: int = 200,
                   region: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """Rejection-sample ``n`` points clear of the geometry and of each other (and, with
    ``region``, only where it is True)."""
    pts: list[np.ndarray] = []
    for _ in range(tries):
        cand = sampler(max(4 * n, 16))
        ok = clearance(cand, geom) > radius + CLEAR
        if region is not None:
            ok &= region(cand)
        for c in cand[ok]:
            if pts and np.min(np.linalg.norm(np.asarray(pts) - c, axis=1)) < 2 * radius + SEP:
                continue
            if keep_from is not None and len(pts) < len(keep_from) and \
                    np.linalg.norm(keep_from[len(pts)] - c) < min_from:
                continue
            pts.append(c)
            if len(pts) == n:
                return np.asarray(pts)
    raise ScenarioError(f"could not place {n} {what} without overlap (placed {len(pts)}); "
                        "use fewer robots or a larger size")


def gen_circle(size: float, n: int, rng: np.random.Generator, radius: float, *,
               radius_frac: float = 0.5, rotate: bool = True) -> Layout:
    """Robots evenly on a circle of diameter ``size``, each going to the opposite point."""
    R = radius_frac * size
    if n > 1 and 2 * R * math.sin(math.pi / n) < 2 * radius + SEP:
        most = int(math.pi / math.asin(min(1.0, (2 * radius + SEP) / (2 * R))))
        raise ScenarioError(f"circle of radius {R} m fits at most {most} robots, asked for {n}")
    offset = rng.uniform(0, 2 * math.pi / max(n, 1)) if rotate else 0.0
    a = offset + 2 * math.pi * np.arange(n) / max(n, 1)
    xy = R * np.column_stack([np.cos(a), np.sin(a)])
    m = R + 1.5
    return (StaticGeometry(bounds=(-m, -m, m, m)),
            np.column_stack([xy, np.mod(a + 2 * math.pi, 2 * math.pi) - math.pi]), -xy)


def gen_random(size: float, n: int, rng: np.random.Generator, radius: float, *,
               obstacles: int = 8, obstacle_radius: tuple[float, float] = (0.25, 0.75),
               min_travel_frac: float = 0.3, walls: bool = True) -> Layout:
    """Round obstacles and robots at random places inside a walled square."""
    h = size / 2
    geom = StaticGeometry(bounds=(-h, -h, h, h))
    if walls:
        geom.add_segments(box_walls(-h, -h, h, h))
    lo, hi = obstacle_radius
    placed: list[tuple[float, float, float]] = []
    for _ in range(100 * max(obstacles, 1)):
        if len(placed) == obstacles:
            break
        r = rng.uniform(lo, hi)
        c = rng.uniform(-h + 1.0 + r, h - 1.0 - r, 2)
        # Keep a robot-wide gap between obstacles so the random world stays connected.
        if all(math.hypot(c[0] - x, c[1] - y) > r + q + 2 * radius + 0.5 for x, y, q in placed):
            placed.append((c[0], c[1], r))
    if len(placed) < obstacles:
        raise ScenarioError(f"could not place {obstacles} obstacles in a {size} m square")
    geom.add_discs(np.array(placed))

    def sampler(k: int) -> np.ndarray:
        return rng.uniform(-h + radius, h - radius, (k, 2))

    starts = _sample_points(n, sampler, geom, rng, radius, "starts")
    goals = _sample_points(n, sampler, geom, rng, radius, "goals", keep_from=starts,
                           min_from=min_travel_frac * size)
    return geom, np.column_stack([starts, rng.uniform(-math.pi, math.pi, n)]), goals


def gen_plus(size: float, n: int, rng: np.random.Generator, radius: float, *,
             width: float = 2.0, end_margin: float = 0.6, spacing: float = 0.7) -> Layout:
    """Two crossing corridors ``width`` x ``size``; robots go from an arm's end to the opposite."""
    L, w = size / 2, width / 2
    outline = np.array([[-L, -w], [-w, -w], [-w, -L], [w, -L], [w, -w], [L, -w],
                        [L, w], [w, w], [w, L], [-w, L], [-w, w], [-L, w]])
    geom = StaticGeometry(bounds=(-L, -L, L, L))
    geom.add_segments(np.hstack([outline, np.roll(outline, -1, axis=0)]))
    k = np.arange(n)
    arm, slot = k % 4, k // 4
    d = np.column_stack([np.cos(arm * math.pi / 2), np.sin(arm * math.pi / 2)])
    perp = np.column_stack([-d[:, 1], d[:, 0]])
    dist = L - end_margin - slot * spacing
    if n and dist.min() < w + radius:
        raise ScenarioError(f"plus of size {size} m fits at most "
                            f"{4 * int((L - end_margin - w - radius) / spacing + 1)} robots")
    lateral = rng.uniform(-0.3, 0.3, n) * (w - radius - CLEAR) / 0.3 * 0.5
    xy = d * dist[:, None] + perp * lateral[:, None]
    return geom, np.column_stack([xy, _face(xy, np.zeros_like(xy))]), -xy


def gen_doorway(size: float, n: int, rng: np.random.Generator, radius: float, *,
                room_depth_frac: float = 0.4, door_width: float = 0.8,
                door_clearance: float = 1.0, wall_thickness: float = WALL_THICKNESS) -> Layout:
    """A ``size`` x 0.4 ``size`` room whose only exit is a door twice the robot diameter wide.

    Goals lie at least ``door_clearance`` from the door's centre: a robot parked on a goal
    just outside the door (0.4 m away, say) would seal the only exit, and every robot still
    in the room would be stuck by the layout, whatever its policy (3 of the 20 doorway_eval
    episodes with 5 robots had a goal within 1 m of the door before this rule).
    The wall with the door is ``wall_thickness`` thick; ``door_width`` is the gap between
    its two jambs.
    """
    h, D, dw = size / 2, room_depth_frac * size, door_width / 2
    geom = StaticGeometry(bounds=(-h, -D, h, D))
    geom.add_segments(box_walls(-h, -D, h, D))
    geom.add_walls(np.array([[-h, 0.0, -dw, 0.0], [dw, 0.0, h, 0.0]]), wall_thickness)
    starts = _sample_points(n, lambda k: np.column_stack(
        [rng.uniform(-h, h, k), rng.uniform(-D, 0.0, k)]), geom, rng, radius, "starts")

    def goal_sampler(k: int) -> np.ndarray:
        pts = np.column_stack([rng.uniform(-h, h, k), rng.uniform(0.0, D, k)])
        return pts[np.hypot(pts[:, 0], pts[:, 1]) >= door_clearance]

    goals = _sample_points(n, goal_sampler, geom, rng, radius, "goals")
    return geom, np.column_stack([starts, np.full(n, math.pi / 2)]), goals


def gen_room(size: float, n: int, rng: np.random.Generator, radius: float, *,
             walls: int = 10, wall_length: tuple[float, float] = (1.0, 3.0),
             min_travel_frac: float = 0.3, wall_thickness: float = WALL_THICKNESS) -> Layout:
    """A walled square with ``walls`` randomly placed straight walls, ``wall_thickness``
    thick, inside (a wall reaching the outer wall is cut there). Starts and goals lie in the
    largest part of the room that is connected with the planner's clearance
    (``route_margin``): walls may cut off corners, never a robot's goal."""
    h, s = size / 2, size / 10.0
    for _ in range(50):
        geom = StaticGeometry(bounds=(-h, -h, h, h))
        geom.add_segments(box_walls(-h, -h, h, h))
        c = rng.uniform(-h + 0.5, h - 0.5, (walls, 2))
        ang = rng.uniform(0, math.pi, walls)
        ln = rng.uniform(wall_length[0] * s, wall_length[1] * s, walls) / 2
        e = np.column_stack([np.cos(ang), np.sin(ang)]) * ln[:, None]
        lines = np.clip(np.hstack([c - e, c + e]), -h, h)
        if wall_thickness > 0:
            for rect in wall_rectangles(lines, wall_thickness):
                geom.add_polygon(np.clip(rect, -h, h))
        else:
            geom.add_segments(lines)
        # Robots start and end in the largest part of the room that is connected with the
        # planner's clearance (one 5 cm cell more: the planner measures clearance from the
        # cell edges of its own raster, and moves diagonally only past free corners), so
        # every goal has a plan.
        space = FreeSpace(geom, radius + route_margin() + 0.05, diagonal=False)

        def sampler(k: int) -> np.ndarray:
            return rng.uniform(-h + radius, h - radius, (k, 2))

        def region(p: np.ndarray, space: FreeSpace = space) -> np.ndarray:
            return space.part_of(p) == space.largest

        try:
            starts = _sample_points(n, sampler, geom, rng, radius, "starts", tries=50,
                                    region=region)
            goals = _sample_points(n, sampler, geom, rng, radius, "goals", keep_from=starts,
                                   min_from=min_travel_frac * size, tries=50, region=region)
        except ScenarioError:
            continue
        return geom, np.column_stack([starts, rng.uniform(-math.pi, math.pi, n)]), goals
    raise ScenarioError(f"could not lay out a connected room for {n} robots")


def gen_hallway(size: float, n: int, rng: np.random.Generator, radius: float, *,
                width: float = 2.5, end_margin: float = 0.6, spacing: float = 0.7,
                lanes: int = 2) -> Layout:
    """A ``size`` x ``width`` corridor; robots start at both ends and swap ends.

    Each end holds the robots in columns of ``lanes`` (column 0 nearest the end wall). A robot
    of column c goes to column C - 1 - c at the other end (C: its end's column count), same
    lane: the front robots, which usually arrive first, take the deepest goals.

    Robots that arrived stop and stay, so every goal must stay reachable whatever the order
    of arrival. The outer lanes therefore lie as close to the side walls as starts and goals
    may (``CLEAR``): that leaves the widest passage down the middle between robots parked in
    neighbouring lanes (at least 1.3 m in a 2.5 m corridor, 0.6 m in a 1.8 m one) and a 0.3 m
    sideways slot between parked lane-mates. A passage narrower than a robot plus the
    planner's margin on both sides is refused: the goals behind a parked column would be
    walled off whatever the policy.
    """
    h, w = size / 2, width / 2
    geom = StaticGeometry(bounds=(-h, -w, h, w))
    geom.add_segments(box_walls(-h, -w, h, w))
    lane_y = np.linspace(-w + radius + CLEAR, w - radius - CLEAR, lanes)
    jitter = 0.05                                    # m, each robot's lane offset, inwards
    if lanes > 1 and n > 2:
        passage = (lane_y[1] - lane_y[0]) - 2 * radius - 2 * jitter
        need = 2 * (radius + route_margin())
        if passage < need - 1e-9:
            raise ScenarioError(
                f"hallway {width} m wide with {lanes} lanes leaves {passage:.2f} m between "
                f"robots parked in neighbouring lanes, less than a robot and the planner's "
                f"margin on both sides ({need:.2f} m): use a wider hallway or fewer lanes")
    k = np.arange(n)
    side = np.where(k % 2 == 0, -1.0, 1.0)
    j = k // 2
    col, lane = j // lanes, j % lanes
    per_side = np.where(side < 0, (n + 1) // 2, n // 2)
    cols = -(-per_side // lanes)                     # columns at this robot's end
    x = side * (h - end_margin - col * spacing)
    x_goal = -side * (h - end_margin - (cols - 1 - col) * spacing)
    if n and np.abs(x).min() < 0.5:
        raise ScenarioError(f"hallway of length {size} m cannot hold {n} robots at its ends")
    y = lane_y[lane] - np.sign(lane_y[lane]) * rng.uniform(0.0, jitter, n)
    starts = np.column_stack([x, y, np.where(side < 0, 0.0, math.pi)])
    return geom, starts, np.column_stack([x_goal, y])


def gen_map(size: float, n: int, rng: np.random.Generator, radius: float, *,
            map_file: str, robots: list[dict], unknown: str = "obstacle",
            base: Path | None = None) -> Layout:
    """A map_server map as the static world; starts and goals listed in the scenario file.

    Occupied and unknown cells are filled obstacles; ``unknown: free`` makes unknown cells
    free space (a map whose grey area is known to be open floor).
    """
    if unknown not in UNKNOWN_POLICIES:
        raise ScenarioError(f"map scenario: unknown = {unknown!r}; accepted values are "
                            f"{list(UNKNOWN_POLICIES)}")
    path = Path(map_file)
    if not path.is_absolute() and base is not None:
        path = base / path
    geom = grid_to_geometry(load_map(path), unknown)
    if not isinstance(robots, list):
        raise ScenarioError("map scenario robots must be a list of "
                            "{start: [x, y, theta], goal: [x, y]}")
    if n > len(robots):
        raise ScenarioError(f"map scenario lists {len(robots)} robots, asked for {n} (its robot "
                            f"count is its robot list: ask for none, or for at most "
                            f"{len(robots)})")
    try:
        starts = np.array([[*r["start"][:2], r["start"][2] if len(r["start"]) > 2 else 0.0]
                           for r in robots[:n]], dtype=float).reshape(-1, 3)
        goals = np.array([r["goal"][:2] for r in robots[:n]], dtype=float).reshape(-1, 2)
    except (KeyError, TypeError, IndexError, ValueError) as e:
        raise ScenarioError("map scenario robots must be a list of "
                            "{start: [x, y, theta], goal: [x, y]}") from e
    return geom, starts, goals


GENERATORS: dict[str, Callable[..., Layout]] = {
    "circle": gen_circle, "random": gen_random, "plus": gen_plus, "doorway": gen_doorway,
    "room": gen_room, "hallway": gen_hallway, "map": gen_map,
}
SIZED = {"circle", "random", "plus", "doorway", "room", "hallway"}


def scenario_dir() -> Path:
    return config_dir() / "scenarios"


def scenario_names() -> list[str]:
    """Names of the scenario files in ``config/scenarios``."""
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def scenario_path(name: str) -> Path:
    """The YAML file of scenario ``name`` (a file in config/scenarios or a path to one)."""
    path = Path(name)
    if path.suffix not in (".yaml", ".yml"):
        path = scenario_dir() / f"{name}.yaml"
        if not path.is_file():
            raise ScenarioError(f"unknown scenario '{name}'; valid: {', '.join(scenario_names())}"
                                " (or a path to a scenario YAML file)")
    return path


def fixed_robot_count(name: str) -> int | None:
    """The robot count a scenario fixes: a map scenario's robot list (its ``robots`` key if
    given), None for a generated scenario, which lays out any count.

    None too for a scenario that cannot be read: ``load_scenario`` says why when it is laid out.
    """
    try:
        doc = load_yaml(scenario_path(name))
    except ConfigError:
        return None
    if not isinstance(doc, dict) or doc.get("generator") != "map":
        return None
    listed = (doc.get("params") or {}).get("robots")
    if not isinstance(listed, list):
        return None
    count = doc.get("robots", len(listed))
    return count if isinstance(count, int) and not isinstance(count, bool) else None


class FreeSpace:
    """The connected parts of the free space at least ``clearance`` from obstacles, on a
    ``resolution`` grid (a loaded map on its own cells); ``diagonal``: cells touching at a
    corner only are connected (the planner's A* never cuts a corner, so for its routes not)."""

    def __init__(self, geom: StaticGeometry, clearance: float, resolution: float = 0.05,
                 diagonal: bool = True) -> None:
        if isinstance(geom, MapGeometry):
            self.grid = geom.grid
            self.labels = free_space_labels(self.grid, clearance, free=~geom.blocked,
                                            diagonal=diagonal)
        else:
            self.grid = occupancy_grid(geom, resolution)
            self.labels = free_space_labels(self.grid, clearance, diagonal=diagonal)

    @cached_property
    def largest(self) -> int:
        """Label of the largest part (0 when there is none)."""
        counts = np.bincount(self.labels.ravel())
        return int(np.argmax(counts[1:]) + 1) if len(counts) > 1 else 0

    def part_of(self, points: np.ndarray) -> np.ndarray:
        """Label of the part each world point (K, 2) lies in; 0 where a point is too close
        to an obstacle or off the grid."""
        H, W = self.labels.shape
        rc = self.grid.world_to_cell(np.asarray(points)[:, :2])
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < H) & (rc[:, 1] >= 0) & (rc[:, 1] < W)
        out = np.zeros(len(rc), dtype=int)
        out[ok] = self.labels[rc[ok, 0], rc[ok, 1]]
        return out


def unreachable(geom: StaticGeometry, starts: np.ndarray, goals: np.ndarray,
                radius: float, resolution: float = 0.05) -> list[int]:
    """Indices of robots whose goal cannot be reached from their start.

    A loaded map is checked on its own cells (``resolution`` applies to rasterised worlds).
    """
    space = FreeSpace(geom, radius, resolution)
    ls, lg = space.part_of(starts), space.part_of(goals)
    # Open scenarios (no walls) have nothing to be cut off by beyond the grid's edge.
    return [i for i in range(len(starts)) if ls[i] == 0 or ls[i] != lg[i]]


def _check_map_cells(sc: Scenario, what: str, pts: np.ndarray) -> None:
    """ScenarioError for the first start/goal in an obstacle cell or outside a loaded map."""
    geom = sc.geometry
    if not isinstance(geom, MapGeometry):
        return
    for i, (kind, p) in enumerate(zip(geom.cell_kinds(pts), pts, strict=True)):
        if kind == "free":
            continue
        x0, y0, x1, y1 = geom.bounds
        where = (f"outside the map (x {x0:g}..{x1:g}, y {y0:g}..{y1:g})" if kind == "outside"
                 else f"in {kind} space (a map cell of value {_cell_value(geom, p)})")
        hint = (" or set 'unknown: free' in the scenario's params" if kind == "unknown" else "")
        raise ScenarioError(f"{sc.name}: robot {i} {what} ({p[0]:.3f}, {p[1]:.3f}) is {where}; "
                            f"{what}s must lie in free space: move it{hint}")


def _cell_value(geom: MapGeometry, p: np.ndarray) -> int:
    r, c = geom.grid.world_to_cell(p)
    return int(geom.grid.data[r, c])


def validate(sc: Scenario, radius: float) -> None:
    """Raise ScenarioError if robots overlap anything at start or at their goals.

    On a loaded map a start or goal must also lie in a free cell: a robot inside an unknown or
    occupied region would be far from its outline, yet inside the obstacle.
    """
    for what, pts in (("start", sc.starts[:, :2]), ("goal", sc.goals)):
        if not np.all(np.isfinite(pts)):
            raise ScenarioError(f"{sc.name}: a robot {what} is not finite")
        _check_map_cells(sc, what, pts)
        c = clearance(pts, sc.geometry)
        bad = np.nonzero(c <= radius)[0]
        if len(bad):
            raise ScenarioError(f"{sc.name}: robot {bad[0]} {what} {pts[bad[0]].round(3).tolist()}"
                                f" is in collision with the static world (clearance "
                                f"{c[bad[0]]:.3f} m <= radius {radius} m)")
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e9
        i, j = np.unravel_index(np.argmin(d), d.shape) if len(pts) > 1 else (0, 0)
        if len(pts) > 1 and d[i, j] <= 2 * radius:
            raise ScenarioError(f"{sc.name}: robots {min(i, j)} and {max(i, j)} {what} in "
                                f"collision (distance {d[i, j]:.3f} m <= {2 * radius} m)")
    bad = unreachable(sc.geometry, sc.starts, sc.goals, radius)
    if bad:
        raise ScenarioError(f"{sc.name}: goal of robot {bad[0]} is not reachable from its start")


def load_scenario(name: str, agents: int | None = None, seed: int = 0,
                  scale: float | None = None) -> Scenario:
    """Lay out scenario ``name`` (a file in config/scenarios or a path to a YAML file).

    ``agents`` overrides the robot count, ``scale`` multiplies the size, ``seed`` picks the
    random layout. Raises ScenarioError naming the problem and the valid choices.
    """
    path = scenario_path(name)
    try:
        doc = load_yaml(path)
    except ConfigError as e:
        raise ScenarioError(str(e)) from e
    if not isinstance(doc, dict) or "generator" not in doc:
        raise ScenarioError(f"{path}: a scenario needs keys generator, size, robots, params")
    gen_name = doc["generator"]
    if gen_name not in GENERATORS:
        raise ScenarioError(f"{path}: unknown generator '{gen_name}'; valid: {sorted(GENERATORS)}")
    gen = GENERATORS[gen_name]
    params = dict(doc.get("params") or {})
    if gen_name == "map":
        params.setdefault("base", path.parent)
    listed = params.get("robots") if gen_name == "map" else None
    default_n = len(listed) if isinstance(listed, list) else 1
    try:
        size = float(doc.get("size", 10.0)) * (1.0 if scale is None else float(scale))
        n = int(doc.get("robots", default_n) if agents is None else agents)
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"{path}: size and robots must be numbers") from e
    if n < 1:
        raise ScenarioError(f"robot count must be >= 1, got {n}")
    if not size > 0:
        raise ScenarioError(f"size must be > 0 m, got {size}")
    accepted = [p for p in inspect.signature(gen).parameters if p not in
                ("size", "n", "rng", "radius", "base")]
    unknown = sorted(set(params) - set(accepted) - {"base"})
    if unknown:
        raise ScenarioError(f"{path}: unknown params {unknown} for generator '{gen_name}'; "
                            f"accepted: {accepted}")
    radius = shared_params().robot.radius
    rng = np.random.default_rng(seed)
    geom, starts, goals = gen(size, n, rng, radius, **params)
    sc = Scenario(str(doc.get("name", path.stem)), geom, np.asarray(starts, float),
                  np.asarray(goals, float), seed, size, str(doc.get("description", "")))
    validate(sc, radius)
    return sc
