"""What OpenSim 4.6 itself makes of a model and of a `.mot` written for it (used by
host-sim/tests/osim.rs; needs the `opensim` package). Prints one JSON line, last.

  opensim_check.py mot MODEL.osim EST.mot ESTIMATES.csv
      per coordinate of the model: its motion type, whether the .mot has its column, and the
      largest difference between the value OpenSim sets it to from the .mot (read as a
      Storage; OpenSim converts degrees for rotational coordinates only; applied with
      Coordinate.setValue, read back with getValue) and the estimate in the CSV (SI units).
  opensim_check.py dynamics MODEL.osim STATES.json
      per state {"q", "qd"} (CoordinateSet order): the mass matrix and the bias
      ID(q, qd, 0) from OpenSim's InverseDynamicsSolver (columns of M from ID(q, 0, e_i) -
      ID(q, 0, 0)), in the generalized-speed order, which is the CoordinateSet order for a
      chain whose JointSet lists parents first.
"""
import csv
import json
import sys

import opensim as osim

# no opensim.log beside the models or in the working directory
osim.Logger.removeFileSink()


def mot(model_path, mot_path, csv_path):
    model = osim.Model(model_path)
    state = model.initSystem()
    sto = osim.Storage(mot_path)
    if sto.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(sto)
    names = sto.getColumnLabels()
    labels = [names.get(i) for i in range(names.getSize())]
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    coords = model.getCoordinateSet()
    out = {"rows": sto.getSize(), "labels": labels, "coordinates": {}}
    for i in range(coords.getSize()):
        c = coords.get(i)
        name = c.getName()
        kind = {1: "rotational", 2: "translational", 3: "coupled"}.get(int(c.getMotionType()), "other")
        entry = {"motion": kind, "in_mot": name in labels}
        if name in labels:
            col = osim.ArrayDouble()
            sto.getDataColumn(name, col)
            worst = 0.0
            for k in range(sto.getSize()):
                c.setValue(state, col.get(k), False)
                worst = max(worst, abs(c.getValue(state) - float(rows[k][name + ".q"])))
            entry["max_diff"] = worst
        out["coordinates"][name] = entry
    return out


def dynamics(model_path, states_path):
    model = osim.Model(model_path)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    n = coords.getSize()
    solver = osim.InverseDynamicsSolver(model)
    samples = []
    for s in json.load(open(states_path))["states"]:
        for i in range(n):
            coords.get(i).setValue(state, s["q"][i], False)
            coords.get(i).setSpeedValue(state, 0.0)
        model.assemble(state)
        model.realizeVelocity(state)

        def inverse(udot):
            v = osim.Vector(n, 0.0)
            for i, x in enumerate(udot):
                v.set(i, x)
            f = solver.solve(state, v)
            return [f.get(i) for i in range(n)]

        g = inverse([0.0] * n)
        m = [[0.0] * n for _ in range(n)]
        for j in range(n):
            col = inverse([1.0 if i == j else 0.0 for i in range(n)])
            for i in range(n):
                m[i][j] = col[i] - g[i]
        for i in range(n):
            coords.get(i).setSpeedValue(state, s["qd"][i])
        model.realizeVelocity(state)
        samples.append({"M": m, "gravity_torque": g, "bias": inverse([0.0] * n)})
    return {"coordinates": [coords.get(i).getName() for i in range(n)], "samples": samples}


if __name__ == "__main__":
    what = sys.argv[1]
    result = mot(*sys.argv[2:5]) if what == "mot" else dynamics(*sys.argv[2:4])
    print(json.dumps(result))
