"""The lab page's WebAssembly module: how it is built from crates/lwrsim-wasm,
reproducibly, so that the committed `lwrsim/data/lab/lwrsim_wasm.wasm` can be
checked against the source (tests/test_lab.py rebuilds it and compares bytes).

    python -m lwrsim.viz.labwasm           # rebuild and replace the committed module

The build: `cargo build -p lwrsim-wasm --target wasm32-unknown-unknown --release`
(the workspace's release profile: fat LTO, one codegen unit) in a target folder
of its own, with the paths the binary would carry (the checkout, cargo's
registry) remapped to fixed names (`--remap-path-prefix`), so the bytes depend
on the source and the toolchain only. `lwrsim_wasm.json` beside the module
records the toolchain (`rustc -V`) and the module's SHA-256."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

TARGET = "wasm32-unknown-unknown"
PACKAGE = "lwrsim-wasm"


def repo_root() -> Path | None:
    """The source checkout this package runs from (None for an installed package)."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / "crates" / "lwrsim-wasm" / "Cargo.toml").is_file() else None


def committed() -> tuple[Path, Path]:
    """The committed module and its record, in the package's data."""
    here = Path(__file__).resolve().parents[1] / "data" / "lab"
    return here / "lwrsim_wasm.wasm", here / "lwrsim_wasm.json"


def rustc_version() -> str:
    return subprocess.run(["rustc", "-V"], capture_output=True, text=True, check=True).stdout.strip()


def build(root: Path, target_dir: Path) -> Path:
    """Builds the module from `root`'s source into `target_dir`; returns the .wasm."""
    cargo_home = Path(os.environ.get("CARGO_HOME", Path.home() / ".cargo")).resolve()
    flags = [f"--remap-path-prefix={root.resolve()}=/lwrsim", f"--remap-path-prefix={cargo_home}=/cargo"]
    env = dict(os.environ, CARGO_TARGET_DIR=str(target_dir), RUSTFLAGS=" ".join(flags))
    env.pop("CARGO_ENCODED_RUSTFLAGS", None)
    subprocess.run(
        ["cargo", "build", "--locked", "-p", PACKAGE, "--target", TARGET, "--release"], cwd=root, env=env, check=True
    )
    return target_dir / TARGET / "release" / "lwrsim_wasm.wasm"


def record(wasm: bytes) -> dict:
    return {
        "rustc": rustc_version(),
        "sha256": hashlib.sha256(wasm).hexdigest(),
        "bytes": len(wasm),
        "command": f"cargo build --locked -p {PACKAGE} --target {TARGET} --release (python -m lwrsim.viz.labwasm)",
    }


def main() -> int:
    root = repo_root()
    if root is None:
        print("lwrsim.viz.labwasm: run it from a source checkout (crates/lwrsim-wasm not found)", file=sys.stderr)
        return 2
    built = build(root, root / "target" / "lab-wasm")
    wasm, rec = committed()
    shutil.copyfile(built, wasm)
    rec.write_text(json.dumps(record(wasm.read_bytes()), indent=2) + "\n")
    print(f"written {wasm} ({wasm.stat().st_size} bytes) and {rec.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
