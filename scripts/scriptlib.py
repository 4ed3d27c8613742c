"""Helpers shared by the measurement scripts in this directory (imported by them; not a
script itself): the repository paths, running the release `dynamocap`, editing one key of a
configuration text, `dynamocap model eval` on a list of states, the model's own torque error
along a trial's ground-truth motion, and a trial's IMU-block NIS."""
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


def inverse_dynamics_error(model_dir, rows, joints, window=5):
    """The URDF's inverse dynamics along a trial's ground-truth motion (encoder q, qd; qdd by
    central differences of qd over +-window samples) minus its `tau` columns: (the sample
    indices used, per joint the list of errors, per joint the gravity torque G(q) at them)."""
    n = len(joints)
    t = [float(r["t"]) for r in rows]
    q = [[float(r[f"{j}.q"]) for j in joints] for r in rows]
    qd = [[float(r[f"{j}.qd"]) for j in joints] for r in rows]
    tau = [[float(r[f"{j}.tau"]) for j in joints] for r in rows]
    ks = range(window, len(rows) - window)
    dyn = model_eval(model_dir, [{"q": q[k], "qd": qd[k], "tau": [0.0] * n} for k in ks])["samples"]
    grav = model_eval(model_dir, [{"q": q[k], "qd": [0.0] * n, "tau": [0.0] * n} for k in ks])["samples"]
    err = [[] for _ in joints]
    for s, k in zip(dyn, ks):
        dt = t[k + window] - t[k - window]
        qdd = [(qd[k + window][i] - qd[k - window][i]) / dt for i in range(n)]
        for i in range(n):
            tid = sum(s["M"][i][c] * qdd[c] for c in range(n)) + s["bias"][i]
            err[i].append(tid - tau[k][i])
    return list(ks), err, [[g["bias"][i] for g in grav] for i in range(n)]
