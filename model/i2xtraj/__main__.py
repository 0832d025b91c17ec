"""python3 -m i2xtraj {train,evaluate,export} --help"""
from __future__ import annotations

import argparse
import json
import sys

from . import evaluate, export, train


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m i2xtraj", description="I2XTraj-RT reference model")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module, text in [("train", train, "train (resumable, data-parallel with torch.distributed.run)"),
                               ("evaluate", evaluate, "evaluate on the test split: report.json + report.md"),
                               ("export", export, "ONNX + model card + golden I/O + calibration set")]:
        p = sub.add_parser(name, help=text, description=module.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(module=module)
    args = parser.parse_args(argv)
    try:
        result = args.module.run(args)
    except ValueError as err:
        print(f"i2xtraj {args.command}: {err}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
