"""From grounding to action: a simulated Franka Panda carries out the planning constraints (`lpmtool execute`).

- `plan.plan(world_model, constraints)`: motions from the world model only (perceived poses and boxes);
- `arm.Arm(spec)`: the scene in PyBullet with the Panda and its suction cup; `run(steps)` executes a plan;
- `judge.judge(...)`: the ground-truth checks, after the run;
- `run.execute(grounder, scene, text)`: the whole of `lpmtool execute`; `run.execute_constraints` from a world
  model and constraints directly.

See docs/EXECUTE.md.
"""

from lpmtool.execute.plan import PlanError, Step, plan
from lpmtool.execute.run import execute, execute_constraints

__all__ = ["PlanError", "Step", "execute", "execute_constraints", "plan"]
