"""What an environment tells a strategy about itself: actuator names, the kinematic tree and, for
tasks built to measure coordination, the coupling graph."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from framework.errors import ConfigError

# MuJoCo transmission and wrap types (mjtTrn, mjtWrap); spelled out so this module needs no mujoco.
_TRN_JOINT, _TRN_JOINTINPARENT, _TRN_SLIDERCRANK, _TRN_TENDON, _TRN_SITE, _TRN_BODY = range(6)
_WRAP_JOINT, _WRAP_SITE = 1, 3


@dataclass(frozen=True)
class EnvStructure:
    """Actuator names and, for MuJoCo models, the body each actuator drives and the body tree.

    `actuator_names[i]` names action dimension i. `actuator_bodies[i]` is the body whose joint the
    actuator moves (None for non-MuJoCo envs). `body_parents` maps every body of the model to its
    parent body (the world body maps to None); None for non-MuJoCo envs.

    `coupling` (tasks built to measure coordination, framework/envs/coord.py): row i holds G_i, the
    dimensions whose actions change which a_i is best (`coupling[i][j]`; never i itself, symmetric);
    None where the env declares no graph. A tuple of tuples so the structure stays hashable.
    """

    actuator_names: tuple[str, ...]
    actuator_bodies: tuple[str, ...] | None = None
    body_parents: dict[str, str | None] | None = None
    coupling: tuple[tuple[bool, ...], ...] | None = None

    @property
    def n_dims(self) -> int:
        return len(self.actuator_names)

    @property
    def has_tree(self) -> bool:
        return self.body_parents is not None

    @property
    def has_graph(self) -> bool:
        return self.coupling is not None

    def coupling_graph(self) -> np.ndarray:
        """G as a bool [N, N] array (row i = G_i); ConfigError where the env declares none."""
        if self.coupling is None:
            raise ConfigError("this env declares no coupling graph (the coordination tasks env=coord_* and game_* do)")
        return np.array(self.coupling, dtype=bool)

    def _require_tree(self) -> dict[str, str | None]:
        if self.body_parents is None:
            raise ConfigError(
                "kinematic-tree distances need a MuJoCo env; this env has no body tree "
                "(use an index-distance strategy instead)"
            )
        return self.body_parents

    def _ancestors(self, body: str) -> list[str]:
        parents = self._require_tree()
        if body not in parents:
            raise KeyError(f"body '{body}' is not in this env's kinematic tree")
        chain = [body]
        while (p := parents[chain[-1]]) is not None:
            chain.append(p)
        return chain

    def tree_distance(self, body_a: str, body_b: str) -> int:
        """Number of edges between two bodies in the kinematic tree."""
        up_a = {b: d for d, b in enumerate(self._ancestors(body_a))}
        for d_b, b in enumerate(self._ancestors(body_b)):
            if b in up_a:
                return up_a[b] + d_b
        raise ValueError(f"bodies '{body_a}' and '{body_b}' share no ancestor")  # not one tree

    def actuator_tree_distances(self) -> np.ndarray:
        """[N, N] int matrix: tree distance between the bodies driven by actuators i and j."""
        self._require_tree()
        if self.actuator_bodies is None:
            raise ConfigError("kinematic-tree distances need the body of each actuator; this env has none")
        bodies = self.actuator_bodies
        n = len(bodies)
        out = np.zeros((n, n), dtype=np.int64)
        for i in range(n):
            for j in range(i + 1, n):
                out[i, j] = out[j, i] = self.tree_distance(bodies[i], bodies[j])
        return out


    def kinematic_order(self) -> list[int]:
        """The actuators in a depth-first (pre-order) walk of the body tree from the world body, children
        in the model's body order; actuators driving one body by index. Every actuator whose body is
        an ancestor of another's comes before it (parents before children)."""
        parents = self._require_tree()
        if self.actuator_bodies is None:
            raise ConfigError("a kinematic order needs the body of each actuator; this env has none")
        children: dict[str | None, list[str]] = {}
        for body, parent in parents.items():
            children.setdefault(parent, []).append(body)
        rank, stack = {}, list(reversed(children.get(None, [])))
        while stack:
            body = stack.pop()
            rank[body] = len(rank)
            stack.extend(reversed(children.get(body, [])))
        return sorted(range(len(self.actuator_bodies)), key=lambda i: (rank[self.actuator_bodies[i]], i))


def generic_structure(n_dims: int) -> EnvStructure:
    """Structure of an env that is not a MuJoCo model: names a0, a1, ... and no tree."""
    return EnvStructure(actuator_names=tuple(f"a{i}" for i in range(n_dims)))


def structure_from_mujoco(model) -> EnvStructure:
    """Read actuator names, driven bodies and body parents from a mujoco.MjModel.

    An unnamed actuator takes the name of its joint (tendon, site, body), else "actuator<i>".

    Joint actuators drive the body their joint belongs to (the joint's child body). A tendon
    actuator drives several joints; its body is the one of those nearest the root (the most
    proximal; the first such in tendon order on a tie), e.g. quadruped 'lift_front_left' ->
    'hip_front_left'. Site actuators drive the site's body; body actuators drive that body.
    """
    body_names = [_name(model.body(i).name, "body", i) for i in range(model.nbody)]
    parent_ids = [int(p) for p in model.body_parentid]
    body_parents = {body_names[i]: (None if i == 0 else body_names[parent_ids[i]]) for i in range(model.nbody)}

    depth = [0] * model.nbody
    for i in range(1, model.nbody):  # MuJoCo orders bodies so a parent comes before its children
        depth[i] = depth[parent_ids[i]] + 1

    names, bodies = [], []
    for i in range(model.nu):
        names.append(model.actuator(i).name or _target_name(model, i) or f"actuator{i}")
        bodies.append(body_names[_actuator_body(model, i, depth)])
    return EnvStructure(actuator_names=tuple(names), actuator_bodies=tuple(bodies), body_parents=body_parents)


def _name(name: str, kind: str, i: int) -> str:
    return name if name else f"{kind}{i}"


def _target_name(model, i: int) -> str:
    """Name of what an unnamed actuator transmits to (e.g. gymnasium Hopper: 'thigh_joint')."""
    trn_type, target = int(model.actuator_trntype[i]), int(model.actuator_trnid[i, 0])
    if target < 0:
        return ""
    if trn_type in (_TRN_JOINT, _TRN_JOINTINPARENT):
        return model.joint(target).name
    if trn_type == _TRN_TENDON:
        return model.tendon(target).name
    if trn_type in (_TRN_SLIDERCRANK, _TRN_SITE):
        return model.site(target).name
    if trn_type == _TRN_BODY:
        return model.body(target).name
    return ""


def _actuator_body(model, i: int, depth: list[int]) -> int:
    trn_type = int(model.actuator_trntype[i])
    target = int(model.actuator_trnid[i, 0])
    if trn_type in (_TRN_JOINT, _TRN_JOINTINPARENT):
        return int(model.jnt_bodyid[target])
    if trn_type in (_TRN_SLIDERCRANK, _TRN_SITE):
        return int(model.site_bodyid[target])
    if trn_type == _TRN_BODY:
        return target
    if trn_type == _TRN_TENDON:
        adr, num = int(model.tendon_adr[target]), int(model.tendon_num[target])
        candidates = []
        for w in range(adr, adr + num):
            kind, obj = int(model.wrap_type[w]), int(model.wrap_objid[w])
            if kind == _WRAP_JOINT:
                candidates.append(int(model.jnt_bodyid[obj]))
            elif kind == _WRAP_SITE:
                candidates.append(int(model.site_bodyid[obj]))
        if candidates:
            return min(candidates, key=lambda b: depth[b])  # min keeps the first on ties
    return 0  # unknown transmission: attach to the world body
