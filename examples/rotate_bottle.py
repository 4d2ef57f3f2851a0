"""Turn the regular bottle in the Allegro hand with seed 001's controller, then look at what happened.

    python examples/rotate_bottle.py            # writes rotate_*.png next to where you run it

The controller sees only joint angles and tactile frames; the metrics compare
its work with the simulator's truth.
"""

from __future__ import annotations

from dexskill.control import Direction, Phase, VirtualContactConfig
from dexskill.experiments import RotationOptions, plot_forces, plot_joints, plot_rotation, run_rotation
from dexskill.sim import load_object

# Ten iterations clockwise, five holding still, then counter-clockwise until the workspace ends.
protocol = (
    Phase(Direction.CW, until_limit=False, iterations=10),
    Phase(Direction.STOP, until_limit=False, iterations=5),
    Phase(Direction.CCW),
)
options = RotationOptions(protocol=protocol, controller=VirtualContactConfig(zeta_m=0.001))
run = run_rotation(load_object("bottle"), options)

for phase in run.metrics()["phases"]:
    print(
        f"{phase['direction']:>4}: {phase['iterations']:3d} iterations, "
        f"turned {phase['rotation_deg']:+6.1f}° (touch says {phase['estimated_rotation_deg']:+6.1f}°), "
        f"ended by {phase['ended_by']}"
    )
print("dropped:", run.dropped, run.message)
plot_joints(run, "rotate_joints.png")
plot_forces(run, "rotate_forces.png")
plot_rotation(run, "rotate_rotation.png")
