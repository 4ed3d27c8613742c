"""Helpers shared by the measurement scripts in this directory (imported by them; not a
script itself): the repository paths, running the release `dynamocap`, editing one key of a
configuration text, `dynamocap model eval` on a list of states, and the model's own torque
error along a trial's ground-truth motion (`dynamocap model torque-floor`)."""
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared")
BIN = os.path.join(ROOT, "target", "release", "dynamocap")
CONFIGS = os.path.join(ROOT, "host-sim", "configs")


def sh(args):
    """Runs a command; its stdout, or exits with its stderr."""
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(args)}\n{r.stderr}")
    return r.stdout


def set_key(text, section, key, value):
    """Sets `key = value` inside `[section]` of a TOML text (adds it if absent)."""
    lines = text.split("\n")
    start = next(i for i, l in enumerate(lines) if l.strip() == f"[{section}]")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("[")), len(lines))
    for i in range(start + 1, end):
        if re.match(rf"^{key}\s*=", lines[i]):
            lines[i] = f"{key} = {value}"
            return "\n".join(lines)
    lines.insert(start + 1, f"{key} = {value}")
    return "\n".join(lines)


def model_eval(model_dir, states):
    """`dynamocap model eval` on a list of states ({"q", "qd", "tau"}): its JSON output."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump({"states": states}, fh)
        path = fh.name
    try:
        return json.loads(sh([BIN, "model", "eval", "--model-dir", model_dir, "--states", path]))
    finally:
        os.unlink(path)


def torque_floor(model_dir, trial, window=5, per_sample=False):
    """`dynamocap model torque-floor` (JSON) on a trial CSV: the model's own torque error
    along the trial's ground-truth motion (qdd by central differences of qd over +-window
    samples), per joint; with `per_sample` also every sample's error and the model's gravity
    torque G(q) (see `dynamocap model torque-floor --help`)."""
    args = [BIN, "model", "torque-floor", "--model-dir", model_dir, "--trial", trial,
            "--window", str(window)]
    return json.loads(sh(args + (["--per-sample"] if per_sample else [])))
