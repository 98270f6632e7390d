"""The lab page's speed in headless Chromium, side by side with the native core in
the same run: the 10 s joint scenario re-simulated in the page (WebAssembly)
and by `lwrsim.run` (the extension module), and the teach pose per slider move
(the core's pose and σ_min, then with the 3-D view redrawn), and the re-run
button's whole work phase by phase (run, log copy, table, plots, replay). Medians of
--repeat; the first re-run in the page is shown apart (before the browser's
optimising compiler has the module). The load average is printed beside them.

    python benchmarks/bench_lab.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import print_machine, table  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    exe = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
    if exe is None:
        print("no Chromium here (Debian: apt-get install chromium)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    import lwrsim
    from lwrsim.viz.lab import lab

    print_machine()
    print(f"load average before: {os.getloadavg()}")
    native = []
    for _ in range(args.repeat):
        native.append(lwrsim.run("joint", plant="analytic").summary["wall_time"] * 1e3)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        page_file = lab("joint", Path(tmp) / "lab.html")
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1300, "height": 1000})
        page.goto(page_file.as_uri(), timeout=180_000)  # slow on a loaded machine
        page.evaluate("window.lwrsimReady.then(() => true)")
        first = page.evaluate("lab.lastRun.ms")  # the run the page makes as it opens
        res = page.evaluate(f"""() => {{
            const s = lab.settingsOnScreen(), runs = [];
            for (let i = 0; i < {args.repeat}; i++) runs.push(lab.run(s).ms);
            const q = lab.q.slice(), moves = 2000;
            let t0 = performance.now();
            for (let i = 0; i < moves; i++) {{ q[1] = 0.5 * Math.sin(i * 1e-3); lab.pose(q); }}
            const pose = (performance.now() - t0) / moves;
            const slider = document.getElementById('q1'), k = 200;
            t0 = performance.now();
            for (let i = 0; i < k; i++) {{ slider.value = String(20 * Math.sin(i * 0.05));
                                          slider.dispatchEvent(new Event('input')); }}
            const move = (performance.now() - t0) / k;
            // The whole re-run as the button makes it: the run, the log copied out, the summary
            // table, the three plots (Plotly.react) and the replay, phase by phase.
            const phases = [];
            for (let i = 0; i < {args.repeat}; i++) {{
              const ph = lab.rerun().phases;
              // The plots out of view (drawn when scrolled to), timed apart.
              const t0 = performance.now();
              lab.drawAllPlots();
              ph.hidden_plots = performance.now() - t0;
              phases.push(ph);
            }}
            return {{runs, pose, move, phases, samples: lab.lastRun.rows}};
        }}""")
        browser.close()
    wasm = statistics.median(res["runs"])
    nat = statistics.median(native)
    print(f"load average after: {os.getloadavg()}")
    print(f"\njoint scenario on the analytic plant, {res['samples']} samples (10.9 s at 1 kHz), computed torque:\n")
    print(
        table(
            ["", "median", "best", "ratio to native"],
            [
                ["native core (lwrsim.run, the loop only)", f"{nat:.1f} ms", f"{min(native):.1f} ms", "1.0×"],
                [
                    "in Chromium (WebAssembly), re-run",
                    f"{wasm:.1f} ms",
                    f"{min(res['runs']):.1f} ms",
                    f"{wasm / nat:.1f}×",
                ],
                ["in Chromium, first run as the page opens", f"{first:.1f} ms", "", f"{first / nat:.1f}×"],
            ],
        )
    )
    ph = {k: statistics.median(p[k] for p in res["phases"]) for k in res["phases"][0]}
    print("\nthe re-run button, phase by phase (medians):\n")
    print(
        table(
            ["phase", "median"],
            [
                ["the run in the module (WebAssembly)", f"{ph['run']:.1f} ms"],
                ["the log copied out (6 columns)", f"{ph['log']:.1f} ms"],
                ["the summary table", f"{ph['table']:.1f} ms"],
                ["the plots on screen (Plotly.react, envelopes as typed arrays)", f"{ph['plots']:.1f} ms"],
                ["the replay (tool paths, first frame)", f"{ph['replay']:.1f} ms"],
                ["the whole re-run", f"{ph['total']:.1f} ms (best {min(p['total'] for p in res['phases']):.1f} ms)"],
                ["(apart: the plots out of view, drawn when scrolled to)", f"{ph['hidden_plots']:.1f} ms"],
            ],
        )
    )
    print("\nteach, per slider move:\n")
    print(
        table(
            ["", "mean"],
            [
                ["pose and σ_min (the core in WebAssembly)", f"{res['pose'] * 1e3:.1f} µs"],
                ["a slider's input event: pose, frames, the 3-D view redrawn", f"{res['move']:.2f} ms"],
            ],
        )
    )
    print(
        f"\ntargets of issue 20: re-run ≤ 100 ms ({'met' if wasm <= 100 else 'NOT met'}), "
        f"pose ≤ 1 ms per move ({'met' if res['pose'] <= 1 else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
