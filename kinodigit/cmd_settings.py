"""``kinodigit settings [TRIAL]``: the settings tree in force, as TOML, each key with its meaning.

A thin shell over :func:`kinodigit.settings.settings_to_toml`: the defaults,
then ``TRIAL/trial.toml``'s ``[settings]`` tables, then ``--set`` (the same
tree ``kinodigit run TRIAL --set ...`` would use). The output can be pasted
under ``[settings]`` in a ``trial.toml``, each section's header prefixed
with ``settings.`` (``--trial-toml`` prints it that way).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["COMMAND", "add_parser", "run"]

COMMAND = "settings"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        COMMAND, help="print the settings tree in force (defaults, trial.toml [settings], --set) as TOML",
        description="Print every key of the settings tree with its value and meaning: the defaults, then "
                    "TRIAL/trial.toml's [settings] tables, then --set SECTION.KEY=VALUE.",
    )
    p.add_argument("trial", type=Path, nargs="?", default=None, help="trial folder (default: the defaults alone)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", dest="assignments",
                   help="set one key (repeat as needed)")
    p.add_argument("--changed", action="store_true", help="only the keys that differ from the defaults")
    p.add_argument("--trial-toml", action="store_true",
                   help="section headers as trial.toml needs them ([settings.tracking.template], ...)")
    return p


def run(args, progress) -> int:
    import tomli_w

    from .settings import RunSettings, apply_overrides, settings_diff, settings_to_toml
    from .trial import TrialError, read_trial

    base = read_trial(args.trial).settings if args.trial is not None else RunSettings()
    try:
        settings = apply_overrides(base, args.assignments)
    except ValueError as exc:
        raise TrialError(str(exc)) from None
    if args.changed:
        diff = settings_diff(settings, RunSettings())
        text = tomli_w.dumps({"settings": diff} if args.trial_toml else diff) if diff else ""
    else:
        text = settings_to_toml(settings)
        if args.trial_toml:
            text = "".join(f"[settings.{line[1:]}\n" if line.startswith("[") else line + "\n"
                           for line in text.splitlines())
    print(text, end="")
    return 0
