"""Export of tracked scenes: USD (``usd``), preview video and contact sheet (``render``), report (``report``).

Reads SIM.npz data only (``simdata``); never imports ``physics``, ``nn`` or ``train``. Heavy libraries
(pxr, mujoco rendering, matplotlib) are imported inside the functions that need them.
"""

from remos_sim.export.simdata import Contacts, SimScene, body_poses, geom_poses, load_sim

__all__ = ["Contacts", "SimScene", "body_poses", "geom_poses", "load_sim"]
