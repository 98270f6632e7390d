"""Looking at runs: the arm's visual model, offscreen video (`animate`), the
interactive viewer (`view`), the self-contained HTML report (`report`) and
saved runs read back (`load_run`). Heavy libraries (MuJoCo's renderer, the
video encoder, plotly) are imported only by the function that needs them."""

from .load import RunDirError, load_run

__all__ = ["RunDirError", "load_run"]
