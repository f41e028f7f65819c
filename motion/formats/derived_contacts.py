"""Contact labels for clips that carry none: body-part skin distance to the object surface.

Each SMPL-H body part is represented by skin samples of the posed body model
(world frame, metres); a part's distance to the object is the smallest signed
distance of its samples to the object surface, and the labels are
:func:`motion.contact.contact_labels` of those distances (1 at or below
``delta_contact``, -1 beyond ``delta_far``, 0 between).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from motion.contact import DELTA_CONTACT, DELTA_FAR, ContactThresholds, PartSamples, contact_labels, part_distances
from motion.errors import HumanDataError
from motion.skeleton import smplh_skeleton

__all__ = ["ContactDerivation", "derive_contacts"]

log = logging.getLogger(__name__)

SdfMode = Literal["auto", "primitives", "hull", "mesh"]


@dataclass(frozen=True)
class ContactDerivation:
    """How derived labels are computed.

    ``delta_contact``/``delta_far`` (m): the label thresholds; ``sdf``: the object
    geometry (``models.objects.from_mesh`` ``sdf=``: auto = the mesh if watertight,
    else its convex hull); ``points_per_part``: skin samples per body part
    (farthest-point), None for every vertex.
    """

    delta_contact: float = DELTA_CONTACT
    delta_far: float = DELTA_FAR
    sdf: SdfMode = "auto"
    points_per_part: int | None = 64


def derive_contacts(points: np.ndarray, samples: PartSamples, joints: np.ndarray, object_pose: np.ndarray,
                    mesh: Path, name: str, cfg: ContactDerivation) -> tuple[np.ndarray, dict[str, Any]]:
    """Labels ``(T, 52)`` from skin-sample distances to the object surface, and what was done.

    Args:
        points: ``(T, K, 3)`` world positions (m) of the skin samples ``samples`` names.
        samples: which body part each sample belongs to.
        joints: ``(T, 52, 3)`` world joint positions (m); stand-ins for parts without skin.
        object_pose: ``(T, 7)`` object mesh frame, position (m) + wxyz.
        mesh: the object's mesh file; ``name`` its object name.

    Raises:
        HumanDataError: naming the mesh when its signed distance cannot be built.
    """
    from models.geometry import ObjectSDF
    from models.geometry.union import union_sdf
    from models.objects import from_mesh

    t0 = time.perf_counter()
    try:
        obj = from_mesh(mesh, name, 1.0, sdf=cfg.sdf)  # mass is irrelevant for distances
    except (ValueError, OSError) as e:  # FileNotFoundError is an OSError
        raise HumanDataError(f"{mesh}: cannot build the object's signed distance ({cfg.sdf}): {e}") from e
    sdf = ObjectSDF(obj)
    n_parts = len(smplh_skeleton().names)
    pts, part = points, samples.part
    empty = samples.empty_parts()
    if empty.size:  # a body without skin vertices (unusual models): use its joint
        pts = np.concatenate([pts, joints[:, empty]], axis=1)
        part = np.concatenate([part, empty])
    bound = None
    if obj.sdf_source == "mesh" and obj.primitives:
        # the fitted primitive encloses the mesh (grown by eps if not quite): its analytic distance
        # is a lower bound that spares most exact (slow) mesh queries
        eps = max(0.0, float(union_sdf(obj.primitives, obj.mesh.vertices).max()))
        bound = lambda p: union_sdf(obj.primitives, p) - eps
    d = part_distances(pts, part, n_parts, object_pose[:, :3], object_pose[:, 3:], sdf.sdf, obj.bounds,
                       cfg.delta_far, lower_bound=bound)
    labels = contact_labels(d, ContactThresholds(cfg.delta_contact, cfg.delta_far))
    radius = samples.radius[np.isfinite(samples.radius)]
    info = {
        "source": "derived from body-part skin distance to the object surface",
        "delta_contact_m": cfg.delta_contact,
        "delta_far_m": cfg.delta_far,
        "object_sdf": f"{sdf.method} ({obj.sdf_source}); " + "; ".join(obj.notes),
        "samples": int(part.size),
        "max_sample_radius_m": float(radius.max()) if radius.size else 0.0,
        "parts_without_skin": [smplh_skeleton().names[i] for i in empty],
    }
    log.info("%s: contact labels from %d skin samples in %.2f s", mesh.name, part.size, time.perf_counter() - t0)
    return labels, info
