#!/usr/bin/env python3
"""Generates the two humanoid URDFs this project ships (g1.urdf, k1.urdf).

Primitive collision shapes only (boxes, capsules, spheres, one cylinder for the paddle blade), solid
inertias computed from the shapes. Every joint carries an XML comment saying where its limits come
from: `public` = the Unitree g1_29dof URDF published by Unitree (unitree_ros), `plausible` = a
human-scaled value chosen here because no public figure was found.

Run: python3 arena/robots/gen_urdf.py   (writes next to this file; the outputs are committed)
"""
import math, os

HERE = os.path.dirname(os.path.abspath(__file__))


def inertia(shape, mass):
    kind = shape[0]
    if kind == "box":
        x, y, z = shape[1]
        return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)
    if kind == "sphere":
        r = shape[1]
        i = 0.4 * mass * r * r
        return (i, i, i)
    if kind in ("capsule", "cylinder"):
        r, l = shape[1], shape[2]
        ixx = mass * (3 * r * r + l * l) / 12
        return (ixx, ixx, 0.5 * mass * r * r)
    raise ValueError(kind)


def geom(shape):
    kind = shape[0]
    if kind == "box":
        return '<box size="%g %g %g"/>' % tuple(shape[1])
    if kind == "sphere":
        return '<sphere radius="%g"/>' % shape[1]
    if kind == "capsule":
        return '<capsule radius="%g" length="%g"/>' % (shape[1], shape[2])
    if kind == "cylinder":
        return '<cylinder radius="%g" length="%g"/>' % (shape[1], shape[2])
    raise ValueError(kind)


class Robot:
    def __init__(self, name, note):
        self.name = name
        self.parts = ['<?xml version="1.0"?>', "<!-- %s -->" % note, '<robot name="%s">' % name]
        self.mass = 0.0
        self.dofs = 0

    def link(self, name, mass, shape=None, xyz=(0, 0, 0), rpy=(0, 0, 0)):
        self.mass += mass
        ishape = shape if shape is not None else ("sphere", 0.02)
        ixx, iyy, izz = inertia(ishape, mass)
        o = '<origin xyz="%g %g %g" rpy="%g %g %g"/>' % (tuple(xyz) + tuple(rpy))
        s = ['  <link name="%s">' % name,
             '    <inertial>%s<mass value="%g"/><inertia ixx="%.6g" ixy="0" ixz="0" iyy="%.6g" iyz="0" izz="%.6g"/></inertial>'
             % (o, mass, ixx, iyy, izz)]
        if shape is not None:
            s.append("    <collision>%s<geometry>%s</geometry></collision>" % (o, geom(shape)))
            s.append("    <visual>%s<geometry>%s</geometry></visual>" % (o, geom(shape)))
        s.append("  </link>")
        self.parts.extend(s)

    def joint(self, name, parent, child, xyz, axis, lo, hi, effort, vel, source):
        self.dofs += 1
        self.parts.append(
            '  <!-- %s: limits %s -->\n  <joint name="%s" type="revolute"><parent link="%s"/><child link="%s"/>'
            '<origin xyz="%g %g %g" rpy="0 0 0"/><axis xyz="%g %g %g"/>'
            '<limit lower="%g" upper="%g" effort="%g" velocity="%g"/></joint>'
            % ((name, source, name, parent, child) + tuple(xyz) + tuple(axis) + (lo, hi, effort, vel)))

    def fixed(self, name, parent, child, xyz, rpy=(0, 0, 0)):
        self.parts.append(
            '  <joint name="%s" type="fixed"><parent link="%s"/><child link="%s"/>'
            '<origin xyz="%g %g %g" rpy="%g %g %g"/></joint>' % ((name, parent, child) + tuple(xyz) + tuple(rpy)))

    def write(self, path):
        self.parts.append("</robot>")
        with open(path, "w") as f:
            f.write("\n".join(self.parts) + "\n")
        print("%s: %d actuated joints, %.2f kg" % (path, self.dofs, self.mass))


def paddle(r, parent, xyz):
    # Blade: a disc of radius 7.5 cm (PHYSICS.md; ITTF leaves blade size free), 12 mm thick with
    # rubbers, mass 0.17 kg (a typical assembled racket). Its face normal is the link's +x axis.
    r.link("paddle", 0.17, ("cylinder", 0.075, 0.012), rpy=(0, math.pi / 2, 0))
    r.fixed("paddle_mount", parent, "paddle", xyz)


def g1():
    r = Robot("g1", "Modelled on the Unitree G1 (29 DoF). Joint limits, efforts and velocities marked public "
              "come from Unitree's g1_29dof URDF; link dimensions and masses are plausible human-scaled "
              "values that add up to about the G1's published 1.32 m and 35 kg.")
    P = "public (Unitree g1_29dof URDF)"
    r.link("pelvis", 3.8, ("box", (0.12, 0.22, 0.12)))
    for side, s in (("left", 1), ("right", -1)):
        r.link(side + "_hip_pitch_link", 1.35, ("sphere", 0.045))
        r.joint(side + "_hip_pitch_joint", "pelvis", side + "_hip_pitch_link", (0, s * 0.064, -0.1), (0, 1, 0), -2.5307, 2.8798, 88, 32, P)
        r.link(side + "_hip_roll_link", 1.5, ("sphere", 0.045))
        lo, hi = (-0.5236, 2.9671) if s > 0 else (-2.9671, 0.5236)
        r.joint(side + "_hip_roll_joint", side + "_hip_pitch_link", side + "_hip_roll_link", (0, s * 0.05, -0.03), (1, 0, 0), lo, hi, 139, 20, P)
        r.link(side + "_hip_yaw_link", 1.7, ("capsule", 0.05, 0.14), xyz=(0, 0, -0.13))
        r.joint(side + "_hip_yaw_joint", side + "_hip_roll_link", side + "_hip_yaw_link", (0, 0, -0.08), (0, 0, 1), -2.7576, 2.7576, 88, 32, P)
        r.link(side + "_knee_link", 1.9, ("capsule", 0.045, 0.18), xyz=(0, 0, -0.15))
        r.joint(side + "_knee_joint", side + "_hip_yaw_link", side + "_knee_link", (0, 0, -0.25), (0, 1, 0), -0.087267, 2.8798, 139, 20, P)
        r.link(side + "_ankle_pitch_link", 0.07)
        r.joint(side + "_ankle_pitch_joint", side + "_knee_link", side + "_ankle_pitch_link", (0, 0, -0.3), (0, 1, 0), -0.87267, 0.5236, 50, 37, P)
        r.link(side + "_ankle_roll_link", 0.6, ("box", (0.2, 0.08, 0.04)), xyz=(0.035, 0, -0.02))
        r.joint(side + "_ankle_roll_joint", side + "_ankle_pitch_link", side + "_ankle_roll_link", (0, 0, -0.017), (1, 0, 0), -0.2618, 0.2618, 50, 37, P)
    r.link("waist_yaw_link", 0.2)
    r.joint("waist_yaw_joint", "pelvis", "waist_yaw_link", (0, 0, 0.06), (0, 0, 1), -2.618, 2.618, 88, 32, P)
    r.link("waist_roll_link", 0.2)
    r.joint("waist_roll_joint", "waist_yaw_link", "waist_roll_link", (0, 0, 0.035), (1, 0, 0), -0.52, 0.52, 50, 37, P)
    r.link("torso_link", 7.8, ("box", (0.12, 0.24, 0.3)), xyz=(0, 0, 0.17))
    r.joint("waist_pitch_joint", "waist_roll_link", "torso_link", (0, 0, 0.02), (0, 1, 0), -0.52, 0.52, 50, 37, P)
    r.link("head_link", 1.2, ("sphere", 0.075))
    r.fixed("head_mount", "torso_link", "head_link", (0, 0, 0.42))
    for side, s in (("left", 1), ("right", -1)):
        r.link(side + "_shoulder_pitch_link", 0.7, ("sphere", 0.045))
        r.joint(side + "_shoulder_pitch_joint", "torso_link", side + "_shoulder_pitch_link", (0, s * 0.16, 0.3), (0, 1, 0), -3.0892, 2.6704, 25, 37, P)
        lo, hi = (-1.5882, 2.2515) if s > 0 else (-2.2515, 1.5882)
        r.link(side + "_shoulder_roll_link", 0.64)
        r.joint(side + "_shoulder_roll_joint", side + "_shoulder_pitch_link", side + "_shoulder_roll_link", (0, s * 0.03, 0), (1, 0, 0), lo, hi, 25, 37, P)
        r.link(side + "_shoulder_yaw_link", 0.6, ("capsule", 0.04, 0.1), xyz=(0, 0, -0.07))
        r.joint(side + "_shoulder_yaw_joint", side + "_shoulder_roll_link", side + "_shoulder_yaw_link", (0, 0, -0.02), (0, 0, 1), -2.618, 2.618, 25, 37, P)
        # Elbow axis -y: positive angle flexes the forearm forward, as on the G1.
        r.link(side + "_elbow_link", 0.6, ("capsule", 0.035, 0.08), xyz=(0, 0, -0.07))
        r.joint(side + "_elbow_joint", side + "_shoulder_yaw_link", side + "_elbow_link", (0, 0, -0.16), (0, -1, 0), -1.0472, 2.0944, 25, 37, P)
        r.link(side + "_wrist_roll_link", 0.1)
        r.joint(side + "_wrist_roll_joint", side + "_elbow_link", side + "_wrist_roll_link", (0, 0, -0.12), (0, 0, 1), -1.97222, 1.97222, 25, 37, P)
        r.link(side + "_wrist_pitch_link", 0.1)
        r.joint(side + "_wrist_pitch_joint", side + "_wrist_roll_link", side + "_wrist_pitch_link", (0, 0, -0.04), (0, 1, 0), -1.61443, 1.61443, 5, 22, P)
        r.link(side + "_wrist_yaw_link", 0.3, ("box", (0.04, 0.06, 0.08)), xyz=(0, 0, -0.05))
        r.joint(side + "_wrist_yaw_joint", side + "_wrist_pitch_link", side + "_wrist_yaw_link", (0, 0, -0.03), (1, 0, 0), -1.61443, 1.61443, 5, 22, P)
    paddle(r, "right_wrist_yaw_link", (0, 0, -0.2))
    r.write(os.path.join(HERE, "g1.urdf"))


def k1():
    r = Robot("k1", "Modelled on the Booster K1 (22 DoF: 2 head, 2x4 arms, 2x6 legs) of the k1_tt report. "
              "No public joint table was found: every limit, effort, velocity, dimension and mass is a "
              "plausible kid-size value (about 0.95 m, 19.5 kg).")
    Q = "plausible (no public K1 figure found)"
    r.link("trunk", 6.5, ("box", (0.1, 0.18, 0.3)), xyz=(0, 0, 0.12))
    r.link("head_yaw_link", 0.2)
    r.joint("head_yaw_joint", "trunk", "head_yaw_link", (0, 0, 0.3), (0, 0, 1), -1.57, 1.57, 6, 12, Q)
    r.link("head_pitch_link", 0.8, ("sphere", 0.065), xyz=(0, 0, 0.07))
    r.joint("head_pitch_joint", "head_yaw_link", "head_pitch_link", (0, 0, 0.02), (0, 1, 0), -0.35, 1.22, 6, 12, Q)
    for side, s in (("left", 1), ("right", -1)):
        r.link(side + "_shoulder_pitch_link", 0.4, ("sphere", 0.035))
        r.joint(side + "_shoulder_pitch_joint", "trunk", side + "_shoulder_pitch_link", (0, s * 0.12, 0.24), (0, 1, 0), -3.31, 1.22, 18, 18, Q)
        lo, hi = (-0.3, 1.57) if s > 0 else (-1.57, 0.3)
        r.link(side + "_shoulder_roll_link", 0.45, ("capsule", 0.03, 0.1), xyz=(0, 0, -0.07))
        r.joint(side + "_shoulder_roll_joint", side + "_shoulder_pitch_link", side + "_shoulder_roll_link", (0, s * 0.02, 0), (1, 0, 0), lo, hi, 18, 18, Q)
        r.link(side + "_elbow_pitch_link", 0.2)
        r.joint(side + "_elbow_pitch_joint", side + "_shoulder_roll_link", side + "_elbow_pitch_link", (0, 0, -0.14), (0, -1, 0), -0.1, 2.1, 18, 18, Q)
        r.link(side + "_elbow_yaw_link", 0.4, ("capsule", 0.028, 0.1), xyz=(0, 0, -0.08))
        r.joint(side + "_elbow_yaw_joint", side + "_elbow_pitch_link", side + "_elbow_yaw_link", (0, 0, -0.02), (0, 0, 1), -2.0, 2.0, 18, 18, Q)
    paddle(r, "right_elbow_yaw_link", (0, 0, -0.24))
    for side, s in (("left", 1), ("right", -1)):
        r.link(side + "_hip_pitch_link", 0.6, ("sphere", 0.035))
        r.joint(side + "_hip_pitch_joint", "trunk", side + "_hip_pitch_link", (0, s * 0.05, -0.06), (0, 1, 0), -1.8, 1.57, 30, 20, Q)
        lo, hi = (-0.3, 1.57) if s > 0 else (-1.57, 0.3)
        r.link(side + "_hip_roll_link", 0.6)
        r.joint(side + "_hip_roll_joint", side + "_hip_pitch_link", side + "_hip_roll_link", (0, s * 0.02, -0.02), (1, 0, 0), lo, hi, 30, 20, Q)
        r.link(side + "_hip_yaw_link", 1.1, ("capsule", 0.04, 0.1), xyz=(0, 0, -0.1))
        r.joint(side + "_hip_yaw_joint", side + "_hip_roll_link", side + "_hip_yaw_link", (0, 0, -0.05), (0, 0, 1), -1.0, 1.0, 30, 20, Q)
        r.link(side + "_knee_link", 1.0, ("capsule", 0.035, 0.12), xyz=(0, 0, -0.1))
        r.joint(side + "_knee_joint", side + "_hip_yaw_link", side + "_knee_link", (0, 0, -0.2), (0, 1, 0), -0.05, 2.3, 60, 14, Q)
        r.link(side + "_ankle_pitch_link", 0.05)
        r.joint(side + "_ankle_pitch_joint", side + "_knee_link", side + "_ankle_pitch_link", (0, 0, -0.21), (0, 1, 0), -0.87, 0.35, 20, 20, Q)
        r.link(side + "_ankle_roll_link", 0.35, ("box", (0.15, 0.06, 0.03)), xyz=(0.025, 0, -0.015))
        r.joint(side + "_ankle_roll_joint", side + "_ankle_pitch_link", side + "_ankle_roll_link", (0, 0, -0.015), (1, 0, 0), -0.3, 0.3, 20, 20, Q)
    r.write(os.path.join(HERE, "k1.urdf"))


if __name__ == "__main__":
    g1()
    k1()
