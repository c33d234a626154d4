"""One entry point for making a scenario: a backend, a situation and a seed."""

from __future__ import annotations

from scene.model import RoadParams, Scenario
from scene.situations import SITUATIONS, random_traffic

BACKENDS = ("sumo", "highway")
MAX_SEED = 2**31 - 1  # SUMO takes a 32-bit signed seed


def make_scenario(
    backend: str = "sumo",
    situation: str = "following",
    *,
    seed: int = 0,
    duration: float = 10.0,
    road: RoadParams | None = None,
    density: float = 20.0,
    mean_speed: float = 10.0,
) -> Scenario:
    """A scenario of `duration` seconds.

    backend: "sumo" places the situation's vehicles (or random traffic) on the SUMO road;
    "highway" runs highway-env's two-way-v0 (its road is fixed: 800 m, 4 m lanes), with its own
    traffic for "random" or the situation's cars placed on it.
    situation: one of SITUATIONS or "random" (density: vehicles per km per lane, mean_speed m/s).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {list(BACKENDS)}")
    if situation != "random" and situation not in SITUATIONS:
        raise ValueError(f"unknown situation {situation!r}; choose from {[*SITUATIONS, 'random']}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(
            f"seed must be an integer from 0 to {MAX_SEED} (SUMO's and highway-env's range), got {seed!r}"
        )
    info = {"situation": situation}
    if backend == "highway":
        from scene.highway_backend import run_highway

        # random: the env's own traffic; a situation: its cars placed on the env's 800 m road
        vehicles = None if situation == "random" else SITUATIONS[situation](RoadParams(length=800.0))
        return run_highway(seed=seed, duration=duration, vehicles=vehicles, provenance=info)
    from scene.sumo_backend import run_sumo

    road = road or RoadParams()
    if situation == "random":
        vehicles = random_traffic(road, seed, density=density, mean_speed=mean_speed)
        info.update(density=repr(density), mean_speed=repr(mean_speed))
    else:
        vehicles = SITUATIONS[situation](road)
    return run_sumo(road, vehicles, duration=duration, seed=seed, provenance=info)
