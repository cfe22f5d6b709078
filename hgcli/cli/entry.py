"""The `hg` console script: Ctrl-C and SIGTERM are taken (:mod:`hgcli.interrupts`) before
anything heavy is imported, so that an interrupt during start-up ends with one line and exit
code 130 like one during a run, never a traceback."""

from __future__ import annotations

import sys


def main() -> int:
    from hgcli import interrupts

    interrupts.install()
    try:
        from hgcli.cli.main import main as run

        interrupts.checkpoint()
    except KeyboardInterrupt as err:
        print(f"hg: {'terminated (SIGTERM)' if 'SIGTERM' in str(err) else 'interrupted'}",
              file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
