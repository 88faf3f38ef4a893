"""The biped as URDF, generated from the body model (Table I).

Seven links (trunk, thighs, shanks, feet) and six revolute joints, on a planar base: two
prismatic joints (x forward, z up) and a pitch joint hold the trunk in the sagittal plane, so
the robot cannot roll, yaw or drift sideways.  The written file loads in any URDF tool.

Conventions shared with the pattern (``cosim.kinematics``): angles counter-clockwise seen
with x forward and up (our y, PyBullet's z) — a rotation about PyBullet's -y axis.  The hip and
ankle joints turn about -y, so their positions are hip flexion (thigh - trunk) and ankle
dorsiflexion (foot - shank); the knee turns about +y, so its position is knee flexion
(thigh - shank, > 0 bent).  Every link frame sits at its proximal joint; the legs are offset
sideways (they would overlap in the plane) and do not collide with each other.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from ..actuation.load import JOINT_DAMPING
from ..model.body import LEGS, BodyModel
from ..model.kinematics import foot_com_local

JOINT_AXIS = {"hip": (0, -1, 0), "knee": (0, 1, 0), "ankle": (0, -1, 0)}
BASE_JOINTS = ("base_x", "base_z", "base_pitch")
TINY_MASS = 1e-4  # kg: the planar base's two carrier links (PyBullet needs mass on moving links)
COLORS = {"trunk": "0.55 0.6 0.7 1", "r": "0.85 0.35 0.25 1", "l": "0.25 0.45 0.85 1"}


def lateral_offset(body: BodyModel, leg: str) -> float:
    return (0.5 if leg == "l" else -0.5) * 0.4 * body.foot_length


def _inertial(mass: float, inertia: float, com: tuple[float, float, float]) -> str:
    i = max(inertia, 1e-12)
    return (f'<inertial><origin xyz="{com[0]:.9g} {com[1]:.9g} {com[2]:.9g}" rpy="0 0 0"/>'
            f'<mass value="{mass:.9g}"/>'
            f'<inertia ixx="{i:.9g}" ixy="0" ixz="0" iyy="{i:.9g}" iyz="0" izz="{i:.9g}"/></inertial>')


def _box(size, center, color, collision=False) -> str:
    geometry = f'<geometry><box size="{size[0]:.9g} {size[1]:.9g} {size[2]:.9g}"/></geometry>'
    origin = f'<origin xyz="{center[0]:.9g} {center[1]:.9g} {center[2]:.9g}" rpy="0 0 0"/>'
    text = f'<visual>{origin}{geometry}<material name="c{abs(hash(color)) % 10000}"><color rgba="{color}"/></material></visual>'
    if collision:
        text += f"<collision>{origin}{geometry}</collision>"
    return text


def _joint(name, kind, parent, child, origin, axis, damping: float = 0.0) -> str:
    """A joint; ``damping`` (N·m·s/rad): an actuated joint's own, ``JOINT_DAMPING`` (the base's are free)."""
    limit = '<limit lower="-10" upper="10" effort="1000" velocity="100"/>' if kind == "prismatic" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{origin[0]:.9g} {origin[1]:.9g} {origin[2]:.9g}" rpy="0 0 0"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}<dynamics damping="{damping:.9g}" friction="0"/></joint>')


def contact_radius(body: BodyModel) -> float:
    """The radius of the feet's contact spheres (m): 5 % of the ankle height (0.78 mm on the
    paper's robot), small beside the sole so that a flat foot's contact is its corners."""
    return 0.05 * body.ankle_height


def biped_urdf(body: BodyModel, name: str = "cosim_biped") -> str:
    """URDF text of the planar biped of ``body``."""
    seg = body.segments
    width = 0.4 * body.foot_length  # visual and contact width of the feet and segments
    thin = 0.25 * width
    parts = [f"<?xml version=\"1.0\"?>\n<robot name={quoteattr(name)}>",
             '<link name="world"/>',
             f'<link name="carrier_x">{_inertial(TINY_MASS, 1e-9, (0, 0, 0))}</link>',
             f'<link name="carrier_z">{_inertial(TINY_MASS, 1e-9, (0, 0, 0))}</link>',
             _joint("base_x", "prismatic", "world", "carrier_x", (0, 0, 0), (1, 0, 0)),
             _joint("base_z", "prismatic", "carrier_x", "carrier_z", (0, 0, 0), (0, 0, 1)),
             _joint("base_pitch", "continuous", "carrier_z", "trunk", (0, 0, 0), (0, -1, 0))]
    trunk = seg["trunk"]
    com = trunk.com_from_proximal * trunk.length
    parts.append(f'<link name="trunk">{_inertial(trunk.mass, trunk.inertia, (0, 0, com))}'
                 f'{_box((thin * 2, width * 1.5, trunk.length), (0, 0, trunk.length / 2), COLORS["trunk"])}</link>')
    fx, fz = foot_com_local(body)
    for leg in LEGS:
        y = lateral_offset(body, leg)
        thigh, shank, foot = seg[f"thigh_{leg}"], seg[f"shank_{leg}"], seg[f"foot_{leg}"]
        color = COLORS[leg]
        parts.append(f'<link name="thigh_{leg}">{_inertial(thigh.mass, thigh.inertia, (0, 0, -thigh.com_from_proximal * thigh.length))}'
                     f'{_box((thin, thin, thigh.length), (0, 0, -thigh.length / 2), color)}</link>')
        parts.append(f'<link name="shank_{leg}">{_inertial(shank.mass, shank.inertia, (0, 0, -shank.com_from_proximal * shank.length))}'
                     f'{_box((thin, thin, shank.length), (0, 0, -shank.length / 2), color)}</link>')
        sole_center = (0.5 * (body.ankle_to_toe - body.heel_to_ankle), 0, -0.5 * body.ankle_height)
        # contact geometry: a small sphere under the heel and one under the toe (sphere-plane
        # contacts are exact and steady, where a box this small rocks between its edges in
        # Bullet's solver; two suffice because the planar base cannot roll).  Each sphere's centre
        # is right above its sole corner, so a flat foot touches the floor at the body model's
        # heel and toe: the ends every judge's support polygon counts (and Eq 7-11's points span)
        r = contact_radius(body)
        spheres = "".join(
            f'<collision><origin xyz="{x:.9g} 0 {-body.ankle_height + r:.9g}" rpy="0 0 0"/>'
            f'<geometry><sphere radius="{r:.9g}"/></geometry></collision>'
            for x in (-body.heel_to_ankle, body.ankle_to_toe))
        parts.append(f'<link name="foot_{leg}">{_inertial(foot.mass, foot.inertia, (fx, 0, fz))}'
                     f'{_box((body.foot_length, width, body.ankle_height), sole_center, color)}{spheres}</link>')
        parts.append(_joint(f"hip_{leg}", "continuous", "trunk", f"thigh_{leg}", (0, y, 0), JOINT_AXIS["hip"],
                            JOINT_DAMPING))
        parts.append(_joint(f"knee_{leg}", "continuous", f"thigh_{leg}", f"shank_{leg}", (0, 0, -body.thigh_length), JOINT_AXIS["knee"],
                            JOINT_DAMPING))
        parts.append(_joint(f"ankle_{leg}", "continuous", f"shank_{leg}", f"foot_{leg}", (0, 0, -body.shank_length), JOINT_AXIS["ankle"],
                            JOINT_DAMPING))
    parts.append("</robot>\n")
    return "\n".join(parts)
