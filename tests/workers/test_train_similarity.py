"""Training follows the robot's units: the authors' table and its exact image on a dynamically similar robot give
the same fit. The control sensitivity J's finite-difference step is in the robot's force unit (an absolute 0.01 N
made the image's Adam fit differ by 1.6e-4 in its weights after 300 epochs; issue 31's trial found different plans).
L-BFGS is left out: it amplifies differences of 1e-11 into the fit's last digits (measured: J perturbed by 1e-9
moved the final loss by 3.5e-3 relative), which is the "up to the policy's fit" of the similarity rule."""

import numpy as np

from workers.jobspec import TrainConfig
from workers.model.robot import PAPER, SMALL, similarity
from workers.reference_data import load_table
from workers.train import TrainingData, control_sensitivity, fit_policy
from workers.trajopt import Bounds


def _table_on(robot) -> TrainingData:
    t = load_table()
    keep = t["level"] > 0
    u = similarity(PAPER, robot)
    pair = lambda a, b: np.c_[t[a][keep] * u.speed, t[b][keep] * u.length]
    controls = np.c_[t["theta"][keep], t["p_c"][keep] * u.force, t["p_r"][keep] * u.force]
    return TrainingData(pair("fixed_xdot", "fixed_y"), pair("xdot", "y"), controls, pair("next_xdot", "next_y"), [1],
                        Bounds.for_robot(robot), robot.lyapunov(), robot.params)


def test_the_control_sensitivity_of_the_image_is_the_papers_in_its_units():
    a, b = _table_on(PAPER), _table_on(SMALL)
    u = similarity(PAPER, SMALL)
    ja = control_sensitivity(a.x_k, a.u, a.params, a.bounds)
    jb = control_sensitivity(b.x_k, b.u, b.params, b.bounds)
    scale = np.array([[u.speed] * 3, [u.length] * 3]) / np.array([1.0, u.force, u.force])
    expected = ja * scale
    assert np.all(np.abs(jb - expected).max(0) <= 1e-7 * np.abs(expected).max(0))


def test_the_image_of_the_table_gives_the_same_fit():
    cfg = TrainConfig(epochs=300, lbfgs_iterations=0, ensemble=1)
    ta, _, ha = fit_policy(_table_on(PAPER), cfg)
    tb, _, hb = fit_policy(_table_on(SMALL), cfg)
    assert abs(ha[-1] - hb[-1]) <= 1e-8 * ha[-1]
    assert max(float(np.max(np.abs(ta[k] - tb[k]))) for k in ta) <= 1e-6
