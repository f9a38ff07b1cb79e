"""Quickstart: identify a two-link arm's model from simulated data in a few seconds.

Run:  python examples/quickstart.py

It simulates the closed-form planar arm under a smooth sliding mode controller along two
different trajectories, trains the paper's IIM on the first, and scores one-step
predictions on the second beside the naive and oracle floors.
"""

import numpy as np

import robodyn as rd
from robodyn.reproduction.report import format_scores

robot = rd.robots.planar2()
controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
train_path = rd.CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
test_path = rd.CosineTrajectory(q_min=(-0.8, -1.2), q_max=(0.9, 1.3), omega=(1.1, 2.5), phi=(0.3, 1.0))

train = rd.simulate(robot, train_path, controller, T=10.0)   # Tp = 0.01 s, 1000 samples
test = rd.simulate(robot, test_path, controller, T=10.0)

model = rd.IIM(seed=0, epochs=200).fit(train)
scores = rd.evaluate(model, test)
print(format_scores(scores))

# The identified inverse inertia beside the true one at one configuration. Expect them to
# differ, by a lot: along one trajectory τ is nearly a function of the state, so the
# bias network P can explain γ without M⁻¹ being right (docs/paper.md, finding 3). Good
# one-step scores do not mean an identified inertia.
q = np.array([0.3, -0.4])
print("identified M^-1(q):\n", np.round(model.inverse_inertia(q), 3))
print("true M^-1(q):\n", np.round(np.linalg.inv(robot.inertia(q)), 3))
