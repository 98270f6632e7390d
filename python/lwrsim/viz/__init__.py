"""Looking at runs: the arm's visual model, offscreen video (`animate`), the
interactive viewer (`view`), the self-contained HTML report (`report`) and
saved runs read back (`load_run`). Heavy libraries (MuJoCo's renderer, the
video encoder, plotly.js) are read only by the function that needs them."""

__all__ = ["RunDirError", "load_run"]


def __getattr__(name: str):
    # Lazy: lwrsim imports lwrsim.viz.gl first thing, before the rest of the package.
    if name in __all__:
        from ..output import reader as load

        return getattr(load, name)
    raise AttributeError(name)
