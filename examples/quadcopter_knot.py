"""A quadcopter following the knot curve (5.2) with the thrust and body-rate controller of Ch. 4."""

from vfnav import VectorField, control, curves, gains, sim

knot = curves.named("knot")  # (5.2)
field = VectorField(knot, speed=4.0, gain=gains.atan(k_f=1.0))
ctl = control.Quadcopter(field, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05)
model = sim.Quadcopter(mass=0.5, drag=0.05)
result = sim.simulate(model, ctl.policy(), model.make_state([3.0, -2.0, 1.0]), 20.0,
                      dt=0.002, control_dt=0.01)
D_end = float(result.signals["D"][-1])
print(f"distance to the curve at the end: {D_end:.4f} m ({result.reason.name})")
# The thesis' claim (Proposition 4): D goes to 0; at 100 Hz control the hold leaves about 1 cm.
assert D_end < 0.02, D_end
