"""The refinement NLP's fingertip penetration planes (``grasp.problem``) and the re-planing of ``grasp.refine``."""

from __future__ import annotations

import numpy as np
import pytest

from grasp.chain import NX
from grasp.problem import GraspProblem, ProblemConfig, relaxed_fingers
from grasp.wrench import force_generators
from models.kinematics import robot_model
from models.robot import names

K = len(names.FINGERTIP_SITES)


@pytest.fixture(scope="module")
def prob() -> GraspProblem:
    return GraspProblem(robot_model(), ProblemConfig(max_iter=5))


def _params(prob: GraspProblem, x: np.ndarray, tgt: np.ndarray, nrm: np.ndarray, **kw) -> np.ndarray:
    f, tq = force_generators(nrm, prob.cfg.friction)
    g = prob.cfg.friction.per_contact
    return prob.params(np.zeros(3), np.eye(3), x, x, 0.0, tgt, nrm, np.ones(K), f.reshape(K, g, 3),
                       tq.reshape(K, g, 3), np.zeros(3), **kw)


def test_tip_penetration_is_measured_against_the_given_planes(prob):
    """Default: the tangent plane at each target; given planes: exactly -(tip - s).m for each fingertip."""
    rng = np.random.default_rng(0)
    x = np.concatenate([np.zeros(NX - 12), relaxed_fingers()])
    tips = np.asarray(prob.tips_fn(x, _params(prob, x, np.zeros((K, 3)), np.tile([0, 0, 1.0], (K, 1))))[0]).T
    nrm = rng.normal(size=(K, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    tgt = tips + rng.normal(scale=0.02, size=(K, 3))
    default = np.asarray(prob.tip_pen_fn(x, _params(prob, x, tgt, nrm))).ravel()
    np.testing.assert_allclose(default, -np.einsum("kj,kj->k", tips - tgt, nrm), atol=1e-12)
    depth = rng.uniform(-0.01, 0.02, K)  # < 0: in front of the plane, > 0: behind it
    plane_n = np.tile([1.0, 0.0, 0.0], (K, 1))
    plane_p = tips + depth[:, None] * plane_n
    got = np.asarray(prob.tip_pen_fn(x, _params(prob, x, tgt, nrm, pen_pt=plane_p, pen_nrm=plane_n))).ravel()
    np.testing.assert_allclose(got, depth, atol=1e-12)
    # the attraction targets are unchanged by the planes: the same tips, the same distances
    t2 = np.asarray(prob.tips_fn(x, _params(prob, x, tgt, nrm, pen_pt=plane_p, pen_nrm=plane_n))[0]).T
    np.testing.assert_array_equal(t2, tips)


def test_true_tip_cost_uses_the_signed_distance_not_a_plane():
    """The re-solve's acceptance cost: la * labelled distances to the targets + lp * depth inside the surface."""
    from grasp.refine import _true_tip_cost

    cfg = ProblemConfig(la=50.0, lp=1000.0)
    tips = np.zeros((K, 3))
    target = np.zeros((K, 3))
    target[0] = (0.03, 0.04, 0.0)  # 5 cm from tip 0
    target[1] = (0.0, 0.0, 0.01)  # 1 cm, but tip 1 is unlabelled
    label = np.zeros(K)
    label[0] = 1.0
    sdf = np.full(K, 0.002)  # outside: no penetration ...
    sdf[3] = -0.004  # ... but tip 3 is 4 mm inside
    assert _true_tip_cost(tips, sdf, target, label, cfg) == pytest.approx(50.0 * 0.05 + 1000.0 * 0.004)
