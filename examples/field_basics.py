"""Curves, closest points and the vector field in a few lines (the README's first example)."""

import numpy as np

from vfnav import VectorField, curves, gains

c = curves.Parametric(lambda s: np.c_[2 * np.cos(s), 1.2 * np.sin(s)],
                      interval=(0, 2 * np.pi), closed=True)
q = c.closest([3.0, 0.5])  # s, point, distance, vector, tangent, unique
field = VectorField(c, speed=1.2, gain=gains.atan(k_f=2.0))
v = field.velocity([[3.0, 0.5], [0.0, 2.0]])  # (..., n) points -> (..., n) velocities
out = field.evaluate([3.0, 0.5])  # velocity, D, closest point, s*, tangent, components, eta
J = field.jacobian([3.0, 0.5])  # (..., n, n)

# The field has the constant speed v_r and its convergent part is orthogonal to the tangent.
assert np.allclose(np.linalg.norm(v, axis=-1), 1.2, atol=1e-12)
assert abs(float(np.dot(out.convergent, out.tangent))) < 1e-12
print(f"D = {float(q.distance):.6f}, s* = {float(q.s):.6f}, |Phi| = {np.linalg.norm(v[0]):.3f}")
