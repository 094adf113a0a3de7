"""Physics: MJCF humanoids (MjSpec), retargeting, PD tracking with contact-aware inverse dynamics,
contact statistics, plausibility metrics on the ground-contact geometry, BVH export of the simulated
motion, and :func:`track_to_sim` (what ``remos-sim track`` does, as a library function)."""

from remos_sim.physics.bvh_export import humanoid_bvh, write_sim_bvh
from remos_sim.physics.contacts import ContactRecord, summarize_contacts
from remos_sim.physics.ground import (
    GroundHeights,
    SoleModel,
    ground_capsules,
    kinematic_heights,
    scene_sole_model,
    simulated_heights,
    sole_model,
)
from remos_sim.physics.mjcf import BodyGeometry, HumanoidConfig, SceneConfig, build_scene, person_geometry
from remos_sim.physics.retarget import PersonKinematics, RetargetConfig, RetargetResult, retarget
from remos_sim.physics.simfile import sim_clip, track_stats, track_to_sim
from remos_sim.physics.tracker import TrackConfig, TrackResult, track, track_arrays, track_batch

__all__ = [
    "BodyGeometry", "ContactRecord", "HumanoidConfig", "PersonKinematics", "RetargetConfig", "RetargetResult",
    "SceneConfig", "TrackConfig", "TrackResult", "build_scene", "person_geometry", "retarget",
    "summarize_contacts", "track", "track_arrays", "track_batch", "humanoid_bvh", "write_sim_bvh",
    "GroundHeights", "SoleModel", "ground_capsules", "kinematic_heights", "scene_sole_model", "simulated_heights",
    "sole_model", "sim_clip", "track_stats", "track_to_sim",
]  # fmt: skip
