"""State of one shuttle episode: passengers, shuttles, guidance, clocks. Plain mutable records.

The step loop works on Python ints and lists, not numpy, because the paper's world is tiny (one
shuttle, six passengers) and per-element numpy calls would cost more than the arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from masp.networks.travel import MANHATTAN, Travel

Cell = tuple[int, int]

# heading index -> forward step; north = +y, as in the published env
FORWARD = ((0, 1), (1, 0), (0, -1), (-1, 0))

WAITING, ONBOARD, SERVED, ABANDONED, UNRELEASED = "waiting", "onboard", "served", "abandoned", "unreleased"


@dataclass(eq=False, slots=True)
class Passenger:
    index: int  # generation order, 0-based; names are P{index+1}
    origin: Cell
    destination: Cell
    request_time: int
    max_wait: int | None = None
    max_ride: int | None = None
    status: str = UNRELEASED
    pickup_time: int | None = None
    dropoff_time: int | None = None
    shuttle: int | None = None

    @property
    def name(self) -> str:
        return f"P{self.index + 1}"

    @property
    def trip_distance(self) -> int:
        return abs(self.origin[0] - self.destination[0]) + abs(self.origin[1] - self.destination[1])


Rect = tuple[int, int, int, int]  # inclusive (x0, x1, y0, y1)


def spanning_rect(a: Cell, b: Cell) -> Rect:
    """The cells on some shortest path between ``a`` and ``b``: their bounding rectangle."""
    return (min(a[0], b[0]), max(a[0], b[0]), min(a[1], b[1]), max(a[1], b[1]))


@dataclass(eq=False, slots=True)
class Guidance:
    """The cells a shuttle may enter on its next move: the union of up to two rectangles.

    ``unrestricted`` is the published env's state before its first step (an empty blocked set).
    With no rectangle and not unrestricted, every move is blocked.
    """

    rects: tuple[Rect, ...] = ()
    unrestricted: bool = True
    pickup_target: Passenger | None = None
    dropoff_target: Passenger | None = None

    def allows(self, x: int, y: int) -> bool:
        if self.unrestricted:
            return True
        for x0, x1, y0, y1 in self.rects:
            if x0 <= x <= x1 and y0 <= y <= y1:
                return True
        return False


@dataclass(eq=False, slots=True)
class Shuttle:
    index: int
    x: int
    y: int
    heading: int  # 0 north, 1 east, 2 south, 3 west
    onboard: list[Passenger] = field(default_factory=list)  # in pickup order
    guidance: Guidance = field(default_factory=Guidance)
    distance: int = 0  # cells driven this episode
    empty_distance: int = 0  # of them, those driven with nobody onboard as the move began
    load_steps: int = 0  # sum over steps of the number onboard, for mean occupancy
    target: Cell | None = None  # action_mode="stop": the cell its last action drove to
    steps_left: int = 0  # steps until it is at ``cell``: 0 on the grid; mid-edge on a road network, > 0

    @property
    def cell(self) -> Cell:
        return (self.x, self.y)


@dataclass(eq=False, slots=True)
class NetworkVehicle:
    """A vehicle on a road network, as a planner reads it (a ``Shuttle`` without headings): at ``node``, or
    on its way there, ``steps_left`` steps away; places are node ids."""

    index: int
    node: int
    steps_left: int = 0
    onboard: list[Passenger] = field(default_factory=list)  # in pickup order
    distance: int = 0
    empty_distance: int = 0
    load_steps: int = 0
    target: int | None = None

    @property
    def cell(self) -> int:
        return self.node


@dataclass(eq=False, slots=True)
class EpisodeState:
    t: int
    passengers: list[Passenger]  # every request of the episode, released or not, by request time
    shuttles: list[Shuttle] | list[NetworkVehicle]
    waiting: list[Passenger] = field(default_factory=list)  # released, not boarded; may hold ghosts
    next_release: int = 0  # index into `passengers` of the first request not yet released
    served: list[Passenger] = field(default_factory=list)  # drop-off order
    travel: Travel = MANHATTAN  # how long a way between two places takes (a network's world: its times)
