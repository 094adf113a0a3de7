"""Physics: MJCF humanoids (MjSpec), retargeting, PD tracking with contact-aware inverse dynamics,
contact statistics, plausibility metrics and BVH export of the simulated motion."""

from remos_sim.physics.bvh_export import humanoid_bvh, write_sim_bvh
from remos_sim.physics.contacts import ContactRecord, summarize_contacts
from remos_sim.physics.mjcf import BodyGeometry, HumanoidConfig, SceneConfig, build_scene, person_geometry
from remos_sim.physics.retarget import PersonKinematics, RetargetConfig, RetargetResult, retarget
from remos_sim.physics.tracker import TrackConfig, TrackResult, track, track_arrays, track_batch

__all__ = [
    "BodyGeometry", "ContactRecord", "HumanoidConfig", "PersonKinematics", "RetargetConfig", "RetargetResult",
    "SceneConfig", "TrackConfig", "TrackResult", "build_scene", "person_geometry", "retarget",
    "summarize_contacts", "track", "track_arrays", "track_batch", "humanoid_bvh", "write_sim_bvh",
]  # fmt: skip
