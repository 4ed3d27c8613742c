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
  opensim_check.py reduced MODEL.osim STATES.json
      a model with enforced CoordinateCouplerConstraints, per state {"q", "qd", "tau"} of
      its independent coordinates ("names"): the dependent coordinates set by the couplers'
      functions; M = G^T M_all G and bias = G^T ID_all(q_all, G qd, 0) (G = d q_all / d q by
      unit steps of the linear couplers); qdd from OpenSim's own forward dynamics (one
      overriding CoordinateActuator per independent coordinate, couplers enforced by
      Simbody); and per IMU frame (PhysicalOffsetFrames named in "imus") gyro and acc in the
      frame, in that forward-dynamics state.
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


def residual_forces(solver, state, udot):
    """OpenSim's inverse dynamics at the accelerations `udot` (constraints ignored)."""
    v = osim.Vector(len(udot), 0.0)
    for i, x in enumerate(udot):
        v.set(i, x)
    f = solver.solve(state, v)
    return [f.get(i) for i in range(len(udot))]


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
            return residual_forces(solver, state, udot)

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


def reduced(model_path, states_path):
    spec = json.load(open(states_path))
    model = osim.Model(model_path)
    names = spec["names"]
    acts = []
    for n in names:
        a = osim.CoordinateActuator(n)
        a.setName("tau_" + n)
        a.setOptimalForce(1.0)
        model.addForce(a)
        acts.append(a)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    nall = coords.getSize()
    couplers = []
    cs = model.getConstraintSet()
    for i in range(cs.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
        if c is not None and c.get_isEnforced():
            ind = c.getIndependentCoordinateNames()
            scale = osim.PropertyHelper.getValueDouble(c.getPropertyByName("scale_factor"))
            couplers.append((c.getDependentCoordinateName(), ind.get(0), c.getFunction(), scale))

    def q_all(q):
        v = {coords.get(i).getName(): coords.get(i).getDefaultValue() for i in range(nall)}
        v.update(dict(zip(names, q)))
        for _ in range(len(couplers) + 1):
            for dep, ind, fn, scale in couplers:
                x = osim.Vector(1, v[ind])
                v[dep] = scale * fn.calcValue(x)
        return [v[coords.get(i).getName()] for i in range(nall)]

    solver = osim.InverseDynamicsSolver(model)
    samples = []
    for s in spec["states"]:
        q, qd, tau = s["q"], s["qd"], s["tau"]
        # the actuators apply nothing while the inverse dynamics are taken
        for a in acts:
            a.overrideActuation(state, True)
            a.setOverrideActuation(state, 0.0)
        base = q_all(q)
        G = []
        for j in range(len(names)):
            step = list(q)
            step[j] += 1.0
            G.append([a - b for a, b in zip(q_all(step), base)])  # column j
        qd_all = [sum(G[j][i] * qd[j] for j in range(len(names))) for i in range(nall)]
        for i in range(nall):
            coords.get(i).setValue(state, base[i], False)
            coords.get(i).setSpeedValue(state, 0.0)
        model.realizeVelocity(state)

        def inverse(udot):
            return residual_forces(solver, state, udot)

        def project(f):
            return [sum(G[j][i] * f[i] for i in range(nall)) for j in range(len(names))]

        g_all = inverse([0.0] * nall)
        m_all = [[0.0] * nall for _ in range(nall)]
        for j in range(nall):
            col = inverse([1.0 if i == j else 0.0 for i in range(nall)])
            for i in range(nall):
                m_all[i][j] = col[i] - g_all[i]
        k = len(names)
        M = [[sum(G[a][i] * m_all[i][j] * G[b][j] for i in range(nall) for j in range(nall))
              for b in range(k)] for a in range(k)]
        for i in range(nall):
            coords.get(i).setSpeedValue(state, qd_all[i])
        model.realizeVelocity(state)
        bias = project(inverse([0.0] * nall))
        for a, t in zip(acts, tau):
            a.overrideActuation(state, True)
            a.setOverrideActuation(state, t)
        model.realizeAcceleration(state)
        qdd = [coords.get(n).getAccelerationValue(state) for n in names]
        imu = {}
        for fname in spec["imus"]:
            fr = None
            for c in model.getComponentsList():
                if c.getName() == fname:
                    fr = osim.PhysicalOffsetFrame.safeDownCast(c)
            R = fr.getTransformInGround(state).R()
            w = fr.getAngularVelocityInGround(state)
            acc = fr.getLinearAccelerationInGround(state)
            grav = model.getGravity()
            wg = [w.get(i) for i in range(3)]
            fg = [acc.get(i) - grav.get(i) for i in range(3)]
            Rm = [[R.get(i, j) for j in range(3)] for i in range(3)]
            imu[fname] = {
                "gyro": [sum(Rm[i][r] * wg[i] for i in range(3)) for r in range(3)],
                "acc": [sum(Rm[i][r] * fg[i] for i in range(3)) for r in range(3)],
            }
        samples.append({"M": M, "bias": bias, "gravity_torque": project(g_all), "qdd": qdd,
                        "imu": imu, "q_all": base})
    return {"coordinates": [coords.get(i).getName() for i in range(nall)], "samples": samples}


if __name__ == "__main__":
    what = sys.argv[1]
    if what == "mot":
        result = mot(*sys.argv[2:5])
    elif what == "reduced":
        result = reduced(*sys.argv[2:4])
    else:
        result = dynamics(*sys.argv[2:4])
    print(json.dumps(result))
