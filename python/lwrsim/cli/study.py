"""The study command: `sweep` (a study file run on every core or a Ray cluster)."""

from __future__ import annotations


def _cmd_sweep(args) -> int:
    from ..study.studyfile import sweep_command

    return sweep_command(args)


def add_commands(sub) -> None:
    sw = sub.add_parser("sweep", help="run a study (a scenario and its variations) on every core or a Ray cluster")
    sw.add_argument("study", help="a study TOML file, or a built-in study name (docs/studies.md)")
    sw.add_argument("--out", default=None, help="study directory (default runs/NAME-TIMESTAMP)")
    sw.add_argument("--workers", type=int, default=None, help="worker threads (default: every core)")
    sw.add_argument("--force", action="store_true", help="replace a previous output in --out")
    sw.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run on Ray: 'auto' (a running cluster), 'local' (start one here) or the head's address")
    sw.set_defaults(func=_cmd_sweep)
