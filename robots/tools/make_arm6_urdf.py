#!/usr/bin/env python3
"""Generate arm6.urdf and arm6-ball.urdf (6-DOF blasting arm, igus Robolink WR-like).

Usage:  python3 tools/make_arm6_urdf.py [OUTDIR]      (default OUTDIR = robots/, the parent of tools/)

Python 3 standard library only. The DH table below is the project's own data, typed in from the
robot fact sheet (robots.md, 6-DOF section; masses close to the paper's Table 3).

Model conventions (standard Denavit-Hartenberg, numbers used literally, alpha = 1.5708 not pi/2):
    T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i),   joint i turns about z of DH frame {i-1}.

URDF structure produced:
    base_link                       = DH frame {0}, massless (fixed base).
    joint{i}   base_link|frame{i-1} -> link{i}     revolute, zero origin, axis z
                                                   => link{i} frame = {i-1} * Rz(q_i)
    frame{i}_joint  link{i} -> frame{i}            fixed, origin Rz(offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
                                                   => frame{i} = DH frame {i}
      written as xyz = (a cos(offset), a sin(offset), d), rpy = (alpha, 0, offset);
      URDF rpy means R = Rz(yaw) Ry(pitch) Rx(roll), so R = Rz(offset) Rx(alpha), and the translation
      Rz(offset) (a, 0, d) - exactly the DH product.
    link{i} inertial: the table gives COM and inertia (about the COM; products are matrix entries,
      not negated) in the frame {i-1} * Rz(q_i + offset_i). In link{i}'s frame ({i-1} * Rz(q_i)) that
      frame is Rz(offset_i): inertial origin xyz = Rz(offset_i) COM, rpy = (0, 0, offset_i), and the
      inertia entries are unchanged (URDF inertia is expressed in the inertial origin frame).

arm6-ball.urdf adds the three virtual joints of the ball-joint model (i = 7, 8, 9) after frame6.
Project convention for virtual joints: the joint name starts with "virtual_" and its child link has
NO <inertial> element (massless, no torque, effort limit 0). DH frame {9} is the link "virtual_ee"
(the cleaning point). a_7 = 0: the cleaning point lies on the jet axis (robots.md; the published
toolbox model's a_7 = -0.07 m is deliberately not used).
"""

import math
import os
import sys

# ---------------------------------------------------------------------------------------------
# Real joints 1..6 (robots.md, 6-DOF table).
#   d, a [m]; alpha, offset [rad]; mass [kg];
#   com [m] in joint-i frame {i-1}*Rz(q_i+offset_i);
#   inertia (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2] about the COM in that same frame.
# Link 6 mass: the paper's 0.35 kg (the published model has 0.38209 kg); COM/inertia unchanged.
# ---------------------------------------------------------------------------------------------
REAL = [
    # i  d      a      alpha    offset    mass       com                          ixx       iyy       izz       ixy      ixz        iyz
    dict(i=1, d=0.09,  a=0.0,   alpha=1.5708,  offset=0.0,      mass=0.567655,
         com=(0.000194, 0.0, 0.020842),   inertia=(0.001347, 0.001317, 0.001187, 0.0, 0.0, 0.0)),
    dict(i=2, d=0.0,   a=0.281, alpha=0.0,     offset=1.30027,  mass=0.87462,
         com=(0.07421, 0.01564, 0.0),     inertia=(0.00144, 0.01278, 0.01312, 0.00223, 0.0, 0.0)),
    dict(i=3, d=0.0,   a=0.0,   alpha=-1.5708, offset=-2.87107, mass=0.12252,
         com=(0.0, 0.00168, 0.00095),     inertia=(7.4e-05, 8.6e-05, 7e-05, 0.0, 0.0, 0.0)),
    dict(i=4, d=0.235, a=0.0,   alpha=1.5708,  offset=0.0,      mass=0.269385,
         com=(0.0, 0.0, 0.13105),         inertia=(0.005837, 0.005815, 0.000127, 0.0, 0.0, 0.0)),
    dict(i=5, d=0.0,   a=0.0,   alpha=-1.5708, offset=0.0,      mass=0.12252,
         com=(0.0, 0.00168, 0.00095),     inertia=(7.4e-05, 8.6e-05, 7e-05, 0.0, 0.0, 0.0)),
    dict(i=6, d=0.134, a=0.0,   alpha=0.0,     offset=0.0,      mass=0.35,   # paper value, not 0.38209
         com=(-0.032768, 0.0, 0.095793),  inertia=(0.003955, 0.004621, 0.000738, 0.0, -0.001368, 0.0)),
]

# Blasting-variant joint limits [deg] (narrow on purpose, as in the paper), max torques [N m]
# (paper Table 3 / robots.md) and joint damping [N m s/rad] (robots.md). Friction 0.
LIMITS_DEG = [(-90.0, 90.0), (-90.0, 90.0), (-60.0, 115.1), (-180.0, 180.0), (-90.0, 90.0), (-180.0, 180.0)]
EFFORT = [10.0, 20.0, 12.0, 5.0, 12.0, 5.0]
DAMPING = [10.0, 5.0, 1.0, 2.0, 1.0, 2.0]
# robots.md gives no velocity limits for this arm: 3.0 rad/s is the project's own choice.
VELOCITY = 3.0

# ---------------------------------------------------------------------------------------------
# Virtual ball joint, i = 7..9 (robots.md): massless, no torque, no torque limit.
# d_7 = 0.2 m = stand-off distance along the jet (z of frame 6); a_7 = 0 (cleaning point on the jet).
# ---------------------------------------------------------------------------------------------
VIRTUAL = [
    dict(i=7, d=0.2, a=0.0, alpha=1.5708,  offset=0.0, limit_deg=540.0),
    dict(i=8, d=0.0, a=0.0, alpha=-1.5708, offset=0.0, limit_deg=30.0),
    dict(i=9, d=0.0, a=0.0, alpha=0.0,     offset=0.0, limit_deg=540.0),
]
# Virtual joints have no physical speed limit: 10.0 rad/s is the project's own (generous) choice.
VIRTUAL_VELOCITY = 10.0


def f(x):
    """Round-trip float text (repr); normalises -0.0 to 0.0."""
    x = float(x)
    if x == 0.0:
        x = 0.0
    return repr(x)


def v3(v):
    return " ".join(f(c) for c in v)


def rotz(angle, v):
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def dh_origin(row):
    """xyz, rpy of Rz(offset) Tz(d) Tx(a) Rx(alpha) in URDF form."""
    off = row["offset"]
    xyz = (row["a"] * math.cos(off), row["a"] * math.sin(off), row["d"])
    rpy = (row["alpha"], 0.0, off)
    return xyz, rpy


HEADER = """<?xml version="1.0"?>
<!--
  {title}
  GENERATED by tools/make_arm6_urdf.py - do not edit by hand; edit the generator and re-run it.
  Facts: project robot fact sheet (robots.md, 6-DOF section), masses close to the paper's Table 3
  (link 6 = 0.35 kg as in the paper). Standard DH taken literally (alpha = 1.5708, not pi/2):
  T_(i-1,i) = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
  base_link = DH frame (0); jointI (revolute about z, zero origin) -> linkI -> fixed frameI_joint
  carrying Rz(offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) -> frameI = DH frame (i); frame6 = nozzle outlet.
  Inertials: COM and inertia from the table (given in (i-1)*Rz(q_i+offset_i)) are placed with
  inertial origin xyz = Rz(offset_i) COM, rpy = (0 0 offset_i), tensor entries unchanged.
  Velocity limits of the real joints (3.0 rad/s) are our own choice; robots.md gives none.{extra}
-->
<robot name="{name}">
"""

BALL_EXTRA = """
  Virtual ball joint (joints 7-9), project convention: a virtual joint's name starts with
  "virtual_" and its child link has NO inertial element (massless; effort limit 0; velocity limit
  10.0 rad/s is our choice). virtual_ee = DH frame (9) = the cleaning point, at the stand-off
  d_7 = 0.2 m along the jet; a_7 = 0 (cleaning point on the jet axis, per robots.md)."""


def build(name, with_ball):
    out = []
    title = ("arm6-ball: 6-DOF blasting arm + 3 virtual joints (9-DOF ball-joint model)" if with_ball
             else "arm6: 6-DOF blasting arm (igus Robolink WR-like), tip frame6")
    out.append(HEADER.format(title=title, name=name, extra=BALL_EXTRA if with_ball else ""))
    out.append('  <link name="base_link"/>\n')
    parent = "base_link"
    for k, row in enumerate(REAL):
        i = row["i"]
        lo, hi = LIMITS_DEG[k]
        off = row["offset"]
        com = rotz(off, row["com"]) if off != 0.0 else row["com"]
        ixx, iyy, izz, ixy, ixz, iyz = row["inertia"]
        out.append(f'\n  <joint name="joint{i}" type="revolute">\n'
                   f'    <parent link="{parent}"/>\n'
                   f'    <child link="link{i}"/>\n'
                   f'    <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                   f'    <axis xyz="0 0 1"/>\n'
                   f'    <limit lower="{f(math.radians(lo))}" upper="{f(math.radians(hi))}"'
                   f' velocity="{f(VELOCITY)}" effort="{f(EFFORT[k])}"/>\n'
                   f'    <dynamics damping="{f(DAMPING[k])}" friction="0.0"/>\n'
                   f'  </joint>\n')
        out.append(f'  <link name="link{i}">\n'
                   f'    <inertial>\n'
                   f'      <origin xyz="{v3(com)}" rpy="0.0 0.0 {f(off)}"/>\n'
                   f'      <mass value="{f(row["mass"])}"/>\n'
                   f'      <inertia ixx="{f(ixx)}" ixy="{f(ixy)}" ixz="{f(ixz)}"'
                   f' iyy="{f(iyy)}" iyz="{f(iyz)}" izz="{f(izz)}"/>\n'
                   f'    </inertial>\n'
                   f'  </link>\n')
        xyz, rpy = dh_origin(row)
        out.append(f'  <joint name="frame{i}_joint" type="fixed">\n'
                   f'    <parent link="link{i}"/>\n'
                   f'    <child link="frame{i}"/>\n'
                   f'    <origin xyz="{v3(xyz)}" rpy="{v3(rpy)}"/>\n'
                   f'  </joint>\n'
                   f'  <link name="frame{i}"/>\n')
        parent = f"frame{i}"
    if with_ball:
        for row in VIRTUAL:
            i = row["i"]
            lim = math.radians(row["limit_deg"])
            tip = "virtual_ee" if i == 9 else f"frame{i}"
            out.append(f'\n  <joint name="virtual_joint{i}" type="revolute">\n'
                       f'    <parent link="{parent}"/>\n'
                       f'    <child link="virtual_link{i}"/>\n'
                       f'    <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                       f'    <axis xyz="0 0 1"/>\n'
                       f'    <limit lower="{f(-lim)}" upper="{f(lim)}"'
                       f' velocity="{f(VIRTUAL_VELOCITY)}" effort="0"/>\n'
                       f'    <dynamics damping="0.0" friction="0.0"/>\n'
                       f'  </joint>\n'
                       f'  <!-- virtual: no inertial -->\n'
                       f'  <link name="virtual_link{i}"/>\n')
            xyz, rpy = dh_origin(row)
            jname = f"frame{i}_joint"  # fixed joint: no "virtual_" prefix
            out.append(f'  <joint name="{jname}" type="fixed">\n'
                       f'    <parent link="virtual_link{i}"/>\n'
                       f'    <child link="{tip}"/>\n'
                       f'    <origin xyz="{v3(xyz)}" rpy="{v3(rpy)}"/>\n'
                       f'  </joint>\n'
                       f'  <link name="{tip}"/>\n')
            parent = tip
    out.append("\n</robot>\n")
    return "".join(out)


def main():
    outdir = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for fname, name, ball in (("arm6.urdf", "arm6", False), ("arm6-ball.urdf", "arm6-ball", True)):
        path = os.path.join(outdir, fname)
        with open(path, "w") as fh:
            fh.write(build(name, ball))
        print("wrote", path)


if __name__ == "__main__":
    main()
