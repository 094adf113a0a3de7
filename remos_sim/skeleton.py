"""Skeletons: joint names, parents, the body/hand partition, wrists, feet, toes and mirror map.

A :class:`Skeleton` is immutable and checked when built. Joints are in topological order (each
parent comes before its children), so forward kinematics and bone lists can walk them in order.

Named skeletons:
  - ``smplh52``: the SMPL-H layout of SPEC, 22 body joints then 15 finger joints per hand
    (index1-3, middle1-3, pinky1-3, ring1-3, thumb1-3; left hand first).
  - ``cmu31``: the 31 joints of the CMU BVH conversion (``../shared/data/cmu_pairs``).
Any other joint list (a BVH read with ``--skeleton source``) becomes a generic skeleton whose
wrists, feet, toes, hands and mirror map are found from the joint names.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from functools import cached_property

import numpy as np

from remos_sim.errors import SkeletonError, did_you_mean

# [m] the ankle joint's height above the sole where the motion cannot tell it (a foot without a toe
# joint): the humanoid builder's default (``HumanoidConfig.ankle_height``), and the height ``convert``
# puts such an ankle at, so that the sole, not the ankle, stands on the floor.
ANKLE_HEIGHT = 0.08


@dataclasses.dataclass(frozen=True)
class Skeleton:
    """A kinematic tree of named joints.

    Attributes:
      name: skeleton name, e.g. ``smplh52``.
      joint_names: (J,) unique joint names.
      parents: (J,) parent index of each joint, -1 for the root; ``parents[j] < j``.
      hand: (J,) True for finger joints (strict descendants of a wrist), False for body joints.
      wrists: (left, right) joint indices.
      ankles: (left, right) joint indices.
      toes: (left, right) joint indices (the foot joint nearest the toes).
      mirror: (J,) index of each joint's left/right counterpart (itself on the mid-line).
      rest_offsets: (J, 3) rest offset of each joint from its parent [m], Z up, facing -Y (the root's
        is zero), where the source says what the rest pose is (a BVH's OFFSETs); None otherwise, and
        then the humanoid builder takes SMPL-H's template or, for other joints, the clip's first frame.
    """

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    hand: tuple[bool, ...]
    wrists: tuple[int, int]
    ankles: tuple[int, int]
    toes: tuple[int, int]
    mirror: tuple[int, ...]
    rest_offsets: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        J = len(self.joint_names)
        _check_tree(self.name, self.joint_names, self.parents)
        if self.rest_offsets is not None:
            r = np.asarray(self.rest_offsets, dtype=np.float64)
            if r.shape != (J, 3) or not np.isfinite(r).all():
                raise SkeletonError(f"skeleton {self.name!r}: rest_offsets must be ({J}, 3) finite numbers, "
                                    f"got shape {r.shape}")
            object.__setattr__(self, "rest_offsets", tuple(tuple(float(v) for v in row) for row in r))
        for field in ("hand", "mirror"):
            if len(getattr(self, field)) != J:
                raise SkeletonError(
                    f"skeleton {self.name!r}: {field} must have {J} entries, got {len(getattr(self, field))}"
                )
        for field in ("wrists", "ankles", "toes"):
            idx = getattr(self, field)
            if len(idx) != 2 or not all(0 <= i < J for i in idx):
                raise SkeletonError(f"skeleton {self.name!r}: {field} must be two joint indices, got {idx}")
        if any(not 0 <= m < J or self.mirror[m] != j for j, m in enumerate(self.mirror)):
            raise SkeletonError(f"skeleton {self.name!r}: the mirror map must be an involution")

    # Derived views -------------------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @cached_property
    def parents_array(self) -> np.ndarray:
        """(J,) int32 parent indices."""
        return np.asarray(self.parents, dtype=np.int32)

    @cached_property
    def body_indices(self) -> np.ndarray:
        """(J_B,) indices of the body joints, in skeleton order."""
        return np.flatnonzero(~np.asarray(self.hand, dtype=bool))

    @cached_property
    def hand_indices(self) -> np.ndarray:
        """(J_H,) indices of the finger joints, in skeleton order."""
        return np.flatnonzero(np.asarray(self.hand, dtype=bool))

    @property
    def has_hands(self) -> bool:
        return len(self.hand_indices) > 0

    @cached_property
    def hand_wrist(self) -> np.ndarray:
        """(J_H,) for each finger joint, the index of the wrist it hangs from."""
        out = []
        for j in self.hand_indices:
            a = int(j)
            while a not in self.wrists:
                a = self.parents[a]
            out.append(a)
        return np.asarray(out, dtype=np.int64)

    @cached_property
    def hand_side(self) -> np.ndarray:
        """(J_H,) 0 for left-hand finger joints, 1 for right-hand ones."""
        return (self.hand_wrist == self.wrists[1]).astype(np.int64)

    @cached_property
    def bones(self) -> np.ndarray:
        """(J-1, 2) (parent, child) index pairs, one per non-root joint."""
        return np.asarray([(p, j) for j, p in enumerate(self.parents) if p >= 0], dtype=np.int64)

    @cached_property
    def body_bones(self) -> np.ndarray:
        """(B_B, 2) the bones whose child is a body joint."""
        return self.bones[~np.asarray(self.hand, dtype=bool)[self.bones[:, 1]]]

    def index(self, name: str) -> int:
        """The index of joint `name`; the error lists the valid names."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise SkeletonError(
                f"skeleton {self.name!r} has no joint {name!r}{did_you_mean(name, self.joint_names)}; joints are: "
                f"{', '.join(self.joint_names)}"
            ) from None

    def check_matches(self, names: Sequence[str], parents: Sequence[int]) -> None:
        """Raises SkeletonError unless `names` and `parents` are exactly this skeleton's."""
        names, parents = tuple(str(n) for n in names), tuple(int(p) for p in parents)
        if names != self.joint_names:
            diff = next(
                (j for j, (a, b) in enumerate(zip(names, self.joint_names, strict=False)) if a != b),
                min(len(names), self.num_joints),
            )
            found = names[diff] if diff < len(names) else "<end>"
            want = self.joint_names[diff] if diff < self.num_joints else "<end>"
            raise SkeletonError(
                f"joint names do not match skeleton {self.name!r} ({self.num_joints} joints, got "
                f"{len(names)}): joint {diff} should be {want!r}, found {found!r}"
            )
        if parents != self.parents:
            j = next(j for j, (a, b) in enumerate(zip(parents, self.parents, strict=True)) if a != b)
            raise SkeletonError(
                f"parents do not match skeleton {self.name!r}: joint {j} ({names[j]!r}) should have "
                f"parent {self.parents[j]}, found {parents[j]}"
            )

    def bone_lengths(self, positions: np.ndarray) -> np.ndarray:
        """(..., J-1) bone lengths [m] of joint positions (..., J, 3)."""
        b = self.bones
        return np.linalg.norm(positions[..., b[:, 1], :] - positions[..., b[:, 0], :], axis=-1)

    @classmethod
    def from_names(cls, name: str, joint_names: Sequence[str], parents: Sequence[int], *,
                   rest_offsets: np.ndarray | None = None) -> Skeleton:
        """A generic skeleton; wrists, feet, toes, hands and mirror map are found from the names.

        `rest_offsets`: (J, 3) rest offsets [m], Z up (see the class), or None.

        Raises:
          SkeletonError: if no left and right wrist or ankle can be found.
        """
        names = tuple(str(n) for n in joint_names)
        parents = tuple(int(p) for p in parents)
        _check_tree(name, names, parents)
        wrists = (_find_side(names, "left", _WRIST), _find_side(names, "right", _WRIST))
        ankles = (_find_side(names, "left", _ANKLE), _find_side(names, "right", _ANKLE))
        toes = tuple(_find_toe(names, parents, a) for a in ankles)
        hand = [False] * len(names)
        for j in range(len(names)):
            a = parents[j]
            while a >= 0 and a not in wrists:
                a = parents[a]
            hand[j] = a >= 0
        mirror = tuple(_mirror_index(names, j) for j in range(len(names)))
        rest = None if rest_offsets is None else tuple(map(tuple, np.asarray(rest_offsets, dtype=np.float64)))
        return cls(name, names, parents, tuple(hand), wrists, ankles, toes, mirror, rest)  # type: ignore[arg-type]


def _check_tree(name: str, names: tuple[str, ...], parents: tuple[int, ...]) -> None:
    """Raises SkeletonError unless names are unique and parents form a tree in topological order."""
    J = len(names)
    if J == 0:
        raise SkeletonError(f"skeleton {name!r} has no joints")
    if len(set(names)) != J:
        dup = sorted({n for n in names if names.count(n) > 1})
        raise SkeletonError(f"skeleton {name!r} has duplicate joint names: {dup}")
    if len(parents) != J:
        raise SkeletonError(f"skeleton {name!r}: parents must have {J} entries, got {len(parents)}")
    if parents[0] != -1 or any(p < 0 for p in parents[1:]):
        raise SkeletonError(f"skeleton {name!r}: joint 0 must be the only root (parent -1)")
    bad = [names[j] for j, p in enumerate(parents) if p >= j]
    if bad:
        raise SkeletonError(f"skeleton {name!r}: parents must precede children; not so for {bad}")


# Name heuristics for generic skeletons ---------------------------------------------------------

_WRIST = (r"wrist", r"hand$")
_ANKLE = (r"ankle", r"foot$")
_TOE = (r"toe",)
_SIDE = {
    "left": (re.compile(r"left", re.I), re.compile(r"^L(?=[A-Z_])"), re.compile(r"^l_"), re.compile(r"[_.][lL]$")),
    "right": (re.compile(r"right", re.I), re.compile(r"^R(?=[A-Z_])"), re.compile(r"^r_"), re.compile(r"[_.][rR]$")),
}


def _side_of(name: str) -> str | None:
    for side, pats in _SIDE.items():
        if any(p.search(name) for p in pats):
            return side
    return None


def _find_side(names: tuple[str, ...], side: str, patterns: tuple[str, ...]) -> int:
    for pat in patterns:
        for j, n in enumerate(names):
            if _side_of(n) == side and re.search(pat, n, re.IGNORECASE):
                return j
    kind = "wrist" if patterns is _WRIST else "ankle"
    raise SkeletonError(
        f"cannot find the {side} {kind} among joints {list(names)}: expected a name such as "
        f"'{side.capitalize()}{'Hand' if kind == 'wrist' else 'Foot'}' or '{side}_{kind}'"
    )


def _find_toe(names: tuple[str, ...], parents: tuple[int, ...], ankle: int) -> int:
    children = [j for j, p in enumerate(parents) if p == ankle]
    for j in children:
        if any(re.search(p, names[j], re.IGNORECASE) for p in _TOE):
            return j
    return children[0] if children else ankle


_SWAPS = (("Left", "Right"), ("left", "right"), ("LEFT", "RIGHT"))


def _mirror_index(names: tuple[str, ...], j: int) -> int:
    n = names[j]
    candidates = []
    for a, b in _SWAPS:
        if a in n:
            candidates.append(n.replace(a, b))
        if b in n:
            candidates.append(n.replace(b, a))
    for a, b in (("L", "R"), ("l_", "r_"), ("l", "r")):
        if n.startswith(a):
            candidates.append(b + n[len(a) :])
        if n.startswith(b):
            candidates.append(a + n[len(b) :])
    for a, b in (("_l", "_r"), (".l", ".r"), ("_L", "_R"), (".L", ".R")):
        if n.endswith(a):
            candidates.append(n[: -len(a)] + b)
        if n.endswith(b):
            candidates.append(n[: -len(b)] + a)
    for c in candidates:
        if c in names and _side_of(c) != _side_of(n):
            return names.index(c)
    return j


# Named skeletons ---------------------------------------------------------------------------------

SMPLH_BODY_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)  # fmt: skip
SMPLH_BODY_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
FINGERS = ("index", "middle", "pinky", "ring", "thumb")


def _build_smplh52() -> Skeleton:
    names = list(SMPLH_BODY_NAMES)
    parents = list(SMPLH_BODY_PARENTS)
    for side in ("left", "right"):
        wrist = names.index(f"{side}_wrist")
        for finger in FINGERS:
            for k in (1, 2, 3):
                parents.append(wrist if k == 1 else len(names) - 1)
                names.append(f"{side}_{finger}{k}")
    return Skeleton.from_names("smplh52", names, parents)


def _build_cmu31() -> Skeleton:
    names_parents = (
        ("Hips", -1), ("LHipJoint", 0), ("LeftUpLeg", 1), ("LeftLeg", 2), ("LeftFoot", 3),
        ("LeftToeBase", 4), ("RHipJoint", 0), ("RightUpLeg", 6), ("RightLeg", 7), ("RightFoot", 8),
        ("RightToeBase", 9), ("LowerBack", 0), ("Spine", 11), ("Spine1", 12), ("Neck", 13),
        ("Neck1", 14), ("Head", 15), ("LeftShoulder", 13), ("LeftArm", 17), ("LeftForeArm", 18),
        ("LeftHand", 19), ("LeftFingerBase", 20), ("LeftHandIndex1", 21), ("LThumb", 20),
        ("RightShoulder", 13), ("RightArm", 24), ("RightForeArm", 25), ("RightHand", 26),
        ("RightFingerBase", 27), ("RightHandIndex1", 28), ("RThumb", 27),
    )  # fmt: skip
    return Skeleton.from_names("cmu31", [n for n, _ in names_parents], [p for _, p in names_parents])


SMPLH52 = _build_smplh52()
CMU31 = _build_cmu31()

# CMU joint for each of smplh52's 22 body joints. CMU's "LeftFoot" is the ankle and "LeftToeBase" the
# ball of the foot, which SMPL calls "left_foot". CMU's LowerBack, Neck and shoulders have zero offsets
# from their parents, so spine1 sits on the pelvis and the collars on spine3 (zero-length bones).
CMU31_TO_SMPLH22 = {
    "pelvis": "Hips", "left_hip": "LeftUpLeg", "right_hip": "RightUpLeg", "spine1": "LowerBack",
    "left_knee": "LeftLeg", "right_knee": "RightLeg", "spine2": "Spine", "left_ankle": "LeftFoot",
    "right_ankle": "RightFoot", "spine3": "Spine1", "left_foot": "LeftToeBase",
    "right_foot": "RightToeBase", "neck": "Neck1", "left_collar": "LeftShoulder",
    "right_collar": "RightShoulder", "head": "Head", "left_shoulder": "LeftArm",
    "right_shoulder": "RightArm", "left_elbow": "LeftForeArm", "right_elbow": "RightForeArm",
    "left_wrist": "LeftHand", "right_wrist": "RightHand",
}  # fmt: skip

SKELETONS: dict[str, Skeleton] = {s.name: s for s in (SMPLH52, CMU31)}


def body_skeleton(skeleton: Skeleton, name: str | None = None) -> Skeleton:
    """The skeleton restricted to its body joints (the first J_B joints must be the body): itself where
    it has no fingers, SMPLH22 for smplh52's body."""
    if not skeleton.has_hands:
        return skeleton
    jb = len(skeleton.body_indices)
    if not np.array_equal(skeleton.body_indices, np.arange(jb)):
        raise SkeletonError(f"skeleton {skeleton.name!r}: body joints must come before finger joints")
    names = skeleton.joint_names[:jb]
    if name is None and "smplh22" in SKELETONS and tuple(names) == SKELETONS["smplh22"].joint_names:
        return SKELETONS["smplh22"]
    return Skeleton.from_names(name or f"{skeleton.name}_body", names, skeleton.parents[:jb])


SMPLH22 = body_skeleton(SMPLH52, "smplh22")
SKELETONS[SMPLH22.name] = SMPLH22


def get_skeleton(name: str) -> Skeleton:
    """The named skeleton; the error lists the known names."""
    try:
        return SKELETONS[name]
    except KeyError:
        raise SkeletonError(f"unknown skeleton {name!r}; known: {', '.join(sorted(SKELETONS))}") from None


def resolve_skeleton(name: str, joint_names: Sequence[str], parents: Sequence[int], *,
                     rest_offsets: np.ndarray | None = None) -> Skeleton:
    """The skeleton a file names: a known one checked against the file's joints (its own rest pose),
    else a generic one (with the file's `rest_offsets` (J, 3) [m] where it has them)."""
    if name in SKELETONS:
        skel = SKELETONS[name]
        skel.check_matches(joint_names, parents)
        return skel
    return Skeleton.from_names(name, joint_names, parents, rest_offsets=rest_offsets)


def joint_map(source: Skeleton, target: Skeleton, mapping: dict[str, str]) -> np.ndarray:
    """(J_target,) source index for each target joint, from a {target name: source name} map."""
    missing = [n for n in target.joint_names if n not in mapping]
    if missing:
        raise SkeletonError(f"joint map to {target.name!r} lacks targets {missing}")
    return np.asarray([source.index(mapping[n]) for n in target.joint_names], dtype=np.int64)


# Data-set skeletons (added by the data-set loaders, remos_sim/datasets) ---------------------------

REMOCAP_FINGERS = ("Pinky", "Ring", "Middle", "Index", "Thumb")


def _remocap_arm(side: str, parent: int, start: int) -> list[tuple[str, int]]:
    """25 joints of one ReMoCap arm in pre-order: shoulder .. hand, hand end site, 5 x 4 finger joints."""
    out = [(f"{side}Shoulder", parent), (f"{side}Arm", start), (f"{side}ForeArm", start + 1),
           (f"{side}Hand", start + 2), (f"{side}HandEnd", start + 3)]  # fmt: skip
    wrist = start + 3
    for finger in REMOCAP_FINGERS:
        base = start + len(out)
        out += [(f"{side}Hand{finger}1", wrist), (f"{side}Hand{finger}2", base),
                (f"{side}Hand{finger}3", base + 1), (f"{side}Hand{finger}3End", base + 2)]  # fmt: skip
    return out


def _build_remocap69() -> Skeleton:
    """ReMoCap's 69 joints (../shared/DATA-FORMATS.md): the bvh-converter CSV order, a pre-order walk of
    the BVH with End Sites named ``<parent>End``. 27 body joints and 21 per hand (the strict descendants
    of ``LeftHand`` / ``RightHand``: the hand's end site and 4 joints per finger)."""
    np_ = [("Hips", -1)]
    for side in ("Right", "Left"):
        b = len(np_)
        np_ += [(f"{side}UpLeg", 0), (f"{side}Leg", b), (f"{side}Foot", b + 1), (f"{side}ToeBase", b + 2),
                (f"{side}ToeBaseEnd", b + 3)]  # fmt: skip
    np_ += [("Spine", 0), ("Spine1", 11), ("Spine2", 12), ("Spine3", 13)]
    np_ += _remocap_arm("Right", 14, len(np_))
    np_ += _remocap_arm("Left", 14, len(np_))
    np_ += [("Spine4", 14), ("Neck", 65), ("Head", 66), ("HeadEnd", 67)]
    return Skeleton.from_names("remocap69", [n for n, _ in np_], [p for _, p in np_])


# ExPI's joint names as the mocap_cleaned.tsv columns give them (per person); the skeleton puts
# ``back`` first, as the root. ExPI has no pelvis joint; the tree below is ours (DATA-FORMATS.md gives
# no bones): the head markers hang from the forehead, the forehead, shoulders and hips from the back.
EXPI_FILE_JOINTS = (
    "fhead", "lhead", "rhead", "back", "lshoulder", "rshoulder", "lelbow", "relbow", "lwrist", "rwrist",
    "lhip", "rhip", "lknee", "rknee", "lheel", "rheel", "ltoes", "rtoes",
)  # fmt: skip
_EXPI_TREE = (
    ("back", None), ("fhead", "back"), ("lhead", "fhead"), ("rhead", "fhead"), ("lshoulder", "back"),
    ("rshoulder", "back"), ("lelbow", "lshoulder"), ("relbow", "rshoulder"), ("lwrist", "lelbow"),
    ("rwrist", "relbow"), ("lhip", "back"), ("rhip", "back"), ("lknee", "lhip"), ("rknee", "rhip"),
    ("lheel", "lknee"), ("rheel", "rknee"), ("ltoes", "lheel"), ("rtoes", "rheel"),
)  # fmt: skip


def _build_expi(name: str, drop: tuple[str, ...]) -> Skeleton:
    """ExPI's joints without `drop`, built explicitly (the name heuristics do not read ``lwrist``).
    Ankles are the heel markers, toes the toe markers; no finger joints."""
    tree = [(n, p) for n, p in _EXPI_TREE if n not in drop]
    names = tuple(n for n, _ in tree)
    parents = tuple(-1 if p is None else names.index(p) for _, p in tree)

    def lr(base: str) -> tuple[int, int]:
        return names.index("l" + base), names.index("r" + base)

    mirror = tuple(names.index({"l": "r", "r": "l"}[n[0]] + n[1:]) if n[0] in "lr" else j
                   for j, n in enumerate(names))
    return Skeleton(name, names, parents, (False,) * len(names), lr("wrist"), lr("heel"), lr("toes"), mirror)


REMOCAP69 = _build_remocap69()
EXPI18 = _build_expi("expi18", ())
# The paper (appendix B) drops two of the three head markers; "thead"/"rhead" in its text, which we
# read as lhead/rhead (there is no "thead" in ExPI's list): forehead kept, 16 joints.
EXPI16 = _build_expi("expi16", ("lhead", "rhead"))
for _s in (REMOCAP69, EXPI18, EXPI16):
    SKELETONS[_s.name] = _s
del _s
