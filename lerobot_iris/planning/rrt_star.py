"""Joint-space RRT* for the classical baseline, with the reference planner's parameters (iris_facts.md §9):
uniform sampling in [-π, π]⁶ (within the joint limits), step 0.2 rad, neighbour radius 0.6, goal bias 0.2, up to
10,000 samples, goal tolerance 0.2 rad, edges checked at 8 interpolations, path densified at 0.02 rad.

Once a path reaches the goal the search keeps refining for ``refine_samples`` more samples (RRT*'s rewiring
shortens it), then stops: the baseline is executed open loop, and what matters is that it is collision free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RRTStarParams:
    step: float = 0.2
    neighbour_radius: float = 0.6
    goal_bias: float = 0.2
    max_samples: int = 10_000
    refine_samples: int = 1_000
    goal_tolerance: float = 0.2
    edge_checks: int = 8
    densify: float = 0.02


@dataclass(frozen=True)
class PlanResult:
    path: np.ndarray | None  # (N, 6) densified joint path from start to goal, or None
    success: bool
    samples: int
    nodes: int
    cost: float  # joint-space length of the path (rad)
    reason: str = ""


def plan_rrt_star(start, goal, checker, lower, upper, rng: np.random.Generator, params: RRTStarParams | None = None):
    """Plan from ``start`` to ``goal`` (joint vectors) with ``checker`` (an :class:`ArmCollisionChecker`)."""
    p = params or RRTStarParams()
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if not checker.valid(start):
        return PlanResult(None, False, 0, 1, np.inf, "start configuration violates the safety radius")
    if not checker.valid(goal):
        return PlanResult(None, False, 0, 1, np.inf, "goal configuration violates the safety radius")
    lo, hi = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)

    capacity = p.max_samples + 2
    nodes = np.empty((capacity, start.size))
    parent = np.full(capacity, -1, dtype=int)
    cost = np.full(capacity, np.inf)
    nodes[0], cost[0], n = start, 0.0, 1
    children: dict[int, list[int]] = {0: []}
    goal_node, best_cost, found_at = -1, np.inf, None

    for sample in range(1, p.max_samples + 1):
        x = goal if rng.random() < p.goal_bias else rng.uniform(lo, hi)
        dist = np.linalg.norm(nodes[:n] - x, axis=1)
        nearest = int(np.argmin(dist))
        direction = x - nodes[nearest]
        if dist[nearest] > p.step:
            x = nodes[nearest] + direction * (p.step / dist[nearest])
        if not checker.edge_valid(nodes[nearest], x, p.edge_checks):
            continue
        # Choose the cheapest valid parent among the neighbours.
        d_new = np.linalg.norm(nodes[:n] - x, axis=1)
        near = np.flatnonzero(d_new <= p.neighbour_radius)
        order = near[np.argsort(cost[near] + d_new[near])]
        best_parent = nearest
        for j in order:
            if j == nearest or checker.edge_valid(nodes[j], x, p.edge_checks):
                best_parent = int(j)
                break
        new = n
        nodes[new], parent[new], cost[new] = x, best_parent, cost[best_parent] + d_new[best_parent]
        children.setdefault(best_parent, []).append(new)
        children[new] = []
        n += 1
        # Rewire neighbours through the new node where that is shorter.
        for j in near:
            j = int(j)
            if j == best_parent or cost[new] + d_new[j] >= cost[j] - 1e-12:
                continue
            if checker.edge_valid(x, nodes[j], p.edge_checks):
                children[int(parent[j])].remove(j)
                parent[j] = new
                children[new].append(j)
                _propagate_cost(j, nodes, parent, cost, children)
        # Goal connection.
        d_goal = np.linalg.norm(x - goal)
        if d_goal <= p.goal_tolerance and cost[new] + d_goal < best_cost and checker.edge_valid(x, goal, p.edge_checks):
            goal_node, best_cost = new, cost[new] + d_goal
            found_at = found_at or sample
        if goal_node >= 0:
            best_cost = cost[goal_node] + np.linalg.norm(nodes[goal_node] - goal)  # rewiring may have shortened it
            if sample - found_at >= p.refine_samples:
                break

    if goal_node < 0:
        return PlanResult(None, False, sample, n, np.inf, f"no path within {p.max_samples} samples")
    chain = [goal]
    i = goal_node
    while i >= 0:
        chain.append(nodes[i])
        i = int(parent[i])
    waypoints = np.array(chain[::-1])
    return PlanResult(densify(waypoints, p.densify), True, sample, n, float(best_cost))


def _propagate_cost(root, nodes, parent, cost, children) -> None:
    stack = [root]
    while stack:
        i = stack.pop()
        cost[i] = cost[parent[i]] + np.linalg.norm(nodes[i] - nodes[parent[i]])
        stack.extend(children.get(i, ()))


def densify(waypoints: np.ndarray, max_step: float) -> np.ndarray:
    """Insert points so that no joint moves more than ``max_step`` between consecutive points."""
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        k = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
        out.extend(a + (b - a) * (i / k) for i in range(1, k + 1))
    return np.array(out)
