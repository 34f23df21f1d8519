"""OpenSim export: a zip with the model, the stride's kinematics and its ground reaction forces.

Files (fixed names, flat; OpenSim 4 XML, ``Version="40000"``)

``model.osim``
    One ``Body`` per body of :mod:`web.exports._tree`: every anatomical segment of the result with its
    mass, COM and inertia about the COM in the segment's own frame (the segment frame is the OpenSim
    body frame).  Segments that share a solver link (``lower26``: head and arms on the thorax; the
    backpack) are separate bodies fixed by a ``WeldJoint``.  Each group of DOF between two bodies is one
    ``CustomJoint`` whose ``SpatialTransform`` holds the group's rotations (``rotation1..3``, intrinsic,
    in the solver's row order) and translations (``translation1..3``) about the exact axes of the
    solver's DH rows, each a ``LinearFunction`` (slope 1) of a ``Coordinate`` named after the solver's
    DOF, with its range from the joint limits and its default value the stride's first sample.  Where
    a group cannot be one CustomJoint (``full55``'s clavicle: the shoulder's centre is offset from it)
    a massless body closes the first joint (``clav_protraction_r_link``).  Gravity ``(0, -9.81, 0)`` (the solver's; OpenSim's default is -9.80665).
``kinematics.mot``
    ``time`` and every coordinate, rotations in degrees (``inDegrees=yes``), translations in metres.
``grf.mot``
    Per foot ``ground_force_{r,l}_v{x,y,z}`` (N), the CoP ``ground_force_{r,l}_p{x,y,z}`` (m) and the free
    moment ``ground_torque_{r,l}_{x,y,z}`` (N m, only y is non-zero), all in the ground frame.  While a
    foot carries no load its force and torque are 0 and its CoP holds the nearest loaded value (so that
    OpenSim's interpolation of the point has no jumps).  "No load" means no CoP in the result: the
    touchdown instant, and, in unconverged results only, contact samples whose normal force is not
    positive; the result carries no ground moment for those, so no load can be exported for them.
``external_loads.xml``
    Two ``ExternalForce``: the right and left ground reactions applied to ``calcn_r`` / ``calcn_l`` at the
    CoP, force, point and torque expressed in ground.
``setup_inverse_dynamics.xml``
    An ``InverseDynamicsTool`` setup over the stride with filtering off; ``opensim-cmd run-tool`` on it
    writes ``inverse_dynamics.sto``.
``README.txt``
    The above, shortly.
"""
from __future__ import annotations

import io
import math
import zipfile

import numpy as np

from ._result import FOOT_SEGMENT, SIDES, Stride, stride
from ._tree import Tree, build_tree

__all__ = ["to_opensim_zip", "opensim_files", "euler_xyz_body_fixed", "FILES"]

FILES = ("model.osim", "kinematics.mot", "grf.mot", "external_loads.xml", "setup_inverse_dynamics.xml",
         "README.txt")
GRAVITY = (0.0, -9.81, 0.0)


def _n(x) -> str:
    return repr(float(x)) if math.isfinite(x) else ("1e+300" if x > 0 else "-1e+300")


def _v(v) -> str:
    return " ".join(_n(x) for x in np.ravel(v))


def euler_xyz_body_fixed(R) -> np.ndarray:
    """Angles (a, b, c) with R = Rx(a) Ry(b) Rz(c): OpenSim's frame ``orientation`` convention."""
    R = np.asarray(R, float)
    b = math.asin(max(-1.0, min(1.0, R[0, 2])))
    if abs(R[0, 2]) < 1 - 1e-12:
        a = math.atan2(-R[1, 2], R[2, 2])
        c = math.atan2(-R[0, 1], R[0, 0])
    else:  # gimbal lock: put everything on a
        a, c = math.atan2(R[2, 1], R[1, 1]), 0.0
    return np.array([a, b, c])


def _complete(axes):
    """Extend 0-3 given unit axes to three independent ones (OpenSim needs all three of each kind)."""
    axes = [np.asarray(a, float) for a in axes]
    for cand in (np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]):
        if len(axes) == 3:
            break
        if len(axes) == 2:
            c = np.cross(axes[0], axes[1])
            axes.append(c / np.linalg.norm(c))
            break
        if len(axes) == 0 or np.linalg.norm(np.cross(axes[0], cand)) > 1e-6:
            if axes:
                c = np.cross(axes[0], cand)
                cand = c / np.linalg.norm(c)
            axes.append(cand)
    return axes


def _frame(name, parent_path, X) -> str:
    return (f'\t\t\t\t\t\t<PhysicalOffsetFrame name="{name}">\n'
            f'\t\t\t\t\t\t\t<socket_parent>{parent_path}</socket_parent>\n'
            f'\t\t\t\t\t\t\t<translation>{_v(X[:3, 3])}</translation>\n'
            f'\t\t\t\t\t\t\t<orientation>{_v(euler_xyz_body_fixed(X[:3, :3]))}</orientation>\n'
            f'\t\t\t\t\t\t</PhysicalOffsetFrame>\n')


def _body_xml(name, mass, com, I) -> str:
    I = np.asarray(I, float)
    six = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return (f'\t\t\t\t<Body name="{name}">\n'
            f'\t\t\t\t\t<mass>{_n(mass)}</mass>\n'
            f'\t\t\t\t\t<mass_center>{_v(com)}</mass_center>\n'
            f'\t\t\t\t\t<inertia>{_v(six)}</inertia>\n'
            f'\t\t\t\t</Body>\n')


def _axis_xml(name, axis, coord=None) -> str:
    fn = ('<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction>' if coord else
          '<Constant name="function"><value>0</value></Constant>')
    return (f'\t\t\t\t\t\t<TransformAxis name="{name}"><coordinates>{coord or ""}</coordinates>'
            f'<axis>{_v(axis)}</axis>{fn}</TransformAxis>\n')


def model_osim(tree: Tree, default_q=None) -> str:
    """The ``.osim`` text of the tree (see the module docstring)."""
    q0 = np.zeros(len(tree.links)) if default_q is None else default_q
    bodies, joints = [], []
    path = lambda k: "/ground" if k < 0 else f"/bodyset/{tree.bodies[k].name}"
    for jt in tree.joints:
        b = tree.bodies[jt.child]
        if b.segment >= 0:
            s = tree.segments[b.segment]
            bodies.append(_body_xml(b.name, s.mass, s.com, s.inertia))
        else:
            bodies.append(_body_xml(b.name, 0.0, np.zeros(3), np.zeros((3, 3))))
        parent = "ground" if jt.parent < 0 else tree.bodies[jt.parent].name
        rots = [(tree.links[i], a) for i, a in zip(jt.dofs, jt.axes_F) if tree.links[i].kind == "revolute"]
        trans = [(tree.links[i], a) for i, a in zip(jt.dofs, jt.axes_F) if tree.links[i].kind == "prismatic"]
        coords = "".join(
            f'\t\t\t\t\t\t<Coordinate name="{L.name}"><default_value>{_n(q0[tree.links.index(L)])}</default_value>'
            f'<range>{_n(L.lower)} {_n(L.upper)}</range><clamped>false</clamped><locked>false</locked></Coordinate>\n'
            for L in (tree.links[i] for i in jt.dofs))
        axes = "".join(_axis_xml(f"rotation{k + 1}", a, rots[k][0].name if k < len(rots) else None)
                       for k, a in enumerate(_complete([a for _, a in rots])))
        axes += "".join(_axis_xml(f"translation{k + 1}", a, trans[k][0].name if k < len(trans) else None)
                        for k, a in enumerate(_complete([a for _, a in trans])))
        joints.append(
            f'\t\t\t\t<CustomJoint name="{parent}_{b.name}">\n'
            f'\t\t\t\t\t<socket_parent_frame>{parent}_offset</socket_parent_frame>\n'
            f'\t\t\t\t\t<socket_child_frame>{b.name}_offset</socket_child_frame>\n'
            f'\t\t\t\t\t<coordinates>\n{coords}\t\t\t\t\t</coordinates>\n'
            f'\t\t\t\t\t<frames>\n{_frame(parent + "_offset", path(jt.parent), jt.X_parent_F)}'
            f'{_frame(b.name + "_offset", path(jt.child), jt.X_child_G)}\t\t\t\t\t</frames>\n'
            f'\t\t\t\t\t<SpatialTransform>\n{axes}\t\t\t\t\t</SpatialTransform>\n'
            f'\t\t\t\t</CustomJoint>\n')
        for w in b.welded:
            s = tree.segments[w]
            bodies.append(_body_xml(s.name, s.mass, s.com, s.inertia))
            X_body_seg = np.linalg.inv(b.X_link_body) @ s.X_link_seg
            joints.append(
                f'\t\t\t\t<WeldJoint name="{b.name}_{s.name}">\n'
                f'\t\t\t\t\t<socket_parent_frame>{b.name}_offset</socket_parent_frame>\n'
                f'\t\t\t\t\t<socket_child_frame>{s.name}_offset</socket_child_frame>\n'
                f'\t\t\t\t\t<frames>\n{_frame(b.name + "_offset", path(jt.child), X_body_seg)}'
                f'{_frame(s.name + "_offset", "/bodyset/" + s.name, np.eye(4))}\t\t\t\t\t</frames>\n'
                f'\t\t\t\t</WeldJoint>\n')
    return ('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
            f'\t<Model name="runpredict_{tree.name}">\n'
            '\t\t<credits>runpredict: predicted running (solver model exported)</credits>\n'
            '\t\t<length_units>meters</length_units>\n\t\t<force_units>N</force_units>\n'
            f'\t\t<gravity>{_v(GRAVITY)}</gravity>\n'
            '\t\t<Ground name="ground"/>\n'
            f'\t\t<BodySet name="bodyset">\n\t\t\t<objects>\n{"".join(bodies)}\t\t\t</objects>\n\t\t</BodySet>\n'
            f'\t\t<JointSet name="jointset">\n\t\t\t<objects>\n{"".join(joints)}\t\t\t</objects>\n\t\t</JointSet>\n'
            '\t</Model>\n</OpenSimDocument>\n')


def _mot(name, labels, rows, in_degrees) -> str:
    """OpenSim storage text (the header NOTES.md checked: version, nRows, nColumns, inDegrees)."""
    head = (f"{name}\nversion=1\nnRows={len(rows)}\nnColumns={len(labels)}\n"
            f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
    body = "\n".join("\t".join(repr(float(x)) for x in r) for r in rows)
    return head + "\t".join(labels) + "\n" + body + "\n"


def kinematics_mot(tree: Tree, st: Stride) -> str:
    q = st.q.copy()
    rot = [L.kind == "revolute" for L in tree.links]
    q[:, rot] = np.degrees(q[:, rot])
    return _mot("kinematics", ["time"] + st.dof_names, np.column_stack([st.time_s, q]), True)


GRF_COLUMNS = {side: ([f"ground_force_{side[0]}_v{c}" for c in "xyz"] + [f"ground_force_{side[0]}_p{c}" for c in "xyz"]
                      + [f"ground_torque_{side[0]}_{c}" for c in "xyz"]) for side in SIDES}


def _fill_nearest(cop):
    """Replace NaN rows by the nearest loaded row (0 if the foot is never loaded)."""
    ok = ~np.isnan(cop[:, 0])
    if not ok.any():
        return np.zeros_like(cop)
    idx = np.where(ok)[0]
    nearest = idx[np.abs(np.arange(len(cop))[:, None] - idx[None, :]).argmin(axis=1)]
    return cop[nearest]


def grf_mot(st: Stride) -> str:
    cols, labels = [st.time_s], ["time"]
    for side in SIDES:
        loaded = st.loaded(side)
        F = np.where(loaded[:, None], st.grf_n[side], 0.0)
        M = np.zeros((st.n, 3))
        M[:, 1] = np.where(loaded, st.free_moment_nm[side], 0.0)
        cols += [F, _fill_nearest(st.cop_m[side]), M]
        labels += GRF_COLUMNS[side]
    return _mot("ground_reaction_forces", labels, np.column_stack(cols), False)


def external_loads_xml() -> str:
    forces = "".join(
        f'\t\t\t<ExternalForce name="{side}_grf">\n'
        f'\t\t\t\t<applied_to_body>{FOOT_SEGMENT[side]}</applied_to_body>\n'
        '\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>\n'
        '\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>\n'
        f'\t\t\t\t<force_identifier>ground_force_{side[0]}_v</force_identifier>\n'
        f'\t\t\t\t<point_identifier>ground_force_{side[0]}_p</point_identifier>\n'
        f'\t\t\t\t<torque_identifier>ground_torque_{side[0]}_</torque_identifier>\n'
        '\t\t\t\t<data_source_name>grf.mot</data_source_name>\n'
        '\t\t\t</ExternalForce>\n' for side in SIDES)
    return ('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
            '\t<ExternalLoads name="runpredict_grf">\n'
            f'\t\t<objects>\n{forces}\t\t</objects>\n'
            '\t\t<datafile>grf.mot</datafile>\n'
            '\t</ExternalLoads>\n</OpenSimDocument>\n')


def setup_id_xml(st: Stride) -> str:
    return ('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
            '\t<InverseDynamicsTool name="runpredict">\n'
            '\t\t<results_directory>.</results_directory>\n'
            '\t\t<model_file>model.osim</model_file>\n'
            f'\t\t<time_range>{_n(st.time_s[0])} {_n(st.time_s[-1])}</time_range>\n'
            '\t\t<forces_to_exclude>Muscles</forces_to_exclude>\n'
            '\t\t<external_loads_file>external_loads.xml</external_loads_file>\n'
            '\t\t<coordinates_file>kinematics.mot</coordinates_file>\n'
            '\t\t<lowpass_cutoff_frequency_for_coordinates>-1</lowpass_cutoff_frequency_for_coordinates>\n'
            '\t\t<output_gen_force_file>inverse_dynamics.sto</output_gen_force_file>\n'
            '\t</InverseDynamicsTool>\n</OpenSimDocument>\n')


README = """runpredict OpenSim export ({model}, {n} samples, {t0:g}-{t1:g} s: one stride = right step + left step)

model.osim                  bodies = the solver's segments (mass, COM, inertia about the COM in the
                            segment frame); every solver DOF is a Coordinate of the same name.
                            World: x forward, y up, z right; gravity (0, -9.81, 0).
kinematics.mot              coordinates, rotations in degrees, translations in metres.
grf.mot                     per foot (r, l): force v (N), CoP p (m), free moment (N m), ground frame.
external_loads.xml          applies them to calcn_r / calcn_l at the CoP.
setup_inverse_dynamics.xml  opensim-cmd run-tool setup_inverse_dynamics.xml -> inverse_dynamics.sto
                            (the tool splines the coordinates to differentiate them; the exact
                            speeds and accelerations are in the result JSON's stride.qd / stride.qdd).
"""


def opensim_files(result: dict) -> dict:
    """File name -> text of every file of the OpenSim export."""
    tree = build_tree(result)
    st = stride(result)
    return {
        "model.osim": model_osim(tree, st.q[0]),
        "kinematics.mot": kinematics_mot(tree, st),
        "grf.mot": grf_mot(st),
        "external_loads.xml": external_loads_xml(),
        "setup_inverse_dynamics.xml": setup_id_xml(st),
        "README.txt": README.format(model=tree.name, n=st.n, t0=st.time_s[0], t1=st.time_s[-1]),
    }


ZIP_DATE = (2020, 1, 1, 0, 0, 0)   # fixed member times: the same result gives the same bytes


def to_opensim_zip(result: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, text in opensim_files(result).items():
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, text)
    return buf.getvalue()
