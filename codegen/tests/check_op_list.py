"""Fails when the exporter's op list (model/i2xtraj/onnx_ops.py) and the
generator's (`i2x-codegen --list-ops`) differ, naming the ops on each side."""
import subprocess
import sys

codegen, model_dir = sys.argv[1], sys.argv[2]
sys.path.insert(0, model_dir)
from i2xtraj.onnx_ops import SUPPORTED_OPS  # noqa: E402

listed = subprocess.run([codegen, "--list-ops"], check=True, capture_output=True,
                        text=True).stdout.split()
if len(listed) != len(set(listed)):
    sys.exit(f"i2x-codegen --list-ops repeats an op: {sorted(listed)}")
only_codegen = sorted(set(listed) - SUPPORTED_OPS)
only_exporter = sorted(SUPPORTED_OPS - set(listed))
if only_codegen or only_exporter:
    sys.exit(f"op lists differ: only in i2x-codegen --list-ops: {only_codegen}; "
             f"only in onnx_ops.py SUPPORTED_OPS: {only_exporter}")
print(f"{len(listed)} ops, the same in both")
