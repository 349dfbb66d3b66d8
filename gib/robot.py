"""The MuJoCo scene of the drawer task, built as an MJCF string.

A Franka-Panda-like arm from the Panda's public kinematic parameters
(modified DH, Craig convention, as published by Franka Emika), primitive
geoms, a parallel two-finger gripper, a table, a "broccoli" (a small graspable
block with a green head) and a cabinet whose drawer slides on a slide joint.

Frames: world x points away from the robot base, z up; the table top is z = 0.

Collision bits (contype / conaffinity), so that only the pairs that matter are
checked (speed): 1 object, 2 gripper, 4 static (table, cabinet), 8 drawer.
The arm links themselves do not collide (a scripted controller keeps them clear).
"""
from __future__ import annotations

import numpy as np

# Panda modified-DH rows (a_{i-1}, d_i, alpha_{i-1}) for joints 1..7, then the flange.
PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]
PANDA_FLANGE = 0.107
# Published joint limits (rad).
PANDA_LIMITS = [
    (-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698),
    (-2.8973, 2.8973), (-0.0175, 3.7525), (-2.8973, 2.8973),
]
# A comfortable start pose: gripper pointing down above the table, in front of the base.
HOME_Q = np.array([0.0, -0.1, 0.0, -2.2, 0.0, 2.1, np.pi / 4])
# Position gains of the joint actuators (N m / rad), shoulder to wrist.
ARM_KP = [1500, 1500, 1200, 1200, 600, 400, 300]

# Scene geometry (m).
OBJ_HALF = (0.03, 0.02, 0.025)        # broccoli block: 6 cm long (x), 4 cm across the grasp (y), 5 cm tall
CAB_FRONT_X = 0.56                    # the cabinet's front face (robot side), drawer closed
CAB_Y = -0.22                         # cabinet centre line
DRAWER_LEN, DRAWER_WID = 0.22, 0.17   # drawer tray inner length (x) and width (y)
DRAWER_BOTTOM_Z = 0.012               # top of the tray's floor
DRAWER_WALL_H = 0.055                 # tray wall height above its floor
DRAWER_MAX_OPEN = 0.18
FINGER_MAX = 0.04                     # each finger's travel (opening = 2 x)
TCP_OFFSET = 0.1034                   # flange -> fingertip centre


def _f(v):
    return " ".join(f"{x:.12g}" for x in np.atleast_1d(v))


def _lookat(pos, target):
    """MJCF xyaxes of a camera at `pos` looking at `target` (image up ~ world z)."""
    pos, target = np.asarray(pos, float), np.asarray(target, float)
    f = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return f'pos="{_f(pos)}" xyaxes="{_f(right)} {_f(up)}"'


def _panda_bodies() -> str:
    """Nested bodies link1..link7, hand and fingers, from the DH table."""
    xml_open, xml_close = [], []
    for i, (a, d, alpha) in enumerate(PANDA_DH):
        pos = np.array([a, -np.sin(alpha) * d, np.cos(alpha) * d])
        quat = np.array([np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])
        lo, hi = PANDA_LIMITS[i]
        # link geometry: a capsule from this joint to the next joint's origin
        if i + 1 < len(PANDA_DH):
            a2, d2, al2 = PANDA_DH[i + 1]
            nxt = np.array([a2, -np.sin(al2) * d2, np.cos(al2) * d2])
        else:
            nxt = np.array([0.0, 0.0, PANDA_FLANGE])
        if np.linalg.norm(nxt) < 1e-6:
            geom = f'<geom class="link" type="sphere" size="0.06" mass="{2.5 if i < 4 else 1.2}"/>'
        else:
            geom = (f'<geom class="link" type="capsule" size="0.055" fromto="0 0 0 {_f(nxt)}" '
                    f'mass="{2.5 if i < 4 else 1.2}"/>')
        xml_open.append(
            f'<body name="link{i + 1}" pos="{_f(pos)}" quat="{_f(quat)}" gravcomp="1">'
            f'<joint name="joint{i + 1}" class="arm" range="{lo} {hi}"/>{geom}')
        xml_close.append("</body>")
    # the hand: rotated -45 deg about the flange axis, as on the real Panda
    c, s = np.cos(-np.pi / 8), np.sin(-np.pi / 8)
    hand = f"""
      <body name="hand" pos="0 0 {PANDA_FLANGE}" quat="{c:.12g} 0 0 {s:.12g}" gravcomp="1">
        <inertial pos="0 0 0.03" mass="0.7" diaginertia="0.002 0.001 0.002"/>
        <!-- Deviation: the hand's collision box is 2 cm thick, thinner than the real hand,
             so it does not catch the cabinet top while pushing the drawer. -->
        <geom class="grip" type="box" size="0.01 0.07 0.022" pos="0 0 0.03" rgba="0.9 0.9 0.9 1"/>
        <geom class="visual" type="cylinder" size="0.035 0.01" pos="0 0 0.003" rgba="0.25 0.25 0.25 1"/>
        <site name="tcp" pos="0 0 {TCP_OFFSET}" size="0.005" rgba="1 0 0 0"/>
        <camera name="robot0_eye_in_hand" pos="0.07 0 0.02" quat="0 0.9914 0 0.1305" fovy="75"/>
        <body name="finger_left" pos="0 0 0.0584" gravcomp="1">
          <joint name="finger_left" class="finger" axis="0 1 0"/>
          <geom class="pad" type="box" size="0.011 0.007 0.025" pos="0 0.007 0.026"/>
        </body>
        <body name="finger_right" pos="0 0 0.0584" gravcomp="1">
          <joint name="finger_right" class="finger" axis="0 -1 0"/>
          <geom class="pad" type="box" size="0.011 0.007 0.025" pos="0 -0.007 0.026"/>
        </body>
      </body>"""
    return "".join(xml_open) + hand + "".join(reversed(xml_close))


def _cabinet() -> str:
    """A cabinet (top, sides, back) and a drawer tray that slides along x toward the robot."""
    L, W = DRAWER_LEN, DRAWER_WID
    t = 0.006  # wall thickness
    x0 = CAB_FRONT_X + t  # tray inner front edge when closed
    cab_depth = L + 0.05
    inner_h = DRAWER_BOTTOM_Z + DRAWER_WALL_H + 0.05  # clearance under the cabinet top
    panel_h = DRAWER_BOTTOM_Z + DRAWER_WALL_H + 0.015  # the drawer front: lower than the cabinet opening
    cx = CAB_FRONT_X + cab_depth / 2
    wall = W / 2 + 2 * t + 0.006
    return f"""
    <body name="cabinet" pos="0 {CAB_Y} 0">
      <geom class="static" type="box" size="{cab_depth / 2} {wall + t} {t}" pos="{cx} 0 {inner_h + t}" rgba="0.55 0.35 0.2 1"/>
      <geom class="static" type="box" size="{cab_depth / 2} {t} {inner_h / 2}" pos="{cx} {wall} {inner_h / 2}" rgba="0.55 0.35 0.2 1"/>
      <geom class="static" type="box" size="{cab_depth / 2} {t} {inner_h / 2}" pos="{cx} {-wall} {inner_h / 2}" rgba="0.55 0.35 0.2 1"/>
      <geom class="static" type="box" size="{t} {wall + t} {inner_h / 2}" pos="{CAB_FRONT_X + cab_depth} 0 {inner_h / 2}" rgba="0.55 0.35 0.2 1"/>
      <body name="drawer" pos="0 0 0">
        <joint name="drawer" type="slide" axis="-1 0 0" range="0 {DRAWER_MAX_OPEN}" damping="8" frictionloss="0.5" armature="0.2"/>
        <inertial pos="{x0 + L / 2} 0 0.03" mass="0.6" diaginertia="0.01 0.01 0.01"/>
        <geom class="drawer" type="box" size="{L / 2 + t} {W / 2 + t} {DRAWER_BOTTOM_Z / 2}" pos="{x0 + L / 2} 0 {DRAWER_BOTTOM_Z / 2}"/>
        <geom class="drawer" type="box" size="{t / 2} {W / 2 + t} {panel_h / 2}" pos="{CAB_FRONT_X + t / 2} 0 {panel_h / 2}" rgba="0.8 0.6 0.35 1"/>
        <geom class="drawer" type="box" size="{t / 2} {W / 2 + t} {DRAWER_WALL_H / 2}" pos="{x0 + L + t / 2} 0 {DRAWER_BOTTOM_Z + DRAWER_WALL_H / 2}"/>
        <geom class="drawer" type="box" size="{L / 2} {t / 2} {DRAWER_WALL_H / 2}" pos="{x0 + L / 2} {W / 2 + t / 2} {DRAWER_BOTTOM_Z + DRAWER_WALL_H / 2}"/>
        <geom class="drawer" type="box" size="{L / 2} {t / 2} {DRAWER_WALL_H / 2}" pos="{x0 + L / 2} {-W / 2 - t / 2} {DRAWER_BOTTOM_Z + DRAWER_WALL_H / 2}"/>
        <geom class="visual" type="box" size="0.008 0.03 0.006" pos="{CAB_FRONT_X - 0.008} 0 {panel_h * 0.6}" rgba="0.2 0.2 0.2 1"/>
        <site name="drawer_front" pos="{CAB_FRONT_X} 0 {panel_h * 0.6}" size="0.005" rgba="0 0 0 0"/>
        <site name="drawer_center" pos="{x0 + L / 2} 0 {DRAWER_BOTTOM_Z}" size="0.005" rgba="0 0 0 0"/>
      </body>
    </body>"""


def scene_xml(timestep: float = 0.004) -> str:
    """The whole scene as an MJCF string."""
    kp = ARM_KP
    acts = "\n".join(
        f'<position name="act{i + 1}" joint="joint{i + 1}" kp="{kp[i]}" dampratio="1" timeconst="0.04" '
        f'ctrlrange="{PANDA_LIMITS[i][0]} {PANDA_LIMITS[i][1]}"/>' for i in range(7))
    ox, oy, oz = OBJ_HALF
    return f"""
<mujoco model="gib_drawer">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="3"/>
  <visual><quality shadowsize="0" offsamples="0" numslices="12" numstacks="6" numquads="1"/><global offwidth="256" offheight="256"/></visual>
  <default>
    <joint damping="0.5"/>
    <default class="arm"><joint axis="0 0 1" armature="0.1" damping="2"/></default>
    <default class="finger"><joint type="slide" range="0 {FINGER_MAX}" damping="10" armature="0.01"/></default>
    <default class="link"><geom contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" mass="0"/></default>
    <default class="grip"><geom contype="2" conaffinity="13" condim="4" friction="1.2 0.02 0.001" mass="0.1"/></default>
    <default class="pad"><geom contype="2" conaffinity="13" condim="4" friction="1.5 0.05 0.001" mass="0.05"
        solref="0.01 1" solimp="0.95 0.99 0.001" rgba="0.2 0.2 0.2 1"/></default>
    <default class="static"><geom contype="4" conaffinity="3"/></default>
    <default class="drawer"><geom contype="8" conaffinity="3" rgba="0.75 0.55 0.3 1"/></default>
  </default>
  <worldbody>
    <light pos="0.4 0 1.5" dir="0 0 -1" diffuse="0.7 0.7 0.7" specular="0.1 0.1 0.1"/>
    <light pos="1.2 -0.6 1.0" dir="-0.6 0.4 -0.6" diffuse="0.4 0.4 0.4"/>
    <geom name="table" class="static" type="plane" size="1.2 1.2 0.02" rgba="0.5 0.46 0.4 1"/>
    <camera name="agentview" {_lookat([0.85, 0.42, 0.42], [0.46, -0.04, 0.06])} fovy="45"/>
    <body name="base" pos="0 0 0">
      <geom class="link" type="cylinder" size="0.08 0.05" pos="0 0 0.05" rgba="0.3 0.3 0.3 1"/>
      {_panda_bodies()}
    </body>
    <body name="broccoli" pos="0.5 0.15 {oz}">
      <freejoint name="broccoli"/>
      <geom name="broccoli" type="box" size="{ox} {oy} {oz}" mass="0.08" contype="1" conaffinity="14" condim="4"
            friction="1.2 0.02 0.001" rgba="0.45 0.7 0.3 1"/>
      <geom class="visual" type="sphere" size="0.022" pos="0.016 0 {oz + 0.008}" rgba="0.15 0.5 0.15 1"/>
      <geom class="visual" type="sphere" size="0.02" pos="-0.014 0 {oz + 0.006}" rgba="0.18 0.55 0.18 1"/>
    </body>
    {_cabinet()}
  </worldbody>
  <actuator>
    {acts}
    <position name="finger_left" joint="finger_left" kp="600" ctrlrange="0 {FINGER_MAX}" forcerange="-25 25"/>
    <position name="finger_right" joint="finger_right" kp="600" ctrlrange="0 {FINGER_MAX}" forcerange="-25 25"/>
  </actuator>
</mujoco>
"""
