"""Read an unpacked OpenSim export with the ``opensim`` package and print what OpenSim computes, as JSON.

Run in its own process (``python tests/opensim_probe.py FOLDER RESULT.json OUT.json``): the PyPI
``opensim`` 4.6 wheel ships its own CasADi 3.7 libraries (for Moco), which cannot share a process with
casadi 3.8.2 in either import order (undefined symbols).  This script imports neither casadi nor
runpredict: it sees only the exported files, plus the exact stride speeds and accelerations taken from
the result JSON for the inverse-dynamics states.

Output keys: ``coordinates`` (name -> [min, max, rotational]), ``total_mass_kg``, ``gravity``,
``bodies`` (name -> mass, com, inertia moments and products), ``kinematics`` (time, labels, q in
radians read through TimeSeriesTable), ``poses`` (per sample: body -> 4x4 ground pose),
``generalized_forces`` (per sample, in the result's DOF order, InverseDynamicsSolver with the
ExternalLoads), ``id_tool`` (InverseDynamicsTool on the setup file: time, labels, data), ``grf``
(time, labels, data) and ``external_forces``.
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np
import opensim as osim


def table(path, model=None):
    tab = osim.TimeSeriesTable(path)
    labels = list(tab.getColumnLabels())
    data = tab.getMatrix().to_numpy()
    if model is not None:  # kinematics: inDegrees=yes, rotational columns to radians
        assert tab.getTableMetaDataAsString("inDegrees") == "yes"
        cs = model.getCoordinateSet()
        for j, n in enumerate(labels):
            if cs.get(n).getMotionType() == osim.Coordinate.Rotational:
                data[:, j] = np.radians(data[:, j])
    return {"time": list(tab.getIndependentColumn()), "labels": labels, "data": data.tolist()}


def main(folder, result_path, out_path):
    result = json.load(open(result_path))
    names = result["model"]["dof_names"]
    qd_all, qdd_all = np.array(result["stride"]["qd"]), np.array(result["stride"]["qdd"])
    model = osim.Model(os.path.join(folder, "model.osim"))
    model.addModelComponent(osim.ExternalLoads(os.path.join(folder, "external_loads.xml"), True))
    s = model.initSystem()
    cs = model.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    u_of = {}
    for c in coords:  # which mobility (U entry) each coordinate drives
        for d in coords:
            d.setSpeedValue(s, 0.0)
        c.setSpeedValue(s, 1.0)
        u = s.getU()
        (j,) = [i for i in range(s.getNU()) if u.get(i) == 1.0]
        u_of[c.getName()] = j
    out = {"coordinates": {c.getName(): [c.getRangeMin(), c.getRangeMax(),
                                         c.getMotionType() == osim.Coordinate.Rotational] for c in coords},
           "total_mass_kg": model.getTotalMass(s),
           "gravity": [model.getGravity().get(i) for i in range(3)]}
    bs = model.getBodySet()
    out["bodies"] = {}
    for i in range(bs.getSize()):
        b = bs.get(i)
        I = b.getInertia()
        out["bodies"][b.getName()] = {
            "mass": b.getMass(), "com": [b.getMassCenter().get(k) for k in range(3)],
            "moments": [I.getMoments().get(k) for k in range(3)],
            "products": [I.getProducts().get(k) for k in range(3)]}
    kin = table(os.path.join(folder, "kinematics.mot"), model)
    out["kinematics"] = kin
    q_rows = np.array(kin["data"])
    solver = osim.InverseDynamicsSolver(model)
    poses, gen = [], []
    for k, t in enumerate(kin["time"]):
        s.setTime(t)
        row = dict(zip(kin["labels"], q_rows[k]))
        for c in coords:
            c.setValue(s, row[c.getName()], False)
            c.setSpeedValue(s, qd_all[k, names.index(c.getName())])
        model.realizeVelocity(s)
        pose = {}
        for i in range(bs.getSize()):
            T = bs.get(i).getTransformInGround(s)
            X = np.eye(4)
            X[:3, :3] = [[T.R().get(a, b) for b in range(3)] for a in range(3)]
            X[:3, 3] = [T.p().get(a) for a in range(3)]
            pose[bs.get(i).getName()] = X.tolist()
        poses.append(pose)
        udot = osim.Vector(len(coords), 0.0)
        for c in coords:
            udot.set(u_of[c.getName()], qdd_all[k, names.index(c.getName())])
        tau = solver.solve(s, udot)
        gen.append([tau.get(u_of[n]) for n in names])
    out["poses"], out["generalized_forces"] = poses, gen
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        ok = osim.InverseDynamicsTool("setup_inverse_dynamics.xml").run()
    finally:
        os.chdir(cwd)
    out["id_tool"] = dict(table(os.path.join(folder, "inverse_dynamics.sto")), ok=bool(ok))
    out["grf"] = table(os.path.join(folder, "grf.mot"))
    el = osim.ExternalLoads(os.path.join(folder, "external_loads.xml"), True)
    out["external_forces"] = [{"name": el.get(i).getName(), "body": el.get(i).get_applied_to_body(),
                               "force_frame": el.get(i).get_force_expressed_in_body(),
                               "point_frame": el.get(i).get_point_expressed_in_body()}
                              for i in range(el.getSize())]
    with open(out_path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(*sys.argv[1:4])
