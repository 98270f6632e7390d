"""Running a scenario: the one description of a run (`RunPlan`, plan.py) built
from the objects of build.py, the loop run in the core, the Cartesian tracking
read from its log (tracking.py), Python controllers loaded (controllers.py), and
one scenario on both plants (comparison.py)."""

from .comparison import Comparison, compare
from .plan import RunPlan, plan_run, reference, run, run_plan

__all__ = ["Comparison", "RunPlan", "compare", "plan_run", "reference", "run", "run_plan"]
